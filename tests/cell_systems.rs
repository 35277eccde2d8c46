//! One test per cell system, bevy style: a cell built with no backend (nothing moves, no
//! physics), the world put in the state the system reacts to, the system run once, and what
//! it wrote checked. The whole-cell runs (`whole_cell.rs`, `backends.rs`) check them together.

use bevy_app::App;
use bevy_ecs::message::Messages;
use bevy_ecs::prelude::*;
use liftcell_core::afferents::Afferents;
use liftcell_core::backend::{BackendFault, BackendInstaller, DepthFrames, FoodPressure, Load, ObjectDue};
use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy};
use liftcell_core::control::{EndReason, GraspController, Phase};
use liftcell_core::episode::{EpisodeLog, EpisodeState};
use liftcell_core::hand::{Finger, JointCommand, JointMode, PadPart, TactileFrame, joint, pad_index};
use liftcell_core::scene::FeatureSource;
use liftcell_core::schedule::{Clock, Hand};
use std::path::Path;
use std::sync::Arc;

const FORCE_N: f64 = 10.0;

/// A lettuce cell (ground-truth features unless `vision`) with a fixed 10 N policy and no
/// backend: the systems alone.
fn cell_with(vision: bool) -> App {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/lettuce_sim.ron");
    let (mut scene, feed) = liftcell::load_scene_unprobed(&path).unwrap();
    scene.features = if vision { FeatureSource::Vision } else { FeatureSource::GroundTruth };
    let feed = FoodFeed::fixed(feed, 0, 1.0);
    CellBuilder::new(Arc::new(scene), feed, vec![ForcePolicy::Fixed { force_n: FORCE_N }]).rollout(0).episodes(3).seed(7).build(&BackendInstaller::new(|_| {}))
}

fn cell() -> App {
    cell_with(false)
}

/// Runs `system` once on the cell's world (a schedule of its own, so a `Local` keeps its
/// state across the calls of one schedule).
fn schedule<M>(system: impl IntoScheduleConfigs<bevy_ecs::system::ScheduleSystem, M>) -> Schedule {
    let mut s = Schedule::default();
    s.add_systems(system);
    s
}

fn controller(app: &mut App) -> Mut<'_, GraspController> {
    let w = app.world_mut();
    let e = w.query_filtered::<Entity, With<Hand>>().single(w).unwrap();
    w.get_mut::<GraspController>(e).unwrap()
}

fn hand<C: Component>(app: &mut App) -> &C {
    let w = app.world_mut();
    let e = w.query_filtered::<Entity, With<Hand>>().single(w).unwrap();
    w.get::<C>(e).unwrap()
}

fn hand_mut<C: Component<Mutability = bevy_ecs::component::Mutable>>(app: &mut App) -> Mut<'_, C> {
    let w = app.world_mut();
    let e = w.query_filtered::<Entity, With<Hand>>().single(w).unwrap();
    w.get_mut::<C>(e).unwrap()
}

#[test]
fn encode_afferents_reads_the_two_distal_pads() {
    let mut app = cell();
    let cal = app.world().resource::<liftcell_core::schedule::SceneConfig>().0.hand.pads;
    let mut s = schedule(liftcell_core::cell::systems::encode_afferents);
    // The filters start from the untouched pads.
    s.run(app.world_mut());
    assert_eq!(hand::<Afferents>(&mut app).grasp_force_n, 0.0);
    {
        let mut frame = hand_mut::<TactileFrame>(&mut app);
        frame.pads[pad_index(Finger::F3, PadPart::Distal)][10] = 500;
        frame.pads[pad_index(Finger::F1, PadPart::Distal)][20] = 300;
        // A proximal pad is not part of the grasp force.
        frame.pads[pad_index(Finger::F1, PadPart::Proximal)][5] = 4000;
    }
    s.run(app.world_mut());
    let frame = hand::<TactileFrame>(&mut app).clone();
    let a = hand::<Afferents>(&mut app).clone();
    let left = cal.pad_force_n(&frame.pads[pad_index(Finger::F3, PadPart::Distal)]);
    let right = cal.pad_force_n(&frame.pads[pad_index(Finger::F1, PadPart::Distal)]);
    assert!(left > right && right > 0.0);
    assert_eq!((a.left_force_n, a.right_force_n), (left, right));
    assert!((a.grasp_force_n - 0.5 * (left + right)).abs() < 1e-12);
    assert!(a.left_contact && a.right_contact);
    // A step from rest is a disturbance.
    assert!(a.disturbance_n > 0.0);
}

