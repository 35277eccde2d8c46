//! The backend contract: what a backend is, in one place.
//!
//! A backend turns the cell's joint commands into motion and fills the cell's sensor
//! components; nothing above it knows which backend runs. liftcell has three: the rapier
//! simulation (`liftcell-sim-rapier`), the real SDH2 with its DSACON32m pads (`liftcell-sdh`,
//! or the emulator behind it) and the replay of a recording ([`crate::replay::ReplayPlugin`]).
//!
//! # Where it runs
//! A backend adds systems to four of the cell's sets ([`crate::cell::CellSystems`]) only,
//! every tick, in this order within the pipeline:
//!
//! | set | the backend … |
//! |---|---|
//! | `Sense` (first) | fills the hand's [`JointState`] and [`TactileFrame`]; optionally [`FoodPressure`]; sets [`BackendFault`] when its hardware is gone |
//! | `Act` | reads the hand's [`JointCommand`] and the [`Load`] messages, and sends them on |
//! | `Step` | advances time by one control tick (physics sub-steps, or waiting for the tick's deadline) |
//! | `Spawn` (last) | reads [`ObjectDue`] and puts that object in place; with `features: Vision`, fills the camera's [`DepthFrames`] for it |
//!
//! # What it reads
//! * The hand entity's [`JointCommand`] (`Act`): one [`crate::hand::JointMode`] per thesis
//!   joint, already through the safety clamp.
//! * [`ObjectDue`] (`Spawn`): a new episode's object, with its sample (type, size, mass,
//!   friction, tissue). Written once per episode by the cell.
//! * [`Load`] (`Act`): the controller released the load (the simulation switches gravity on,
//!   a real cell's support is taken away) or took it back at the episode's end. Written on
//!   the tick the state changes.
//! * [`crate::cell::SceneConfig`], [`crate::cell::RolloutRng`] (the roll-out's one random
//!   stream: a backend that draws from it, as the simulated camera does, draws in `Spawn`).
//!
//! # What it writes
//! * [`JointState`] (thesis order, rad, rad/s) and [`TactileFrame`] (six pads of raw 12-bit
//!   texels in the DSA's matrix order), every tick, on the hand entity.
//! * [`FoodPressure`], when it can tell the food's own pressure (the simulation can; a real
//!   hand cannot, and the cell then uses the texels).
//! * [`DepthFrames`] on the camera entity, at `Spawn`, stamped with the episode's generation.
//! * [`BackendFault`] (`Sense`), once the hardware is gone: the running episode ends as
//!   `link_lost`, no new one starts, the run ends with what it has.
//!
//! # Its settings and its plugin
//! A backend's scene settings are one variant of [`crate::scene::BackendConfig`], checked
//! with every other scene value by [`crate::scene::Scene::check`] (file:line:col errors). The
//! [`Backend`] trait ties a backend's plugin to that variant: `from_scene` refuses a scene
//! that selects another backend, and [`installer`] makes the cell's
//! [`crate::cell::BackendInstaller`] from it. The conformance suite in `tests/backends.rs`
//! runs the same scripted episode through every backend.

use crate::cell::CellSystems;
use crate::food::FoodSample;
use crate::scene::Scene;
use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;

pub use crate::hand::{JointCommand, JointState, TactileFrame};

/// A new episode's object is due (written by the cell in `Episode`, read by the backend in
/// `Spawn` of the same tick).
#[derive(Message, Debug, Clone)]
pub struct ObjectDue {
    /// The episode's generation (the same stamp [`DepthFrames::generation`] carries).
    pub generation: u64,
    /// The episode index within the roll-out.
    pub episode: usize,
    /// What to put between the fingers.
    pub sample: FoodSample,
}

/// The controller released the load onto the grip, or took it back (written by the cell in
/// `Control` on the tick the state changes, read by the backend in `Act`).
#[derive(Message, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Load {
    /// The object now hangs in the grip: gravity on, the support taken away.
    Released,
    /// The episode ended: the object is supported again (weightless in simulation).
    Supported,
}

/// A backend that lost its hardware (link gone, no replies, a controller fault) says so
/// here, in `Sense`: the cell fails the running episode ([`crate::control::EndReason::LinkLost`]),
/// starts no new one, and ends the run with what it has (records, learner state).
#[derive(Resource, Debug, Clone, Default)]
pub struct BackendFault(pub Option<String>);

/// The highest pressure on the food this tick, kPa, when the backend can tell (the
/// simulation knows the food's own contact patch); otherwise the cell uses the texels.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct FoodPressure {
    /// Peak pressure, kPa.
    pub peak_kpa: Option<f64>,
    /// Volume of the food's tissue that has yielded so far this episode, mm³ (a deformable
    /// food in simulation; `None` where the backend cannot know it).
    pub plastic_mm3: Option<f64>,
}

/// The camera's depth frames of the current episode (filled by the backend at `Spawn`).
#[derive(Component, Debug, Clone, Default)]
pub struct DepthFrames {
    /// Support without the object.
    pub reference: crate::vision::DepthImage,
    /// Support with the object.
    pub object: crate::vision::DepthImage,
    /// Intrinsics of both frames.
    pub intrinsics: Option<crate::vision::Intrinsics>,
    /// The episode generation these frames belong to.
    pub generation: u64,
}

/// A backend a scene selects: a bevy plugin that keeps the contract above, built from the
/// scene variant that names it. (Replay is started from a recording, not a scene:
/// [`crate::replay::ReplayPlugin::new`].)
pub trait Backend: Plugin + Clone {
    /// The scene's name for it (`Sim`, `Sdh`).
    const NAME: &'static str;

    /// Builds the plugin for `scene`; an error when the scene selects another backend or the
    /// backend's own files (a URDF, a recording) cannot be read.
    fn from_scene(scene: &Scene) -> Result<Self, String>;
}

/// The cell's installer for a built backend plugin (cloned into every roll-out's cell).
pub fn installer<B: Backend>(backend: B) -> Box<crate::cell::BackendInstaller> {
    Box::new(move |app: &mut App| {
        app.add_plugins(backend.clone());
    })
}

/// Registers the contract's messages in a cell and rotates their buffers once per tick,
/// after `Spawn` (the cell's schedule is not bevy's main one, so nothing else would).
pub(crate) fn install_messages(app: &mut App) {
    app.init_resource::<Messages<ObjectDue>>().init_resource::<Messages<Load>>();
    app.add_systems(crate::cell::Tick, rotate_messages.after(CellSystems::Spawn));
}

fn rotate_messages(mut due: ResMut<Messages<ObjectDue>>, mut load: ResMut<Messages<Load>>) {
    due.update();
    load.update();
}
