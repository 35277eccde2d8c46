//! The command line as a user calls it.

use std::path::Path;
use std::process::Command;

mod common;
use common::{liftcell, root};

#[test]
fn render_then_vision_recovers_the_object() {
    let dir = std::env::temp_dir().join(format!("liftcell-cli-{}", std::process::id()));
    let out = liftcell().args(["render", "scenes/lettuce_sim.ron", "--scale", "1.0", "--seed", "4", "--out"]).arg(&dir).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let k: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("intrinsics.json")).unwrap()).unwrap();
    let intrinsics = format!("{},{},{},{}", k["fx"], k["fy"], k["cx"], k["cy"]);
    let debug = dir.join("debug");
    let out = liftcell()
        .arg("vision")
        .arg("--reference")
        .arg(dir.join("reference.png"))
        .arg("--object")
        .arg(dir.join("object.png"))
        .args(["--intrinsics", &intrinsics, "--debug-dir"])
        .arg(&debug)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let o = &v["objects"][0];
    assert!((o["l_a_mm"].as_f64().unwrap() - 140.0).abs() < 3.0, "{o}");
    assert!((o["w_a_mm"].as_f64().unwrap() - 70.0).abs() < 3.0, "{o}");
    for stage in ["1_difference.png", "2_threshold.png", "3_opening.png", "4_contour.png"] {
        assert!(debug.join(stage).is_file(), "missing {stage}");
    }
    // The same pair the wrong way round has no object: an answer, not a crash.
    let out = liftcell()
        .arg("vision")
        .arg("--reference")
        .arg(dir.join("object.png"))
        .arg("--object")
        .arg(dir.join("object.png"))
        .args(["--intrinsics", &intrinsics])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["error"].as_str().unwrap().contains("no object"), "{v}");
}

#[test]
fn check_reports_located_errors_and_exits_2() {
    let out = liftcell().args(["check", "tests/scenes/broken/negative_mass.ron"]).current_dir(root()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.starts_with("tests/scenes/broken/negative_mass.ron:"), "{err}");
    assert!(err.contains("food.types[0].mass: mass must be positive"), "{err}");
    let ok = liftcell().args(["check", "scenes/lettuce_sim.ron"]).current_dir(root()).output().unwrap();
    assert!(ok.status.success());
}

#[test]
fn bad_intrinsics_are_refused_with_a_message() {
    let out = liftcell().args(["vision", "--reference", "a.png", "--object", "b.png", "--intrinsics", "1,2,3"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--intrinsics"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn plugins_lists_compiled_in_and_loadable_food_types() {
    let out = liftcell().arg("plugins").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    for line in ["lettuce", "courgette"] {
        assert!(text.lines().any(|l| l.starts_with(line) && l.contains("compiled in")), "{line} missing in:\n{text}");
    }
    assert!(text.lines().any(|l| l.starts_with("bell-pepper") && l.contains("liftcell_food_bell_pepper")), "{text}");
    assert!(text.lines().any(|l| l.starts_with("refused:") && l.contains("ABI version 2")), "{text}");
}

#[test]
fn check_print_shows_the_composed_scene_and_the_resolved_food() {
    let out = liftcell().args(["check", "--print", "scenes/courgette_sim.ron"]).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("cells/sdh_sim.ron"), "{text}");
    assert!(text.contains("model: AsusXtion"), "{text}");
    assert!(text.contains("food type `courgette`"), "{text}");
    assert!(text.trim_end().ends_with("scenes/courgette_sim.ron: ok (courgette 0.1.0)"), "{text}");
}

/// Everything of `summary.json` but the wall-clock time.
fn summary_without_wall(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("wall_s");
    v
}

/// Runs `args` + `dir` five times, each killed with SIGKILL after the given delay (each
/// after the first with `--resume`); returns how many kills hit a live process.
fn kill_five_times(args: &[&str], dir: &Path, delays_ms: [u64; 5]) -> usize {
    let mut interrupted = 0;
    for (i, ms) in delays_ms.into_iter().enumerate() {
        let mut cmd = liftcell();
        cmd.args(args).arg(dir).current_dir(root()).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null());
        if i > 0 {
            cmd.arg("--resume");
        }
        let mut child = cmd.spawn().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(ms));
        interrupted += usize::from(child.try_wait().unwrap().is_none());
        let _ = child.kill();
        let _ = child.wait();
    }
    interrupted
}