#[test]
fn track_pressure_keeps_the_sustained_peak_only() {
    let mut app = cell();
    let pa = app.world().resource::<liftcell_core::schedule::SceneConfig>().0.hand.pads.pressure_pa_per_count;
    hand_mut::<TactileFrame>(&mut app).pads[0][0] = 1000;
    let mut s = schedule(liftcell_core::cell::systems::track_pressure);
    s.run(app.world_mut());
    // One tick of a high texel is a spike, not damage.
    assert_eq!(app.world().resource::<EpisodeState>().peak_pressure_kpa, 0.0);
    s.run(app.world_mut());
    s.run(app.world_mut());
    let kpa = app.world().resource::<EpisodeState>().peak_pressure_kpa;
    assert!((kpa - 1000.0 * pa * 1e-3).abs() < 1e-9, "{kpa}");
    // The backend's own food pressure wins over the texels.
    *hand_mut::<FoodPressure>(&mut app) = FoodPressure { peak_kpa: Some(900.0), plastic_mm3: Some(12.0) };
    for _ in 0..3 {
        s.run(app.world_mut());
    }
    let e = app.world().resource::<EpisodeState>();
    assert_eq!((e.peak_pressure_kpa, e.plastic_mm3), (900.0, Some(12.0)));
}

#[test]
fn advance_phase_ends_a_closing_episode_as_link_lost_on_a_fault() {
    let mut app = cell();
    controller(&mut app).start();
    assert_eq!(controller(&mut app).phase, Phase::Closing);
    let mut s = schedule(liftcell_core::cell::systems::advance_phase);
    s.run(app.world_mut());
    assert_eq!(controller(&mut app).phase, Phase::Closing, "no contact yet, no timeout");
    app.world_mut().resource_mut::<BackendFault>().0 = Some("cable pulled".into());
    s.run(app.world_mut());
    let c = controller(&mut app);
    assert_eq!((c.outcome, c.just_ended), (Some(EndReason::LinkLost), true));
}

#[test]
fn start_episode_waits_an_idle_tick_then_announces_the_object() {
    let mut app = cell();
    let mut s = schedule(liftcell_core::cell::systems::start_episode);
    s.run(app.world_mut());
    assert_eq!(app.world().resource::<Messages<ObjectDue>>().len(), 0, "the idle tick between episodes");
    s.run(app.world_mut());
    let due: Vec<ObjectDue> = app.world_mut().resource_mut::<Messages<ObjectDue>>().drain().collect();
    assert_eq!(due.len(), 1);
    assert_eq!((due[0].generation, due[0].episode, due[0].sample.type_name.as_str()), (1, 0, "lettuce"));
    let e = app.world().resource::<EpisodeState>();
    assert_eq!((e.generation, e.desired_force_n, e.features.len()), (1, FORCE_N, 2));
    assert!(e.features.iter().all(|f| f.is_finite()), "ground-truth features");
    assert_eq!(controller(&mut app).phase, Phase::Closing);
}

#[test]
fn start_episode_stops_the_run_on_a_fault() {
    let mut app = cell();
    app.world_mut().resource_mut::<BackendFault>().0 = Some("no hand".into());
    let mut s = schedule(liftcell_core::cell::systems::start_episode);
    s.run(app.world_mut());
    s.run(app.world_mut());
    assert!(app.world().resource::<EpisodeState>().done);
    assert_eq!(app.world().resource::<EpisodeLog>().stopped.as_deref(), Some("no hand"));
    assert_eq!(app.world().resource::<Messages<ObjectDue>>().len(), 0);
}

#[test]
fn choose_force_sets_the_policys_force_when_the_pads_grip() {
    let mut app = cell();
    app.world_mut().resource_mut::<EpisodeState>().desired_force_n = 0.0;
    {
        let mut c = controller(&mut app);
        c.phase = Phase::Holding;
        c.just_gripped = true;
    }
    hand_mut::<Afferents>(&mut app).grasp_force_n = 3.0;
    schedule(liftcell_core::cell::systems::choose_force).run(app.world_mut());
    let e = app.world().resource::<EpisodeState>();
    assert_eq!((e.desired_force_n, e.force_peak, e.force_ticks), (FORCE_N, 3.0, 0), "not loaded yet: no force sample");
}

