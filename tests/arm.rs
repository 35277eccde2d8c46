//! The hand on an arm (docs/arm.md): the trip through the whole cell, what the arm reports,
//! what the trip does to a grasp, and the fixed-frame cell left as it was.

use liftcell_core::backend::{ArmState, ObjectPose};
use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy, run_cell};
use liftcell_core::schedule::ArmMarker;
use std::sync::Arc;

mod common;
use common::{backend, root, scene, test_scene};

/// One episode at a constant desired force and a fixed scale; the record and the cell.
fn episode(
    s: &Arc<liftcell_core::scene::Scene>,
    feed: &[liftcell_core::scene::FeedType],
    scale: f64,
    force_n: f64,
) -> (liftcell_core::episode::EpisodeRecord, bevy_app::App) {
    let b = backend(s);
    let mut app =
        CellBuilder::new(s.clone(), FoodFeed::fixed(feed.to_vec(), 0, scale), vec![ForcePolicy::Fixed { force_n }]).rollout(0).episodes(1).seed(0).build(&b);
    let record = run_cell(&mut app, |_| {}).remove(0);
    (record, app)
}

#[test]
fn a_held_head_is_carried_into_the_crate_and_the_arm_reports_its_joints_and_palm() {
    let (s, feed) = scene("lettuce_pick_place.ron");
    let s = Arc::new(s);
    let (record, mut app) = episode(&s, &feed, 0.9, 28.0);
    assert!(record.held(), "{record:?}");
    // The row carries what the trip asked of the grasp, and whether the head arrived.
    let trip = record.trip.expect("the trip's figures");
    assert!(trip.delivered, "{trip:?}");
    // Success is what the cell is for: in the crate and unbruised (28 N presses harder than
    // the lettuce's damage rule allows, so this head is delivered bruised).
    assert_eq!(record.success, trip.delivered && !record.bruised, "{record:?}");
    assert!(trip.load_factor > 1.05 && trip.peak_acceleration_m_s2 > 1.0, "{trip:?}");
    let over = trip.transport_force_over_minimum.expect("the head was carried across");
    assert!(over > 1.0, "held through the transport at {over} × the minimum");
    let world = app.world_mut();
    let pose = world.query::<&ObjectPose>().single(world).unwrap().0.expect("the object's pose");
    let crate_spec = s.arm.as_ref().unwrap().crate_spec;
    assert!(crate_spec.holds([pose[0], pose[1], pose[2]]), "the head ended at {pose:?}, not in the crate");
    let state = world.query_filtered::<&ArmState, bevy_ecs::query::With<ArmMarker>>().single(world).unwrap().clone();
    assert_eq!(state.names, ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]);
    assert_eq!(state.position_rad.len(), 6);
    // The arm waits at the place while the hand opens.
    let palm = [state.tool_pose[0], state.tool_pose[1], state.tool_pose[2]];
    let place = [0.15, 0.45, 0.25];
    assert!(palm.iter().zip(place).all(|(a, b)| (a - b).abs() < 1e-3), "the palm is at {palm:?}");
    assert!(state.velocity_rad_s.iter().all(|v| v.abs() < 1e-6), "{:?}", state.velocity_rad_s);
    // The contract: the backend reports the point the cell last commanded as reached.
    let command =
        world.query_filtered::<&liftcell_core::backend::ArmCommand, bevy_ecs::query::With<ArmMarker>>().single(world).unwrap().0.clone().expect("a command");
    assert_eq!(command.positions_rad, state.position_rad);
}

