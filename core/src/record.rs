//! Recording and replay: how a real-hand session is debugged.
//!
//! A recording is a folder: `meta.json` (scene, algorithm, seed, roll-out), `ticks.jsonl`
//! (one line per control tick: the sensor frames the cell read — joint state, the six pads'
//! raw texels — the commands it sent, and on the tick a new object was placed the roll-out
//! generator's state after the backend drew from it) and `frames/` (the camera's depth
//! frames of each object, 16-bit PNG), and `end.json` once the recorded run has finished
//! (the ticks and episodes it holds): a recording without it, or with fewer ticks than it
//! names, is incomplete, and replay says so instead of comparing what is there.
//!
//! [`crate::replay::ReplayPlugin`] is the backend that feeds a recording back into a fresh cell.

use crate::backend::{DepthFrames, FoodPressure, ObjectDue};
use crate::control::GraspController;
use crate::episode::EpisodeState;
use crate::hand::{JointCommand, JointMode, JointState, NUM_JOINTS, TactileFrame};
use crate::schedule::{CellSystems, Hand, RolloutRng, Tick};
use crate::vision::Intrinsics;
use bevy_app::App;
use bevy_ecs::prelude::*;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};

/// What a recording was made of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingMeta {
    /// The scene file.
    pub scene: PathBuf,
    /// Algorithm (command-line name).
    pub algorithm: String,
    /// Seed.
    pub seed: u64,
    /// The recorded roll-out.
    pub rollout: usize,
    /// Episodes.
    pub episodes: usize,
    /// The episodes recorded, when not all of them were (`run --record-episodes`): such a
    /// recording is for viewing and export; replay needs a whole roll-out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub only_episodes: Option<Vec<usize>>,
}

/// The forces and afferents of a tick, N.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TickForces {
    /// Desired grasp force.
    pub desired_n: f64,
    /// SA-I grasp force `F_g`.
    pub grasp_n: f64,
    /// FA-I disturbance `F̃_g`.
    pub disturbance_n: f64,
    /// Left (F3) fingertip force.
    pub left_n: f64,
    /// Right (F1) fingertip force.
    pub right_n: f64,
    /// Left distal pad in contact.
    pub left_contact: bool,
    /// Right distal pad in contact.
    pub right_contact: bool,
}

/// The arm of a tick, in a scene with `arm:` (what the backend's [`crate::backend::ArmState`]
/// said, and the frames that follow from it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmTick {
    /// Joint angles, base outward (the URDF's joint order), rad.
    pub position_rad: Vec<f64>,
    /// Joint speeds, rad/s.
    pub velocity_rad_s: Vec<f64>,
    /// The hand's palm in the cell, as the backend reports it `[x, y, z, qx, qy, qz, qw]`.
    pub tool_pose: [f32; 7],
    /// The arm's frames in the cell ([`crate::arm::ArmModel::frames_in`]: the root link, the
    /// link each joint moves, the tool link), from the joint angles on the scene's mount.
    pub links: Vec<[f32; 7]>,
}

/// One recorded object (`objects.jsonl`, a line per episode's object).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRecord {
    /// The episode generation it belongs to.
    pub generation: u64,
    /// The episode index.
    pub episode: usize,
    /// Food type.
    pub food: String,
    /// Size factor.
    pub scale: f64,
    /// Its shape at that size.
    pub shape: crate::food::FoodShape,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Friction coefficient against the pads.
    pub friction: f64,
}

