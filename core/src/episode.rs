//! One episode's state while it runs ([`EpisodeState`]), its finished row ([`EpisodeRecord`],
//! a line of `episodes.csv`), the roll-out's log of rows ([`EpisodeLog`]) and the friction
//! limit a row's minimal holding force comes from ([`friction_limit_n`]).

use crate::control::EndReason;
use crate::food::FoodSample;
use crate::learn::EpisodeLearning;
use bevy_ecs::prelude::*;

/// State of the current episode.
#[derive(Resource, Debug, Clone, Default)]
pub struct EpisodeState {
    /// Index of the current episode (0-based); equals the number finished when idle.
    pub index: usize,
    /// Episodes to run.
    pub episodes: usize,
    /// Bumped each time a new object is due (the [`ObjectDue`](crate::backend::ObjectDue) message and the camera's
    /// [`DepthFrames`](crate::backend::DepthFrames) carry it).
    pub generation: u64,
    /// The current object.
    pub sample: Option<FoodSample>,
    /// The visual features of the current object (learner order, mm).
    pub features: Vec<f64>,
    /// Desired grasp force now, N.
    pub desired_force_n: f64,
    /// The first desired force of the episode, N.
    pub initial_force_n: f64,
    /// Sum of the grasp force over the loaded holding ticks, N (the episode's mean force).
    pub force_sum: f64,
    /// Loaded holding ticks so far.
    pub force_ticks: u32,
    /// Highest grasp force while holding, N.
    pub force_peak: f64,
    /// Sum over the loaded ticks of the distal pads' tilt, rad (the friction limit's φ).
    pub tilt_sum: f64,
    /// Highest pressure on the food sustained for [`PRESSURE_TICKS`] ticks so far this
    /// episode, kPa.
    pub peak_pressure_kpa: f64,
    pub(crate) recent_pressure: [f64; PRESSURE_TICKS],
    /// Yielded tissue so far this episode, mm³ (backends that model it).
    pub plastic_mm3: Option<f64>,
    /// The features are still to come from the camera (`features: Vision`).
    pub features_pending: bool,
    /// Consecutive draws the vision pipeline could not measure.
    pub vision_failures: u32,
    /// The hand has been idle for a whole tick: the next episode starts on the next tick.
    /// (Each episode starts on a tick of its own, the boundary a checkpoint is taken at.)
    pub idle_ready: bool,
    /// True when every episode has been run.
    pub done: bool,
    /// Sum of the grasp force over the ticks the arm carried the head across (`arm:`), N.
    pub transport_force_sum: f64,
    /// Those ticks.
    pub transport_ticks: u32,
}

/// Ticks (0.1 s at 30 Hz) a pressure must last to count for damage: a one-tick spike (the
/// closing impact, a contact on the very edge of a pad) does not bruise.
pub const PRESSURE_TICKS: usize = 3;

/// After this many consecutive vision failures the episode is counted as failed, so a
/// broken camera cannot stall a run.
pub const MAX_VISION_RETRIES: u32 = 20;

/// An episode whose object the vision pipeline could not measure: redrawn, and logged here.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SkippedEpisode {
    /// Roll-out.
    pub rollout: usize,
    /// The episode index it would have had.
    pub episode: usize,
    /// The pipeline's answer.
    pub reason: String,
}

