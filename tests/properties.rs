//! Property-based tests over the scene schema's values and the commands' flags:
//! whatever number a user writes, the scene is either refused with located messages, or it
//! is accepted and a cell built from it runs without a panic and within a time bound; a
//! command given any value either runs or refuses it with exit 2 — never a panic, an abort or
//! a hang. Bounded: a fixed number of cases from a fixed seed, each with a time limit.

use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

mod common;
use common::root;

/// A number as RON writes it (`NaN`, `inf`, `1e308`).
fn ron_f64(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{v:?}")
    }
}

/// Hostile floats: the special values that once broke the loader, and any finite value.
fn hostile_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-1.0),
        Just(1e308),
        Just(1e-308),
        Just(4_294_967_296.0),
        -1e6..1e6f64,
        0.0..2.0f64,
    ]
}

/// Hostile counts.
fn hostile_u64() -> impl Strategy<Value = u64> {
    prop_oneof![Just(0u64), Just(1), Just(u64::MAX), Just(u32::MAX as u64 + 1), Just(1_000_000_000_000), 0..300u64]
}

/// The scene's numeric fields as `(override template, kind)`: `{}` is replaced by the value.
const FLOAT_FIELDS: &[&str] = &[
    "backend: Sim((physics_hz: {}))",
    "backend: Sim((contact_natural_frequency_hz: {}))",
    "backend: Sim((servo_stiffness_nm_per_rad: {}))",
    "backend: Sim((max_joint_torque_nm: {}))",
    "backend: Sim((length_unit_m: {}))",
    "backend: Sim((pad_skin_mm: {}))",
    "backend: Sim((gravity_m_s2: {}))",
    "backend: Sim((armature_kg_m2: {}))",
    "backend: Sim((distal_pad_radius_mm: Some({})))",
    "controller: (rate_hz: {})",
    "controller: (v_close_rad_s: {})",
    "controller: (kv_close: {})",
    "controller: (contact_lost_s: {})",
    "controller: (hold_s: {})",
    "controller: (closing_timeout_s: {})",
    "controller: (opening_timeout_s: {})",
    "controller: (max_joint_velocity_rad_s: {})",
    "learner: (alpha0: {})",
    "learner: (q0_init: {})",
    "learner: (q_init: {})",
    "learner: (damage_penalty: {})",
    "hand: (pads: (pressure_pa_per_count: {}))",
    "food: (types: [(type: \"lettuce\", friction: {})])",
    "food: (types: [(type: \"lettuce\", max_grasp_force_n: {})])",
    "food: (types: [(type: \"lettuce\", scale: (mean: {}, std: 0.1, min: 0.6, max: 1.25))])",
    "food: (types: [(type: \"lettuce\", body: Some(Soft), soft: Some((young_modulus_kpa: 150.0, poisson_ratio: 0.25, yield_stress_kpa: 20.0, bruise_volume_mm3: 5000.0, cell_mm: {})))])",
];

const COUNT_FIELDS: &[&str] = &[
    "backend: Sim((solver_iterations: {}))",
    "backend: Sim((free_solver_iterations: {}))",
    "learner: (n_adapt: {})",
    "experiment: (rollouts: {})",
    "experiment: (episodes: {})",
    "experiment: (success_window: {})",
    "food: (types: [(type: \"lettuce\", vision: (threshold_mm: 15, kernel_px: 2, open_iterations: {}, min_area_px: 500.0, max_area_px: 100000.0, median_window_px: 5))])",
    "food: (types: [(type: \"lettuce\", vision: (threshold_mm: 15, kernel_px: 2, open_iterations: 5, min_area_px: 500.0, max_area_px: 100000.0, median_window_px: {}))])",
];

/// A scene with one override: refused with located issues, or accepted and runnable for a
/// few ticks within `limit` (the cell is run on its own thread, so a hang fails the case
/// instead of the suite).
static ACCEPTED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static REFUSED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