/// One recorded tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TickRecord {
    /// Clock tick.
    pub tick: u64,
    /// Joint angles, thesis order, rad.
    pub position_rad: [f64; NUM_JOINTS],
    /// Joint velocities, rad/s.
    pub velocity_rad_s: [f64; NUM_JOINTS],
    /// Raw texels of the six pads.
    pub pads: Vec<Vec<u16>>,
    /// The commands the cell sent this tick.
    pub commands: [JointMode; NUM_JOINTS],
    /// Episode generation after this tick.
    pub generation: u64,
    /// The generator's state after the backend's draws, on ticks a new object was placed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rng_after_spawn: Option<ChaCha8Rng>,
    /// Intrinsics of the depth frames saved for this generation, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrinsics: Option<Intrinsics>,
    /// The saved frames' own time stamps (reference, object), ns since the Unix epoch, where
    /// the camera gave them (a ROS 2 driver's header stamps).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_stamps_ns: Option<[u64; 2]>,
    /// The backend's pressure on the food this tick, kPa (damage accounting), if it reports one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub food_kpa: Option<f64>,
    /// The backend's yielded food volume, mm³ (deformable food).
    #[serde(default)]
    pub food_plastic_mm3: Option<f64>,
    /// Whether the load was released onto the grip after this tick (absent in recordings
    /// made before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load_released: Option<bool>,
    /// The episode this tick belongs to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode: Option<usize>,
    /// The controller's phase after this tick (`Idle`, `Closing`, `Holding`, `Opening`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<String>,
    /// Forces and afferents after this tick.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forces: Option<TickForces>,
    /// Every hand link's world pose `[x, y, z, qx, qy, qz, qw]` (URDF walk order): the
    /// backend's ([`crate::backend::LinkPoses`], the simulation's bodies), or else from the
    /// measured joint angles through the URDF's kinematics on the cell's mount
    /// ([`crate::kinematics::palm_mount`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub links: Vec<[f32; 7]>,
    /// The object's world pose, when the backend knows it ([`crate::backend::ObjectPose`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_pose: Option<[f32; 7]>,
    /// The arm, in a scene with `arm:` (absent otherwise: a fixed-frame recording is
    /// unchanged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<ArmTick>,
}

impl TickRecord {
    /// The palm's pose in the cell: where the arm put it, or the fixed frame's mount.
    pub fn palm(&self) -> nalgebra::Isometry3<f64> {
        self.arm.as_ref().map_or_else(crate::kinematics::palm_mount, |a| iso7(&a.tool_pose.map(f64::from)))
    }
}

/// The isometry of `[x, y, z, qx, qy, qz, qw]`.
pub fn iso7(p: &[f64; 7]) -> nalgebra::Isometry3<f64> {
    use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
    Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), UnitQuaternion::from_quaternion(Quaternion::new(p[6], p[3], p[4], p[5])))
}

/// The arm's tick from what the backend reported (`None` before its first report), its
/// frames through the scene's chain on `base`.
pub fn arm_tick(state: &crate::backend::ArmState, model: &crate::arm::ArmModel, base: &nalgebra::Isometry3<f64>) -> Option<ArmTick> {
    if state.position_rad.is_empty() {
        return None;
    }
    Some(ArmTick {
        position_rad: state.position_rad.clone(),
        velocity_rad_s: state.velocity_rad_s.clone(),
        tool_pose: state.tool_pose.map(|v| v as f32),
        links: model.frames_in(base, &state.position_rad).iter().map(pose7).collect(),
    })
}

/// The arm entity's report and chain, as the recorder and the live bridge read them.
pub type ArmView<'a> = (&'a crate::backend::ArmState, &'a crate::cell::arm::ArmTrip);

/// The arm's tick of a cell (`None` without `arm:`).
pub fn arm_of(scene: &crate::scene::Scene, arms: &Query<ArmView<'static>, With<crate::schedule::ArmMarker>>) -> Option<ArmTick> {
    let config = scene.arm.as_ref()?;
    let (state, trip) = arms.iter().next()?;
    arm_tick(state, &trip.model, &config.mount.isometry())
}

impl Serialize for JointMode {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            JointMode::Velocity { velocity_rad_s, acceleration_rad_s2 } => (0u8, velocity_rad_s, acceleration_rad_s2).serialize(s),
            JointMode::Position { position_rad } => (1u8, position_rad, None::<f64>).serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for JointMode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let (kind, a, b): (u8, f64, Option<f64>) = Deserialize::deserialize(d)?;
        match kind {
            0 => Ok(JointMode::Velocity { velocity_rad_s: a, acceleration_rad_s2: b }),
            1 => Ok(JointMode::Position { position_rad: a }),
            k => Err(serde::de::Error::custom(format!("unknown joint mode {k}"))),
        }
    }
}

