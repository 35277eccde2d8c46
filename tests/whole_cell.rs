//! Whole-cell runs through the real pipeline (ECS cell + rapier backend + lettuce).
//! Nothing here measures time; every check is about behaviour.

use liftcell_core::backend::BackendInstaller;
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::{FeedType, Scene};
use liftcell_study::results::write_episodes_csv;
use liftcell_study::rollouts::{RolloutPlan, measure_min_force};
use std::path::Path;
use std::sync::Arc;

mod common;
use common::backend;

fn scene(name: &str) -> Arc<Scene> {
    Arc::new(Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(name)).unwrap())
}

/// The scene's resolved feed.
fn feed(s: &Scene) -> Vec<FeedType> {
    s.resolve_feed(&mut liftcell::foods()).unwrap()
}

#[test]
fn same_scene_and_seed_give_the_same_episodes_csv() {
    let s = scene("lettuce_fast.ron");
    let b = backend(&s);
    let dir = std::env::temp_dir().join(format!("liftcell-det-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = feed(&s);
    let names: Vec<String> = f[0].learner.ranges.features.iter().map(|f| f.name.clone()).collect();
    let mut files = Vec::new();
    for run in 0..2 {
        let r = RolloutPlan { scene: &s, feed: &f, algorithm: Algorithm::Lift, episodes: 3, seed: 11, backend: b.as_ref() }.rollouts(2, &|_| {});
        assert_eq!(r.records.len(), 6);
        let path = dir.join(format!("episodes-{run}.csv"));
        write_episodes_csv(&path, &r, &names, std::slice::from_ref(&names)).unwrap();
        files.push(std::fs::read(&path).unwrap());
    }
    assert_eq!(files[0], files[1]);
    // Another seed draws other heads.
    let other = RolloutPlan { scene: &s, feed: &f, algorithm: Algorithm::Lift, episodes: 3, seed: 12, backend: b.as_ref() }.rollouts(2, &|_| {});
    let scales = |r: &liftcell_study::rollouts::RunResult| r.records.iter().map(|e| e.scale).collect::<Vec<_>>();
    let first = RolloutPlan { scene: &s, feed: &f, algorithm: Algorithm::Lift, episodes: 3, seed: 11, backend: b.as_ref() }.rollouts(2, &|_| {});
    assert_ne!(scales(&other), scales(&first));
}

/// One episode of the real cell with a constant desired force at a fixed scale.
fn episode_at(s: &Arc<Scene>, b: &BackendInstaller, scale: f64, force_n: f64) -> liftcell_core::episode::EpisodeRecord {
    use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy, run_cell};
    let feed = FoodFeed::fixed(feed(s), 0, scale);
    let mut app = CellBuilder::new(s.clone(), feed, vec![ForcePolicy::Fixed { force_n }]).rollout(0).episodes(1).seed(0).build(b);
    run_cell(&mut app, |_| {}).remove(0)
}

/// With the object held, the steady grip is the asked force (±10 % or
/// ±0.3 N) for every action of the lettuce's range, at four sizes, through the whole cell.
#[test]
fn the_pads_apply_the_asked_force_over_the_action_range_at_four_sizes() {
    let s = scene("lettuce_fast.ron");
    let b = backend(&s);
    let f = &feed(&s)[0];
    let actions = f.spec.learning.actions;
    let forces: Vec<f64> = (0..actions.n).map(|k| actions.force_n(k)).collect();
    for scale in [0.7, 0.8, 0.9, 1.05] {
        let rows = liftcell_study::rollouts::force_sweep(&s, f, &forces, &[scale], b.as_ref(), &|| {}).unwrap();
        let held: Vec<_> = rows.iter().zip(&forces).filter(|(r, _)| r.success).collect();
        // The top of the range holds every size, so the check is never empty.
        assert!(rows.last().is_some_and(|r| r.success), "s = {scale}: the top action dropped the head");
        for (r, &force) in held {
            let tolerance = (0.1 * force).max(0.3);
            assert!((r.mean_force_n - force).abs() <= tolerance, "s = {scale}: asked {force} N, the pads applied {:.2} N", r.mean_force_n);
        }
    }
}

/// Force closure. No size holds itself: half the friction limit at the measured pad tilt
/// drops the head, 1.2 × holds it, and the bisected minimum is within 10 % of the limit (a
/// small head and a large one that the top action can still hold with that margin).
#[test]
fn force_closure_half_the_friction_limit_drops_and_more_than_the_limit_holds() {
    let s = scene("lettuce_fast.ron");
    let b = backend(&s);
    let f = &feed(&s)[0];
    let top = f.spec.learning.actions.max_n;
    for scale in [0.7, 1.05] {
        let m = measure_min_force(&s, f, scale, 0.1, false, b.as_ref()).unwrap();
        let limit = m.static_estimate_n(9.81);
        assert!(m.pad_tilt_rad.abs() < 3f64.to_radians(), "s = {scale}: the pads met it tilted by {:.1}°", m.pad_tilt_rad.to_degrees());
        assert!(
            (m.min_force_n - limit).abs() <= 0.10 * limit,
            "s = {scale}: bisected {:.2} N, friction limit {limit:.2} N at {:.2}°",
            m.min_force_n,
            m.pad_tilt_rad.to_degrees()
        );
        let half = episode_at(&s, b.as_ref(), scale, 0.5 * limit);
        assert!(!half.success, "s = {scale}: half the friction limit ({:.2} N) held the head", 0.5 * limit);
        let above = episode_at(&s, b.as_ref(), scale, (1.2 * limit).min(top));
        assert!(above.success, "s = {scale}: {:.2} N dropped a head whose friction limit is {limit:.2} N", (1.2 * limit).min(top));
    }
}

/// The benchmark lettuce is calibrated to the spread the thesis's baselines imply
/// (docs/design.md §7): over 40 heads of the size distribution the lowest action holds < 5 %,
/// the middle action (where every untried state starts) 35–45 % and the top action ≥ 97 %. A
/// plant that makes the task trivial again (a wedge, a self-holding pinch) fails here.
#[test]
fn the_benchmark_lettuce_is_held_by_force_bottom_never_middle_two_in_five_top_always() {
    let s = scene("lettuce_fast.ron");
    let b = backend(&s);
    let f = &feed(&s)[0];
    let forces = liftcell_study::rollouts::sweep_forces(&f.spec.learning.actions);
    let scales = liftcell_study::rollouts::sweep_scales(f, 40, 2019);
    let rows = liftcell_study::rollouts::force_sweep(&s, f, &forces, &scales, b.as_ref(), &|| {}).unwrap();
    let held = |i: usize| rows[i * scales.len()..(i + 1) * scales.len()].iter().filter(|r| r.success).count() as f64 / scales.len() as f64;
    let (bottom, middle, top) = (held(0), held(1), held(2));
    assert!(bottom < 0.05, "{} N held {bottom}", forces[0]);
    assert!((0.35..=0.45).contains(&middle), "{} N held {middle}", forces[1]);
    assert!(top >= 0.97, "{} N held {top}", forces[2]);
}

#[test]
fn min_force_of_a_rigid_cylinder_between_parallel_pads_is_m_g_over_2_mu() {
    // Flat pads that meet the cylinder parallel (the scene's parallel preshape): holding is
    // pure friction and the minimal normal force per pad is m·g/(2μ).
    let s = scene("parallel_pads.ron");
    let b = backend(&s);
    let m = measure_min_force(&s, &feed(&s)[0], 0.9, 0.05, true, b.as_ref()).unwrap();
    assert!(m.pad_tilt_rad.abs() < 3f64.to_radians(), "the pads were not parallel: {:.1}°", m.pad_tilt_rad.to_degrees());
    let expected = m.mass_kg * 9.81 / (2.0 * m.friction);
    assert!((m.min_force_n - expected).abs() <= 0.10 * expected, "measured {} N, m·g/(2μ) = {expected} N", m.min_force_n);
    // The tilt-aware friction limit agrees as well.
    let tilted = m.static_estimate_n(9.81);
    assert!((m.min_force_n - tilted).abs() <= 0.10 * tilted, "measured {} N, tilt-corrected {tilted} N", m.min_force_n);
}

#[test]
fn lift_learns_to_hold_more_often_with_a_higher_return() {
    // 4 roll-outs × 200 episodes of the real cell (vision in the loop): the second hundred
    // episodes succeed more often than the first and earn higher returns, outer (r0, eq. 5-7)
    // and inner (J, eq. 5-8: success, low force, low disturbance).
    let s = scene("lettuce_fast.ron");
    let b = backend(&s);
    let f = feed(&s);
    let r = RolloutPlan { scene: &s, feed: &f, algorithm: Algorithm::Lift, episodes: 200, seed: 2019, backend: b.as_ref() }.rollouts(4, &|_| {});
    let part = |lo: usize, hi: usize| {
        let x: Vec<_> = r.records.iter().filter(|e| e.episode >= lo && e.episode < hi).collect();
        let n = x.len() as f64;
        let success = x.iter().filter(|e| e.success).count() as f64 / n;
        let r0 = x.iter().map(|e| e.learning.r0).sum::<f64>() / n;
        let j = x.iter().map(|e| e.learning.j).sum::<f64>() / n;
        (success, r0, j)
    };
    let (early_success, early_r0, early_j) = part(0, 100);
    let (late_success, late_r0, late_j) = part(100, 200);
    assert!(late_success > early_success, "success {early_success} → {late_success}");
    assert!(late_r0 > early_r0, "outer reward {early_r0} → {late_r0}");
    assert!(late_j > early_j, "return {early_j} → {late_j}");
}

#[test]
fn vision_in_the_loop_measures_the_true_size() {
    let s = scene("lettuce_fast.ron");
    assert_eq!(s.features, liftcell_core::scene::FeatureSource::Vision);
    let b = backend(&s);
    let f = feed(&s);
    let r = RolloutPlan { scene: &s, feed: &f, algorithm: Algorithm::Lift, episodes: 4, seed: 5, backend: b.as_ref() }.rollouts(1, &|_| {});
    for e in &r.records {
        let (l, w) = (140.0 * e.scale, 70.0 * e.scale);
        assert!((e.features[0] - l).abs() < 3.0, "l_a {} vs {l}", e.features[0]);
        assert!((e.features[1] - w).abs() < 3.0, "w_a {} vs {w}", e.features[1]);
    }
}

#[test]
fn an_object_out_of_view_is_skipped_then_failed_without_a_panic() {
    let mut s = (*scene("lettuce_fast.ron")).clone();
    // The camera looks at an empty patch of floor two metres away.
    s.camera.position_m = vec![2.0, 0.0, 0.5];
    s.camera.look_at_m = vec![2.0, 0.0, 0.0];
    let s = Arc::new(s);
    let b = backend(&s);
    use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy};
    use liftcell_core::learn::{GraspLearner, LearnerConfig};
    let feed = FoodFeed::new(feed(&s), s.food.order);
    let policy = ForcePolicy::Learn(Box::new(GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::Lift))));
    let mut app = CellBuilder::new(s.clone(), feed, vec![policy]).rollout(0).episodes(1).seed(0).build(b.as_ref());
    let records = liftcell_core::cell::run_cell(&mut app, |_| {});
    assert_eq!(records.len(), 1);
    assert_eq!(records[0].reason, liftcell_core::control::EndReason::VisionFailed);
    let log = app.world().resource::<liftcell_core::episode::EpisodeLog>();
    assert_eq!(log.skipped.len(), liftcell_core::episode::MAX_VISION_RETRIES as usize);
    assert!(log.skipped[0].reason.contains("no object"), "{}", log.skipped[0].reason);
}

