//! The backend contract (`liftcell_core::backend`), checked once against every backend: the
//! simulation, the SDH backend through the emulator, and the replay of a recording. The same
//! scripted episodes run through each: a grip far below the courgette's holding force and
//! one at the top of its range. Every tick the sensor frames must have the contract's shapes;
//! the weak grip must drop the courgette once the load is released (a backend that ignored the
//! release would hold it weightless for ever) and the strong one must hold it; a lost link
//! ends the running episode as `link_lost`. With `arm:` the contract adds the arm: its state
//! every tick, under the URDF's joint names, at the point last commanded, with the palm where
//! the arm's kinematics put it; a backend that cannot move an arm refuses the scene.

use bevy_app::App;
use liftcell_core::backend::BackendInstaller;
use liftcell_core::backend::{Backend, Backends};
use liftcell_core::backend::{BackendFault, Load, ObjectDue};
use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy, run_cell};
use liftcell_core::control::{EndReason, GraspController, Phase};
use liftcell_core::episode::EpisodeRecord;
use liftcell_core::hand::{JointState, NUM_PADS, TactileFrame, pad_cells};
use liftcell_core::scene::{FeedType, Scene};
use liftcell_core::schedule::Hand;
use liftcell_sdh::SdhPlugin;
use liftcell_sdh::settings::{Endpoint, Operator};
use liftcell_sdh_emulator::{Emulator, EmulatorConfig, Faults, WorldClient};
use std::sync::Arc;
use std::time::Duration;

mod common;
use common::scene;

/// The bottom and the top of the courgette's force range, N.
const WEAK_N: f64 = 2.0;
const STRONG_N: f64 = 15.0;

/// One cell running `episodes` episodes at a constant desired force.
fn cell(s: &Scene, feed: &[FeedType], force_n: f64, episodes: usize, backend: &BackendInstaller) -> App {
    CellBuilder::new(Arc::new(s.clone()), FoodFeed::new(feed.to_vec(), s.food.order), vec![ForcePolicy::Fixed { force_n }])
        .rollout(0)
        .episodes(episodes)
        .seed(2019)
        .build(backend)
}

/// What the contract promises, tick by tick, and the episodes the cell recorded.
#[derive(Default)]
struct Seen {
    ticks: usize,
    objects_due: usize,
    releases: usize,
    records: Vec<EpisodeRecord>,
}

/// Runs the cell to its end, checking every tick's sensor frames against the contract.
fn run_checked(app: &mut App, max_ticks: usize) -> Seen {
    let mut seen = Seen::default();
    let mut due = app.world().resource::<bevy_ecs::message::Messages<ObjectDue>>().get_cursor();
    let mut load = app.world().resource::<bevy_ecs::message::Messages<Load>>().get_cursor();
    for _ in 0..max_ticks {
        app.update();
        seen.ticks += 1;
        let w = app.world_mut();
        let (joints, frame) = w.query_filtered::<(&JointState, &TactileFrame), bevy_ecs::query::With<Hand>>().single(w).unwrap();
        assert_eq!(frame.pads.len(), NUM_PADS);
        for (p, texels) in frame.pads.iter().enumerate() {
            let (x, y) = pad_cells(p);
            assert_eq!(texels.len(), x * y, "pad {p}: {} texels, the DSA's matrix has {x}×{y}", texels.len());
            assert!(texels.iter().all(|&v| v <= liftcell_core::hand::TEXEL_MAX_RAW), "pad {p}: a texel above 12 bits");
        }
        assert!(joints.position_rad.iter().chain(&joints.velocity_rad_s).all(|v| v.is_finite()), "{joints:?}");
        seen.objects_due += due.read(w.resource::<bevy_ecs::message::Messages<ObjectDue>>()).count();
        seen.releases += load.read(w.resource::<bevy_ecs::message::Messages<Load>>()).filter(|&&m| m == Load::Released).count();
        if w.resource::<liftcell_core::episode::EpisodeState>().done {
            break;
        }
    }
    seen.records = app.world().resource::<liftcell_core::episode::EpisodeLog>().records.clone();
    seen
}