/// The recorder (a resource of the recorded cell).
#[derive(Resource)]
pub struct Recorder {
    dir: PathBuf,
    ticks: BufWriter<std::fs::File>,
    ticks_written: u64,
    ended: bool,
    /// The hand's kinematics and its links' names, in the walk order.
    kinematics: Option<(std::sync::Arc<crate::kinematics::HandKinematics>, Vec<String>)>,
    only: Option<std::collections::BTreeSet<usize>>,
    /// Episode of each generation placed so far.
    episode_of: std::collections::HashMap<u64, usize>,
    episodes_written: usize,
    /// The first write error, if any (the run goes on; the recording is then incomplete).
    pub error: Option<String>,
}

/// The end marker of a finished recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingEnd {
    /// Ticks in `ticks.jsonl`.
    pub ticks: u64,
    /// Episodes the recorded run finished.
    pub episodes: usize,
}

impl Recorder {
    /// Starts a recording in `dir` (created; an existing recording there is replaced).
    pub fn create(dir: &Path, meta: &RecordingMeta) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir.join("frames"))?;
        std::fs::write(dir.join("meta.json"), serde_json::to_string_pretty(meta).map_err(std::io::Error::other)?)?;
        let ticks = BufWriter::new(std::fs::File::create(dir.join("ticks.jsonl"))?);
        // A new recording replaces an old one whole: no end marker, object or episode of the
        // old one survives.
        for old in ["end.json", "objects.jsonl", "episodes.jsonl"] {
            let _ = std::fs::remove_file(dir.join(old));
        }
        Ok(Self {
            dir: dir.to_owned(),
            ticks,
            ticks_written: 0,
            ended: false,
            kinematics: None,
            only: meta.only_episodes.as_ref().map(|v| v.iter().copied().collect()),
            episode_of: std::collections::HashMap::new(),
            episodes_written: 0,
            error: None,
        })
    }

    /// Records the links' poses too: the backend's [`crate::backend::LinkPoses`] where it has
    /// them, the rest from the joint angles through these kinematics (`names`: the links of
    /// [`crate::kinematics::HandKinematics::link_poses`], in order).
    pub fn with_kinematics(mut self, kinematics: std::sync::Arc<crate::kinematics::HandKinematics>, names: Vec<String>) -> Self {
        self.kinematics = Some((kinematics, names));
        self
    }

    fn selected(&self, generation: u64) -> bool {
        match (&self.only, self.episode_of.get(&generation)) {
            (None, _) => true,
            (Some(set), Some(e)) => set.contains(e),
            (Some(_), None) => false,
        }
    }

    fn append(&mut self, file: &str, value: &impl Serialize) {
        let path = self.dir.join(file);
        let line = serde_json::to_string(value).map_err(std::io::Error::other);
        let written = line.and_then(|l| {
            let mut f = std::fs::OpenOptions::new().create(true).append(true).open(&path)?;
            writeln!(f, "{l}")
        });
        if let Err(e) = written {
            self.error.get_or_insert(format!("{}: {e}", path.display()));
        }
    }

    /// Flushes the tick log.
    pub fn flush(&mut self) {
        if let Err(e) = self.ticks.flush() {
            self.error.get_or_insert(e.to_string());
        }
    }
}