#[test]
fn a_run_killed_five_times_and_resumed_gives_the_uninterrupted_results() {
    let base = std::env::temp_dir().join(format!("liftcell-resume-{}", std::process::id()));
    let (whole, killed) = (base.join("whole"), base.join("killed"));
    let _ = std::fs::remove_dir_all(&base);
    let args = ["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "2", "--episodes", "40", "--seed", "5", "--out"];
    let out = liftcell().args(args).arg(&whole).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // SIGKILL at five moments (wherever they fall: mid-episode, mid-write), resuming each
    // time, then a last resume to finish.
    let interrupted = kill_five_times(&args, &killed, [120, 450, 260, 700, 330]);
    assert!(interrupted >= 3, "only {interrupted} of 5 kills hit a running process");
    let out = liftcell().args(args).arg(&killed).arg("--resume").current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read(whole.join("episodes.csv")).unwrap(), std::fs::read(killed.join("episodes.csv")).unwrap());
    assert_eq!(summary_without_wall(&whole), summary_without_wall(&killed));
    // A checkpoint of another run is refused, not silently mixed in.
    let out = liftcell()
        .args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "2", "--episodes", "6", "--seed", "6", "--out"])
        .arg(&killed)
        .arg("--resume")
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("different run"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_study_killed_five_times_and_resumed_gives_the_uninterrupted_results() {
    let base = std::env::temp_dir().join(format!("liftcell-study-resume-{}", std::process::id()));
    let (whole, killed) = (base.join("whole"), base.join("killed"));
    let _ = std::fs::remove_dir_all(&base);
    let args = [
        "experiment",
        "tests/scenes/lettuce_fast.ron",
        "--algorithms",
        "lift,flat-qlambda,romano",
        "--rollouts",
        "2",
        "--episodes",
        "30",
        "--seed",
        "8",
        "--out",
    ];
    let out = liftcell().args(args).arg(&whole).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let interrupted = kill_five_times(&args, &killed, [300, 650, 200, 900, 450]);
    assert!(interrupted >= 3, "only {interrupted} of 5 kills hit a running study");
    let out = liftcell().args(args).arg(&killed).arg("--resume").current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for algorithm in ["lift", "flat-qlambda", "romano"] {
        let (a, b) = (whole.join(algorithm), killed.join(algorithm));
        assert_eq!(std::fs::read(a.join("episodes.csv")).unwrap(), std::fs::read(b.join("episodes.csv")).unwrap(), "{algorithm}");
        assert_eq!(summary_without_wall(&a), summary_without_wall(&b), "{algorithm}");
    }
    assert!(killed.join("report.md").is_file() && killed.join("fig_success.png").is_file());
}

/// `experiment --seeds 2` on a tiny study: one folder per algorithm and seed, and a claims
/// table whose every verdict is one of the three words, with how it was computed.
#[test]
fn a_tiny_multi_seed_study_writes_a_claims_table_with_three_word_verdicts() {
    let out_dir = std::env::temp_dir().join(format!("liftcell-claims-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out_dir);
    let out = liftcell()
        .args([
            "experiment",
            "tests/scenes/lettuce_fast.ron",
            "--algorithms",
            "lift,flat-qlambda,lift-no-assumptions",
            "--rollouts",
            "2",
            "--episodes",
            "12",
            "--seeds",
            "2",
            "--out",
        ])
        .arg(&out_dir)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for a in ["lift", "flat-qlambda", "lift-no-assumptions"] {
        for seed in ["seed-2019", "seed-2020"] {
            assert!(out_dir.join(a).join(seed).join("episodes.csv").is_file(), "{a}/{seed}");
        }
    }
    let claims: Vec<serde_json::Value> = serde_json::from_str(&std::fs::read_to_string(out_dir.join("claims.json")).unwrap()).unwrap();
    // Every simulation claim that these three algorithms measure (the real-world one needs
    // the real-world protocol).
    assert_eq!(claims.len(), 10, "{claims:?}");
    for c in &claims {
        let v = c["verdict"].as_str().unwrap();
        assert!(["holds", "contradicted", "inconclusive"].contains(&v), "{c}");
        assert_eq!(c["rollouts"].as_array().unwrap()[0], 4, "two seeds × two roll-outs pooled: {c}");
        // A statistic the study cannot give (NaN, written as null) is inconclusive, never a verdict.
        match (c["ours"]["lo"].as_f64(), c["ours"]["hi"].as_f64()) {
            (Some(lo), Some(hi)) => assert!(lo <= hi, "{c}"),
            _ => assert_eq!(v, "inconclusive", "{c}"),
        }
    }
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(
        report.contains("## The thesis's claims") && report.contains("percentile bootstrap over roll-outs") && report.contains("Nothing was tuned"),
        "{report}"
    );
    assert!(report.contains("2 seeds (2019, 2020)"), "{report}");
    assert_eq!(report.matches("| **").count(), 10, "{report}");
    // A bad seed count is refused with the flag named.
    let bad = liftcell().args(["experiment", "tests/scenes/lettuce_fast.ron", "--seeds", "0"]).current_dir(root()).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--seeds"), "{}", String::from_utf8_lossy(&bad.stderr));
}

/// A one-roll-out run of the fast scene into `base/run`, recorded into `rec`.
fn record_run(base: &Path, rec: &Path, episodes: usize) {
    let out = liftcell()
        .args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "1", "--episodes", &episodes.to_string(), "--out"])
        .arg(base.join("run"))
        .arg("--record")
        .arg(rec)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_recording_replays_to_identical_commands_and_a_changed_one_does_not() {
    let base = std::env::temp_dir().join(format!("liftcell-replay-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let rec = base.join("rec");
    record_run(&base, &rec, 2);
    let out = liftcell().arg("replay").arg(&rec).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["identical"], true);
    assert!(v["replayed_ticks"].as_u64().unwrap() > 100);
    // Change what the pads felt on one holding tick: the replayed commands must differ.
    let ticks = std::fs::read_to_string(rec.join("ticks.jsonl")).unwrap();
    let mut lines: Vec<String> = ticks.lines().map(String::from).collect();
    let pressed = |l: &str| {
        let t: serde_json::Value = serde_json::from_str(l).unwrap();
        t["pads"].as_array().is_some_and(|pads| pads.iter().flat_map(|p| p.as_array().unwrap()).any(|x| x.as_u64() != Some(0)))
    };
    let i = lines.iter().position(|l| pressed(l)).expect("no tick with a pressed pad");
    let mut t: serde_json::Value = serde_json::from_str(&lines[i]).unwrap();
    for pad in t["pads"].as_array_mut().unwrap() {
        for x in pad.as_array_mut().unwrap() {
            *x = serde_json::json!(x.as_u64().unwrap() * 2);
        }
    }
    lines[i] = t.to_string();
    std::fs::write(rec.join("ticks.jsonl"), lines.join("\n") + "\n").unwrap();
    let out = liftcell().arg("replay").arg(&rec).current_dir(root()).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["mismatches"].as_u64().unwrap() > 0, "{v}");
}

#[test]
fn courgette_real_runs_end_to_end_against_the_emulator_started_here() {
    use std::io::BufRead;
    let free = || std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let (hand, tactile, world) = (free(), free(), free());
    let mut emu = liftcell()
        .args(["sdh-emulator", "--scene", "scenes/courgette_sim.ron", "--lockstep"])
        .args(["--port-hand", &hand.to_string(), "--port-tactile", &tactile.to_string(), "--port-world", &world.to_string()])
        .current_dir(root())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(emu.stdout.take().unwrap()).read_line(&mut line).unwrap();
    assert!(line.contains(&format!("127.0.0.1:{hand}")), "{line}");
    let dir = std::env::temp_dir().join(format!("liftcell-real-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("real.ron");
    std::fs::write(
        &scene,
        format!(
            "Scene(include: [{:?}], backend: Sdh((hand: Tcp(host: \"127.0.0.1\", port: {hand}), tactile: Tcp(host: \"127.0.0.1\", port: {tactile}), operator: Emulator(port: {world}))))",
            root().join("scenes/courgette_real.ron")
        ),
    )
    .unwrap();
    let out = liftcell().arg("run").arg(&scene).args(["--rollouts", "1", "--episodes", "3", "--out"]).arg(dir.join("out")).output().unwrap();
    let _ = emu.kill();
    let _ = emu.wait();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap()).unwrap();
    assert_eq!(s["episodes"], 3);
    assert!(s["stopped"].as_array().unwrap().is_empty(), "{s}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("reference: thesis, real world"));
}

#[test]
fn force_sweep_reports_held_and_bruised_shares_per_force() {
    let out =
        liftcell().args(["force-sweep", "scenes/lettuce_soft.ron", "--forces", "6,30", "--objects", "3", "--seed", "5"]).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v["forces"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(v["scales"].as_array().unwrap().len(), 3);
    let bruised = |i: usize| rows[i]["bruised"].as_f64().unwrap();
    assert!(bruised(1) > bruised(0), "30 N bruised no more than 6 N: {v}");
    assert!(rows[1]["mean_plastic_volume_mm3"].as_f64().unwrap() > 0.0);
    // A force that is not a number is refused with the offending value.
    let bad = liftcell().args(["force-sweep", "scenes/lettuce_soft.ron", "--forces", "6,lots"]).current_dir(root()).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("`lots`"), "{}", String::from_utf8_lossy(&bad.stderr));
}

/// A run never silently replaces another run's results, nor a recording.
#[test]
fn a_run_refuses_a_folder_holding_another_run_and_never_overwrites_a_recording() {
    let base = std::env::temp_dir().join(format!("liftcell-guard-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (out_dir, rec) = (base.join("run"), base.join("rec"));
    let run = |seed: &str, extra: &[&str]| {
        liftcell()
            .args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "1", "--episodes", "2", "--seed", seed, "--out"])
            .arg(&out_dir)
            .args(extra)
            .current_dir(root())
            .output()
            .unwrap()
    };
    let first = run("3", &[]);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let kept = std::fs::read(out_dir.join("episodes.csv")).unwrap();
    // Another run into the same folder: refused, exit 2, nothing touched.
    let again = run("4", &[]);
    assert_eq!(again.status.code(), Some(2), "{}", String::from_utf8_lossy(&again.stderr));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("--resume") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(out_dir.join("episodes.csv")).unwrap(), kept);
    // Told to, it replaces the results whole.
    let forced = run("4", &["--force"]);
    assert!(forced.status.success(), "{}", String::from_utf8_lossy(&forced.stderr));
    assert_ne!(std::fs::read(out_dir.join("episodes.csv")).unwrap(), kept);
    assert!(!out_dir.join(".staging").exists(), "the staging folder was left behind");
    // A recording is refused the same way.
    let record = |force: bool| {
        let mut c = liftcell();
        c.args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "1", "--episodes", "1", "--force", "--out"])
            .arg(base.join("rec-run"))
            .arg("--record")
            .arg(&rec);
        if !force {
            // `--force` above is for the output folder; without it the recording is guarded too.
            c = liftcell();
            c.args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "1", "--episodes", "1", "--out"])
                .arg(base.join("rec-run-2"))
                .arg("--record")
                .arg(&rec);
        }
        c.current_dir(root()).output().unwrap()
    };
    assert!(record(true).status.success());
    let ticks = std::fs::read(rec.join("ticks.jsonl")).unwrap();
    let refused = record(false);
    assert_eq!(refused.status.code(), Some(2), "{}", String::from_utf8_lossy(&refused.stderr));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("holds a recording"));
    assert_eq!(std::fs::read(rec.join("ticks.jsonl")).unwrap(), ticks);
}

