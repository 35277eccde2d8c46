//! Hot-path figures for the README: `cargo bench --bench cell`.
//!
//! A plain timing harness (no extra dependencies, so the test build stays lean): each figure
//! is the median of several repetitions on one thread.

use liftcell_core::food::FoodType;
use liftcell_core::hand::{JointMode, PadCalibration, TactileFrame};
use liftcell_core::learn::{Algorithm, DenseTraces, GraspLearner, LearnerConfig, QTable, SparseTraces, Traces};
use liftcell_core::scene::Scene;
use liftcell_sim_rapier::model::HandModel;
use liftcell_sim_rapier::world::SimWorld;
use rand::SeedableRng;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time<F: FnMut()>(reps: usize, iters: usize, mut f: F) -> f64 {
    median(
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                for _ in 0..iters {
                    f();
                }
                t.elapsed().as_secs_f64() / iters as f64
            })
            .collect(),
    )
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut registry = liftcell_core::food::FoodRegistry::new();
    registry.register(std::sync::Arc::new(liftcell_food_lettuce::Lettuce));
    let (scene, feed) = Scene::load_with_feed(&root.join("scenes/lettuce_sim.ron"), &mut registry).expect("scene");
    let liftcell_core::scene::BackendConfig::Sim(settings) = &scene.backend else { panic!("lettuce_sim.ron selects the simulation") };
    let model = HandModel::from_urdf(&scene.urdf_path()).expect("urdf");
    let spec = liftcell_food_lettuce::Lettuce.spec();
    let sample = liftcell_core::food::FoodSample::at_scale(&spec, 1.0);
    let pre = scene.pregrasp();
    let cal = PadCalibration { ..scene.hand.pads };

    // A world squeezing the object, as in the holding phase.
    let mut world = SimWorld::build(&model, settings, scene.controller.rate_hz, &pre, Some(&sample));
    let mut cmd: [JointMode; 7] = std::array::from_fn(|j| JointMode::Position { position_rad: pre[j] });
    cmd[3] = JointMode::Velocity { velocity_rad_s: 0.4, acceleration_rad_s2: None };
    cmd[5] = cmd[3];
    cmd[4] = JointMode::HOLD;
    cmd[6] = JointMode::HOLD;
    world.command(&cmd);
    for _ in 0..60 {
        world.step_tick();
    }
    let substeps = (settings.physics_hz / scene.controller.rate_hz).round();
    let tick = time(5, 30, || world.step_tick());
    let mut frame = TactileFrame::default();
    let sense = time(5, 200, || world.read_texels(&cal, black_box(&mut frame.pads)));

    // Learner per tick: sparse traces vs a dense loop over the whole 200,000-entry table.
    let config = LearnerConfig::thesis_simulation(Algorithm::Lift);
    let entries = config.n_inner_entries();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut learner = GraspLearner::new(config.clone());
    learner.begin_episode(&[126.0, 54.0], &mut rng);
    let mut k = 0u32;
    let learn_sparse = time(5, 150, || {
        k += 1;
        black_box(learner.step(5.0 + f64::from(k % 7), f64::from(k % 3), &mut rng));
    });
    let mut q = QTable::new(entries / config.actions.n, config.actions.n, 1.0);
    let mut dense = DenseTraces::new(entries);
    let mut sparse = SparseTraces::default();
    let dense_t = time(5, 20, || {
        dense.accumulate(black_box(1234));
        dense.update_and_decay(&mut q, 0.01, 0.495);
    });
    let sparse_t = time(5, 150, || {
        sparse.accumulate(black_box(1234 + (k as usize % 150)));
        sparse.update_and_decay(&mut q, 0.01, 0.495);
        k += 1;
    });

    // The simulated camera and the vision pipeline on one 640×480 pair.
    let cam = liftcell_sim_rapier::camera::DepthCamera::new(&scene.camera);
    let mut rng2 = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let lying = liftcell_sim_rapier::camera::LyingObject::on_support(&sample.shape, 0.01, -0.01, 0.4);
    let render_ref = time(5, 10, || {
        black_box(cam.render(None, &mut rng2));
    });
    let render_obj = time(5, 10, || {
        black_box(cam.render(Some(&lying), &mut rng2));
    });
    let (reference, object) = liftcell_sim_rapier::render_frames(&cam, &sample.shape, &mut rng2);
    let k = cam.intrinsics();
    let vp = spec.vision;
    let vision = time(5, 20, || {
        black_box(liftcell_core::vision::detect(&reference, &object, &k, &vp).ok());
    });
    let frames_dir = std::env::temp_dir().join("liftcell-bench-frames");
    if std::fs::create_dir_all(&frames_dir).is_ok() {
        let _ = reference.write_png(&frames_dir.join("reference.png"));
        let _ = object.write_png(&frames_dir.join("object.png"));
    }

    // A whole episode through the ECS cell (LIFT, held for the 5 s hold time).
    let plugin = liftcell_sim_rapier::SimRapierPlugin::from_scene(&scene).expect("backend");
    let installer = move |app: &mut bevy_app::App| {
        app.add_plugins(plugin.clone());
    };
    let s = std::sync::Arc::new(scene.clone());
    let t = Instant::now();
    let result = liftcell_core::experiment::run_rollouts(&s, &feed, Algorithm::Lift, 1, 10, 3, &installer, &|_| {});
    let wall = t.elapsed().as_secs_f64();

    println!("| figure | value |");
    println!("|---|---|");
    println!("| physics sub-step ({} per tick, {} solver iterations) | {:.1} µs |", substeps, settings.solver_iterations, tick / substeps * 1e6);
    println!("| physics per control tick | {:.0} µs |", tick * 1e6);
    println!("| texel sensing per tick (6 pads, 486 texels) | {:.1} µs |", sense * 1e6);
    println!("| learner tick, sparse traces (Q(λ) + ε-greedy) | {:.2} µs |", learn_sparse * 1e6);
    println!("| trace update, sparse (≤150 entries) | {:.2} µs |", sparse_t * 1e6);
    println!("| trace update, dense loop over {} entries | {:.0} µs |", entries, dense_t * 1e6);
    println!("| camera render, reference frame (640×480, noise) | {:.2} ms |", render_ref * 1e3);
    println!("| camera render, object frame (640×480, noise) | {:.2} ms |", render_obj * 1e3);
    println!("| vision pipeline on a 640×480 pair | {:.2} ms |", vision * 1e3);
    println!("| 10 LIFT episodes, one roll-out, one thread | {:.2} s wall, {:.0} s simulated ({:.1}× real time) |", wall, result.simulated_s, result.simulated_s / wall);
}