/// The slip bench's verdict: 0.85 × `limit` drops `what` at `scale` and 1.15 × holds it;
/// returns the held episode.
fn drops_below_and_holds_above(s: &Arc<Scene>, b: &BackendInstaller, scale: f64, limit: f64, what: &str) -> liftcell_core::episode::EpisodeRecord {
    let below = episode_at(s, b, scale, 0.85 * limit);
    assert!(!below.success, "{:.2} N held {what} whose minimal force is {limit:.2} N", 0.85 * limit);
    let above = episode_at(s, b, scale, 1.15 * limit);
    assert!(above.success, "{:.2} N dropped {what} whose minimal force is {limit:.2} N: {above:?}", 1.15 * limit);
    above
}

/// The slip bench: desired forces just below and just above the minimal holding force must
/// drop and hold. Rigid cylinder between parallel pads, load on once the force has settled,
/// so the boundary is the friction law's m·g/(2μ) (8.8 N at s = 0.9): ±15 % of it.
#[test]
fn slip_bench_rigid_just_below_the_friction_limit_drops_and_just_above_holds() {
    // The default cell lifts once the grip has settled: the friction limit decides.
    let s = scene("parallel_pads.ron");
    let b = backend(&s);
    let f = &feed(&s)[0];
    let sample = liftcell_core::food::FoodSample::at_scale(&f.spec, 0.9);
    let (mass, limit) = (sample.mass_kg, sample.mass_kg * 9.81 / (2.0 * sample.friction));
    drops_below_and_holds_above(&s, b.as_ref(), 0.9, limit, &format!("a {mass:.3} kg cylinder"));
}