#[test]
fn announce_load_writes_a_message_only_when_the_state_changes() {
    let mut app = cell();
    let mut s = schedule(liftcell_core::cell::systems::announce_load);
    s.run(app.world_mut());
    assert_eq!(app.world().resource::<Messages<Load>>().len(), 0);
    controller(&mut app).load_released = true;
    s.run(app.world_mut());
    s.run(app.world_mut());
    let loads: Vec<Load> = app.world_mut().resource_mut::<Messages<Load>>().drain().collect();
    assert_eq!(loads, vec![Load::Released]);
    controller(&mut app).load_released = false;
    s.run(app.world_mut());
    let loads: Vec<Load> = app.world_mut().resource_mut::<Messages<Load>>().drain().collect();
    assert_eq!(loads, vec![Load::Supported]);
}

#[test]
fn compute_joint_commands_closes_the_proximal_joints_and_holds_the_rest() {
    let mut app = cell();
    let v_close = app.world().resource::<liftcell_core::schedule::SceneConfig>().0.controller.v_close_rad_s;
    controller(&mut app).start();
    schedule(liftcell_core::cell::systems::compute_joint_commands).run(app.world_mut());
    let cmd = hand::<JointCommand>(&mut app).clone();
    for j in [joint::F1_PROXIMAL, joint::F3_PROXIMAL] {
        assert!(matches!(cmd.joints[j], JointMode::Velocity { velocity_rad_s, .. } if velocity_rad_s == v_close), "{:?}", cmd.joints[j]);
    }
    assert!(matches!(cmd.joints[0], JointMode::Position { .. }), "the base joint keeps its pre-grasp angle");
}

#[test]
fn advance_clock_counts_ticks() {
    let mut app = cell();
    let mut s = schedule(liftcell_core::cell::systems::advance_clock);
    s.run(app.world_mut());
    s.run(app.world_mut());
    assert_eq!(app.world().resource::<Clock>().tick, 2);
}

#[test]
fn finish_episode_writes_the_row_and_counts_the_episode() {
    let mut app = cell();
    // The episode as `start_episode` leaves it, then held.
    let mut start = schedule(liftcell_core::cell::systems::start_episode);
    start.run(app.world_mut());
    start.run(app.world_mut());
    {
        let mut e = app.world_mut().resource_mut::<EpisodeState>();
        e.force_sum = 2.0 * FORCE_N;
        e.force_ticks = 2;
        e.force_peak = 11.0;
    }
    {
        let mut c = controller(&mut app);
        c.phase = Phase::Opening;
        c.outcome = Some(EndReason::Held);
        c.just_ended = true;
    }
    schedule(liftcell_core::cell::systems::finish_episode).run(app.world_mut());
    let log = app.world().resource::<EpisodeLog>();
    assert_eq!(log.records.len(), 1);
    let r = &log.records[0];
    assert!(r.success && !r.damaged);
    assert_eq!((r.episode, r.food.as_str(), r.mean_force_n, r.peak_force_n), (0, "lettuce", FORCE_N, 11.0));
    // The friction limit of the held object between parallel pads (no tilt summed), with
    // the cell's gravity.
    let sample = app.world().resource::<EpisodeState>().sample.clone().unwrap();
    let expected = liftcell_core::episode::friction_limit_n(sample.mass_kg, sample.friction, 0.0, liftcell_core::backend::STANDARD_GRAVITY_M_S2);
    let r = &app.world().resource::<EpisodeLog>().records[0];
    assert_eq!(r.min_force_n, Some(expected));
    assert_eq!(app.world().resource::<EpisodeState>().index, 1);
}

#[test]
fn extract_features_waits_for_its_frames_and_skips_a_draw_it_cannot_measure() {
    let mut app = cell_with(true);
    let mut start = schedule(liftcell_core::cell::systems::start_episode);
    start.run(app.world_mut());
    start.run(app.world_mut());
    assert!(app.world().resource::<EpisodeState>().features_pending);
    let mut s = schedule(liftcell_core::cell::systems::extract_features);
    // No frames of this episode yet (the camera still holds generation 0).
    s.run(app.world_mut());
    assert!(app.world().resource::<EpisodeState>().features_pending);
    // Frames stamped for this episode, but empty: a skipped draw, the hand back to idle.
    {
        let w = app.world_mut();
        let mut frames = w.query::<&mut DepthFrames>().single_mut(w).unwrap();
        frames.generation = 1;
    }
    s.run(app.world_mut());
    let e = app.world().resource::<EpisodeState>();
    assert!(!e.features_pending);
    assert_eq!(e.vision_failures, 1);
    assert_eq!(app.world().resource::<EpisodeLog>().skipped.len(), 1);
    assert_eq!(controller(&mut app).phase, Phase::Idle);
}