/// Replay of an empty or cut recording, or one missing a depth frame, says the
/// recording is incomplete instead of "identical".
#[test]
fn replay_of_an_empty_cut_or_frameless_recording_says_incomplete() {
    let base = std::env::temp_dir().join(format!("liftcell-cut-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let rec = base.join("rec");
    record_run(&base, &rec, 1);
    let full = std::fs::read_to_string(rec.join("ticks.jsonl")).unwrap();
    let lines: Vec<&str> = full.lines().collect();
    let replay = || liftcell().arg("replay").arg(&rec).current_dir(root()).output().unwrap();
    assert!(replay().status.success());
    for cut in [String::new(), lines[..lines.len() / 2].join("\n") + "\n"] {
        std::fs::write(rec.join("ticks.jsonl"), &cut).unwrap();
        let out = replay();
        assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stdout));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["identical"], false);
        assert!(String::from_utf8_lossy(&out.stderr).contains("recording incomplete"), "{}", String::from_utf8_lossy(&out.stderr));
    }
    std::fs::write(rec.join("ticks.jsonl"), &full).unwrap();
    let frame = std::fs::read_dir(rec.join("frames")).unwrap().flatten().next().unwrap().path();
    std::fs::remove_file(&frame).unwrap();
    let out = replay();
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["complete"], false, "{v}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("recording incomplete"));
}

