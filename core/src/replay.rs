//! The replay backend: a recording fed back into a fresh cell.
//!
//! [`ReplayPlugin`] keeps the backend contract ([`crate::backend`]) from a recording made by
//! `run --record` ([`crate::record`]): in `Sense` the recorded joint state, texels and food
//! pressure (and, in a scene with `arm:`, the arm's state); at `Spawn`, on the cell's [`ObjectDue`], the recorded depth frames and the
//! roll-out generator's state after the recorded backend drew from it; in `Act` it compares
//! the cell's commands and its [`Load`] messages with what was recorded. With the same scene
//! and seed the controller and the learner see exactly what they saw, so every command and
//! every load release must come out the same; a difference is reported with its tick.

use crate::backend::{DepthFrames, FoodPressure, Load, ObjectDue};
use crate::episode::EpisodeState;
use crate::hand::{JointCommand, JointState, NUM_JOINTS, NUM_PADS, TactileFrame};
use crate::record::TickRecord;
use crate::schedule::{CellSystems, Hand, RolloutRng, Tick};
use crate::vision::DepthImage;
use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// A difference between the replayed and the recorded cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mismatch {
    /// Tick.
    pub tick: u64,
    /// What differs: `joint N` (a thesis joint's command), `load` (the load release) or
    /// `object` (an object due at another generation than recorded).
    pub what: String,
    /// Recorded.
    pub recorded: String,
    /// Replayed.
    pub replayed: String,
}

/// The replay's state and verdict.
#[derive(Resource, Debug, Default)]
pub struct Replay {
    dir: PathBuf,
    ticks: Vec<TickRecord>,
    next: usize,
    /// Ticks compared.
    pub compared: usize,
    /// Every difference.
    pub mismatches: Vec<Mismatch>,
    /// Set when the recording ran out before the cell finished.
    pub exhausted: bool,
    /// Depth frames the recording names but does not hold.
    pub missing_frames: Vec<String>,
    started: bool,
    loaded: bool,
}

/// The replay backend.
#[derive(Clone)]
pub struct ReplayPlugin {
    dir: PathBuf,
    ticks: std::sync::Arc<Vec<TickRecord>>,
}

impl ReplayPlugin {
    /// Over a recording read with [`crate::record::read_recording`].
    pub fn new(dir: &Path, ticks: Vec<TickRecord>) -> Self {
        Self { dir: dir.to_owned(), ticks: std::sync::Arc::new(ticks) }
    }
}

impl Plugin for ReplayPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(Replay { dir: self.dir.clone(), ticks: (*self.ticks).clone(), ..Default::default() });
        app.add_systems(Tick, (replay_sense.in_set(CellSystems::Sense), replay_act.in_set(CellSystems::Act), replay_spawn.in_set(CellSystems::Spawn)));
    }
}

fn replay_sense(
    mut replay: ResMut<Replay>,
    mut episode: ResMut<EpisodeState>,
    mut hands: Query<(&mut JointState, &mut TactileFrame, &mut FoodPressure), With<Hand>>,
    mut arms: Query<(&mut crate::backend::ArmState, &crate::cell::arm::ArmTrip), With<crate::schedule::ArmMarker>>,
) {
    // Every system of a tick reads the same recorded tick: advance once, at its start.
    if replay.started {
        replay.next += 1;
    }
    replay.started = true;
    let Some(t) = replay.ticks.get(replay.next).cloned() else {
        replay.exhausted = true;
        episode.done = true;
        return;
    };
    for (mut j, mut f, mut food) in &mut hands {
        food.peak_kpa = t.food_kpa;
        food.plastic_mm3 = t.food_plastic_mm3;
        j.position_rad = t.position_rad;
        j.velocity_rad_s = t.velocity_rad_s;
        for (pad, texels) in f.pads.iter_mut().zip(t.pads.iter()).take(NUM_PADS) {
            pad.clone_from(texels);
        }
    }
    // The arm as it was recorded, under the scene's joint names.
    if let Some(a) = &t.arm {
        for (mut state, trip) in &mut arms {
            *state = crate::backend::ArmState {
                names: trip.model.joints.iter().map(|j| j.name.clone()).collect(),
                position_rad: a.position_rad.clone(),
                velocity_rad_s: a.velocity_rad_s.clone(),
                tool_pose: a.tool_pose.map(f64::from),
            };
        }
    }
}

fn replay_act(mut replay: ResMut<Replay>, hands: Query<&JointCommand, With<Hand>>, mut load: MessageReader<Load>) {
    for m in load.read() {
        replay.loaded = *m == Load::Released;
    }
    let Some(t) = replay.ticks.get(replay.next) else { return };
    let Ok(cmd) = hands.single() else { return };
    let tick = t.tick;
    let mut diffs: Vec<Mismatch> = (0..NUM_JOINTS)
        .filter(|&j| cmd.joints[j] != t.commands[j])
        .map(|j| Mismatch { tick, what: format!("joint {j}"), recorded: format!("{:?}", t.commands[j]), replayed: format!("{:?}", cmd.joints[j]) })
        .collect();
    if let Some(recorded) = t.load_released
        && recorded != replay.loaded
    {
        diffs.push(Mismatch { tick, what: "load".into(), recorded: format!("released: {recorded}"), replayed: format!("released: {}", replay.loaded) });
    }
    replay.mismatches.extend(diffs);
    replay.compared += 1;
}

fn replay_spawn(mut replay: ResMut<Replay>, mut due: MessageReader<ObjectDue>, mut rng: ResMut<RolloutRng>, mut cameras: Query<&mut DepthFrames>) {
    let Some(object) = due.read().last().cloned() else { return };
    let Some(t) = replay.ticks.get(replay.next).cloned() else { return };
    if t.generation != object.generation {
        let (tick, recorded) = (t.tick, t.generation);
        replay.mismatches.push(Mismatch {
            tick,
            what: "object".into(),
            recorded: format!("generation {recorded}"),
            replayed: format!("generation {}", object.generation),
        });
        return;
    }
    if let Some(state) = t.rng_after_spawn {
        rng.0 = state;
    }
    if let (Some(k), Ok(mut frames)) = (t.intrinsics, cameras.single_mut()) {
        let base = replay.dir.join("frames").join(format!("gen-{}", t.generation));
        let read = |suffix: &str| DepthImage::read_png(&base.with_extension(suffix));
        match (read("reference.png"), read("object.png")) {
            (Ok(reference), Ok(image)) => {
                *frames = DepthFrames { reference, object: image, intrinsics: Some(k), generation: object.generation, stamps_ns: None }
            }
            (Err(e), _) | (_, Err(e)) => replay.missing_frames.push(format!("gen-{}: {e}", t.generation)),
        }
    }
}