fn accepted_scenes_run(dir: &Path, case: usize, value_override: &str, limit: Duration) -> Result<(), TestCaseError> {
    let path = dir.join(format!("case-{case}.ron"));
    let text =
        format!("Scene(include: [\"{}\"], name: \"prop\", features: GroundTruth, {value_override})", root().join("tests/scenes/lettuce_fast.ron").display());
    std::fs::write(&path, text).unwrap();
    let loaded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| liftcell::backends().load_scene(&path, &mut liftcell::foods())));
    let Ok(loaded) = loaded else { return Err(TestCaseError::fail(format!("loading panicked: {value_override}"))) };
    let (scene, feed) = match loaded {
        Err(e) => {
            let text = e.to_string();
            prop_assert!(text.contains(":"), "an error without a location: {text}");
            REFUSED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return Ok(());
        }
        Ok(x) => x,
    };
    ACCEPTED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let scene = Arc::new(scene);
    let (tx, rx) = std::sync::mpsc::channel();
    let label = value_override.to_owned();
    std::thread::spawn(move || {
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let installer = liftcell::backends().installer(&scene).map_err(|e| e.to_string())?;
            let feed = FoodFeed::fixed(feed, 0, 0.9);
            let mut app = CellBuilder::new(scene.clone(), feed, vec![ForcePolicy::Fixed { force_n: 10.0 }]).rollout(0).episodes(1).seed(0).build(&installer);
            for _ in 0..60 {
                app.update();
            }
            Ok::<(), String>(())
        }));
        let _ = tx.send(run.map_err(|_| format!("a cell of an accepted scene panicked: {label}")));
    });
    let start = Instant::now();
    match rx.recv_timeout(limit) {
        Ok(Ok(_)) => Ok(()),
        Ok(Err(e)) => Err(TestCaseError::fail(e)),
        Err(_) => Err(TestCaseError::fail(format!("an accepted scene ran 60 ticks for more than {:?}: {value_override}", start.elapsed()))),
    }
}

fn runner(cases: u32) -> TestRunner {
    let seed = [7u8; 32];
    TestRunner::new_with_rng(Config { cases, failure_persistence: None, ..Config::default() }, TestRng::from_seed(RngAlgorithm::ChaCha, &seed))
}

#[test]
fn any_scene_value_is_refused_with_a_location_or_runs() {
    let dir = std::env::temp_dir().join(format!("liftcell-prop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let counter = std::sync::atomic::AtomicUsize::new(0);
    let floats = (0..FLOAT_FIELDS.len(), hostile_f64());
    runner(96)
        .run(&floats, |(field, v)| {
            let case = counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            accepted_scenes_run(&dir, case, &FLOAT_FIELDS[field].replace("{}", &ron_f64(v)), Duration::from_secs(120))
        })
        .unwrap();
    let counts = (0..COUNT_FIELDS.len(), hostile_u64());
    runner(48)
        .run(&counts, |(field, v)| {
            let case = counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            accepted_scenes_run(&dir, case, &COUNT_FIELDS[field].replace("{}", &v.to_string()), Duration::from_secs(120))
        })
        .unwrap();
    // Not vacuous: both answers occurred.
    let (a, r) = (ACCEPTED.load(std::sync::atomic::Ordering::Relaxed), REFUSED.load(std::sync::atomic::Ordering::Relaxed));
    assert!(a >= 10 && r >= 10, "{a} accepted, {r} refused");
}

static RAN: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

#[test]
fn any_flag_value_runs_or_is_refused_with_exit_2() {
    let flags = (prop_oneof![Just("trace"), Just("render")], prop_oneof![hostile_f64(), 0.5..1.3f64], prop_oneof![hostile_f64(), 0.0..30.0f64]);
    let out_dir = std::env::temp_dir().join(format!("liftcell-prop-flags-{}", std::process::id()));
    runner(32)
        .run(&flags, |(command, scale, force)| {
            let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_liftcell"));
            cmd.arg(command).arg("scenes/lettuce_sim.ron").arg(format!("--scale={}", ron_f64(scale).to_lowercase()));
            match command {
                "trace" => cmd.arg(format!("--force={}", ron_f64(force).to_lowercase())),
                _ => cmd.arg("--out").arg(&out_dir),
            };
            let mut child = cmd.current_dir(root()).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
            let start = Instant::now();
            let status = loop {
                if let Some(s) = child.try_wait().unwrap() {
                    break s;
                }
                if start.elapsed() > Duration::from_secs(120) {
                    let _ = child.kill();
                    return Err(TestCaseError::fail(format!("{command} --scale {scale} --force {force} did not return")));
                }
                std::thread::sleep(Duration::from_millis(10));
            };
            prop_assert!(matches!(status.code(), Some(0) | Some(2)), "{command} --scale {scale} --force {force}: {status:?}");
            if status.code() == Some(0) {
                RAN.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            Ok(())
        })
        .unwrap();
    assert!(RAN.load(std::sync::atomic::Ordering::Relaxed) >= 3, "too few accepted flag values to exercise the commands");
}

/// The scene-loader fuzz target (`fuzz/fuzz_targets/scene_loader.rs`) run in the suite for a
/// bounded time: 3,000 mutations (byte flips, cuts, hostile tokens spliced in) of the shipped
/// and the broken scenes, each parsed, checked and resolved exactly as the target does —
/// every one answers, none panics.
#[test]
fn the_scene_loader_survives_mutated_scenes() {
    use rand::{Rng, SeedableRng};
    let mut seeds: Vec<String> = Vec::new();
    for dir in ["scenes", "scenes/cells", "tests/scenes", "tests/scenes/broken"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap().flatten() {
            if e.path().extension().is_some_and(|x| x == "ron") {
                seeds.push(std::fs::read_to_string(e.path()).unwrap());
            }
        }
    }
    const TOKENS: &[&str] = &[
        "NaN",
        "inf",
        "-inf",
        "1e308",
        "-1",
        "18446744073709551615",
        "4294967296",
        "(",
        ")",
        "[",
        "]",
        ",",
        ":",
        "\"",
        "include: [\"cells/sdh_sim.ron\"]",
        "Some(",
        "None",
        "0.0",
        "//",
        "/*",
        "\u{0}",
        "é",
    ];
    let at = root().join("scenes/fuzz.ron");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut answered = 0usize;
        for i in 0..3000 {
            let mut text = seeds[i % seeds.len()].clone().into_bytes();
            for _ in 0..rng.random_range(1..6) {
                if text.is_empty() {
                    break;
                }
                let at = rng.random_range(0..text.len());
                match rng.random_range(0..3) {
                    0 => text[at] = rng.random(),
                    1 => {
                        let end = (at + rng.random_range(1..40)).min(text.len());
                        text.drain(at..end);
                    }
                    _ => {
                        let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                        text.splice(at..at, t.iter().copied());
                    }
                }
            }
            let Ok(s) = String::from_utf8(text) else { continue };
            let result =
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| liftcell::backends().scene_from_str(&s, &at, &mut liftcell::foods()).map(|_| ())));
            match result {
                Ok(_) => answered += 1,
                Err(_) => {
                    let _ = tx.send(Err(format!("the loader panicked on:\n{s}")));
                    return;
                }
            }
        }
        let _ = tx.send(Ok(answered));
    });
    match rx.recv_timeout(Duration::from_secs(300)) {
        Ok(Ok(n)) => assert!(n > 1000, "only {n} mutations were valid UTF-8"),
        Ok(Err(e)) => panic!("{e}"),
        Err(_) => panic!("the scene loader did not answer 3,000 mutated scenes within 300 s"),
    }
}

