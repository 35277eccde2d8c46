//! The core systems of the tick (module docs of [`crate::cell`] give their sets and order).

use super::PinchKinematics;
use super::feed::FoodFeed;
use super::policy::{ForcePolicy, Learner};
use crate::afferents::{AfferentEncoder, Afferents};
use crate::backend::{BackendFault, DepthFrames, FoodPressure, Gravity, Load, ObjectDue};
use crate::control::{EndReason, GraspController, Phase, clamp_force};
use crate::episode::*;
use crate::hand::{Finger, JointCommand, JointState, PadPart, TactileFrame, pad_index};
use crate::learn::EpisodeLearning;
use crate::scene::FeatureSource;
use crate::schedule::{Clock, FoodObject, Hand, RolloutRng, SceneConfig};
use bevy_ecs::prelude::*;

/// Perceive: SA-I / FA-I and pad contact from the raw texels.
pub fn encode_afferents(scene: Res<SceneConfig>, mut hands: Query<(&TactileFrame, &mut AfferentEncoder, &mut Afferents), With<Hand>>) {
    let cal = &scene.0.hand.pads;
    for (frame, mut encoder, mut out) in &mut hands {
        let left = &frame.pads[pad_index(Finger::F3, PadPart::Distal)];
        let right = &frame.pads[pad_index(Finger::F1, PadPart::Distal)];
        *out = encoder.encode(cal.pad_force_n(left), cal.pad_force_n(right), cal.in_contact(left), cal.in_contact(right));
    }
}

/// Perceive: the highest pressure on the food of the episode (damage accounting): the
/// backend's [`FoodPressure`] if it has one, else the highest texel.
pub fn track_pressure(scene: Res<SceneConfig>, mut episode: ResMut<EpisodeState>, hands: Query<(&TactileFrame, &FoodPressure), With<Hand>>) {
    let Ok((frame, food)) = hands.single() else { return };
    let peak = frame.pads.iter().flat_map(|p| p.iter()).copied().max().unwrap_or(0);
    let kpa = food.peak_kpa.unwrap_or(f64::from(peak) * scene.0.hand.pads.pressure_pa_per_count * 1e-3);
    episode.recent_pressure.rotate_left(1);
    episode.recent_pressure[PRESSURE_TICKS - 1] = kpa;
    let sustained = episode.recent_pressure.iter().copied().fold(f64::INFINITY, f64::min);
    if sustained > episode.peak_pressure_kpa {
        episode.peak_pressure_kpa = sustained;
    }
    if let Some(v) = food.plastic_mm3 {
        episode.plastic_mm3 = Some(episode.plastic_mm3.map_or(v, |p| p.max(v)));
    }
}

/// Judge: one tick of the phase machine.
pub fn advance_phase(
    scene: Res<SceneConfig>,
    episode: Res<EpisodeState>,
    fault: Res<BackendFault>,
    mut hands: Query<(&mut GraspController, &Afferents, &JointState), With<Hand>>,
) {
    for (mut ctrl, aff, joints) in &mut hands {
        if fault.0.is_some() {
            match ctrl.phase {
                Phase::Approaching | Phase::Closing | Phase::Holding => ctrl.fail(EndReason::LinkLost),
                // The hand cannot open without its link: the episode is over.
                Phase::Opening => ctrl.abandon(),
                Phase::Idle => {}
            }
            continue;
        }
        ctrl.advance(&scene.0.controller, aff, joints, &scene.0.pregrasp(), episode.desired_force_n);
    }
}