/// The episode starts with the approach: the arm puts the open hand above the head and brings
/// it straight down while the controller waits; nothing touches the pads until the fingers
/// close, and they close only once the palm is at the pick.
#[test]
fn the_hand_comes_down_onto_the_head_before_the_fingers_close() {
    use liftcell_core::control::{GraspController, Phase};
    use liftcell_core::hand::TactileFrame;
    let (s, feed) = scene("lettuce_pick_place.ron");
    let s = Arc::new(s);
    let b = backend(&s);
    let mut app = CellBuilder::new(s.clone(), FoodFeed::fixed(feed.to_vec(), 0, 0.9), vec![ForcePolicy::Fixed { force_n: 28.0 }])
        .rollout(0)
        .episodes(1)
        .seed(0)
        .build(&b);
    let pick_z = liftcell_core::kinematics::palm_mount().translation.z;
    let mut seen: Vec<(Phase, f64, u16)> = Vec::new();
    for _ in 0..400 {
        app.update();
        let w = app.world_mut();
        let phase = w.query::<&GraspController>().single(w).unwrap().phase;
        let pads = w.query::<&TactileFrame>().single(w).unwrap().pads.iter().flatten().copied().max().unwrap_or(0);
        let palm_z = w.query_filtered::<&ArmState, bevy_ecs::query::With<ArmMarker>>().single(w).unwrap().tool_pose[2];
        seen.push((phase, palm_z, pads));
        if phase == Phase::Holding {
            break;
        }
    }
    // The tick the object is placed sensed before it was: the approach is seen from the next.
    let approach: Vec<&(Phase, f64, u16)> = seen.iter().filter(|(p, _, _)| *p == Phase::Approaching).skip(1).collect();
    assert!(approach.len() >= 10, "{} approaching ticks", approach.len());
    let lift = s.arm.as_ref().unwrap().lift_m;
    assert!((approach[0].1 - (pick_z + lift)).abs() < 0.01, "the approach starts {} m above the pick", approach[0].1 - pick_z);
    // Down all the way, to within the joint-space motion's bow (under a millimetre).
    let z: Vec<f64> = approach.iter().map(|a| a.1).collect();
    assert!(z.windows(2).all(|w| w[1] <= w[0] + 1e-3) && z.iter().all(|&h| h >= pick_z - 1e-3), "the palm only comes down: {z:?}");
    assert!(approach.iter().all(|(_, _, pads)| *pads == 0), "a pad touched the head during the approach");
    let closing = seen.iter().position(|(p, _, _)| *p == Phase::Closing).expect("the fingers close");
    assert!(seen[..closing].iter().all(|(p, _, _)| *p != Phase::Closing), "closing only after the approach");
    assert!((seen[closing].1 - pick_z).abs() < 1e-4, "the fingers close with the palm at the pick ({} m off)", seen[closing].1 - pick_z);
    assert_eq!(seen.last().unwrap().0, Phase::Holding, "the head was gripped");
}

/// A constant force 20 % above the static friction limit (bisected on the fixed frame) holds
/// a head on a gentle trip and loses it on a hard one: the trip's accelerations load the grasp.
#[test]
fn a_constant_force_above_the_static_limit_holds_on_a_gentle_trip_and_drops_on_a_hard_one() {
    let (fixed, feed) = scene("lettuce_sim.ron");
    let scale = 0.9;
    let limit = liftcell_study::rollouts::measure_min_force(&fixed, &feed[0], scale, 0.1, false, backend(&fixed).as_ref()).unwrap().min_force_n;
    let force = 1.2 * limit;
    let (gentle, feed) = test_scene("pick_place_gentle.ron");
    let (held, _) = episode(&gentle, &feed, scale, force);
    assert!(held.held() && held.trip.is_some_and(|t| t.delivered), "{force:.2} N (1.2 × {limit:.2} N) dropped the head on the gentle trip: {held:?}");
    let (hard, feed) = test_scene("pick_place_hard.ron");
    let (dropped, _) = episode(&hard, &feed, scale, force);
    assert!(!dropped.held() && !dropped.success, "{force:.2} N held the head through the hard trip");
}

/// The fixed-frame cell is the cell it was before the arm: the thesis scene's 2 × 40
/// `episodes.csv`, byte for byte (`LIFTCELL_BLESS=1` rewrites the file after a change that
/// is meant to move the results).
#[test]
fn the_fixed_frame_cell_gives_the_episodes_it_gave_before_the_arm() {
    let golden = root().join("tests/golden/thesis_2x40_episodes.csv");
    let dir = std::env::temp_dir().join(format!("liftcell-golden-{}", std::process::id()));
    let out = common::liftcell()
        .args(["run", "scenes/lettuce_sim.ron", "--rollouts", "2", "--episodes", "40", "--no-checkpoints", "--force", "--out"])
        .arg(&dir)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let now = std::fs::read(dir.join("episodes.csv")).unwrap();
    if std::env::var_os("LIFTCELL_BLESS").is_some() {
        std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
        std::fs::write(&golden, &now).unwrap();
    }
    assert!(std::fs::read(&golden).unwrap() == now, "episodes.csv of the thesis scene 2 × 40 differs from {}", golden.display());
}