/// The first food type of a shipped scene.
fn food_of(scene: &str) -> liftcell_core::scene::FeedType {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(scene);
    liftcell::load_scene_unprobed(&path).unwrap().1.remove(0)
}

#[test]
fn the_feed_draws_fixed_single_cycled_and_weighted_objects() {
    use liftcell_core::scene::FeedOrder;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    let (lettuce, courgette) = (food_of("lettuce_sim.ron"), food_of("courgette_sim.ron"));
    // Fixed: the named type at the named scale in every episode, and no random draw.
    let fixed = FoodFeed::fixed(vec![lettuce.clone(), courgette.clone()], 1, 1.2);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let untouched = rng.clone();
    for e in 0..3 {
        let s = fixed.draw(e, &mut rng);
        assert_eq!((s.type_index, s.type_name.as_str(), s.scale), (1, "courgette", 1.2));
    }
    assert_eq!(rng, untouched, "a fixed object draws nothing");
    // One type: the stream is the object's alone (no draw for the type).
    let single = FoodFeed::new(vec![lettuce.clone()], FeedOrder::Random);
    let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(2), ChaCha8Rng::seed_from_u64(2));
    let drawn = single.draw(0, &mut a);
    let alone = lettuce.food.sample(&lettuce.spec, &mut b);
    assert_eq!((drawn.type_index, drawn.scale), (0, alone.scale));
    assert_eq!(a, b);
    // Cycle: episode e gets type e mod n.
    let cycle = FoodFeed::new(vec![lettuce.clone(), courgette.clone()], FeedOrder::Cycle);
    let types: Vec<usize> = (0..5).map(|e| cycle.draw(e, &mut rng).type_index).collect();
    assert_eq!(types, [0, 1, 0, 1, 0]);
    // Random: in proportion to the weights (3 : 1).
    let (mut l, mut c) = (lettuce, courgette);
    (l.weight, c.weight) = (3.0, 1.0);
    let random = FoodFeed::new(vec![l, c], FeedOrder::Random);
    let n = 4000;
    let share = (0..n).filter(|&e| random.draw(e, &mut rng).type_index == 0).count() as f64 / n as f64;
    assert!((share - 0.75).abs() < 0.03, "lettuce share {share}, weights 3 : 1");
}

#[test]
fn a_snapshot_restored_into_a_fresh_cell_continues_the_roll_out_exactly() {
    use liftcell_core::cell::{CellSnapshot, restore, run_cell, run_cell_checkpointed};
    use liftcell_core::learn::Algorithm;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/lettuce_sim.ron");
    let (scene, feed) = liftcell::load_scene_unprobed(&path).unwrap();
    let scene = Arc::new(scene);
    let backend = liftcell::backends().installer(&scene).unwrap();
    let build = || {
        let policies = liftcell_study::rollouts::fresh_policies(Algorithm::Lift, &feed);
        CellBuilder::new(scene.clone(), FoodFeed::new(feed.clone(), scene.food.order), policies).rollout(3).episodes(4).seed(11).build(&backend)
    };
    let whole = run_cell(&mut build(), |_| {});
    assert_eq!(whole.len(), 4);
    // Stopped after two episodes: the snapshot of that boundary, through its JSON.
    let mut taken: Option<String> = None;
    let mut first = build();
    run_cell_checkpointed(
        &mut first,
        |_| {},
        |snap| {
            if snap.records.len() == 2 && taken.is_none() {
                taken = Some(serde_json::to_string(&snap).unwrap());
            }
        },
    );
    let snap: CellSnapshot = serde_json::from_str(&taken.expect("a snapshot after the second episode")).unwrap();
    assert_eq!((snap.index, snap.records.len(), snap.done), (2, 2, false));
    let mut resumed = build();
    restore(&mut resumed, &snap);
    let records = run_cell(&mut resumed, |_| {});
    assert_eq!(records, whole, "the resumed roll-out differs from the uninterrupted one");
}