/// Records the tick: runs after every other system of the tick (a tick an object was due
/// saves its depth frames and the generator's state after the backend drew from it).
#[allow(clippy::too_many_arguments, reason = "a bevy system takes the resources and queries it reads and writes as its parameters")]
pub fn record_tick(
    mut rec: ResMut<Recorder>,
    clock: Res<crate::schedule::Clock>,
    episode: Res<EpisodeState>,
    log: Res<crate::episode::EpisodeLog>,
    rng: Res<RolloutRng>,
    mut due: MessageReader<ObjectDue>,
    hands: Query<HandView<'static>, With<Hand>>,
    objects: Query<&crate::backend::ObjectPose>,
    cameras: Query<&DepthFrames>,
    scene: Res<crate::schedule::SceneConfig>,
    arms: Query<ArmView<'static>, With<crate::schedule::ArmMarker>>,
) {
    let mut placed = None;
    for o in due.read() {
        rec.episode_of.insert(o.generation, o.episode);
        placed = Some(o.generation);
        if rec.selected(o.generation) {
            let s = &o.sample;
            let object = ObjectRecord {
                generation: o.generation,
                episode: o.episode,
                food: s.type_name.clone(),
                scale: s.scale,
                shape: s.shape,
                mass_kg: s.mass_kg,
                friction: s.friction,
            };
            rec.append("objects.jsonl", &object);
        }
    }
    while rec.episodes_written < log.records.len() {
        let r = &log.records[rec.episodes_written];
        rec.episodes_written += 1;
        if rec.only.as_ref().is_none_or(|set| set.contains(&r.episode)) {
            let r = r.clone();
            rec.append("episodes.jsonl", &r);
        }
    }
    let Ok((joints, frame, cmd, food, ctrl, aff, link_poses)) = hands.single() else { return };
    let selected = rec.selected(episode.generation);
    if selected {
        let arm = arm_of(&scene.0, &arms);
        record_line(&mut rec, &clock, &episode, &rng, placed, (joints, frame, cmd, food, ctrl, aff, link_poses), &objects, &cameras, arm);
    }
    if episode.done && !rec.ended {
        rec.ended = true;
        rec.flush();
        // Written only by a recording that got every tick down.
        if rec.error.is_none() {
            let end = RecordingEnd { ticks: rec.ticks_written, episodes: episode.index };
            let path = rec.dir.join("end.json");
            if let Err(e) = serde_json::to_string(&end).map_err(std::io::Error::other).and_then(|t| std::fs::write(&path, t)) {
                rec.error.get_or_insert(format!("{}: {e}", path.display()));
            }
        }
    }
}

