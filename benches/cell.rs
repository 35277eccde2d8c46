//! Hot-path benchmarks (criterion): `cargo bench --bench cell`. One thread each: the physics
//! tick, texel sensing, the afferents, the learner tick with sparse traces against a dense
//! loop over the 200,000-entry table, the camera render, the vision pipeline, and one whole
//! LIFT episode through the ECS cell.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use liftcell_core::afferents::AfferentEncoder;
use liftcell_core::hand::{PadCalibration, TactileFrame};
use liftcell_core::learn::{Algorithm, DenseTraces, GraspLearner, LearnerConfig, QTable, SparseTraces, Traces};
use rand::SeedableRng;
mod common;

use common::{Hold, scene, scene_file, scene_with_body, squeezing_world};
use std::hint::black_box;
use std::sync::Arc;

fn physics(c: &mut Criterion) {
    let (scene, _) = scene();
    let mut world = squeezing_world(&scene);
    c.bench_function("physics tick (the scene's settings: 2 steps × 16 solver sub-steps)", |b| b.iter(|| world.step_tick()));
    // A hold creeps (the head slips out after a few minutes of simulated time), so each
    // measurement is one hold of the episode's 5 s from a freshly settled grip.
    c.bench_function("a real hold, 150 ticks (fingertips parallel on the head, force loop at 25 N)", |b| {
        b.iter_batched(
            || Hold::new(&scene),
            |mut hold| {
                for _ in 0..150 {
                    hold.tick();
                }
                hold
            },
            BatchSize::SmallInput,
        )
    });
    let cal = PadCalibration { ..scene.hand.pads };
    let mut frame = TactileFrame::default();
    c.bench_function("texel sensing per tick (6 pads, 486 texels, + food-side pressure)", |b| {
        b.iter(|| {
            world.forget_sensing();
            world.read_texels(&cal, black_box(&mut frame.pads));
            black_box(world.food_peak_pressure_kpa(&cal))
        })
    });
    let mut enc = AfferentEncoder::new(&scene.afferents, scene.controller.rate_hz);
    let mut k = 0u32;
    c.bench_function("afferents per tick (SA-I, FA-I, contact)", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            black_box(enc.encode(5.0 + f64::from(k % 7), 5.1, true, true))
        })
    });
}

fn learner(c: &mut Criterion) {
    let config = LearnerConfig::thesis_simulation(Algorithm::Lift);
    let entries = config.n_inner_entries();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut learner = GraspLearner::new(config.clone());
    learner.begin_episode(&[126.0, 54.0], &mut rng);
    let mut k = 0u32;
    c.bench_function("learner tick, sparse traces (Q(λ) + ε-greedy)", |b| {
        b.iter(|| {
            k += 1;
            black_box(learner.step(5.0 + f64::from(k % 7), f64::from(k % 3), &mut rng))
        })
    });
    let mut q = QTable::new(entries / config.ranges.actions.n, config.ranges.actions.n, 1.0);
    let mut sparse = SparseTraces::default();
    c.bench_function("trace update, sparse (≤ 150 entries)", |b| {
        b.iter(|| {
            sparse.accumulate(black_box(1234 + (k as usize % 150)));
            sparse.update_and_decay(&mut q, 0.01, 0.495);
            k += 1;
        })
    });
    let mut dense = DenseTraces::new(entries);
    c.bench_function("trace update, dense loop over 200,000 entries", |b| {
        b.iter(|| {
            dense.accumulate(black_box(1234));
            dense.update_and_decay(&mut q, 0.01, 0.495);
        })
    });
}

fn camera_and_vision(c: &mut Criterion) {
    let (scene, feed) = scene();
    let cam = liftcell_sim_rapier::camera::DepthCamera::new(&scene.camera);
    let sample = liftcell_core::food::FoodSample::at_scale(&feed[0].spec, 1.0);
    let lying = liftcell_sim_rapier::camera::LyingObject::on_support(&sample.shape, 0.01, -0.01, 0.4);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    c.bench_function("camera render, reference frame (640×480, noise)", |b| b.iter(|| black_box(cam.render(None, &mut rng))));
    c.bench_function("camera render, object frame (640×480, noise)", |b| b.iter(|| black_box(cam.render(Some(&lying), &mut rng))));
    let (reference, object) = liftcell_sim_rapier::render_frames(&cam, &sample.shape, &mut rng);
    let k = cam.intrinsics();
    let vp = feed[0].spec.vision;
    c.bench_function("vision pipeline on a 640×480 pair", |b| b.iter(|| black_box(liftcell_core::vision::detect(&reference, &object, &k, &vp).ok())));
    // A ROS 2 camera's frame, from the bytes that arrive (CDR of a 16UC1 sensor_msgs/Image)
    // to the features: decode, the REP 118 checks and conversion, the vision pipeline.
    let header = liftcell_ros2::msgs::Header { stamp: liftcell_ros2::msgs::Time::from_ns(1), frame_id: "camera_depth_optical_frame".into() };
    let wire = liftcell_ros2::msgs::encode(&liftcell_ros2::msgs::depth_image(header.clone(), &object)).expect("encode");
    let info = liftcell_ros2::msgs::CameraInfo::pinhole(header, object.width as u32, object.height as u32, &k);
    c.bench_function("ROS 2 depth frame (640×480 16UC1, as received) to the features", |b| {
        b.iter(|| {
            let img: liftcell_ros2::msgs::Image = liftcell_ros2::msgs::decode(black_box(&wire)).expect("decode");
            let (frame, k) = liftcell_ros2::frames::depth_frame(&img, Some(&info)).expect("frame");
            black_box(liftcell_core::vision::detect(&reference, &frame, &k, &vp).ok())
        })
    });
    // The pair for the OpenCV comparison (benches/opencv_pipeline.py).
    let dir = std::env::temp_dir().join("liftcell-bench-frames");
    if std::fs::create_dir_all(&dir).is_ok() {
        let _ = reference.write_png(&dir.join("reference.png"));
        let _ = object.write_png(&dir.join("object.png"));
    }
}

fn episode(c: &mut Criterion) {
    let mut g = c.benchmark_group("cell");
    g.sample_size(10);
    // The default cell, and the soft scene's cell (μ = 0.5) once with a rigid head and once
    // with the deformable one (its mesh is built once per process, before the measurement);
    // the same first episode (seed 3) each time.
    use liftcell_core::food::BodyKind;
    for (name, (scene, feed)) in [
        ("one LIFT episode through the ECS cell (vision, physics, learner)", scene_file("scenes/lettuce_sim.ron")),
        ("one LIFT episode, pick-and-place cell (the arm's trip planned and carried)", scene_file("scenes/lettuce_pick_place.ron")),
        ("one LIFT episode, lettuce_soft cell, rigid head", scene_with_body("scenes/lettuce_soft.ron", BodyKind::Rigid)),
        ("one LIFT episode, lettuce_soft cell, soft-body head (finite-element contact and damage)", scene_with_body("scenes/lettuce_soft.ron", BodyKind::Soft)),
    ] {
        let installer = liftcell::backends().installer(&scene).expect("backend");
        let s = Arc::new(scene);
        g.bench_function(name, |b| {
            b.iter_batched(
                || (),
                |_| {
                    black_box(
                        liftcell_study::rollouts::RolloutPlan { scene: &s, feed: &feed, algorithm: Algorithm::Lift, episodes: 1, seed: 3, backend: &installer }
                            .rollouts(1, &|_| {}),
                    )
                },
                BatchSize::PerIteration,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, physics, learner, camera_and_vision, episode);
criterion_main!(benches);
