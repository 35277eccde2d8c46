//! A recording and its replay (`liftcell_core::record`, `liftcell_core::replay`): a recorded
//! roll-out replayed on its own sensor frames gives the very commands it sent; a recording
//! whose commands were changed is caught at the tick and joint changed; one cut short says
//! it ran out.

mod common;

use liftcell_core::backend::BackendInstaller;
use liftcell_core::cell::{CellBuilder, FoodFeed, run_cell};
use liftcell_core::hand::JointMode;
use liftcell_core::learn::Algorithm;
use liftcell_core::record::{TickRecord, check_complete, read_recording};
use liftcell_core::replay::{Replay, ReplayPlugin};
use liftcell_core::scene::{FeedType, Scene};
use liftcell_study::study::{Study, run_study};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Records one roll-out of two lettuce episodes into a fresh folder; returns it with the scene.
fn recorded(name: &str) -> (PathBuf, Arc<Scene>, Vec<FeedType>) {
    let base = std::env::temp_dir().join(format!("liftcell-recording-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (scene, feed) = common::scene("lettuce_sim.ron");
    let scene = Arc::new(scene);
    let rec = base.join("rec");
    let study = Study {
        algorithm: Algorithm::Lift,
        rollouts: 1,
        episodes: 2,
        seed: 5,
        checkpoints: false,
        resume: false,
        record: Some(rec.clone()),
        record_episodes: None,
        rollout_range: None,
    };
    run_study(&scene, &feed, &study, &base.join("out"), &|_| {}).unwrap();
    (rec, scene, feed)
}

/// Replays `ticks` of the recording in `dir` through a fresh cell; the replay's verdict.
fn replay(dir: &Path, scene: &Arc<Scene>, feed: &[FeedType], ticks: Vec<TickRecord>) -> (usize, Vec<liftcell_core::replay::Mismatch>, bool) {
    let plugin = ReplayPlugin::new(dir, ticks);
    let installer = BackendInstaller::new(move |app: &mut bevy_app::App| {
        app.add_plugins(plugin.clone());
    });
    let policies = liftcell_study::rollouts::fresh_policies(Algorithm::Lift, feed);
    let mut app = CellBuilder::new(scene.clone(), FoodFeed::new(feed.to_vec(), scene.food.order), policies).episodes(2).seed(5).build(&installer);
    run_cell(&mut app, |_| {});
    let r = app.world().resource::<Replay>();
    (r.compared, r.mismatches.clone(), r.exhausted)
}

#[test]
fn a_recorded_roll_out_replays_to_the_same_commands_and_a_changed_command_is_caught() {
    let (dir, scene, feed) = recorded("same");
    let (meta, ticks) = read_recording(&dir).unwrap();
    assert_eq!((meta.rollout, meta.episodes), (0, 2));
    assert_eq!(check_complete(&dir, ticks.len()).unwrap().ticks as usize, ticks.len());
    let n = ticks.len();
    let (compared, mismatches, _) = replay(&dir, &scene, &feed, ticks.clone());
    assert_eq!(compared, n, "every recorded tick compared");
    assert!(mismatches.is_empty(), "{mismatches:?}");
    // One recorded command changed: the replay names that tick and joint, and nothing else.
    let mut changed = ticks;
    let k = n / 2;
    let tick = changed[k].tick;
    changed[k].commands[3] = JointMode::Velocity { velocity_rad_s: 9.0, acceleration_rad_s2: None };
    let (_, mismatches, _) = replay(&dir, &scene, &feed, changed);
    assert_eq!(mismatches.len(), 1, "{mismatches:?}");
    assert_eq!((mismatches[0].tick, mismatches[0].what.as_str()), (tick, "joint 3"));
}

#[test]
fn a_recording_cut_short_runs_out_and_its_end_marker_says_it_is_incomplete() {
    let (dir, scene, feed) = recorded("cut");
    let (_, mut ticks) = read_recording(&dir).unwrap();
    let n = ticks.len();
    ticks.truncate(n / 3);
    assert!(matches!(check_complete(&dir, ticks.len()), Err(liftcell_core::record::RecordingError::Incomplete(_))));
    let (compared, _, exhausted) = replay(&dir, &scene, &feed, ticks);
    assert!(exhausted, "the replay ran out of ticks");
    assert_eq!(compared, n / 3);
}