/// The hand's components a tick's record reads.
pub type HandView<'a> =
    (&'a JointState, &'a TactileFrame, &'a JointCommand, &'a FoodPressure, &'a GraspController, &'a crate::afferents::Afferents, &'a crate::backend::LinkPoses);

/// Writes one tick's line (and, on the tick an object was placed, its depth frames).
#[allow(clippy::too_many_arguments, reason = "the tick's line reads what the recording system hands it: its resources and queries")]
fn record_line(
    rec: &mut Recorder,
    clock: &crate::schedule::Clock,
    episode: &EpisodeState,
    rng: &RolloutRng,
    placed: Option<u64>,
    (joints, frame, cmd, food, ctrl, aff, link_poses): HandView<'_>,
    objects: &Query<&crate::backend::ObjectPose>,
    cameras: &Query<&DepthFrames>,
    arm: Option<ArmTick>,
) {
    let spawned = placed.is_some();
    let mut intrinsics = None;
    let mut frame_stamps_ns = None;
    if let Some(generation) = placed
        && let Some(f) = cameras.iter().find(|f| f.generation == generation && f.intrinsics.is_some())
    {
        let base = rec.dir.join("frames").join(format!("gen-{generation}"));
        let saved = f.reference.write_png(&base.with_extension("reference.png")).and_then(|_| f.object.write_png(&base.with_extension("object.png")));
        match saved {
            Ok(()) => {
                intrinsics = f.intrinsics;
                frame_stamps_ns = f.stamps_ns;
            }
            Err(e) => {
                rec.error.get_or_insert(e.to_string());
            }
        }
    }
    let links = rec.kinematics.as_ref().map(|(k, names)| (k.as_ref(), names.as_slice()));
    let mut line = tick_record(clock, episode, (joints, frame, cmd, food, ctrl, aff, link_poses), objects, links, arm);
    line.rng_after_spawn = spawned.then(|| rng.0.clone());
    line.intrinsics = intrinsics;
    line.frame_stamps_ns = frame_stamps_ns;
    line.episode = rec.episode_of.get(&episode.generation).copied();
    let written = serde_json::to_string(&line).map_err(|e| e.to_string()).and_then(|t| writeln!(rec.ticks, "{t}").map_err(|e| e.to_string()));
    match written {
        Ok(()) => rec.ticks_written += 1,
        Err(e) => {
            rec.error.get_or_insert(e);
        }
    }
}

/// The tick as a recording's line (and the live bridge's messages) see it: sensor frames,
/// commands, forces, phase, link and object poses (links through `kinematics`, the links'
/// names in its walk order, where given), the arm. What only a recording knows (the
/// generator's state, saved frames, the episode index) is left empty.
pub fn tick_record(
    clock: &crate::schedule::Clock,
    episode: &EpisodeState,
    (joints, frame, cmd, food, ctrl, aff, link_poses): HandView<'_>,
    objects: &Query<&crate::backend::ObjectPose>,
    kinematics: Option<(&crate::kinematics::HandKinematics, &[String])>,
    arm: Option<ArmTick>,
) -> TickRecord {
    let mut t = TickRecord {
        tick: clock.tick,
        position_rad: joints.position_rad,
        velocity_rad_s: joints.velocity_rad_s,
        pads: frame.pads.to_vec(),
        commands: cmd.joints,
        generation: episode.generation,
        rng_after_spawn: None,
        intrinsics: None,
        frame_stamps_ns: None,
        food_kpa: food.peak_kpa,
        food_plastic_mm3: food.plastic_mm3,
        load_released: Some(ctrl.load_released),
        episode: None,
        phase: Some(format!("{:?}", ctrl.phase)),
        forces: Some(TickForces {
            desired_n: episode.desired_force_n,
            grasp_n: aff.grasp_force_n,
            disturbance_n: aff.disturbance_n,
            left_n: aff.left_force_n,
            right_n: aff.right_force_n,
            left_contact: aff.left_contact,
            right_contact: aff.right_contact,
        }),
        links: Vec::new(),
        object_pose: objects.iter().find_map(|p| p.0).map(|p| p.map(|v| v as f32)),
        arm,
    };
    if let Some((k, names)) = kinematics {
        t.links = world_links(k, names, &joints.position_rad, &link_poses.0, &t.palm());
    }
    t
}

/// Every link's world pose (what the recording and the live bridge write): the backend's where
/// it reports one (by name), else its parent's (as recorded) times the link's pose relative to
/// it by the kinematics; the palm and links under it without a report, the kinematics on
/// `mount` (the palm's pose: the fixed frame's, or where the arm holds it).
pub fn world_links(
    k: &crate::kinematics::HandKinematics,
    names: &[String],
    q: &[f64; NUM_JOINTS],
    reported: &[(String, [f64; 7])],
    mount: &nalgebra::Isometry3<f64>,
) -> Vec<[f32; 7]> {
    use nalgebra::Isometry3;
    let iso = iso7;
    let fk = k.link_poses(q);
    let mut world: Vec<Isometry3<f64>> = Vec::with_capacity(fk.len());
    for (i, f) in fk.iter().enumerate() {
        let own = names.get(i).and_then(|n| reported.iter().find(|(m, _)| m == n)).map(|(_, p)| iso(p));
        let pose = own.unwrap_or_else(|| match k.parent(i) {
            Some(p) if p < world.len() => world[p] * (fk[p].inverse() * f),
            _ => mount * f,
        });
        world.push(pose);
    }
    world.iter().map(pose7).collect()
}

/// `[x, y, z, qx, qy, qz, qw]` of an isometry.
pub fn pose7(p: &nalgebra::Isometry3<f64>) -> [f32; 7] {
    let (t, q) = (p.translation.vector, p.rotation.coords);
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(|v| v as f32)
}

/// Adds the recorder to a cell (its system runs after the whole tick).
pub fn install_recorder(app: &mut App, recorder: Recorder) {
    app.insert_resource(recorder);
    app.add_systems(Tick, record_tick.after(CellSystems::Observe));
}

/// Why a recording (or a shard) cannot be read: each names the file, and the line where
/// there is one.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file is not there.
    #[error("{}: no such file", .0.display())]
    Missing(PathBuf),
    /// A FIFO, a device or a folder where a file should be.
    #[error("{}: not a regular file (a FIFO or a device is never read)", .0.display())]
    NotRegular(PathBuf),
    /// Larger than its bound.
    #[error("{}: more than the {max}-byte bound", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// The bound, bytes.
        max: u64,
    },
    /// Reading failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A line (1-based) or a whole small file that is not what it should be: too long, not
    /// UTF-8, not the JSON expected, or a tick of the wrong shape.
    #[error("{name}:{line}: {why}")]
    Line {
        /// The file, as named.
        name: String,
        /// Line, 1-based (0: the whole file).
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// The recorded run did not finish, or its files were cut.
    #[error("recording incomplete: {0}")]
    Incomplete(String),
}