/// The slip bench in the default cell (domed fingertips meeting the head parallel, load on
/// once the grip has settled): around the bisected minimum of a heavy head.
#[test]
fn slip_bench_rigid_lettuce_around_its_bisected_minimum() {
    let s = scene("lettuce_fast.ron");
    let b = backend(&s);
    let f = &feed(&s)[0];
    let m = measure_min_force(&s, f, 1.05, 0.05, false, b.as_ref()).unwrap();
    drops_below_and_holds_above(&s, b.as_ref(), 1.05, m.min_force_n, "a lettuce of s = 1.05");
}

/// The slip bench for a deformable object: the parallel-pad cylinder as a finite-element body.
/// Between parallel pads holding is still friction. The pads sink 2–3 mm into the body and
/// the distal joints turn by a few degrees as they do, which the joint-angle tilt counts in
/// full while the domed pad's contact normal turns far less: the bisected minimum lies
/// between the friction limit at that full tilt and the parallel-pad `m·g/(2μ)` (+10 %), and
/// ±15 % of it must drop and hold.
#[test]
fn slip_bench_soft_just_below_the_friction_limit_drops_and_just_above_holds() {
    let s = scene("parallel_pads_soft.ron");
    let b = backend(&s);
    let f = &feed(&s)[0];
    let sample = liftcell_core::food::FoodSample::at_scale(&f.spec, 0.9);
    assert!(sample.soft.is_some(), "the scene's food is not deformable");
    let m = measure_min_force(&s, f, 0.9, 0.05, true, b.as_ref()).unwrap();
    let (tilted, parallel) = (m.static_estimate_n(9.81), m.mass_kg * 9.81 / (2.0 * m.friction));
    assert!(
        m.min_force_n >= 0.95 * tilted && m.min_force_n <= 1.10 * parallel,
        "bisected {} N, friction limit {tilted} N at {:.1}°, {parallel} N parallel",
        m.min_force_n,
        m.pad_tilt_rad.to_degrees()
    );
    let above = drops_below_and_holds_above(&s, b.as_ref(), 0.9, m.min_force_n, "a soft cylinder");
    assert!(above.plastic_volume_mm3.is_some(), "the episode did not account the soft body's damage");
}

