//! `liftcell view`: one self-contained HTML page that replays recorded episodes — the hand
//! and the food in 3-D, the six pads' texels as heatmaps, the forces over time with the
//! phases, and the vision pipeline's stages. Everything (script, data, images) is inline: the
//! page opens from `file://` with no network. The drawing code is this project's own
//! (`src/view.js`, a canvas renderer), so no JavaScript library is bundled.

use base64::Engine as _;
use liftcell_core::episode::EpisodeRecord;
use liftcell_core::hand::{NUM_PADS, pad_cells};
use liftcell_core::kinematics::HandKinematics;
use liftcell_core::record::{ObjectRecord, RecordingMeta, TickRecord};
use liftcell_core::scene::{FeedType, Scene};
use liftcell_core::vision::{DepthImage, VisionParams, write_debug_images};
use serde::Serialize;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

const TEMPLATE: &str = include_str!("view.html");
const SCRIPT: &str = include_str!("view.js");

/// A recording read back for viewing and export.
pub struct Recorded {
    /// Its meta.
    pub meta: RecordingMeta,
    /// Every recorded tick.
    pub ticks: Vec<TickRecord>,
    /// The recorded episodes' objects.
    pub objects: Vec<ObjectRecord>,
    /// The recorded episodes' outcomes.
    pub episodes: Vec<EpisodeRecord>,
}

use liftcell_core::record::read_jsonl;

/// Most episodes one page shows.
pub const MAX_PAGE_EPISODES: usize = 30;