/// `--resume` refuses checkpoints it would mix in wrongly: of more roll-outs than
/// the run has, without learners, or with records out of order.
#[test]
fn resume_refuses_stale_or_inconsistent_checkpoints() {
    let dir = std::env::temp_dir().join(format!("liftcell-stale-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = |rollouts: &str, resume: bool| {
        let mut c = liftcell();
        c.args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", rollouts, "--episodes", "3", "--seed", "2", "--out"]).arg(&dir);
        if resume {
            c.arg("--resume");
        }
        c.current_dir(root()).output().unwrap()
    };
    assert!(run("2", false).status.success());
    let fewer = run("1", true);
    assert!(!fewer.status.success());
    assert!(String::from_utf8_lossy(&fewer.stderr).contains("--rollouts 2"), "{}", String::from_utf8_lossy(&fewer.stderr));
    let path = dir.join("checkpoints/rollout-0.json");
    let original: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let mut no_learner = original.clone();
    no_learner["snapshot"]["policies"] = serde_json::json!([]);
    std::fs::write(&path, no_learner.to_string()).unwrap();
    let out = run("2", true);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no learner"), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::write(&path, original.to_string()).unwrap();
    // The records are in the log beside it, one line each, the checkpoint counting them.
    assert_eq!(original["records_logged"], 3, "{original}");
    let log_path = dir.join("checkpoints/rollout-0.records.jsonl");
    let log = std::fs::read_to_string(&log_path).unwrap();
    let lines: Vec<&str> = log.lines().collect();
    assert_eq!(lines.len(), 3);
    std::fs::write(&log_path, format!("{}\n{}\n{}\n", lines[0], lines[0], lines[2])).unwrap();
    let out = run("2", true);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("inconsistent checkpoint") && err.contains("record 1 is episode 0"), "{err}");
    std::fs::write(&log_path, format!("{}\n{}\n", lines[0], lines[1])).unwrap();
    let out = run("2", true);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("counts 3 episode records, the log holds 2"), "{err}");
    // Lines past the count (a crash between the log and the checkpoint) are left out.
    std::fs::write(&log_path, format!("{log}{{\"half a rec")).unwrap();
    let out = run("2", true);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(&log_path).unwrap(), log, "the log is rewritten to the records the run stands on");
}