/// Learn: on the tick an episode is judged, the learner's terminal update and the log row.
#[allow(clippy::too_many_arguments, reason = "a bevy system takes the resources and queries it reads and writes as its parameters")]
pub fn finish_episode(
    gravity: Res<Gravity>,
    feed: Res<FoodFeed>,
    mut episode: ResMut<EpisodeState>,
    mut log: ResMut<EpisodeLog>,
    hands: Query<(&GraspController, &Afferents), With<Hand>>,
    mut learners: Query<&mut Learner>,
    arms: Query<&super::arm::ArmTrip>,
    scene: Res<SceneConfig>,
    objects: Query<&crate::backend::ObjectPose>,
) {
    let Ok((ctrl, aff)) = hands.single() else { return };
    let (true, Some(reason)) = (ctrl.just_ended, ctrl.outcome) else { return };
    // On an arm the grasp must hold the trip's peak load, not gravity alone.
    let arm = arms.iter().next().filter(|a| a.path.is_some());
    let load = arm.map_or(1.0, |a| a.load_factor);
    let held = reason == EndReason::Held;
    // With an arm the head must also arrive: held through a trip that ran, inside the crate.
    let delivered =
        held && arm.is_some() && scene.0.arm.as_ref().is_some_and(|a| objects.iter().find_map(|p| p.0).is_none_or(|p| a.crate_spec.holds([p[0], p[1], p[2]])));
    let type_index = episode.sample.as_ref().map_or(0, |s| s.type_index);
    let scene_features = feed.learner(type_index).ranges.features.len();
    let damaged = episode.sample.as_ref().is_some_and(|s| episode.peak_pressure_kpa > s.damage_pressure_kpa);
    // A deformable food is bruised when its yielded tissue passes the type's threshold; a
    // rigid one when the pressure rule says it is damaged.
    let bruised = match (episode.plastic_mm3, episode.sample.as_ref().and_then(|s| s.soft)) {
        (Some(v), Some(t)) => v > t.bruise_volume_mm3,
        _ => damaged,
    };
    let learning = match learners.single_mut().ok().and_then(|l| l.into_inner().policy_mut(type_index)) {
        // A fault (a non-finite reading, a lost link) says nothing about the force: the
        // episode is recorded with its reason and teaches the learner nothing — no terminal
        // failure backup, no outer update ("this force was too low" from a pulled cable).
        Some(ForcePolicy::Learn(l)) => match reason {
            r if r.is_fault() || matches!(r, EndReason::NoContact | EndReason::VisionFailed) => l.abort_episode(),
            _ => l.finish_episode(held, bruised, aff.disturbance_n),
        },
        _ => EpisodeLearning::default(),
    };
    // What the cell is for: on a fixed frame the grasp held; with an arm the head also arrived
    // in the crate, unbruised. The learner is told what happened (held, bruised) either way.
    let success = if scene.0.arm.is_some() { delivered && !bruised } else { held };
    let sample = episode.sample.clone();
    let tilt = if episode.force_ticks > 0 { episode.tilt_sum / f64::from(episode.force_ticks) } else { 0.0 };
    let min_force_n = sample.as_ref().filter(|_| episode.force_ticks > 0).map(|s| friction_limit_n(s.mass_kg, s.friction, tilt, gravity.0 * load));
    let record = EpisodeRecord {
        rollout: log.rollout,
        episode: episode.index,
        food: sample.as_ref().map(|s| s.type_name.clone()).unwrap_or_default(),
        food_index: type_index,
        scale: sample.as_ref().map_or(0.0, |s| s.scale),
        features: if episode.features.len() == scene_features { episode.features.clone() } else { vec![f64::NAN; scene_features] },
        initial_action: learning.initial_action,
        initial_force_n: episode.initial_force_n,
        success,
        reason,
        mean_force_n: if episode.force_ticks > 0 { episode.force_sum / f64::from(episode.force_ticks) } else { 0.0 },
        peak_force_n: episode.force_peak,
        pad_tilt_rad: tilt,
        peak_pressure_kpa: episode.peak_pressure_kpa,
        damaged,
        plastic_volume_mm3: episode.plastic_mm3,
        bruised,
        learning,
        min_force_n,
        trip: arm.map(|a| crate::episode::TripFigures {
            peak_acceleration_m_s2: a.peak_acceleration_m_s2,
            load_factor: a.load_factor,
            transport_force_over_minimum: min_force_n
                .filter(|_| episode.transport_ticks > 0)
                .map(|m| episode.transport_force_sum / f64::from(episode.transport_ticks) / m),
            delivered,
        }),
    };
    log.records.push(record);
    episode.index += 1;
}