impl RecordingError {
    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RecordingError + '_ {
        move |source| RecordingError::Io { path: path.to_owned(), source }
    }
}

/// Largest file of a recording that is read, bytes (a 300-episode roll-out's `ticks.jsonl`
/// is about 60 MB).
pub const MAX_RECORDING_FILE_BYTES: u64 = 2 << 30;
/// Longest line of a recording's JSON-lines files, bytes (a tick is about 3 KB).
pub const MAX_RECORDING_LINE_BYTES: usize = 1 << 20;
/// Largest `meta.json` or `end.json`, bytes.
const MAX_SMALL_FILE_BYTES: u64 = 1 << 20;

/// Whether a file of a recording (or a shard) is there to read: `Ok(false)` when absent, an
/// error when it is not a regular file (a FIFO or a device is never read) or is larger than
/// `max` bytes.
pub fn regular_file(path: &Path, max: u64) -> Result<bool, RecordingError> {
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(RecordingError::io(path)(e)),
        Ok(m) if !m.is_file() => Err(RecordingError::NotRegular(path.to_owned())),
        Ok(m) if m.len() > max => Err(RecordingError::TooLarge { path: path.to_owned(), max }),
        Ok(_) => Ok(true),
    }
}

/// A whole regular file of at most `max` bytes as text (absent, a FIFO, a device or a larger
/// file is an error that names it). What every reader of a recording or a shard goes through.
pub fn read_bounded(path: &Path, max: u64) -> Result<String, RecordingError> {
    if !regular_file(path, max)? {
        return Err(RecordingError::Missing(path.to_owned()));
    }
    // The size is checked again on the read itself: a file that grows meanwhile stops at the bound.
    let mut text = String::new();
    let file = std::fs::File::open(path).map_err(RecordingError::io(path))?;
    std::io::Read::read_to_string(&mut std::io::Read::take(file, max + 1), &mut text).map_err(RecordingError::io(path))?;
    if text.len() as u64 > max {
        return Err(RecordingError::TooLarge { path: path.to_owned(), max });
    }
    Ok(text)
}

/// The values of a JSON-lines file, each line at most [`MAX_RECORDING_LINE_BYTES`], the file
/// at most [`MAX_RECORDING_FILE_BYTES`] and regular (absent: none). Errors name the file and
/// the line.
pub fn read_jsonl<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, RecordingError> {
    if !regular_file(path, MAX_RECORDING_FILE_BYTES)? {
        return Ok(Vec::new());
    }
    let file = std::fs::File::open(path).map_err(RecordingError::io(path))?;
    jsonl_from(std::io::BufReader::new(std::io::Read::take(file, MAX_RECORDING_FILE_BYTES)), &path.display().to_string())
}