/// A checkpoint as earlier versions wrote it (the records inline, no record log) still
/// resumes: here a finished roll-out's, which gives the run's results again.
#[test]
fn a_checkpoint_with_its_records_inline_still_resumes() {
    let dir = std::env::temp_dir().join(format!("liftcell-inline-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = |resume: bool| {
        let mut c = liftcell();
        c.args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "1", "--episodes", "3", "--seed", "4", "--out"]).arg(&dir);
        if resume {
            c.arg("--resume");
        }
        c.current_dir(root()).output().unwrap()
    };
    assert!(run(false).status.success());
    let csv = std::fs::read(dir.join("episodes.csv")).unwrap();
    let (state, log) = (dir.join("checkpoints/rollout-0.json"), dir.join("checkpoints/rollout-0.records.jsonl"));
    let mut file: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    let records: Vec<serde_json::Value> = std::fs::read_to_string(&log).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(records.len(), 3);
    file["snapshot"]["records"] = serde_json::Value::Array(records);
    file.as_object_mut().unwrap().remove("records_logged");
    std::fs::write(&state, file.to_string()).unwrap();
    std::fs::remove_file(&log).unwrap();
    std::fs::remove_file(dir.join("episodes.csv")).unwrap();
    let out = run(true);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read(dir.join("episodes.csv")).unwrap(), csv);
    assert_eq!(std::fs::read_to_string(&log).unwrap().lines().count(), 3, "the resumed roll-out's log holds its records");
}

/// Values `check` used to accept, and flags the commands used to take, that then
/// panicked, never returned or allocated without bound: each is now refused with exit 2, the
/// field or flag and the allowed range.
#[test]
fn extreme_values_and_flags_are_refused_with_their_range() {
    let dir = std::env::temp_dir().join(format!("liftcell-extreme-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = root().join("scenes/lettuce_sim.ron");
    let scene_rows = [
        ("learner: (q0_init: NaN)", "learner.q0_init"),
        ("learner: (n_adapt: 18446744073709551615)", "learner.n_adapt"),
        ("backend: Sim((physics_hz: 1e308))", "backend.physics_hz"),
        ("backend: Sim((solver_iterations: 4294967296))", "backend.solver_iterations"),
        ("controller: (hold_s: 1e308)", "controller.hold_s"),
        ("controller: (rate_hz: 1e-308)", "controller.rate_hz"),
        ("experiment: (rollouts: 100000)", "experiment.rollouts"),
        (
            "food: (types: [(type: \"lettuce\", vision: (threshold_mm: 15, kernel_px: 2, open_iterations: 4294967296, min_area_px: 500.0, max_area_px: 100000.0, median_window_px: 5))])",
            "vision.open_iterations",
        ),
        (
            "food: (types: [(type: \"lettuce\", vision: (threshold_mm: 15, kernel_px: 2, open_iterations: 5, min_area_px: 500.0, max_area_px: 100000.0, median_window_px: 4294967296))])",
            "vision.median_window_px",
        ),
        (
            "food: (types: [(type: \"lettuce\", body: Some(Soft), soft: Some((young_modulus_kpa: 150.0, poisson_ratio: 0.25, yield_stress_kpa: 20.0, bruise_volume_mm3: 5000.0, cell_mm: 2.0)))])",
            "soft.cell_mm",
        ),
    ];
    for (i, (value, field)) in scene_rows.iter().enumerate() {
        let path = dir.join(format!("row{i}.ron"));
        std::fs::write(&path, format!("Scene(include: [\"{}\"], name: \"row\", {value})", base.display())).unwrap();
        let out = liftcell().arg("check").arg(&path).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{value}: {err}");
        assert!(err.contains(field) && (err.contains("must be within") || err.contains("at most")), "{value}: {err}");
    }
    let s = "scenes/lettuce_sim.ron";
    let out_dir = dir.join("out");
    let flag_rows: [(&[&str], &str); 12] = [
        (&["trace", s, "--scale=-1"], "--scale"),
        (&["trace", s, "--scale=-inf"], "--scale"),
        (&["trace", s, "--scale", "0"], "--scale"),
        (&["trace", s, "--scale", "NaN"], "--scale"),
        (&["min-force", s, "--scale", "inf"], "--scale"),
        (&["min-force", s, "--resolution=-1"], "--resolution"),
        (&["vision-eval", s, "--height", "0"], "--height"),
        (&["force-sweep", s, "--objects", "0"], "--objects"),
        (&["force-sweep", s, "--objects", "1000000000000"], "--objects"),
        (&["run", s, "--rollouts", "18446744073709551615", "--out", out_dir.to_str().unwrap()], "--rollouts"),
        (&["sdh-emulator", "--scene", "scenes/courgette_sim.ron", "--drop-bytes", "nan"], "--drop-bytes"),
        (&["sdh-emulator", "--scene", "scenes/courgette_sim.ron", "--blocked-axis", "100"], "--blocked-axis"),
    ];
    for (args, flag) in flag_rows {
        let out = liftcell().args(args).current_dir(root()).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?}: {err}");
    }
    // A real-hand scene in `trace` with no hand there: the backend's fault, not a panic or a
    // hang; a FIFO as a scene: refused.
    let out = liftcell().args(["trace", "scenes/courgette_real.ron", "--force", "5"]).current_dir(root()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("the backend stopped at tick 0: cannot start the SDH backend"), "{err}");
    let fifo = dir.join("fifo.ron");
    let _ = std::fs::remove_file(&fifo);
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let out = liftcell().arg("check").arg(&fifo).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a regular file"));
}

/// `liftcell trace … | head -1` ends quietly when the pipe closes.
#[test]
fn a_closed_pipe_ends_trace_quietly() {
    let mut child = liftcell()
        .args(["trace", "scenes/lettuce_sim.ron", "--force", "10"])
        .current_dir(root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Read as _;
        let mut first = [0u8; 16];
        child.stdout.as_mut().unwrap().read_exact(&mut first).unwrap();
    }
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
}

/// A full disk. The output folder lives on a 1 MiB tmpfs that is filled up before
/// a second run replaces the first: the second run fails, and every file of the first is as
/// it was (no half-written `episodes.csv`, no staging folder or temp file left). Needs root
/// to mount the tmpfs (the CI machine has it); where the mount is refused the test says so
/// and `staged_results_are_all_or_nothing` (core) covers the same path with an injected error.
#[test]
fn a_full_disk_keeps_the_earlier_results_whole() {
    let mnt = std::env::temp_dir().join(format!("liftcell-full-{}", std::process::id()));
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount").args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"]).arg(&mnt).status().is_ok_and(|s| s.success());
    // A test that cannot run fails with the reason; it never passes without running.
    assert!(mounted, "a_full_disk_keeps_the_earlier_results_whole mounts a 1 MiB tmpfs as its full disk and needs root for it (CI runs as root)");
    struct Unmount(std::path::PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(&self.0).status();
        }
    }
    let _guard = Unmount(mnt.clone());
    let out_dir = mnt.join("run");
    let run = |seed: &str, extra: &[&str]| {
        liftcell()
            .args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "1", "--episodes", "2", "--no-checkpoints", "--seed", seed, "--out"])
            .arg(&out_dir)
            .args(extra)
            .current_dir(root())
            .output()
            .unwrap()
    };
    let first = run("3", &[]);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let names = ["episodes.csv", "summary.json", "skipped.csv", "success.png", "success.svg"];
    let before: Vec<Vec<u8>> = names.iter().map(|n| std::fs::read(out_dir.join(n)).unwrap()).collect();
    // Fill the disk to the last byte.
    let mut filler = std::fs::File::create(mnt.join("filler")).unwrap();
    {
        use std::io::Write as _;
        let block = vec![0u8; 4096];
        while filler.write_all(&block).is_ok() {}
        while filler.write_all(&[0u8]).is_ok() {}
    }
    let second = run("4", &["--force"]);
    assert_eq!(second.status.code(), Some(1), "the run into a full disk did not fail: {}", String::from_utf8_lossy(&second.stderr));
    for (n, b) in names.iter().zip(&before) {
        assert_eq!(&std::fs::read(out_dir.join(n)).unwrap(), b, "{n} changed");
    }
    assert!(!out_dir.join(".staging").exists(), "the staging folder was left on the full disk");
    let leftovers: Vec<_> = std::fs::read_dir(&out_dir).unwrap().flatten().filter(|e| e.file_name().to_string_lossy().ends_with(".tmp")).collect();
    assert!(leftovers.is_empty(), "temp files left: {leftovers:?}");
}