/// Decide: the learner re-picks the desired force every holding tick.
pub fn choose_force(
    feed: Res<FoodFeed>,
    mut episode: ResMut<EpisodeState>,
    mut rng: ResMut<RolloutRng>,
    hands: Query<(&GraspController, &Afferents, &JointState), With<Hand>>,
    mut learners: Query<&mut Learner>,
) {
    let Ok((ctrl, aff, joints)) = hands.single() else { return };
    if ctrl.phase != Phase::Holding {
        return;
    }
    episode.force_peak = episode.force_peak.max(aff.grasp_force_n);
    // The force is chosen on the tick the pads grip and on every tick the object is loaded;
    // while a settled release waits for the squeeze to reach the chosen force, it stays.
    if !(ctrl.just_gripped || ctrl.load_released) {
        return;
    }
    let Ok(mut learner) = learners.single_mut() else { return };
    let type_index = episode.sample.as_ref().map_or(0, |s| s.type_index);
    let Some(policy) = learner.policy_mut(type_index) else { return };
    let force = match policy {
        ForcePolicy::Learn(l) => {
            let a = l.step(aff.grasp_force_n, aff.disturbance_n, &mut rng.0);
            l.config().ranges.actions.force_n(a)
        }
        ForcePolicy::Fixed { force_n } => *force_n,
        ForcePolicy::Romano(r) => r.step(aff.grasp_force_n, aff.disturbance_n),
    };
    let force = clamp_force(force, feed.get(type_index).spec.max_grasp_force_n);
    if ctrl.just_gripped && matches!(policy, ForcePolicy::Learn(l) if l.config().settings.algorithm == crate::learn::Algorithm::FlatQLambda) {
        episode.initial_force_n = force;
    }
    episode.desired_force_n = force;
    if ctrl.load_released {
        use crate::hand::joint;
        let q = &joints.position_rad;
        episode.force_sum += aff.grasp_force_n;
        episode.force_ticks += 1;
        episode.tilt_sum += 0.5 * (q[joint::F1_PROXIMAL] + q[joint::F1_DISTAL] + q[joint::F3_PROXIMAL] + q[joint::F3_DISTAL]);
    }
}

/// Control: tells the backend when the controller releases the load or takes it back
/// ([`Load`], on the tick the state changes).
pub fn announce_load(mut released: Local<bool>, hands: Query<&GraspController, With<Hand>>, mut load: MessageWriter<Load>) {
    let Ok(ctrl) = hands.single() else { return };
    if ctrl.load_released != *released {
        *released = ctrl.load_released;
        load.write(if ctrl.load_released { Load::Released } else { Load::Supported });
    }
}

/// Control: joint commands for the current phase (safety-clamped inside).
pub fn compute_joint_commands(
    scene: Res<SceneConfig>,
    episode: Res<EpisodeState>,
    mut hands: Query<(&GraspController, &Afferents, &mut JointCommand), With<Hand>>,
) {
    for (ctrl, aff, mut cmd) in &mut hands {
        *cmd = ctrl.commands(&scene.0.controller, aff, episode.desired_force_n, &scene.0.pregrasp());
    }
}

/// Episode: the clock.
pub fn advance_clock(mut clock: ResMut<Clock>) {
    clock.tick += 1;
}

/// Episode: when the hand is idle, draw the next object, observe its features and let the
/// learner pick the initial force; then start closing.
#[allow(clippy::too_many_arguments, reason = "a bevy system takes the resources and queries it reads and writes as its parameters")]
pub fn start_episode(
    scene: Res<SceneConfig>,
    kinematics: Res<PinchKinematics>,
    feed: Res<FoodFeed>,
    fault: Res<BackendFault>,
    mut log: ResMut<EpisodeLog>,
    mut episode: ResMut<EpisodeState>,
    mut rng: ResMut<RolloutRng>,
    mut hands: Query<(&mut GraspController, &mut AfferentEncoder), With<Hand>>,
    mut objects: Query<&mut FoodObject>,
    mut learners: Query<&mut Learner>,
    mut due: MessageWriter<ObjectDue>,
) {
    let Ok((mut ctrl, mut encoder)) = hands.single_mut() else { return };
    if ctrl.phase != Phase::Idle || episode.done {
        return;
    }
    if !episode.idle_ready {
        // One whole idle tick between episodes: a clean boundary for checkpoints.
        episode.idle_ready = true;
        return;
    }
    if episode.index >= episode.episodes {
        episode.done = true;
        return;
    }
    if let Some(reason) = &fault.0 {
        log.stopped = Some(reason.clone());
        episode.done = true;
        return;
    }
    let sample = feed.draw(episode.index, &mut rng.0);
    let (features, pending) = match scene.0.features {
        FeatureSource::GroundTruth => {
            (feed.learner(sample.type_index).ranges.features.iter().map(|f| sample.ground_truth_feature_mm(&f.name).unwrap_or(f64::NAN)).collect(), false)
        }
        // The backend renders the frames at Spawn; `extract_features` measures them next tick.
        FeatureSource::Vision => (Vec::new(), true),
    };
    let initial = if pending { None } else { begin_learning(sample.type_index, &features, &mut learners, &mut rng) };
    let initial = clamp_force(initial.unwrap_or(0.0), feed.get(sample.type_index).spec.max_grasp_force_n);
    let closing_distal = if pending { None } else { kinematics.closing_distal_rad(&scene.0, sample.ground_truth_feature_mm("w_a")) };
    if let Ok(mut obj) = objects.single_mut() {
        obj.sample = Some(sample.clone());
    }
    let (index, episodes, generation, failures) = (episode.index, episode.episodes, episode.generation, episode.vision_failures);
    due.write(ObjectDue { generation: generation + 1, episode: index, sample: sample.clone() });
    *episode = EpisodeState {
        index,
        episodes,
        generation: generation + 1,
        sample: Some(sample),
        features,
        desired_force_n: initial,
        initial_force_n: initial,
        features_pending: pending,
        vision_failures: failures,
        ..Default::default()
    };
    encoder.reset();
    ctrl.start();
    ctrl.closing_distal_rad = closing_distal;
}