/// Why a recording cannot be shown (or exported) truthfully.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// One of its files cannot be read.
    #[error("{0}")]
    Read(#[from] liftcell_core::record::RecordingError),
    /// It is not what a page or an MCAP can show: it predates them, it was cut, or its ticks
    /// name an object or links it does not hold.
    #[error("{}: {why}", dir.display())]
    Recording {
        /// The recording.
        dir: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// The scene's hand or arm (its URDF) cannot be read.
    #[error("the scene's hand or arm: {0}")]
    Hand(String),
    /// A depth frame it names cannot be read.
    #[error("the recording's depth frame is unreadable: {0}")]
    Frame(#[source] liftcell_core::vision::DepthError),
    /// An episode asked for that it does not hold.
    #[error("--episode: episode {episode} is not in the recording (it holds {holds})")]
    Episode {
        /// The episode asked for.
        episode: usize,
        /// The episodes it holds.
        holds: String,
    },
    /// Writing the page failed.
    #[error("the page: {0}")]
    Page(String),
}

impl Recorded {
    /// Reads a recording folder (`run --record`) through the one reader `replay` uses too
    /// (`liftcell_core::record::read_recording`: bounded regular files, each tick's shape),
    /// and refuses what a page or an MCAP could not show truthfully: no objects, a cut
    /// recording (against its own `end.json`), ticks of a generation no object names.
    pub fn read(dir: &Path) -> Result<Self, ViewError> {
        let bad = |why: String| ViewError::Recording { dir: dir.to_owned(), why };
        let (meta, ticks) = liftcell_core::record::read_recording(dir)?;
        let objects: Vec<ObjectRecord> = read_jsonl(&dir.join("objects.jsonl"))?;
        let episodes = read_jsonl(&dir.join("episodes.jsonl"))?;
        if objects.is_empty() {
            return Err(bad("no objects.jsonl: the recording predates what `view` and `export` need (record it again)".into()));
        }
        // A cut or emptied recording is never shown (or exported) as whole.
        liftcell_core::record::check_complete(dir, ticks.len()).map_err(|e| bad(e.to_string()))?;
        let known: std::collections::BTreeSet<u64> = objects.iter().map(|o| o.generation).collect();
        if let Some((i, t)) = ticks.iter().enumerate().find(|(_, t)| t.generation > 0 && !known.contains(&t.generation)) {
            return Err(bad(format!(
                "ticks.jsonl line {}: tick {} is of object generation {}, which objects.jsonl does not name",
                i + 1,
                t.tick,
                t.generation
            )));
        }
        Ok(Self { meta, ticks, objects, episodes })
    }

    /// Checks the recorded poses against the scene: one per link of the hand's URDF, or none;
    /// the arm's joints and frames as many as the scene's arm has, and no arm without one.
    pub fn check_links(&self, dir: &Path, scene: &Scene) -> Result<(), ViewError> {
        let bad = |why: String| ViewError::Recording { dir: dir.to_owned(), why };
        let shapes = liftcell_core::kinematics::link_shapes(&scene.urdf_path()).map_err(|e| ViewError::Hand(e.to_string()))?;
        if let Some(t) = self.ticks.iter().find(|t| !t.links.is_empty() && t.links.len() != shapes.len()) {
            return Err(bad(format!(
                "tick {} holds {} link poses; the scene's hand ({}) has {} links",
                t.tick,
                t.links.len(),
                scene.urdf_path().display(),
                shapes.len()
            )));
        }
        let Some(t) = self.ticks.iter().find(|t| t.arm.is_some()) else { return Ok(()) };
        let Some(config) = &scene.arm else {
            return Err(bad(format!("tick {} holds an arm's state; the scene ({}) has no arm", t.tick, scene.source.display())));
        };
        let model = arm_model(scene)?.ok_or_else(|| ViewError::Hand("no arm".into()))?;
        let wrong = |a: &liftcell_core::record::ArmTick| a.position_rad.len() != model.dof() || a.links.len() != model.frame_names().len();
        match self.ticks.iter().find(|t| t.arm.as_ref().is_some_and(wrong)) {
            Some(t) => Err(bad(format!(
                "tick {} holds an arm of {} joints and {} frames; the scene's arm ({}) has {} joints and {} frames",
                t.tick,
                t.arm.as_ref().map_or(0, |a| a.position_rad.len()),
                t.arm.as_ref().map_or(0, |a| a.links.len()),
                config.urdf.display(),
                model.dof(),
                model.frame_names().len()
            ))),
            None => Ok(()),
        }
    }

    /// The recorded episode indices, in order.
    pub fn episode_indices(&self) -> Vec<usize> {
        self.objects.iter().map(|o| o.episode).collect()
    }

    /// The ticks of episode `episode` (those of its object's generation).
    pub fn ticks_of(&self, episode: usize) -> Vec<&TickRecord> {
        let Some(o) = self.objects.iter().find(|o| o.episode == episode) else { return Vec::new() };
        self.ticks.iter().filter(|t| t.generation == o.generation).collect()
    }
}

/// The scene's arm, read from its URDF (`None` without `arm:`).
fn arm_model(scene: &Scene) -> Result<Option<liftcell_core::arm::ArmModel>, ViewError> {
    scene.arm.as_ref().map(|a| liftcell_core::arm::ArmModel::from_urdf(&a.urdf, &a.tool_link).map_err(|e| ViewError::Hand(e.to_string()))).transpose()
}

/// The page's arm: its frames' names, its URDF collision shapes on them, the support and the
/// crate's boxes (`null` without `arm:`).
fn arm_panel(scene: &Scene) -> Result<Value, ViewError> {
    let (Some(config), Some(model)) = (&scene.arm, arm_model(scene)?) else { return Ok(Value::Null) };
    let shapes: Vec<Value> = model
        .shapes
        .iter()
        .map(|s| {
            let pose = liftcell_core::record::pose7(&s.pose).map(|v| round(f64::from(v), 6));
            let kind = match s.kind {
                liftcell_core::arm::ArmShapeKind::Cylinder { radius_m, length_m } => json!({ "cylinder": [radius_m, length_m] }),
                liftcell_core::arm::ArmShapeKind::Box { size_m } => json!({ "box": size_m }),
                liftcell_core::arm::ArmShapeKind::Sphere { radius_m } => json!({ "sphere": radius_m }),
            };
            json!({ "frame": s.link, "pose": pose, "shape": kind })
        })
        .collect();
    let boxes = |b: &[liftcell_core::arm::config::BoxSpec]| b.iter().map(|b| json!({ "centre": b.centre_m, "size": b.size_m })).collect::<Vec<_>>();
    Ok(json!({
        "joints": model.joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
        "frames": model.frame_names(),
        "shapes": shapes,
        "support": boxes(std::slice::from_ref(&config.support)),
        "crate": boxes(&config.crate_spec.boxes()),
    }))
}

fn round(v: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (v * k).round() / k
}

fn png_data_url(write: impl FnOnce(&Path) -> Result<(), String>) -> Result<String, String> {
    let tmp = std::env::temp_dir().join(format!("liftcell-view-{}-{}.png", std::process::id(), rand_suffix()));
    write(&tmp)?;
    let bytes = std::fs::read(&tmp).map_err(|e| e.to_string());
    let _ = std::fs::remove_file(&tmp);
    Ok(format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(bytes?)))
}

fn rand_suffix() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

/// A depth image as an 8-bit grey PNG over the depth range `[lo, hi]` mm (near = bright,
/// 0 = no reading = black).
fn depth_png(d: &DepthImage, (lo, hi): (u16, u16)) -> Result<String, String> {
    let span = f64::from(hi.saturating_sub(lo).max(1));
    let img = image::GrayImage::from_fn(d.width as u32, d.height as u32, |x, y| {
        let v = d.data[y as usize * d.width + x as usize];
        image::Luma([if v == 0 { 0 } else { (255.0 - 200.0 * (f64::from(v.clamp(lo, hi) - lo) / span)) as u8 }])
    });
    png_data_url(|p| img.save(p).map_err(|e| e.to_string()))
}

/// The vision panel of one episode: the depth pair, the pipeline's stages, its result.
fn vision_panel(dir: &Path, generation: u64, tick: Option<&TickRecord>, params: &VisionParams) -> Result<Value, ViewError> {
    // No intrinsics on the placing tick: no frames were recorded (features: GroundTruth).
    let Some(k) = tick.and_then(|t| t.intrinsics) else { return Ok(Value::Null) };
    let base = dir.join("frames").join(format!("gen-{generation}"));
    // Recorded but unreadable is an error, never "no frames".
    let read = |name: &str| {
        let p = base.with_extension(name);
        DepthImage::read_png(&p).map_err(ViewError::Frame)
    };
    let (reference, object) = (read("reference.png")?, read("object.png")?);
    let stages = std::env::temp_dir().join(format!("liftcell-view-stages-{}-{}", std::process::id(), rand_suffix()));
    let result = write_debug_images(&reference, &object, &k, params, &stages);
    let mut images = serde_json::Map::new();
    // One depth range for both frames (the object's top to the support), 5 mm of margin.
    let valid = || reference.data.iter().chain(&object.data).copied().filter(|&v| v > 0);
    let range = (valid().min().unwrap_or(0).saturating_sub(5), valid().max().unwrap_or(1).saturating_add(5));
    for (name, img) in [("reference", &reference), ("object", &object)] {
        if let Ok(url) = depth_png(img, range) {
            images.insert(name.into(), url.into());
        }
    }
    for (name, file) in [("difference", "1_difference.png"), ("threshold", "2_threshold.png"), ("contour", "4_contour.png")] {
        if let Ok(bytes) = std::fs::read(stages.join(file)) {
            images.insert(name.into(), format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(bytes)).into());
        }
    }
    let _ = std::fs::remove_dir_all(&stages);
    let result = match result {
        Ok(Ok(objects)) => serde_json::to_value(&objects[0]).unwrap_or(Value::Null),
        Ok(Err(e)) => json!({ "error": e.to_string() }),
        Err(e) => json!({ "error": e.to_string() }),
    };
    Ok(json!({ "images": images, "result": result }))
}