/// The weak and the strong episode through one backend: the weak grip drops the courgette
/// once loaded, the strong one holds it.
fn weak_drops_strong_holds(s: &Scene, feed: &[FeedType], backend: &BackendInstaller) -> (Seen, Seen) {
    let weak = run_checked(&mut cell(s, feed, WEAK_N, 1, backend), 3000);
    let strong = run_checked(&mut cell(s, feed, STRONG_N, 1, backend), 3000);
    for (seen, want) in [(&weak, EndReason::Dropped), (&strong, EndReason::Held)] {
        assert_eq!(seen.records.len(), 1);
        assert_eq!(seen.objects_due, 1, "one ObjectDue per episode");
        assert_eq!(
            seen.releases,
            1,
            "the load is released once per gripped episode: {:?} after {} ticks",
            seen.records.iter().map(|e| e.reason).collect::<Vec<_>>(),
            seen.ticks
        );
        assert_eq!(seen.records[0].reason, want, "at {} N", seen.records[0].initial_force_n);
    }
    (weak, strong)
}

fn sim_backend(s: &Scene) -> Box<BackendInstaller> {
    assert!(Backends::selects::<liftcell_sim_rapier::SimRapierPlugin>(s));
    liftcell::backends().installer(s).unwrap()
}

#[test]
fn the_simulation_keeps_the_contract() {
    let (s, feed) = scene("courgette_sim.ron");
    weak_drops_strong_holds(&s, &feed, sim_backend(&s).as_ref());
}

fn emulator(faults: Faults) -> Emulator {
    let (sim, _) = scene("courgette_sim.ron");
    let pads = liftcell_core::hand::PadCalibration::DSA;
    Emulator::start(EmulatorConfig { scene: Arc::new(sim), pads, hand_port: 0, tactile_port: 0, world_port: 0, lockstep: true, faults, seed: 3 }).unwrap()
}

fn real_scene(emu: &Emulator) -> (Scene, Vec<FeedType>) {
    let (mut s, feed) = scene("courgette_real.ron");
    let mut sdh = SdhPlugin::scene_settings(&s).expect("courgette_real.ron selects the SDH");
    sdh.hand = Endpoint::Tcp { host: "127.0.0.1".into(), port: emu.hand_port };
    sdh.tactile = Endpoint::Tcp { host: "127.0.0.1".into(), port: emu.tactile_port };
    sdh.operator = Operator::Emulator { port: emu.world_port };
    SdhPlugin::set_settings(&mut s, &sdh);
    (s, feed)
}

fn sdh_backend(s: &Scene) -> Box<BackendInstaller> {
    assert!(Backends::selects::<liftcell_sdh::SdhPlugin>(s));
    liftcell::backends().installer(s).unwrap()
}

#[test]
fn the_sdh_backend_keeps_the_contract_through_the_emulator() {
    let emu = emulator(Faults::default());
    let (s, feed) = real_scene(&emu);
    weak_drops_strong_holds(&s, &feed, sdh_backend(&s).as_ref());
    // The release reached the emulator as the cell's own message, not its first-contact rule.
    let events = WorldClient::connect(emu.world_port, Duration::from_secs(5)).unwrap().status().unwrap().events;
    assert_eq!(events.iter().filter(|(_, e)| e == "load released").count(), 2, "{events:?}");
    // Supported when placed (the cell, not the first-contact rule, drives it) and at the end.
    assert_eq!(events.iter().filter(|(_, e)| e == "load supported").count(), 4, "{events:?}");
}