/// A study split into roll-out ranges and merged is the study run whole: the same
/// `episodes.csv` bytes, the same learners, the same `summary.json` but for the wall time.
#[test]
fn shards_merge_into_the_whole_study() {
    let dir = std::env::temp_dir().join(format!("liftcell-shards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = |extra: &[&str], out: &str| {
        let mut c = liftcell();
        c.args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "3", "--episodes", "4", "--seed", "11", "--no-checkpoints", "--out"])
            .arg(dir.join(out))
            .args(extra);
        let o = c.current_dir(root()).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&[], "whole");
    run(&["--rollout-range", "0..1"], "a");
    run(&["--rollout-range", "1..3"], "b");
    let merged = liftcell().arg("merge").arg(dir.join("b")).arg(dir.join("a")).arg("--out").arg(dir.join("merged")).current_dir(root()).output().unwrap();
    assert!(merged.status.success(), "{}", String::from_utf8_lossy(&merged.stderr));
    let read = |d: &str, f: &str| std::fs::read(dir.join(d).join(f)).unwrap();
    assert_eq!(read("whole", "episodes.csv"), read("merged", "episodes.csv"));
    for r in 0..3 {
        let f = format!("learners/rollout-{r}.json");
        assert_eq!(read("whole", &f), read("merged", &f), "{f}");
    }
    let summary = |d: &str| {
        let mut v: serde_json::Value = serde_json::from_slice(&read(d, "summary.json")).unwrap();
        v.as_object_mut().unwrap().remove("wall_s");
        v
    };
    assert_eq!(summary("whole"), summary("merged"));
    // A shard's own episodes are its roll-outs only.
    let b = String::from_utf8(read("b", "episodes.csv")).unwrap();
    assert!(b.lines().skip(1).all(|l| l.starts_with("lift,1,") || l.starts_with("lift,2,")), "{b}");
    // Merging shards with a gap, or of another study, is refused with the reason.
    let gap = liftcell().arg("merge").arg(dir.join("b")).arg("--out").arg(dir.join("gap")).current_dir(root()).output().unwrap();
    assert_eq!(gap.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&gap.stderr).contains("roll-outs 0..1 are missing"), "{}", String::from_utf8_lossy(&gap.stderr));
    let bad = liftcell()
        .args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "3", "--rollout-range", "2..5", "--out"])
        .arg(dir.join("bad"))
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--rollout-range: 2..5 is not a non-empty part"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `merge` trusts no shard: each carries its study's size and a fingerprint of the composed
/// scene, its food types and liftcell, and every record is checked. A part of a study, a
/// scene edited between shards and hand-edited `shard.json` files are refused, and nothing
/// is written.
#[test]
fn merge_refuses_a_partial_study_an_edited_scene_and_edited_shards() {
    let dir = std::env::temp_dir().join(format!("liftcell-shard-trust-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.ron");
    let write_scene = |name: &str| {
        let include = root().join("scenes/lettuce_sim.ron");
        std::fs::write(&scene, format!("Scene(include: [{:?}], name: {name:?}, experiment: (rollouts: 1, episodes: 3))", include.display().to_string()))
            .unwrap();
    };
    write_scene("trust");
    let run = |range: &str, out: &str| {
        let o = liftcell()
            .args(["run"])
            .arg(&scene)
            .args(["--rollouts", "3", "--episodes", "3", "--seed", "5", "--no-checkpoints", "--rollout-range", range, "--out"])
            .arg(dir.join(out))
            .current_dir(root())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let merge = |parts: &[&str], out: &str| {
        let mut c = liftcell();
        c.arg("merge");
        for p in parts {
            c.arg(dir.join(p));
        }
        let o = c.arg("--out").arg(dir.join(out)).current_dir(root()).output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    run("0..1", "a");
    run("1..3", "b");
    assert_eq!(merge(&["a", "b"], "whole").0, Some(0));
    // A part of the study is not the study.
    let (code, err) = merge(&["a"], "part");
    assert_eq!(code, Some(1));
    assert!(err.contains("roll-outs 1..3 are missing: the study has 3 roll-outs"), "{err}");
    // The scene edited between the shards.
    write_scene("trust, edited");
    run("1..3", "b-edited");
    let (code, err) = merge(&["a", "b-edited"], "edited");
    assert_eq!(code, Some(1));
    assert!(err.contains("another study"), "{err}");
    // Edited after every shard ran: the shards agree, the scene does not.
    let (code, err) = merge(&["a", "b"], "edited-after");
    assert_eq!(code, Some(1));
    assert!(err.contains("has changed since the shards ran"), "{err}");
    write_scene("trust");
    // Hand-edited shards.
    let original: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("b/shard.json")).unwrap()).unwrap();
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit, &str); 7] = [
        ("a record deleted", |v| drop(v["run"]["records"].as_array_mut().unwrap().remove(2)), "roll-out 1 ends after 2 of its 3 episodes"),
        (
            "a record duplicated",
            |v| {
                let r = v["run"]["records"][0].clone();
                v["run"]["records"].as_array_mut().unwrap().insert(1, r);
            },
            "roll-out 1 expects episode 1 here",
        ),
        ("roll-out 999", |v| v["run"]["records"][0]["rollout"] = 999.into(), "the roll-out is not in this part's 1..3"),
        ("food index 7", |v| v["run"]["records"][0]["food_index"] = 7.into(), "food index 7 is not `lettuce`"),
        ("a learner dropped", |v| drop(v["run"]["learners"].as_array_mut().unwrap().pop()), "1 learners for 2 roll-outs"),
        ("a force of −1e308", |v| v["run"]["records"][0]["mean_force_n"] = serde_json::json!(-1e308), "below zero"),
        ("no fingerprint", |v| v["fingerprint"] = "".into(), "written by an older liftcell"),
    ];
    for (what, edit, expected) in edits {
        let mut v = original.clone();
        edit(&mut v);
        std::fs::write(dir.join("b/shard.json"), serde_json::to_vec(&v).unwrap()).unwrap();
        let (code, err) = merge(&["a", "b"], "edited-shard");
        assert_eq!(code, Some(1), "{what}: {err}");
        assert!(err.contains(expected), "{what}: {err}");
        assert!(!dir.join("edited-shard").exists(), "{what}: something was written");
    }
    // A shard.json that is a FIFO is refused, never read (it would hang).
    std::fs::remove_file(dir.join("b/shard.json")).unwrap();
    assert!(Command::new("mkfifo").arg(dir.join("b/shard.json")).status().unwrap().success());
    let (code, err) = merge(&["a", "b"], "fifo");
    assert_eq!(code, Some(1));
    assert!(err.contains("not a regular file"), "{err}");
    std::fs::remove_file(dir.join("b/shard.json")).unwrap();
    std::fs::write(dir.join("b/shard.json"), serde_json::to_vec(&original).unwrap()).unwrap();
    assert_eq!(merge(&["a", "b"], "again").0, Some(0));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A shard that does not run roll-out 0 has nothing to record (`--record-episodes` records
/// roll-out 0's episodes): refused before anything runs, instead of an empty recording.
#[test]
fn a_recording_of_roll_out_0_in_a_shard_without_it_is_refused() {
    let dir = std::env::temp_dir().join(format!("liftcell-shard-record-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = liftcell()
        .args(["run", "tests/scenes/lettuce_fast.ron", "--rollouts", "2", "--episodes", "2", "--rollout-range", "1..2", "--record"])
        .arg(dir.join("rec"))
        .args(["--record-episodes", "0", "--out"])
        .arg(dir.join("out"))
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--record-episodes: the episodes recorded are roll-out 0's, which this shard does not run"), "{err}");
    assert!(!dir.join("rec").exists() && !dir.join("out").exists());
}

/// The algorithms are named once (`Algorithm::cli_name`): clap lists them in `--help` and
/// refuses any other name with the list, exit status 2, before anything runs.
#[test]
fn an_unknown_algorithm_is_refused_with_the_five_names() {
    for args in [
        &["run", "tests/scenes/lettuce_fast.ron", "--algorithm", "sarsa"][..],
        &["experiment", "tests/scenes/lettuce_fast.ron", "--algorithms", "lift,sarsa"][..],
    ] {
        let o = liftcell().args(args).arg("--out").arg(std::env::temp_dir().join("liftcell-never-written")).current_dir(root()).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("'sarsa'") && err.contains("lift, flat-qlambda, lift-no-assumptions, lift-cmaes, romano"), "{err}");
    }
    let help = liftcell().args(["experiment", "--help"]).output().unwrap();
    assert!(String::from_utf8_lossy(&help.stdout).contains("[default: lift flat-qlambda lift-no-assumptions lift-cmaes romano]"));
    assert!(!std::env::temp_dir().join("liftcell-never-written").exists());
}

#[test]
fn trip_plans_the_arm_s_path_the_simulation_runs_it_and_the_real_hand_refuses_it() {
    let dir = std::env::temp_dir().join(format!("liftcell-trip-{}", std::process::id()));
    let out = liftcell().args(["trip", "scenes/lettuce_pick_place.ron", "--out"]).arg(&dir).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("trip.json")).unwrap()).unwrap();
    let limit = 0.5; // the scene's tool_speed_m_s
    assert!(summary["peak_speed_m_s"].as_f64().unwrap() <= limit + 1e-6, "{summary}");
    assert!(summary["peak_load_factor"].as_f64().unwrap() > 1.0, "a trip loads the grasp more than gravity: {summary}");
    let csv = std::fs::read_to_string(dir.join("trip.csv")).unwrap();
    assert!(csv.starts_with("t_s,phase,shoulder_pan_joint,"), "{}", &csv[..80]);
    for phase in ["Lift", "Transport", "Place"] {
        assert!(csv.contains(&format!(",{phase},")), "no {phase} rows");
    }
    assert!(dir.join("trip.svg").is_file() && dir.join("trip.png").is_file());
    // A scene without an arm has no trip.
    let out = liftcell().args(["trip", "scenes/lettuce_sim.ron", "--out"]).arg(&dir).current_dir(root()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no `arm:` section"));
    // The simulation runs the trip; the real hand's backend, which has no arm driver, refuses
    // it where the scene says `arm:`.
    let out = liftcell()
        .args(["run", "scenes/lettuce_pick_place.ron", "--rollouts", "1", "--episodes", "1", "--no-checkpoints", "--out"])
        .arg(dir.join("run"))
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let header = std::fs::read_to_string(dir.join("run/episodes.csv")).unwrap().lines().next().unwrap().to_owned();
    assert!(header.ends_with(",peak_tool_acceleration_m_s2,trip_load_factor,transport_force_over_minimum,delivered"), "{header}");
    let real = dir.join("real_with_arm.ron");
    std::fs::write(&real, format!("Scene(include: [\"{0}/scenes/lettuce_pick_place.ron\", \"{0}/scenes/courgette_real.ron\"])", root().display())).unwrap();
    let out =
        liftcell().args(["run"]).arg(&real).args(["--rollouts", "1", "--episodes", "1", "--no-checkpoints", "--out"]).arg(dir.join("real")).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("lettuce_pick_place.ron:") && err.contains("arm: the real cell has no arm driver"), "{err}");
}