/// The values of JSON lines read from `reader` (named `name` in errors), each line at most
/// [`MAX_RECORDING_LINE_BYTES`]; blank lines are skipped.
pub fn jsonl_from<T: serde::de::DeserializeOwned, R: BufRead>(mut reader: R, name: &str) -> Result<Vec<T>, RecordingError> {
    let mut out = Vec::new();
    let mut line = Vec::new();
    for number in 1.. {
        let at = |why: String| RecordingError::Line { name: name.to_owned(), line: number, why };
        line.clear();
        // At most one byte past the bound per line: a line without an end is never read whole.
        let n = std::io::Read::take(&mut reader, MAX_RECORDING_LINE_BYTES as u64 + 1).read_until(b'\n', &mut line).map_err(|e| at(e.to_string()))?;
        if n == 0 {
            break;
        }
        if line.len() > MAX_RECORDING_LINE_BYTES {
            return Err(at(format!("a line longer than {MAX_RECORDING_LINE_BYTES} bytes")));
        }
        let text = std::str::from_utf8(&line).map_err(|e| at(e.to_string()))?;
        if text.trim().is_empty() {
            continue;
        }
        out.push(serde_json::from_str(text).map_err(|e| at(e.to_string()))?);
    }
    Ok(out)
}

/// Whether a recording is complete: its end marker is there and names as many ticks as
/// `ticks.jsonl` holds. `Err` says what is missing.
pub fn check_complete(dir: &Path, ticks: usize) -> Result<RecordingEnd, RecordingError> {
    let path = dir.join("end.json");
    if !regular_file(&path, MAX_SMALL_FILE_BYTES)? {
        return Err(RecordingError::Incomplete(format!("no {} (the recorded run did not finish, or its files were cut)", path.display())));
    }
    let end: RecordingEnd = serde_json::from_str(&read_bounded(&path, MAX_SMALL_FILE_BYTES)?)
        .map_err(|e| RecordingError::Incomplete(format!("{} is unreadable ({e})", path.display())))?;
    if end.ticks as usize != ticks {
        return Err(RecordingError::Incomplete(format!("ticks.jsonl holds {ticks} ticks, the run recorded {}", end.ticks)));
    }
    Ok(end)
}

/// Reads a recording's meta and ticks, and checks each tick's shape: the six pads with their
/// texel counts, ticks in order and each once, one link count for every tick, finite link
/// and object poses. `view`, `export` and `replay` all read a recording here.
pub fn read_recording(dir: &Path) -> Result<(RecordingMeta, Vec<TickRecord>), RecordingError> {
    let meta_path = dir.join("meta.json");
    let meta: RecordingMeta = serde_json::from_str(&read_bounded(&meta_path, MAX_SMALL_FILE_BYTES)?).map_err(|e| RecordingError::Line {
        name: meta_path.display().to_string(),
        line: e.line(),
        why: e.to_string(),
    })?;
    let ticks_path = dir.join("ticks.jsonl");
    if !regular_file(&ticks_path, MAX_RECORDING_FILE_BYTES)? {
        return Err(RecordingError::Missing(ticks_path));
    }
    let ticks: Vec<TickRecord> = read_jsonl(&ticks_path)?;
    check_ticks(&ticks).map_err(|(line, why)| RecordingError::Line { name: ticks_path.display().to_string(), line, why })?;
    Ok((meta, ticks))
}

