//! The tick's vocabulary, shared by the cell and every backend: the schedule ([`Tick`]), its
//! ordered sets ([`CellSystems`]), the resources every system may read ([`SceneConfig`],
//! [`Clock`], [`RolloutRng`]) and the entity markers ([`Hand`], [`FoodObject`], [`Camera`]).
//!
//! A backend imports this module and [`crate::backend`] only; the cell itself ([`crate::cell`])
//! chains the sets and adds the core systems.

use crate::food::FoodSample;
use crate::scene::{CameraConfig, Scene};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SystemSet};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// The schedule that runs one control tick.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Tick;

/// The ordered phases of one tick (see the module docs).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CellSystems {
    /// Backend fills sensor components.
    Sense,
    /// Afferents.
    Perceive,
    /// Phase machine and episode judgement.
    Judge,
    /// Learning at episode end.
    Learn,
    /// Desired-force choice.
    Decide,
    /// Joint commands.
    Control,
    /// Backend sends commands.
    Act,
    /// Backend advances time.
    Step,
    /// Episode bookkeeping.
    Episode,
    /// A camera source that is not the backend's takes the new episode's reference frame
    /// (the empty support), before the object is placed.
    Reference,
    /// Backend spawns the new object.
    Spawn,
    /// A camera source that is not the backend's takes the frame with the object, and fills
    /// the camera's `DepthFrames`; live publishers read the finished tick.
    Observe,
}

/// The scene this cell runs.
#[derive(Resource, Clone)]
pub struct SceneConfig(pub Arc<Scene>);

/// Simulated (or wall) time of the cell.
#[derive(Resource, Debug, Clone, Default)]
pub struct Clock {
    /// Ticks since start.
    pub tick: u64,
    /// Seconds per tick.
    pub dt_s: f64,
}

impl Clock {
    /// Seconds since start.
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.dt_s
    }
}

/// The roll-out's one seeded random generator: every random draw of the cell comes from it.
#[derive(Resource, Debug, Clone)]
pub struct RolloutRng(pub ChaCha8Rng);

impl RolloutRng {
    /// Stream `rollout` of `seed`: roll-outs are independent and each reproducible.
    pub fn new(seed: u64, rollout: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(rollout);
        Self(rng)
    }
}

/// Marks the hand entity.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Hand;

/// The food object entity; its sample is the episode's object.
#[derive(Component, Debug, Clone, Default)]
pub struct FoodObject {
    /// The object currently spawned.
    pub sample: Option<FoodSample>,
}

/// Marks the arm entity (a scene with `arm:`).
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct ArmMarker;

/// The camera entity.
#[derive(Component, Debug, Clone)]
pub struct Camera(pub CameraConfig);