/// The learner's outer pick for an episode's features; the initial desired force, N.
fn begin_learning(type_index: usize, features: &[f64], learners: &mut Query<&mut Learner>, rng: &mut RolloutRng) -> Option<f64> {
    let mut learner = learners.single_mut().ok()?;
    match learner.policy_mut(type_index)? {
        ForcePolicy::Learn(l) => {
            let a0 = l.begin_episode(features, &mut rng.0)?;
            Some(l.config().ranges.actions.force_n(a0))
        }
        ForcePolicy::Fixed { force_n } => Some(*force_n),
        ForcePolicy::Romano(r) => {
            r.force_n = r.start_n;
            Some(r.start_n)
        }
    }
}

/// Judge: once per episode, the vision pipeline on the camera's frames gives the
/// features and the learner picks the initial force. A failed measurement skips the draw
/// (logged in [`EpisodeLog::skipped`]); after [`MAX_VISION_RETRIES`] in a row the episode is
/// counted as failed.
#[allow(clippy::too_many_arguments, reason = "a bevy system takes the resources and queries it reads and writes as its parameters")]
pub fn extract_features(
    scene: Res<SceneConfig>,
    kinematics: Res<PinchKinematics>,
    feed: Res<FoodFeed>,
    mut episode: ResMut<EpisodeState>,
    mut log: ResMut<EpisodeLog>,
    mut rng: ResMut<RolloutRng>,
    cameras: Query<&DepthFrames>,
    mut hands: Query<&mut GraspController, With<Hand>>,
    mut learners: Query<&mut Learner>,
) {
    if !episode.features_pending {
        return;
    }
    let Ok(frames) = cameras.single() else { return };
    if frames.generation != episode.generation {
        return;
    }
    episode.features_pending = false;
    let type_index = episode.sample.as_ref().map_or(0, |s| s.type_index);
    let food = feed.get(type_index);
    let measured = match frames.intrinsics {
        Some(k) => crate::vision::detect(&frames.reference, &frames.object, &k, &food.spec.vision),
        None => Err(crate::vision::VisionError::EmptyImage),
    };
    let mut width_mm = None;
    let features: Result<Vec<f64>, String> = measured.map_err(|e| e.to_string()).and_then(|objects| {
        let o = &objects[0];
        width_mm = o.get("w_a");
        food.learner.ranges.features.iter().map(|f| o.get(&f.name).ok_or_else(|| format!("no feature `{}`", f.name))).collect()
    });
    match features {
        Ok(features) => {
            if let Ok(mut ctrl) = hands.single_mut() {
                ctrl.closing_distal_rad = kinematics.closing_distal_rad(&scene.0, width_mm);
            }
            episode.vision_failures = 0;
            let initial = begin_learning(type_index, &features, &mut learners, &mut rng);
            let initial = clamp_force(initial.unwrap_or(0.0), food.spec.max_grasp_force_n);
            episode.features = features;
            episode.desired_force_n = initial;
            episode.initial_force_n = initial;
        }
        Err(reason) => {
            episode.vision_failures += 1;
            let rollout = log.rollout;
            log.skipped.push(SkippedEpisode { rollout, episode: episode.index, reason: reason.clone() });
            let Ok(mut ctrl) = hands.single_mut() else { return };
            if episode.vision_failures >= MAX_VISION_RETRIES {
                // Judged as failed: the row is written by `finish_episode` this tick.
                episode.vision_failures = 0;
                ctrl.fail(EndReason::VisionFailed);
            } else {
                // Redraw: back to idle, the next tick starts a new object.
                ctrl.abandon();
            }
        }
    }
}
