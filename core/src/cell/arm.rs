//! The arm in the cell (a scene with `arm:`, docs/arm.md): each episode's trip is planned
//! when its object is due. The episode starts with the approach: the arm is put above the
//! pick (the backend places it at the first point, commanded as the object is placed) and
//! brings the open hand straight down onto the head while the controller waits
//! ([`crate::control::Phase::Approaching`]); the fingers close once it has arrived. The
//! trip starts on the tick the controller releases the load (the grip has settled at its
//! force: the lift). One [`JointTrajectoryPoint`] goes to the backend per tick; after the
//! hand lets go over the crate, the next episode starts above the pick again.

use crate::arm::ArmModel;
use crate::arm::path::{TripPath, plan_trip};
use crate::backend::{ArmCommand, JointTrajectoryPoint, Load, ObjectDue};
use crate::schedule::{ArmMarker, Clock, RolloutRng, SceneConfig};
use bevy_ecs::prelude::*;
use std::sync::Arc;

/// The arm entity's plan: the model, this episode's trip and when it started.
#[derive(Component)]
pub struct ArmTrip {
    /// The arm's chain.
    pub model: Arc<ArmModel>,
    /// The trip of the current episode (`None` if it could not be planned: the episode
    /// then runs with the arm at rest at the pick, and the reason is in `error`).
    pub path: Option<Arc<TripPath>>,
    /// The place the current trip goes to: the next episode with the same place (every
    /// episode of a `Pose` target) reuses the trip instead of planning it again.
    pub place: Option<nalgebra::Isometry3<f64>>,
    /// The control tick on which the trip started (the load's release).
    pub started: Option<u64>,
    /// The control tick on which the approach started (the object's placing), while it runs.
    pub approach_from: Option<u64>,
    /// Why the last trip could not be planned.
    pub error: Option<String>,
    /// The trip's peak `|g − a| / g` (1 without a trip): the episode's minimal holding force
    /// is the friction limit under it.
    pub load_factor: f64,
    /// The trip's peak palm acceleration, m/s².
    pub peak_acceleration_m_s2: f64,
}

/// Episode (after the object is due): plans the trip for the new object, commands the
/// approach's first point (where the backend puts the arm with the new object) and holds the
/// controller until the approach has arrived.
#[allow(clippy::too_many_arguments, reason = "a bevy system takes the resources and queries it reads and writes as its parameters")]
pub fn plan_episode_trip(
    scene: Res<SceneConfig>,
    clock: Res<Clock>,
    gravity: Res<crate::backend::Gravity>,
    mut due: MessageReader<ObjectDue>,
    mut rng: ResMut<RolloutRng>,
    mut arms: Query<(&mut ArmTrip, &mut ArmCommand), With<ArmMarker>>,
    mut hands: Query<&mut crate::control::GraspController, With<crate::schedule::Hand>>,
) {
    let Some(config) = scene.0.arm.as_ref() else { return };
    if due.read().last().is_none() {
        return;
    }
    let pick = crate::kinematics::palm_mount();
    for (mut arm, mut cmd) in &mut arms {
        let (place, _) = crate::arm::config::place_pose(config, &pick, &mut rng.0);
        arm.started = None;
        if arm.place != Some(place) || arm.path.is_none() {
            arm.place = Some(place);
            match plan_trip(&arm.model, config, &pick, &place) {
                Ok(path) => {
                    (arm.peak_acceleration_m_s2, arm.load_factor) = crate::arm::path::peaks(&path.sampled(&arm.model, 1000.0), gravity.0);
                    (arm.path, arm.error) = (Some(Arc::new(path)), None);
                }
                Err(e) => (arm.path, arm.error, arm.load_factor) = (None, Some(e.to_string()), 1.0),
            }
        }
        // Without a trip the episode runs with the arm at rest at the pick, and no approach.
        arm.approach_from = arm.path.as_ref().map(|_| clock.tick);
        cmd.0 = arm.path.as_ref().map(|p| point(&p.approach_sample(0.0), 0.0));
        if arm.approach_from.is_some()
            && let Ok(mut ctrl) = hands.single_mut()
        {
            ctrl.approach();
        }
    }
}

fn point(s: &crate::arm::path::ArmSample, t: f64) -> JointTrajectoryPoint {
    JointTrajectoryPoint { time_from_start_s: t, positions_rad: s.q.clone(), velocities_rad_s: s.qd.clone(), accelerations_rad_s2: s.qdd.clone() }
}

/// Control (after the load is announced and the hand's commands are made): the arm's point at
/// the end of this tick: the approach's while it runs (the controller starts closing on the
/// tick it arrives), then the pick at rest, then the trip's from the load's release on. The
/// grasp force is summed over the transport for the episode's row.
pub fn drive_arm(
    clock: Res<Clock>,
    mut episode: ResMut<crate::episode::EpisodeState>,
    mut hands: Query<(&crate::afferents::Afferents, &mut crate::control::GraspController), With<crate::schedule::Hand>>,
    mut load: MessageReader<Load>,
    mut arms: Query<(&mut ArmTrip, &mut ArmCommand), With<ArmMarker>>,
) {
    let released = load.read().fold(None, |_, m| Some(*m == Load::Released));
    for (mut arm, mut cmd) in &mut arms {
        // The trip runs from the release to its end and stays there when the load is taken
        // back (the hand opens over the crate); the next object's episode starts above the pick.
        if released == Some(true) {
            arm.started = Some(clock.tick);
        }
        let Some(path) = arm.path.clone() else {
            cmd.0 = None;
            continue;
        };
        if let Some(from) = arm.approach_from {
            let t = (clock.tick - from) as f64 * clock.dt_s;
            cmd.0 = Some(point(&path.approach_sample(t), t));
            if t >= path.approach.duration_s {
                arm.approach_from = None;
                if let Ok((_, mut ctrl)) = hands.single_mut() {
                    ctrl.arrived();
                }
            }
            continue;
        }
        let t = arm.started.map_or(0.0, |start| (clock.tick - start + 1) as f64 * clock.dt_s);
        let s = path.sample(t);
        if s.phase == crate::arm::path::TripPhase::Transport
            && let Ok((aff, _)) = hands.single()
        {
            episode.transport_force_sum += aff.grasp_force_n;
            episode.transport_ticks += 1;
        }
        cmd.0 = Some(point(&s, t));
    }
}