#[test]
fn the_replay_keeps_the_contract() {
    use liftcell_core::record::{Recorder, RecordingMeta, install_recorder, read_recording};
    use liftcell_core::replay::{Replay, ReplayPlugin};
    let (s, feed) = scene("courgette_sim.ron");
    for force in [WEAK_N, STRONG_N] {
        let dir = std::env::temp_dir().join(format!("liftcell-conformance-{}-{force}", std::process::id()));
        let meta = RecordingMeta { scene: "courgette_sim.ron".into(), algorithm: "fixed".into(), seed: 2019, rollout: 0, episodes: 1, only_episodes: None };
        let at = dir.clone();
        let recording = sim_backend(&s).and_then(move |app: &mut App| {
            install_recorder(app, Recorder::create(&at, &meta).unwrap());
        });
        let mut recorded = cell(&s, &feed, force, 1, &recording);
        let original = run_checked(&mut recorded, 3000);
        recorded.world_mut().resource_mut::<Recorder>().flush();
        let (_, ticks) = read_recording(&dir).unwrap();
        let plugin = ReplayPlugin::new(&dir, ticks);
        let replay = BackendInstaller::new(move |app: &mut App| {
            app.add_plugins(plugin.clone());
        });
        let mut replayed = cell(&s, &feed, force, 1, &replay);
        let again = run_checked(&mut replayed, 3000);
        let r = replayed.world().resource::<Replay>();
        assert!(r.mismatches.is_empty(), "{:?}", &r.mismatches[..r.mismatches.len().min(3)]);
        assert_eq!((again.objects_due, again.releases), (original.objects_due, original.releases));
        assert_eq!(again.records.iter().map(|e| e.reason).collect::<Vec<_>>(), original.records.iter().map(|e| e.reason).collect::<Vec<_>>());
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The arm's part of the contract: each tick after its first command the backend reports the
/// point the cell commanded on the tick before as reached (a position-controlled arm follows
/// its trajectory), under the URDF's joint names, finite, with the palm where the scene's arm
/// puts it through its kinematics; the replay reports the recorded arm; the SDH backend,
/// which has no arm driver, refuses the scene.
#[test]
fn the_arm_keeps_the_contract() {
    use liftcell_core::arm::ArmModel;
    use liftcell_core::backend::{ArmCommand, ArmState};
    use liftcell_core::record::{Recorder, RecordingMeta, install_recorder, read_recording};
    use liftcell_core::replay::ReplayPlugin;
    use liftcell_core::schedule::ArmMarker;
    let (s, feed) = scene("lettuce_pick_place.ron");
    let config = s.arm.clone().expect("an arm scene");
    let model = ArmModel::from_urdf(&config.urdf, &config.tool_link).unwrap();
    let names: Vec<String> = model.joints.iter().map(|j| j.name.clone()).collect();
    let dir = std::env::temp_dir().join(format!("liftcell-conformance-arm-{}", std::process::id()));
    let meta = RecordingMeta { scene: "lettuce_pick_place.ron".into(), algorithm: "fixed".into(), seed: 2019, rollout: 0, episodes: 1, only_episodes: None };
    let at = dir.clone();
    let recording = sim_backend(&s).and_then(move |app: &mut App| {
        install_recorder(app, Recorder::create(&at, &meta).unwrap());
    });
    let mut app = cell(&s, &feed, 28.0, 1, &recording);
    let (mut commanded, mut reports, mut moved) = (None::<Vec<f64>>, 0, 0.0f64);
    let mut states = Vec::new();
    for _ in 0..3000 {
        app.update();
        let w = app.world_mut();
        let (state, cmd) = w.query_filtered::<(&ArmState, &ArmCommand), bevy_ecs::query::With<ArmMarker>>().single(w).unwrap();
        if let Some(q) = &commanded {
            assert_eq!(state.names, names, "the arm's joints under the URDF's names");
            assert_eq!(&state.position_rad, q, "the point commanded on the tick before, reached");
            assert!(state.position_rad.iter().chain(&state.velocity_rad_s).chain(&state.tool_pose).all(|v| v.is_finite()), "{state:?}");
            let palm = config.mount.isometry() * model.tool_pose(&state.position_rad) * config.tool_offset.isometry();
            let reported = liftcell_core::record::iso7(&state.tool_pose);
            assert!((palm.translation.vector - reported.translation.vector).norm() < 1e-9 && palm.rotation.angle_to(&reported.rotation) < 1e-9);
            moved = moved.max((palm.translation.vector - liftcell_core::kinematics::palm_mount().translation.vector).norm());
            reports += 1;
            states.push(state.clone());
        }
        commanded = cmd.0.as_ref().map(|p| p.positions_rad.clone());
        if w.resource::<liftcell_core::episode::EpisodeState>().done {
            break;
        }
    }
    assert!(reports > 100 && moved > 0.3, "{reports} reports, the palm carried {moved:.2} m");
    app.world_mut().resource_mut::<Recorder>().flush();
    // The replay reports the arm as it was recorded.
    let (_, ticks) = read_recording(&dir).unwrap();
    let plugin = ReplayPlugin::new(&dir, ticks);
    let replay = BackendInstaller::new(move |app: &mut App| {
        app.add_plugins(plugin.clone());
    });
    let mut replayed = cell(&s, &feed, 28.0, 1, &replay);
    let mut again = Vec::new();
    for _ in 0..3000 {
        replayed.update();
        let w = replayed.world_mut();
        let state = w.query_filtered::<&ArmState, bevy_ecs::query::With<ArmMarker>>().single(w).unwrap().clone();
        if !state.position_rad.is_empty() {
            again.push(state);
        }
        if w.resource::<liftcell_core::episode::EpisodeState>().done {
            break;
        }
    }
    assert!(again.len() >= states.len() && again.iter().all(|a| a.names == names), "{} replayed arm states, {} recorded", again.len(), states.len());
    let close = |a: &ArmState, b: &ArmState| a.position_rad.iter().zip(&b.position_rad).all(|(x, y)| (x - y).abs() < 1e-12);
    assert!(states.iter().zip(&again[again.len() - states.len()..]).all(|(a, b)| close(a, b)), "the replay reports the recorded arm");
    let _ = std::fs::remove_dir_all(&dir);
    // The SDH backend has no arm driver: it refuses the scene, naming `arm`.
    let emu = emulator(Faults::default());
    let (mut real, _) = real_scene(&emu);
    real.arm = Some(config);
    let err = liftcell::backends().installer(&real).err().expect("the SDH backend refuses an arm").to_string();
    assert!(err.contains("arm") && err.contains("no arm driver"), "{err}");
}

/// A fault in `Sense` ends the running episode as `link_lost` and the run with it.
fn fault_mid_hold(app: &mut App) -> Vec<EpisodeRecord> {
    for _ in 0..3000 {
        app.update();
        let w = app.world_mut();
        let holding = w.query::<&GraspController>().iter(w).next().is_some_and(|c| c.phase == Phase::Holding);
        if holding {
            break;
        }
    }
    run_cell(app, |_| {})
}

#[test]
fn a_lost_link_ends_the_episode_as_link_lost_on_every_backend() {
    // The simulation has no link to lose: its one fault (a soft mesh that cannot be built)
    // is written where the contract says, so the cell's handling is checked by writing it.
    let (s, feed) = scene("courgette_sim.ron");
    let faulty = sim_backend(&s).and_then(|app: &mut App| {
        app.add_systems(liftcell_core::schedule::Tick, pull_cable_while_holding.in_set(liftcell_core::schedule::CellSystems::Sense));
    });
    let mut app = cell(&s, &feed, STRONG_N, 3, &faulty);
    let records = fault_mid_hold(&mut app);
    assert_eq!(records.iter().map(|e| e.reason).collect::<Vec<_>>(), vec![EndReason::LinkLost]);
    // The SDH backend: the emulator closes the hand's connection mid-episode.
    let emu = emulator(Faults { disconnect_after: Some(150), ..Faults::default() });
    let (s, feed) = real_scene(&emu);
    let records = fault_mid_hold(&mut cell(&s, &feed, STRONG_N, 3, sdh_backend(&s).as_ref()));
    assert_eq!(records.last().map(|e| e.reason), Some(EndReason::LinkLost), "{:?}", records.iter().map(|e| e.reason).collect::<Vec<_>>());
}

use bevy_ecs::prelude::*;

fn pull_cable_while_holding(hands: Query<&GraspController>, mut fault: ResMut<BackendFault>) {
    if hands.iter().any(|c| c.phase == Phase::Holding && c.load_released) {
        fault.0.get_or_insert_with(|| "cable pulled (test)".into());
    }
}