/// One finished episode: a row of `episodes.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    /// Roll-out index.
    pub rollout: usize,
    /// Episode index.
    pub episode: usize,
    /// Food type.
    pub food: String,
    /// Index of the food type in the feed.
    pub food_index: usize,
    /// Scale of the object.
    pub scale: f64,
    /// Visual features (mm), learner order.
    pub features: Vec<f64>,
    /// Initial action index.
    pub initial_action: usize,
    /// Initial desired force, N.
    pub initial_force_n: f64,
    /// Held for the hold time; with an arm, also set down in the crate and unbruised (the
    /// thesis's own judgement, the grasp held, is `reason == Held`: [`EpisodeRecord::held`]).
    pub success: bool,
    /// Why it ended.
    pub reason: EndReason,
    /// Learning metrics (zeros for a fixed policy).
    pub learning: EpisodeLearning,
    /// Mean grasp force while loaded, N.
    pub mean_force_n: f64,
    /// Peak grasp force while holding, N.
    pub peak_force_n: f64,
    /// Minimal holding force of this object as it was held, N: the friction limit
    /// `m·g / (2·(μ·cos φ + sin φ))` at the measured pad tilt φ (see [`friction_limit_n`]);
    /// `None` when the object was never loaded.
    pub min_force_n: Option<f64>,
    /// Highest pressure on the food sustained for 0.1 s during the episode, kPa.
    pub peak_pressure_kpa: f64,
    /// The peak pressure passed the food's damage threshold.
    pub damaged: bool,
    /// Volume of tissue that yielded, mm³ (a deformable food; `None` for a rigid one).
    #[serde(default)]
    pub plastic_volume_mm3: Option<f64>,
    /// Bruised: a deformable food's yielded volume passed its `bruise_volume_mm3`; a rigid
    /// food's pressure passed its damage threshold (= `damaged`).
    #[serde(default)]
    pub bruised: bool,
    /// Mean tilt of the distal pads while loaded, rad: `((θ3+θ4) + (θ5+θ6))/2`, the
    /// distal links' flexion from the finger axis; positive = fingertips converge (the
    /// pads cradle the object), 0 = pads parallel to gravity.
    pub pad_tilt_rad: f64,
    /// What the arm's trip asked of the grasp (a scene with `arm:`; absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trip: Option<TripFigures>,
}

impl EpisodeRecord {
    /// Whether the grasp held for the hold time (the thesis's success; on a fixed frame the
    /// same as `success`).
    pub fn held(&self) -> bool {
        self.reason == crate::control::EndReason::Held
    }
}

/// What an arm's trip asked of the grasp in one episode (docs/arm.md).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TripFigures {
    /// The palm's peak acceleration on the trip, m/s².
    pub peak_acceleration_m_s2: f64,
    /// The trip's peak `|g − a| / g` (the factor in `min_force_n`).
    pub load_factor: f64,
    /// Mean grasp force while the arm carried the head across, over `min_force_n` (`None`
    /// when the head was not carried that far).
    pub transport_force_over_minimum: Option<f64>,
    /// Held through the trip and set down inside the crate's walls (where the backend knows
    /// the object's pose; a held head counts as set down where it does not).
    #[serde(default)]
    pub delivered: bool,
}

/// Finished episodes, in order.
#[derive(Resource, Debug, Clone, Default)]
pub struct EpisodeLog {
    /// The rows.
    pub records: Vec<EpisodeRecord>,
    /// Draws skipped because vision failed.
    pub skipped: Vec<SkippedEpisode>,
    /// Roll-out index written into each row.
    pub rollout: usize,
    /// Why the run stopped early (a backend fault), if it did.
    pub stopped: Option<String>,
}

/// The smallest normal force per pad that holds a mass `m` against gravity by friction
/// between two pads tilted by `φ` (positive: the fingertips converge and cradle the object):
/// `m·g / (2·(μ·cos φ + sin φ))`; with parallel pads the textbook `m·g/(2μ)`.
pub fn friction_limit_n(mass_kg: f64, friction: f64, tilt_rad: f64, gravity_m_s2: f64) -> f64 {
    let k = friction * tilt_rad.cos() + tilt_rad.sin();
    if k > 1e-9 { mass_kg * gravity_m_s2 / (2.0 * k) } else { f64::INFINITY }
}

#[cfg(test)]
mod tests {
    use super::friction_limit_n;

    #[test]
    fn the_friction_limit_is_m_g_over_2_mu_between_parallel_pads() {
        assert!((friction_limit_n(0.6, 0.5, 0.0, 9.81) - 5.886).abs() < 1e-12);
        // A cradle (fingertips converging) needs less, diverging pads need more.
        assert!(friction_limit_n(0.6, 0.5, 0.2, 9.81) < 5.886);
        assert!(friction_limit_n(0.6, 0.5, -0.2, 9.81) > 5.886);
        // Pads diverging past the friction angle cannot hold at all.
        assert!(friction_limit_n(0.6, 0.5, -0.5, 9.81).is_infinite());
    }
}