/// What every tick of a recording must hold for a page, an MCAP or a replay to say the truth;
/// `Err` gives the first tick (its 1-based line) that does not, and why.
pub fn check_ticks(ticks: &[TickRecord]) -> Result<(), (usize, String)> {
    use crate::hand::{NUM_PADS, pad_cells};
    let mut last: Option<u64> = None;
    let links = ticks.iter().find(|t| !t.links.is_empty()).map_or(0, |t| t.links.len());
    let arm = ticks.iter().find_map(|t| t.arm.as_ref()).map(|a| (a.position_rad.len(), a.links.len()));
    for (i, t) in ticks.iter().enumerate() {
        let line = i + 1;
        if t.pads.len() != NUM_PADS {
            return Err((line, format!("{} pads, the hand has {NUM_PADS}", t.pads.len())));
        }
        for (m, texels) in t.pads.iter().enumerate() {
            let (cols, rows) = pad_cells(m);
            if texels.len() != cols * rows {
                return Err((line, format!("pad {m} holds {} texels, it has {cols} × {rows}", texels.len())));
            }
        }
        if last.is_some_and(|l| t.tick <= l) {
            return Err((line, format!("tick {} comes after tick {} (shuffled or duplicated ticks)", t.tick, last.unwrap_or_default())));
        }
        last = Some(t.tick);
        if !t.links.is_empty() && t.links.len() != links {
            return Err((line, format!("{} link poses, the recording's first has {links}", t.links.len())));
        }
        if t.links.iter().chain(t.object_pose.iter()).flatten().any(|v| !v.is_finite()) {
            return Err((line, "a link or object pose that is not finite".to_string()));
        }
        if let (Some(a), Some((joints, frames))) = (&t.arm, arm) {
            if a.position_rad.len() != joints || a.velocity_rad_s.len() != joints {
                return Err((
                    line,
                    format!("the arm's {} angles and {} speeds, the recording's first arm has {joints} joints", a.position_rad.len(), a.velocity_rad_s.len()),
                ));
            }
            if a.links.len() != frames {
                return Err((line, format!("{} arm frames, the recording's first arm has {frames}", a.links.len())));
            }
            let poses = a.links.iter().flatten().chain(&a.tool_pose).map(|&v| f64::from(v));
            if a.position_rad.iter().chain(&a.velocity_rad_s).copied().chain(poses).any(|v| !v.is_finite()) {
                return Err((line, "an arm joint or frame that is not finite".to_string()));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Deserialize)]
    struct Row {
        n: u32,
    }

    #[test]
    fn json_lines_skip_blank_lines_and_name_the_line_of_a_bad_one() {
        let text = "{\"n\": 1}\n\n  \n{\"n\": 2}\n";
        let rows: Vec<Row> = jsonl_from(text.as_bytes(), "t.jsonl").unwrap();
        assert_eq!(rows, [Row { n: 1 }, Row { n: 2 }]);
        let err = jsonl_from::<Row, _>("{\"n\": 1}\n{\"n\": \"two\"}\n".as_bytes(), "t.jsonl").unwrap_err();
        assert!(matches!(&err, RecordingError::Line { name, line: 2, .. } if name == "t.jsonl"), "{err}");
        assert!(err.to_string().starts_with("t.jsonl:2: "), "{err}");
        // A line past the bound is refused without being read whole.
        let long = format!("{{\"n\": 1, \"pad\": \"{}\"}}\n", "x".repeat(MAX_RECORDING_LINE_BYTES));
        let err = jsonl_from::<Row, _>(long.as_bytes(), "t.jsonl").unwrap_err();
        assert!(err.to_string().contains("t.jsonl:1: a line longer than"), "{err}");
    }

    #[test]
    fn a_bounded_read_refuses_what_is_absent_too_large_or_not_a_regular_file() {
        let dir = std::env::temp_dir().join(format!("liftcell-record-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("meta.json");
        std::fs::write(&file, "0123456789").unwrap();
        assert_eq!(read_bounded(&file, 10).unwrap(), "0123456789");
        assert!(matches!(read_bounded(&file, 9), Err(RecordingError::TooLarge { max: 9, .. })));
        assert!(matches!(read_bounded(&dir.join("none.json"), 10), Err(RecordingError::Missing(_))));
        assert!(matches!(read_bounded(&dir, 10), Err(RecordingError::NotRegular(_))));
        assert!(!regular_file(&dir.join("none.json"), 10).unwrap(), "absent is not an error");
        // A missing ticks file is no ticks, a missing meta an error.
        assert!(read_jsonl::<Row>(&dir.join("ticks.jsonl")).unwrap().is_empty());
        assert!(read_recording(&dir.join("nothing")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
