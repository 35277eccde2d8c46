//! Records for tests of what reads a run (here and in the results files).

use liftcell_core::control::EndReason;
use liftcell_core::episode::EpisodeRecord;
use liftcell_core::learn::EpisodeLearning;

/// An episode of food `x`: held with 4 N mean against a 2 N minimum, or dropped; bruised
/// on the last episode of each ten and every fourth before it.
pub fn record(rollout: usize, episode: usize, success: bool) -> EpisodeRecord {
    EpisodeRecord {
        rollout,
        episode,
        food: "x".into(),
        food_index: 0,
        scale: 1.0,
        features: vec![],
        initial_action: 0,
        initial_force_n: 0.0,
        success,
        reason: if success { EndReason::Held } else { EndReason::Dropped },
        learning: EpisodeLearning::default(),
        mean_force_n: 4.0,
        peak_force_n: 5.0,
        min_force_n: Some(2.0),
        pad_tilt_rad: 0.0,
        peak_pressure_kpa: if success { 10.0 } else { 80.0 },
        damaged: !success,
        // Bruised: the last episode of each roll-out and every fourth before it.
        plastic_volume_mm3: Some(if episode % 4 == 1 || episode == 9 { 900.0 } else { 0.0 }),
        bruised: episode % 4 == 1 || episode == 9,
        trip: None,
    }
}

/// A run of `rollouts` × `episodes` of LIFT at seed 0, feeding food `x`, holding `records`.
pub fn run(records: Vec<EpisodeRecord>, rollouts: usize, episodes: usize) -> super::RunResult {
    super::RunResult {
        algorithm: liftcell_core::learn::Algorithm::Lift,
        records,
        rollouts,
        episodes,
        seed: 0,
        simulated_s: 1.0,
        first_rollout: 0,
        rollout_simulated_s: vec![],
        skipped: vec![],
        food_types: vec!["x".into()],
        stopped: vec![],
        learners: vec![],
    }
}