/// A deformable lettuce: squeezing with the top of the action range bruises most heads, the
/// force a head needs bruises few, and the yielded volume is what decides.
#[test]
fn a_soft_lettuce_bruises_when_squeezed_hard_and_not_when_held_gently() {
    let s = Arc::new(Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/lettuce_soft.ron")).unwrap());
    let b = backend(&s);
    let top = feed(&s)[0].spec.learning.actions.max_n;
    let scales = [0.8, 0.85, 0.9, 0.95];
    let hard: Vec<_> = scales.iter().map(|&sc| episode_at(&s, b.as_ref(), sc, top)).collect();
    // 8 N: above the friction limit of every one of these heads (4–7 N at μ = 0.5).
    let gentle: Vec<_> = scales.iter().map(|&sc| episode_at(&s, b.as_ref(), sc, 8.0)).collect();
    let bruised = |v: &[liftcell_core::episode::EpisodeRecord]| v.iter().filter(|r| r.bruised).count();
    assert!(hard.iter().chain(&gentle).all(|r| r.plastic_volume_mm3.is_some()));
    assert!(gentle.iter().all(|r| r.success), "8 N dropped a head: {gentle:?}");
    assert!(bruised(&hard) * 2 >= hard.len(), "{top} N bruised {} of {}: {hard:?}", bruised(&hard), hard.len());
    assert!(bruised(&gentle) <= 1, "8 N bruised {} of {}: {gentle:?}", bruised(&gentle), gentle.len());
    // The pinch squeezes harder when asked to (the scene's drives carry their armature).
    let mean = |v: &[liftcell_core::episode::EpisodeRecord]| v.iter().map(|r| r.mean_force_n).sum::<f64>() / v.len() as f64;
    assert!(mean(&hard) > 1.5 * mean(&gentle), "grasp force {} N at {top} N desired, {} N at 8 N", mean(&hard), mean(&gentle));
    for r in hard.iter().chain(&gentle) {
        let threshold = liftcell_food_lettuce::SOFT.bruise_volume_mm3;
        assert_eq!(r.bruised, r.plastic_volume_mm3.unwrap() > threshold, "{r:?}");
    }
}

/// A fault teaches the learner nothing. An episode a lost link ends mid-hold is
/// recorded as `link_lost`, its learner gets no outer update (the dominance update would
/// have marked "too low" on every force up to the one taken), and the summary leaves it out
/// of the success rates and counts it.
#[test]
fn a_faulted_episode_is_recorded_but_teaches_nothing() {
    use liftcell_core::backend::BackendFault;
    use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy, Learner, run_cell};
    use liftcell_core::control::{EndReason, GraspController, Phase};
    use liftcell_core::learn::GraspLearner;
    let s = scene("lettuce_fast.ron");
    let b = backend(&s);
    let types = feed(&s);
    let fresh = GraspLearner::new(types[0].learner.clone());
    let policy = ForcePolicy::Learn(Box::new(fresh.clone()));
    let mut app = CellBuilder::new(s.clone(), FoodFeed::new(types.clone(), s.food.order), vec![policy]).rollout(0).episodes(2).seed(0).build(b.as_ref());
    // Run into the hold, then pull the cable.
    for _ in 0..400 {
        app.update();
        let w = app.world_mut();
        let holding = w.query::<&GraspController>().iter(w).next().is_some_and(|c| c.phase == Phase::Holding && c.load_released);
        if holding {
            w.resource_mut::<BackendFault>().0 = Some("cable pulled (test)".into());
            break;
        }
    }
    let records = run_cell(&mut app, |_| {});
    assert_eq!(records.len(), 1, "the fault ends the run after the episode");
    assert_eq!(records[0].reason, EndReason::LinkLost);
    let w = app.world_mut();
    let learner = w.query::<&Learner>().iter(w).next().unwrap().0[0].clone();
    let ForcePolicy::Learn(l) = learner else { panic!("not a learner") };
    let (after, before) = (serde_json::to_value(&l).unwrap(), serde_json::to_value(&fresh).unwrap());
    assert_eq!(after["q0"], before["q0"], "the outer table learned from a lost link");
    let result = liftcell_study::rollouts::RunResult {
        algorithm: liftcell_core::learn::Algorithm::Lift,
        records,
        rollouts: 1,
        episodes: 2,
        seed: 0,
        simulated_s: 1.0,
        first_rollout: 0,
        rollout_simulated_s: vec![1.0],
        skipped: vec![],
        food_types: vec!["lettuce".into()],
        stopped: vec![(0, "cable pulled (test)".into())],
        learners: vec![],
    };
    let summary = liftcell_study::rollouts::summarise(&result, 1, 0.0);
    assert_eq!(summary.faulted_episodes, 1);
    assert!(summary.figures.success_first_window.mean.is_nan(), "a faulted episode counted in the success rate: {:?}", summary.figures.success_first_window);
}