/// Mutated recordings and shards: 2,000 mutations of a real recording's
/// `ticks.jsonl` (byte flips, cuts, lines duplicated, dropped or swapped, hostile tokens) read
/// through the reader `view`, `export` and `replay` share, and 2,000 of a real shard's run
/// (a record's field set to a hostile value, records dropped or duplicated) checked as
/// `merge` checks it. Each answers with an error, or with what it was given: every line a
/// tick, in order (nothing dropped silently), every record of the study in place. None panics.
#[test]
fn mutated_recordings_and_shards_are_refused_or_read_faithfully() {
    use liftcell_core::record::{TickRecord, check_ticks, jsonl_from};
    use liftcell_study::rollouts::RunResult;
    use rand::{Rng, SeedableRng};
    let dir = std::env::temp_dir().join(format!("liftcell-prop-recordings-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cli = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_liftcell")).args(args).current_dir(root()).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    let (rec, out, shard) = (dir.join("rec"), dir.join("out"), dir.join("shard"));
    cli(&["run", "tests/scenes/lettuce_fast.ron", "--episodes", "2", "--record", rec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-checkpoints"]);
    cli(&[
        "run",
        "tests/scenes/lettuce_fast.ron",
        "--rollouts",
        "3",
        "--episodes",
        "3",
        "--rollout-range",
        "1..3",
        "--out",
        shard.to_str().unwrap(),
        "--no-checkpoints",
    ]);
    let ticks = std::fs::read_to_string(rec.join("ticks.jsonl")).unwrap();
    let shard_json: serde_json::Value = serde_json::from_slice(&std::fs::read(shard.join("shard.json")).unwrap()).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(30);
        let lines: Vec<&str> = ticks.lines().collect();
        const TOKENS: &[&str] = &["NaN", "1e308", "-1", "18446744073709551615", "null", "[]", "{}", "\"x\"", ",", "]", "\n", "\u{0}"];
        let (mut refused, mut read) = (0usize, 0usize);
        for _ in 0..2000 {
            let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            match rng.random_range(0..4) {
                0 => {
                    let i = rng.random_range(0..l.len());
                    l.insert(i, l[i].clone());
                }
                1 => {
                    l.remove(rng.random_range(0..l.len()));
                }
                2 => {
                    let (a, b) = (rng.random_range(0..l.len()), rng.random_range(0..l.len()));
                    l.swap(a, b);
                }
                _ => {
                    let i = rng.random_range(0..l.len());
                    let mut bytes = l[i].clone().into_bytes();
                    let at = rng.random_range(0..bytes.len());
                    match rng.random_range(0..3) {
                        0 => bytes[at] = rng.random(),
                        1 => bytes.truncate(at),
                        _ => {
                            let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                            bytes.splice(at..at, t.iter().copied());
                        }
                    }
                    l[i] = String::from_utf8_lossy(&bytes).into_owned();
                }
            }
            let text = l.join("\n");
            let answer = std::panic::catch_unwind(|| {
                jsonl_from::<TickRecord, _>(text.as_bytes(), "ticks.jsonl")
                    .map_err(|e| e.to_string())
                    .and_then(|t| check_ticks(&t).map(|()| t).map_err(|(line, why)| format!("line {line}: {why}")))
            });
            match answer {
                Err(_) => return tx.send(Err(format!("the recording reader panicked on:\n{}", &text[..text.len().min(2000)]))).unwrap(),
                Ok(Err(_)) => refused += 1,
                Ok(Ok(t)) => {
                    let lines = text.lines().filter(|x| !x.trim().is_empty()).count();
                    if t.len() != lines || t.windows(2).any(|w| w[0].tick >= w[1].tick) {
                        return tx.send(Err(format!("{} ticks read from {lines} lines, or out of order, without an error", t.len()))).unwrap();
                    }
                    read += 1;
                }
            }
        }
        let hostile = [
            serde_json::json!(-1e308),
            serde_json::json!(1e308),
            serde_json::json!(-1),
            serde_json::json!(999),
            serde_json::json!(7),
            serde_json::json!(null),
            serde_json::json!("x"),
            serde_json::json!(0),
        ];
        let fields =
            ["rollout", "episode", "food_index", "mean_force_n", "peak_force_n", "min_force_n", "scale", "initial_force_n", "peak_pressure_kpa", "food"];
        let n_records = shard_json["run"]["records"].as_array().unwrap().len();
        for _ in 0..2000 {
            let mut v = shard_json.clone();
            let records = v["run"]["records"].as_array_mut().unwrap();
            match rng.random_range(0..3) {
                0 => drop(records.remove(rng.random_range(0..records.len()))),
                1 => {
                    let r = records[rng.random_range(0..records.len())].clone();
                    let at = rng.random_range(0..=records.len());
                    records.insert(at, r);
                }
                _ => {
                    let i = rng.random_range(0..records.len());
                    records[i][fields[rng.random_range(0..fields.len())]] = hostile[rng.random_range(0..hostile.len())].clone();
                }
            }
            let answer = std::panic::catch_unwind(|| {
                serde_json::from_value::<RunResult>(v["run"].clone()).map_err(|e| e.to_string()).and_then(|r| r.check(3).map(|()| r))
            });
            match answer {
                Err(_) => return tx.send(Err("the shard check panicked".into())).unwrap(),
                Ok(Err(_)) => refused += 1,
                Ok(Ok(r)) => {
                    // Accepted: every episode of both roll-outs in place, every number sane.
                    if r.records.len() != n_records
                        || r.records.iter().any(|x| !(x.mean_force_n.is_finite() && x.mean_force_n >= 0.0) || x.food_index >= r.food_types.len())
                    {
                        return tx.send(Err(format!("a broken shard passed the check: {} records", r.records.len()))).unwrap();
                    }
                    read += 1;
                }
            }
        }
        let _ = tx.send(Ok((refused, read)));
    });
    match rx.recv_timeout(Duration::from_secs(300)) {
        Ok(Ok((refused, read))) => assert!(refused > 1000 && read > 0, "{refused} refused, {read} read"),
        Ok(Err(e)) => panic!("{e}"),
        Err(_) => panic!("the readers did not answer 4,000 mutations within 300 s"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}
