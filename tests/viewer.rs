//! What `run --record`, `view` and `export` write, checked without a browser or Python (those
//! checks are `tests/viewer/`, run by `scripts/test.sh`): the page is self-contained and small
//! enough, a partial recording holds only its episodes and is refused by replay, and the MCAP
//! file holds one message per tick on every per-tick topic.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{liftcell, root};

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("liftcell-viewer-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(args: &[&str]) -> std::process::Output {
    let out = liftcell().args(args).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn lines(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn a_recorded_run_views_as_one_self_contained_page_and_exports_as_mcap() {
    let dir = temp("whole");
    let (rec, out, page, mcap) = (dir.join("rec"), dir.join("out"), dir.join("replay.html"), dir.join("rec.mcap"));
    run(&["run", "tests/scenes/lettuce_fast.ron", "--episodes", "2", "--record", rec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-checkpoints"]);
    let ticks = lines(&rec.join("ticks.jsonl"));
    assert_eq!(lines(&rec.join("objects.jsonl")).len(), 2);
    assert_eq!(lines(&rec.join("episodes.jsonl")).len(), 2);
    let holding = ticks.iter().find(|t| t["phase"] == "Holding").expect("a holding tick");
    assert_eq!(holding["links"].as_array().unwrap().len(), 15, "every URDF link");
    assert!(holding["object_pose"].is_array(), "the simulation reports the object's pose");
    assert!(holding["forces"]["grasp_n"].as_f64().unwrap() > 0.0);

    run(&["view", rec.to_str().unwrap(), "--out", page.to_str().unwrap()]);
    let html = std::fs::read_to_string(&page).unwrap();
    for remote in ["http://", "https://", "src=\"//", "@import"] {
        assert!(!html.contains(remote), "the page reaches out: {remote}");
    }
    assert!(html.contains("Content-Security-Policy") && html.contains("window.liftcellViewer"));
    // The policy runs the page's own script by its hash, nothing inline besides.
    let csp = &html[html.find("Content-Security-Policy").unwrap()..];
    let csp = &csp[..csp.find('>').unwrap()];
    assert!(!csp.contains("script-src 'unsafe-inline'"), "{csp}");
    let script_start = html.rfind("<script>").unwrap() + "<script>".len();
    let script = &html[script_start..script_start + html[script_start..].find("</script>").unwrap()];
    let hash = {
        use base64::Engine as _;
        use sha2::Digest as _;
        base64::engine::general_purpose::STANDARD.encode(sha2::Sha256::digest(script.as_bytes()))
    };
    assert!(csp.contains(&format!("'sha256-{hash}'")), "{csp}");
    assert!(!html.contains(".innerHTML"), "the page puts text in as text");
    // The data block parses and holds every tick of both episodes.
    let data = page_data(&page);
    let episodes = data["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 2);
    let shown: usize = episodes.iter().map(|e| e["ticks"].as_array().unwrap().len()).sum();
    let per_generation = ticks.iter().filter(|t| t["generation"].as_u64().unwrap() > 0).count();
    assert_eq!(shown, per_generation, "every tick of each episode's object");
    assert!(episodes.iter().all(|e| e["vision"]["images"]["contour"].is_string()), "the vision panel's stages");
    // Under 5 MB per 200 ticks.
    assert!((html.len() as f64) < 5e6 * (shown as f64 / 200.0).max(1.0), "{} bytes for {shown} ticks", html.len());

    run(&["export", rec.to_str().unwrap(), "--mcap", mcap.to_str().unwrap()]);
    let bytes = std::fs::read(&mcap).unwrap();
    let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "cdr");
        assert_eq!(m.channel.schema.as_ref().unwrap().encoding, "ros2msg");
        assert_eq!(&m.data[..4], &[0, 1, 0, 0], "CDR little-endian encapsulation");
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
    }
    for topic in ["/joint_states", "/tf", "/tactile/m0_proximal", "/tactile/m5_distal", "/grasp/desired_force", "/grasp/phase"] {
        assert_eq!(per_topic[topic], ticks.len(), "{topic}");
    }
    assert_eq!(per_topic["/camera/depth/image_raw"], 2);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The page's data block of a page written by `view`.
fn page_data(page: &Path) -> serde_json::Value {
    let html = std::fs::read_to_string(page).unwrap();
    let start = html.find("type=\"application/json\">").unwrap() + "type=\"application/json\">".len();
    let end = start + html[start..].find("</script>").unwrap();
    serde_json::from_str(&html[start..end].replace("<\\/", "</")).unwrap()
}

#[test]
fn a_pick_and_place_recording_shows_the_arm_on_the_page_and_in_the_mcap() {
    use liftcell_ros2::msgs::{JointState, TfMessage, decode};
    let dir = temp("arm");
    let (rec, out, page, mcap) = (dir.join("rec"), dir.join("out"), dir.join("replay.html"), dir.join("rec.mcap"));
    // Three LIFT episodes (seed 2019): the third is carried into the crate (delivered).
    run(&[
        "run",
        "scenes/lettuce_pick_place.ron",
        "--rollouts",
        "1",
        "--episodes",
        "3",
        "--record",
        rec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-checkpoints",
    ]);
    let ticks = lines(&rec.join("ticks.jsonl"));
    let frames = ["base_link", "shoulder_pan_link", "shoulder_lift_link", "elbow_link", "wrist_1_link", "wrist_2_link", "wrist_3_link", "tool0"];
    let joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"];
    // Every tick after the one that placed the first object (the simulation reports the arm at
    // rest at the pick from then on).
    let first = ticks.iter().position(|t| t["generation"].as_u64() > Some(0)).unwrap();
    let ticks = ticks[first + 1..].to_vec();
    assert!(ticks.iter().all(|t| t["arm"]["links"].as_array().map(Vec::len) == Some(frames.len())), "every tick holds the arm's frames");
    // The arm moves the hand: the palm (the hand's first link) rides on the arm's tool pose,
    // and the trip carries it away from the pick.
    let at = |t: &serde_json::Value, k: usize| t[k].as_f64().unwrap();
    let palm_moved =
        ticks.iter().map(|t| (&t["links"][0], &t["arm"]["tool_pose"])).all(|(palm, tool)| (0..3).all(|k| (at(palm, k) - at(tool, k)).abs() < 1e-4));
    assert!(palm_moved, "the hand's palm is where the arm reports it");
    assert!(lines(&rec.join("episodes.jsonl")).iter().any(|e| e["trip"]["delivered"] == true), "a head carried into the crate");
    let pick = [0.0, 0.0, 0.5];
    let reach = ticks.iter().map(|t| (0..3).map(|k| (at(&t["arm"]["tool_pose"], k) - pick[k]).powi(2)).sum::<f64>().sqrt()).fold(0.0, f64::max);
    assert!(reach > 0.3, "the trip took the palm {reach:.2} m from the pick");

    run(&["view", rec.to_str().unwrap(), "--out", page.to_str().unwrap()]);
    let data = page_data(&page);
    let arm = &data["arm"];
    assert_eq!(arm["frames"], serde_json::json!(frames));
    assert_eq!(arm["joints"], serde_json::json!(joints));
    // The URDF's collision cylinders, one or more on every link, and the crate's five boxes.
    let shapes = arm["shapes"].as_array().unwrap();
    assert!(shapes.len() >= 7 && shapes.iter().all(|s| s["shape"]["cylinder"].is_array()), "{shapes:?}");
    assert_eq!(arm["crate"].as_array().unwrap().len(), 5);
    let shown = data["episodes"].as_array().unwrap().iter().flat_map(|e| e["ticks"].as_array().unwrap()).skip(1);
    assert!(shown.into_iter().all(|t| t["arm"].as_array().map(Vec::len) == Some(frames.len())), "the page's ticks hold the arm's frames");

    run(&["export", rec.to_str().unwrap(), "--mcap", mcap.to_str().unwrap()]);
    let bytes = std::fs::read(&mcap).unwrap();
    let (mut states, mut tf_with_tool) = (Vec::new(), 0);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/arm/joint_states" => states.push(decode::<JointState>(&m.data).unwrap()),
            "/tf" => {
                let tf = decode::<TfMessage>(&m.data).unwrap();
                let names: Vec<&str> = tf.transforms.iter().map(|t| t.child_frame_id.as_str()).collect();
                assert!(names.contains(&"palm"), "{names:?}");
                if !states.is_empty() {
                    assert!(frames.iter().all(|f| names.contains(f)), "{names:?}");
                }
                tf_with_tool += 1;
            }
            _ => {}
        }
    }
    assert_eq!(states.len(), ticks.len(), "one arm state per tick of an object");
    assert_eq!(tf_with_tool, ticks.len() + first + 1, "one /tf per tick");
    for (s, t) in states.iter().zip(&ticks) {
        assert_eq!(s.name, joints);
        let recorded: Vec<f64> = t["arm"]["position_rad"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(s.position, recorded);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn chosen_episodes_of_a_multi_roll_out_run_are_recorded_alone_and_not_replayed() {
    let dir = temp("chosen");
    let (rec, out) = (dir.join("rec"), dir.join("out"));
    run(&[
        "run",
        "tests/scenes/lettuce_fast.ron",
        "--rollouts",
        "2",
        "--episodes",
        "4",
        "--record",
        rec.to_str().unwrap(),
        "--record-episodes",
        "1,3",
        "--out",
        out.to_str().unwrap(),
        "--no-checkpoints",
    ]);
    let objects = lines(&rec.join("objects.jsonl"));
    assert_eq!(objects.iter().map(|o| o["episode"].as_u64().unwrap()).collect::<Vec<_>>(), vec![1, 3]);
    let episodes = lines(&rec.join("episodes.jsonl"));
    assert!(episodes.iter().all(|e| e["rollout"] == 0), "roll-out 0 only");
    assert_eq!(episodes.len(), 2);
    let ticks = lines(&rec.join("ticks.jsonl"));
    assert!(ticks.iter().all(|t| [1, 3].contains(&t["episode"].as_u64().unwrap())), "only the chosen episodes' ticks");
    // The recorded episodes equal those of the run's episodes.csv for roll-out 0.
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    let row = csv.lines().find(|l| l.starts_with("lift,0,3,")).unwrap();
    let success = row.split(',').nth(8).unwrap();
    assert_eq!(episodes[1]["success"].as_bool().unwrap(), success == "1");

    let replay = liftcell().args(["replay", rec.to_str().unwrap()]).current_dir(root()).output().unwrap();
    assert!(!replay.status.success());
    let err = String::from_utf8_lossy(&replay.stderr);
    assert!(err.contains("holds episodes 1,3 of roll-out 0 only") && err.contains("replay needs a whole roll-out"), "{err}");
    // view and export read it.
    run(&["view", rec.to_str().unwrap(), "--episode", "3", "--out", dir.join("p.html").to_str().unwrap()]);
    let bad =
        liftcell().args(["view", rec.to_str().unwrap(), "--episode", "2", "--out", dir.join("q.html").to_str().unwrap()]).current_dir(root()).output().unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("episode 2 is not in the recording (it holds 1, 3)"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `view` and `export` never write over one of their own inputs, nor over anything but a
/// regular file or a new path; their temporary file is their own (an existing `notes.tmp`
/// beside the output survives) and none is left behind.
#[test]
fn an_output_that_is_an_input_or_not_a_regular_file_is_refused_and_nothing_is_destroyed() {
    let dir = temp("outputs");
    let (rec, out) = (dir.join("rec"), dir.join("out"));
    run(&["run", "tests/scenes/lettuce_fast.ron", "--episodes", "1", "--record", rec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-checkpoints"]);
    let refused = |args: &[&str], why: &str| {
        let o = liftcell().args(args).current_dir(root()).output().unwrap();
        assert!(!o.status.success(), "{args:?} was accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(why), "{args:?}: {err}");
    };
    let r = rec.to_str().unwrap();
    for input in ["meta.json", "ticks.jsonl", "end.json"] {
        let target = rec.join(input);
        let before = std::fs::read(&target).unwrap();
        refused(&["view", r, "--out", target.to_str().unwrap()], "which this command reads");
        refused(&["export", r, "--mcap", target.to_str().unwrap()], "which this command reads");
        assert_eq!(std::fs::read(&target).unwrap(), before, "{input} was touched");
    }
    // A FIFO, a symbolic link and a directory stay what they are.
    let fifo = dir.join("fifo");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let kept = dir.join("kept.html");
    std::fs::write(&kept, "mine").unwrap();
    let link = dir.join("link.html");
    std::os::unix::fs::symlink(&kept, &link).unwrap();
    for (path, why) in [(&fifo, "not a regular file"), (&link, "a symbolic link"), (&dir, "a directory")] {
        refused(&["view", r, "--out", path.to_str().unwrap()], why);
        refused(&["export", r, "--mcap", path.to_str().unwrap()], why);
    }
    use std::os::unix::fs::FileTypeExt as _;
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    assert_eq!(std::fs::read_to_string(&kept).unwrap(), "mine");
    // A device node is refused the same way, by what it is (checked without writing to one).
    assert!(liftcell_study::results::check_output("--out", Path::new("/dev/null"), &[]).unwrap_err().contains("not a regular file"));
    // Another file's temporary name is not this command's.
    std::fs::write(dir.join("notes.tmp"), "someone's").unwrap();
    run(&["view", r, "--out", dir.join("notes.html").to_str().unwrap()]);
    run(&["export", r, "--mcap", dir.join("notes.mcap").to_str().unwrap()]);
    assert_eq!(std::fs::read_to_string(dir.join("notes.tmp")).unwrap(), "someone's");
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp") && n != "notes.tmp")
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

/// `view` and `export` read a recording against its own `end.json` and its shapes: a cut
/// or emptied `ticks.jsonl`, shuffled or duplicated ticks, a pad of the wrong size and
/// unreadable depth frames are each refused with what is wrong, never shown as whole.
/// A tick's `arm` of six joints and `frames` frames.
fn arm_tick(frames: usize) -> serde_json::Value {
    serde_json::json!({ "position_rad": vec![0.0; 6], "velocity_rad_s": vec![0.0; 6], "tool_pose": [0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], "links": vec![[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]; frames] })
}

#[test]
fn a_broken_recording_is_refused_by_view_and_export_with_what_is_wrong() {
    let dir = temp("broken");
    let (rec, out) = (dir.join("rec"), dir.join("out"));
    run(&["run", "tests/scenes/lettuce_fast.ron", "--episodes", "2", "--record", rec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-checkpoints"]);
    let ticks = std::fs::read_to_string(rec.join("ticks.jsonl")).unwrap();
    let lines: Vec<&str> = ticks.lines().collect();
    let broken = |name: &str, edit: &dyn Fn(&Path)| {
        let copy = dir.join(name);
        assert!(Command::new("cp").arg("-r").arg(&rec).arg(&copy).status().unwrap().success());
        edit(&copy);
        copy
    };
    let cases: Vec<(PathBuf, &str)> = vec![
        (broken("cut", &|d| std::fs::write(d.join("ticks.jsonl"), lines[..lines.len() / 3].join("\n") + "\n").unwrap()), "recording incomplete"),
        (broken("empty", &|d| std::fs::write(d.join("ticks.jsonl"), "").unwrap()), "recording incomplete"),
        (
            broken("shuffled", &|d| {
                let mut l = lines.clone();
                l.swap(10, 11);
                std::fs::write(d.join("ticks.jsonl"), l.join("\n") + "\n").unwrap()
            }),
            "shuffled or duplicated",
        ),
        (
            broken("pads", &|d| {
                let mut t: serde_json::Value = serde_json::from_str(lines[5]).unwrap();
                t["pads"][1] = serde_json::json!(vec![0u16; 5000]);
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                l[5] = t.to_string();
                std::fs::write(d.join("ticks.jsonl"), l.join("\n") + "\n").unwrap()
            }),
            "holds 5000 texels",
        ),
        (
            broken("links", &|d| {
                let mut t: serde_json::Value = serde_json::from_str(lines[7]).unwrap();
                t["links"].as_array_mut().unwrap().truncate(5);
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                l[7] = t.to_string();
                std::fs::write(d.join("ticks.jsonl"), l.join("\n") + "\n").unwrap()
            }),
            "5 link poses",
        ),
        (
            broken("all-links", &|d| {
                // Every tick with 5 link poses: consistent, but not the scene's hand.
                let l: Vec<String> = lines
                    .iter()
                    .map(|s| {
                        let mut t: serde_json::Value = serde_json::from_str(s).unwrap();
                        t["links"].as_array_mut().unwrap().truncate(5);
                        t.to_string()
                    })
                    .collect();
                std::fs::write(d.join("ticks.jsonl"), l.join("\n") + "\n").unwrap()
            }),
            "holds 5 link poses; the scene's hand",
        ),
        (
            broken("arm-frames", &|d| {
                // Two ticks with an arm, of 8 and of 3 frames.
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                for (i, n) in [(6, 8), (8, 3)] {
                    let mut t: serde_json::Value = serde_json::from_str(lines[i]).unwrap();
                    t["arm"] = arm_tick(n);
                    l[i] = t.to_string();
                }
                std::fs::write(d.join("ticks.jsonl"), l.join("\n") + "\n").unwrap()
            }),
            "3 arm frames, the recording's first arm has 8",
        ),
        (
            broken("arm-in-a-fixed-frame", &|d| {
                let mut t: serde_json::Value = serde_json::from_str(lines[6]).unwrap();
                t["arm"] = arm_tick(8);
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                l[6] = t.to_string();
                std::fs::write(d.join("ticks.jsonl"), l.join("\n") + "\n").unwrap()
            }),
            "holds an arm's state; the scene",
        ),
        (
            broken("generation", &|d| {
                let mut t: serde_json::Value = serde_json::from_str(lines[20]).unwrap();
                t["generation"] = 77.into();
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                l[20] = t.to_string();
                std::fs::write(d.join("ticks.jsonl"), l.join("\n") + "\n").unwrap()
            }),
            "object generation 77, which objects.jsonl does not name",
        ),
        (
            broken("duplicated", &|d| {
                let mut l = lines.clone();
                l.insert(12, lines[12]);
                l.pop();
                std::fs::write(d.join("ticks.jsonl"), l.join("\n") + "\n").unwrap()
            }),
            "shuffled or duplicated",
        ),
        (
            broken("long-line", &|d| {
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                l[3] = format!("{{\"pad\": \"{}\"}}", "x".repeat(2 << 20));
                std::fs::write(d.join("ticks.jsonl"), l.join("\n") + "\n").unwrap()
            }),
            "a line longer than 1048576 bytes",
        ),
        (
            broken("frames", &|d| {
                let frame =
                    std::fs::read_dir(d.join("frames")).unwrap().map(|e| e.unwrap().path()).find(|p| p.to_string_lossy().ends_with("object.png")).unwrap();
                std::fs::write(frame, b"not a png").unwrap()
            }),
            "unreadable",
        ),
    ];
    for (copy, why) in cases {
        // `replay` reads through the same reader: what the tick shapes refuse, it refuses too.
        if ["shuffled", "pads", "links", "duplicated", "long-line", "arm-frames"].iter().any(|n| copy.ends_with(n)) {
            let o = liftcell().args(["replay", copy.to_str().unwrap()]).current_dir(root()).output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success() && err.contains(why), "replay {}: {err}", copy.display());
        }
        for (cmd, flag, file) in [("view", "--out", "page.html"), ("export", "--mcap", "x.mcap")] {
            let target = dir.join(format!("{}-{file}", copy.file_name().unwrap().to_string_lossy()));
            let o = liftcell().args([cmd, copy.to_str().unwrap(), flag, target.to_str().unwrap()]).current_dir(root()).output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "{cmd} accepted the {} recording", copy.display());
            assert!(err.contains(why), "{cmd} {}: {err}", copy.display());
            assert!(!target.exists(), "{cmd} wrote {}", target.display());
        }
    }
}

/// Reads with bounds: a recording file that is a FIFO or a device is refused, not read; a
/// depth frame that declares 15000 × 15000 px is refused from its header; `--episode`
/// asked 400 times for the same episode makes a page of one, and more than 30 is refused.
#[test]
fn reads_are_bounded_fifos_and_devices_are_refused_and_the_episode_list_is_capped() {
    let dir = temp("bounds");
    let (rec, out) = (dir.join("rec"), dir.join("out"));
    run(&["run", "tests/scenes/lettuce_fast.ron", "--episodes", "2", "--record", rec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-checkpoints"]);
    let copy = |name: &str| {
        let c = dir.join(name);
        assert!(Command::new("cp").arg("-r").arg(&rec).arg(&c).status().unwrap().success());
        c
    };
    let refused = |args: &[&str], why: &str| {
        let o = liftcell().args(args).current_dir(root()).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(why), "{args:?}: {err}");
    };
    let fifo = copy("fifo");
    std::fs::remove_file(fifo.join("objects.jsonl")).unwrap();
    assert!(Command::new("mkfifo").arg(fifo.join("objects.jsonl")).status().unwrap().success());
    let zero = copy("zero");
    std::fs::remove_file(zero.join("ticks.jsonl")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", zero.join("ticks.jsonl")).unwrap();
    for bad in [&fifo, &zero] {
        let page = dir.join("page.html");
        refused(&["view", bad.to_str().unwrap(), "--out", page.to_str().unwrap()], "not a regular file");
        refused(&["export", bad.to_str().unwrap(), "--mcap", dir.join("x.mcap").to_str().unwrap()], "not a regular file");
    }
    // A PNG header that declares 15000 × 15000 px of 16-bit grey, and nothing behind it.
    let huge = copy("huge");
    let frame = std::fs::read_dir(huge.join("frames")).unwrap().map(|e| e.unwrap().path()).find(|p| p.to_string_lossy().ends_with("object.png")).unwrap();
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&15000u32.to_be_bytes());
    ihdr.extend_from_slice(&15000u32.to_be_bytes());
    ihdr.extend_from_slice(&[16, 0, 0, 0, 0]);
    let crc = {
        let mut c = 0xFFFF_FFFFu32;
        for &b in &ihdr {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    };
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend_from_slice(&13u32.to_be_bytes());
    png.extend_from_slice(&ihdr);
    png.extend_from_slice(&crc.to_be_bytes());
    // An empty IDAT and the end: the header is all there is.
    png.extend_from_slice(&[0, 0, 0, 0, b'I', b'D', b'A', b'T', 0x35, 0xAF, 0x06, 0x1E]);
    png.extend_from_slice(&[0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82]);
    std::fs::write(&frame, png).unwrap();
    refused(&["view", huge.to_str().unwrap(), "--out", dir.join("huge.html").to_str().unwrap()], "at most 4096 px");
    refused(&["export", huge.to_str().unwrap(), "--mcap", dir.join("huge.mcap").to_str().unwrap()], "at most 4096 px");
    // The episode list: each once, at most 30.
    let r = rec.to_str().unwrap();
    let one = dir.join("one.html");
    let many = vec!["0"; 400].join(",");
    run(&["view", r, "--episode", &many, "--out", one.to_str().unwrap()]);
    let single = dir.join("single.html");
    run(&["view", r, "--episode", "0", "--out", single.to_str().unwrap()]);
    assert_eq!(std::fs::metadata(&one).unwrap().len(), std::fs::metadata(&single).unwrap().len(), "400 × episode 0 is one episode");
    let thirty_one = (0..31).map(|e| e.to_string()).collect::<Vec<_>>().join(",");
    refused(&["view", r, "--episode", &thirty_one, "--out", dir.join("31.html").to_str().unwrap()], "at most 30");
}