#[derive(Serialize)]
struct TickView {
    t: u64,
    phase: String,
    loaded: bool,
    /// desired, F_g, F̃_g, left, right (N).
    f: [f64; 5],
    links: Vec<[f64; 7]>,
    obj: Option<[f64; 7]>,
    /// The arm's frames (a scene with `arm:`).
    #[serde(skip_serializing_if = "Option::is_none")]
    arm: Option<Vec<[f64; 7]>>,
    pads: Vec<Vec<u16>>,
    /// Distal pad faces (F3 left, F1 right): centre and inward normal, world frame.
    faces: Vec<[f64; 6]>,
}

/// The page's data for the chosen episodes of a recording.
pub fn page_data(dir: &Path, rec: &Recorded, scene: &Scene, feed: &[FeedType], episodes: &[usize]) -> Result<Value, ViewError> {
    let urdf = scene.urdf_path();
    let shapes = liftcell_core::kinematics::link_shapes(&urdf).map_err(|e| ViewError::Hand(e.to_string()))?;
    let kin = HandKinematics::cached(&urdf).map_err(|e| ViewError::Hand(e.to_string()))?;
    let mut out = Vec::new();
    for &e in episodes {
        let Some(object) = rec.objects.iter().find(|o| o.episode == e) else {
            return Err(ViewError::Episode { episode: e, holds: list(&rec.episode_indices()) });
        };
        let ticks = rec.ticks_of(e);
        let food = feed.iter().find(|t| t.spec.name == object.food);
        let vision = food.map(|t| t.spec.vision).unwrap_or_default();
        let feature_names: Vec<String> = food.map(|t| t.learner.ranges.features.iter().map(|f| f.name.clone()).collect()).unwrap_or_default();
        let views: Vec<TickView> = ticks
            .iter()
            .map(|t| {
                let f = t.forces.unwrap_or(liftcell_core::record::TickForces {
                    desired_n: 0.0,
                    grasp_n: 0.0,
                    disturbance_n: 0.0,
                    left_n: 0.0,
                    right_n: 0.0,
                    left_contact: false,
                    right_contact: false,
                });
                let faces = [
                    liftcell_core::hand::pad_index(liftcell_core::hand::Finger::F3, liftcell_core::hand::PadPart::Distal),
                    liftcell_core::hand::pad_index(liftcell_core::hand::Finger::F1, liftcell_core::hand::PadPart::Distal),
                ]
                .iter()
                .filter_map(|&k| kin.pad_face(&t.position_rad, k))
                .map(|(c, n)| {
                    let mount = t.palm();
                    let (c, n) = (mount * c, mount.rotation * n);
                    [c.x, c.y, c.z, n.x, n.y, n.z].map(|v| round(v, 4))
                })
                .collect();
                TickView {
                    t: t.tick,
                    phase: t.phase.clone().unwrap_or_default(),
                    loaded: t.load_released.unwrap_or(false),
                    f: [f.desired_n, f.grasp_n, f.disturbance_n, f.left_n, f.right_n].map(|v| round(v, 3)),
                    links: t.links.iter().map(|p| p.map(|v| round(f64::from(v), 5))).collect(),
                    obj: t.object_pose.map(|p| p.map(|v| round(f64::from(v), 5))),
                    arm: t.arm.as_ref().map(|a| a.links.iter().map(|p| p.map(|v| round(f64::from(v), 5))).collect()),
                    pads: t.pads.clone(),
                    faces,
                }
            })
            .collect();
        let record = rec.episodes.iter().find(|r| r.episode == e);
        out.push(json!({
            "episode": e,
            "object": object,
            "record": record,
            "feature_names": feature_names,
            "vision": vision_panel(dir, object.generation, ticks.iter().find(|t| t.intrinsics.is_some()).copied(), &vision)?,
            "ticks": views,
        }));
    }
    Ok(json!({
        "title": format!("{} — {} (seed {}, roll-out {})", scene.name, rec.meta.algorithm, rec.meta.seed, rec.meta.rollout),
        "rate_hz": scene.controller.rate_hz,
        "pa_per_count": scene.hand.pads.pressure_pa_per_count,
        "pad_cells": (0..NUM_PADS).map(pad_cells).collect::<Vec<_>>(),
        "links": shapes,
        "arm": arm_panel(scene)?,
        "camera": { "position": scene.camera.position_m, "look_at": scene.camera.look_at_m },
        "episodes": out,
    }))
}

fn list(v: &[usize]) -> String {
    v.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
}

/// The whole page: the template with the script and the data inline. The page's Content
/// Security Policy runs exactly its own script, named by its SHA-256 (no `'unsafe-inline'`),
/// and the data sits in a JSON block that never runs; the script puts the data's strings in
/// as text, so nothing a recording holds can run when the page is opened.
pub fn render_page(data: &Value) -> Result<String, ViewError> {
    use base64::Engine as _;
    use sha2::Digest as _;
    // Inside a <script> element nothing may close it: `</` is written `<\/` (valid JSON).
    let json = serde_json::to_string(data).map_err(|e| ViewError::Page(e.to_string()))?.replace("</", "<\\/");
    let hash = base64::engine::general_purpose::STANDARD.encode(sha2::Sha256::digest(SCRIPT.as_bytes()));
    Ok(TEMPLATE.replacen("LIFTCELL_SCRIPT_SHA256", &hash, 1).replacen("/*LIFTCELL_SCRIPT*/", SCRIPT, 1).replacen("/*LIFTCELL_DATA*/", &json, 1))
}
