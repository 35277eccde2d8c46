//! The real-hand drivers against the wire-level emulator: every command and reply form, the
//! tactile controller's packets and push mode, split and merged TCP reads, faults (link loss,
//! dead-man, corrupted frames, dropped bytes, delays, over-temperature, a blocked axis) and the
//! thesis's real-world protocol running end to end through the cell.

use liftcell_core::backend::Backend;
use liftcell_core::backend::BackendInstaller;
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::{FeedType, Scene};
use liftcell_sdh::SdhPlugin;
use liftcell_sdh::errors::ErrorCode;
use liftcell_sdh::hand::{HandClient, HandError};
use liftcell_sdh::sdh_wire::AsciiLine;
use liftcell_sdh::settings::{Endpoint, Operator, SdhProtocol};
use liftcell_sdh::tactile::TactileClient;
use liftcell_sdh_emulator::{Emulator, EmulatorConfig, Faults, WorldClient};
use liftcell_study::rollouts::RolloutPlan;
use std::io::{Read, Write};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn registry() -> liftcell_core::food::FoodRegistry {
    let mut r = liftcell_core::food::FoodRegistry::new();
    r.register(Arc::new(liftcell_food_lettuce::Lettuce));
    r.register(Arc::new(liftcell_food_courgette::Courgette));
    r
}

/// The backends this crate's tests drive: the SDH (through the emulator) and the simulation
/// the emulator's own scene selects.
fn backends() -> liftcell_core::backend::Backends {
    liftcell_core::backend::Backends::default().with::<liftcell_sdh::SdhPlugin>().with::<liftcell_sim_rapier::SimRapierPlugin>()
}

fn scene(name: &str) -> (Scene, Vec<FeedType>) {
    backends().load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes").join(name), &mut registry()).unwrap()
}

fn emulator(lockstep: bool, faults: Faults) -> Emulator {
    let (sim, _) = scene("courgette_sim.ron");
    Emulator::start(EmulatorConfig {
        scene: Arc::new(sim),
        pads: liftcell_core::hand::PadCalibration::DSA,
        hand_port: 0,
        tactile_port: 0,
        world_port: 0,
        lockstep,
        faults,
        seed: 3,
    })
    .unwrap()
}

fn tcp(port: u16) -> Endpoint {
    Endpoint::Tcp { host: "127.0.0.1".into(), port }
}

const T: Duration = Duration::from_millis(500);

/// The timing tests (link loss, dead-man) must not share the machine with the tests that run
/// whole cells: they hold this lock, and so do the heavy ones.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

#[test]
fn every_ascii_command_form_and_error_is_answered() {
    let emu = emulator(false, Faults::default());
    let mut h = HandClient::connect(&tcp(emu.hand_port), SdhProtocol::Ascii, T).unwrap();
    assert!(h.firmware.contains("emulated"), "{}", h.firmware);
    assert_eq!(h.ascii_exchange("numaxis").unwrap(), AsciiLine::Reply { name: "NUMAXIS".into(), axis: None, values: vec![7.0] });
    let pos = h.get("pos").unwrap();
    assert!((pos[0] - 90.0).abs() < 0.5 && (pos[1] + 45.0).abs() < 0.5, "pre-grasp in firmware degrees: {pos:?}");
    // Set one, read one, set all.
    h.ascii_exchange("p(3)=12.5").unwrap();
    assert_eq!(h.ascii_exchange("p(3)").unwrap(), AsciiLine::Reply { name: "P".into(), axis: Some(3), values: vec![12.5] });
    assert_eq!(h.set("v", &[0.0, 5.0, 0.0, 0.0, 0.0, -5.0, 0.0]).unwrap()[1], 5.0);
    assert_eq!(h.get("vlim").unwrap()[0], 80.0);
    // Errors: unknown command, range, not enough parameters, index out of bounds.
    let code = |r: Result<AsciiLine, HandError>| match r {
        Err(HandError::Controller { code, .. }) => code,
        other => panic!("expected a controller error, got {other:?}"),
    };
    assert_eq!(code(h.ascii_exchange("frobnicate")), ErrorCode::UNKNOWN_COMMAND);
    assert_eq!(code(h.ascii_exchange("p(1)=170")), ErrorCode::RANGE);
    assert_eq!(code(h.ascii_exchange("v=1,2")), ErrorCode::NOT_ENOUGH_PARAMETERS);
    assert_eq!(code(h.ascii_exchange("p(9)")), ErrorCode::INDEX_OUT_OF_BOUNDS);
    assert_eq!(code(h.ascii_exchange("con=7")), ErrorCode::RANGE);
    // Scalars and moves.
    assert!(matches!(h.ascii_exchange("con=2").unwrap(), AsciiLine::Reply { ref name, ref values, .. } if name == "CON" && values == &[2.0]));
    // A pose move with an axis asked to move at 0 °/s would never arrive: refused.
    assert_eq!(code(h.ascii_exchange("m")), ErrorCode::RANGE);
    h.set("v", &[0.0, 5.0, 0.0, 10.0, 0.0, -5.0, 0.0]).unwrap();
    assert!(matches!(h.ascii_exchange("m").unwrap(), AsciiLine::Reply { ref name, .. } if name == "M"));
    assert!(matches!(h.ascii_exchange("stop").unwrap(), AsciiLine::Reply { ref name, .. } if name == "STOP"));
    assert!(h.get("temp").is_err(), "temp has 9 values, not 7");
    h.power(true).unwrap();
    assert_eq!(h.get("power").unwrap(), [1.0; 7]);
    h.close();
}

#[test]
fn the_binary_protocol_moves_the_emulated_hand() {
    let emu = emulator(false, Faults::default());
    let mut h = HandClient::connect(&tcp(emu.hand_port), SdhProtocol::Binary, T).unwrap();
    // Velocity control (the firmware powers up with the pose controller).
    h.set_controller(liftcell_sdh::settings::SdhController::Velocity).unwrap();
    h.power(true).unwrap();
    let before = h.get("pos").unwrap();
    // Close finger 0's proximal joint (firmware axis 1) for a while.
    let mut v = [0.0; 7];
    v[1] = 20.0;
    assert_eq!(h.set("v", &v).unwrap()[1], 20.0);
    std::thread::sleep(Duration::from_millis(400));
    let after = h.get("pos").unwrap();
    assert!(after[1] > before[1] + 2.0, "axis 1 moved {} → {}", before[1], after[1]);
    assert!(h.get("vel").unwrap()[1] > 5.0);
    assert_eq!(h.get("state").unwrap()[1], 2.0, "speed mode");
    // Range errors come back in the status byte.
    assert!(matches!(h.set("v", &[500.0; 7]), Err(HandError::Controller { code: ErrorCode::RANGE, .. })));
    h.set("v", &[0.0; 7]).unwrap();
    h.close();
}

#[test]
fn split_and_merged_tcp_reads_are_handled_by_the_emulator() {
    let emu = emulator(false, Faults::default());
    let mut s = std::net::TcpStream::connect(("127.0.0.1", emu.hand_port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    // One command byte by byte, then two commands in one write.
    for b in b"numaxis\r\n" {
        s.write_all(&[*b]).unwrap();
        s.flush().unwrap();
    }
    s.write_all(b"ver\r\nnumaxis\r\n").unwrap();
    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(2);
    while got.iter().filter(|&&b| b == b'\n').count() < 3 && Instant::now() < deadline {
        let mut buf = [0u8; 256];
        let n = s.read(&mut buf).unwrap();
        got.extend_from_slice(&buf[..n]);
    }
    let text = String::from_utf8(got).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0].trim(), "NUMAXIS=7");
    assert!(lines[1].starts_with("VER="));
    assert_eq!(lines[2].trim(), "NUMAXIS=7");
}

#[test]
fn the_tactile_controller_answers_its_info_packets_and_pushes_frames() {
    let emu = emulator(false, Faults::default());
    let mut t = TactileClient::connect(&tcp(emu.tactile_port), T).unwrap();
    let c = t.controller_info().unwrap();
    assert_eq!(c.error, 0);
    t.check_layout().unwrap();
    assert_eq!(t.matrix_info(1).unwrap().cells_y, 13);
    t.start_push(30).unwrap();
    let first = t.frame_after(None).unwrap().timestamp_ms;
    let second = t.frame_after(Some(first)).unwrap();
    assert!(second.timestamp_ms > first);
    assert_eq!(second.pads.iter().map(Vec::len).sum::<usize>(), 486);
    t.stop();
}

#[test]
fn corrupted_tactile_frames_are_counted_and_dropped() {
    let emu = emulator(false, Faults { corrupt_crc_probability: 0.5, ..Faults::default() });
    let mut t = TactileClient::connect(&tcp(emu.tactile_port), T).unwrap();
    t.start_push(60).unwrap();
    let mut last = None;
    for _ in 0..20 {
        last = Some(t.frame_after(last).unwrap().timestamp_ms);
    }
    assert!(t.crc_errors() > 0, "no corrupted frame was seen");
    assert!(t.frames >= 20);
}

#[test]
fn dropped_bytes_and_delays_are_survived_by_retries() {
    let emu = emulator(false, Faults { drop_byte_probability: 0.2, delay_ms: 5, ..Faults::default() });
    let mut h = HandClient::connect(&tcp(emu.hand_port), SdhProtocol::Binary, Duration::from_millis(100)).unwrap();
    let mut ok = 0;
    for _ in 0..40 {
        if h.get("pos").is_ok() {
            ok += 1;
        }
    }
    assert!(ok >= 38, "only {ok}/40 reads survived");
    assert!(h.stats.retries > 0 && h.stats.resyncs > 0, "{:?}", h.stats);
}

#[test]
fn after_link_loss_the_hand_stops_at_once_and_powers_off() {
    let _serial = serial();
    let emu = emulator(false, Faults::default());
    let mut world = WorldClient::connect(emu.world_port, T).unwrap();
    let mut h = HandClient::connect(&tcp(emu.hand_port), SdhProtocol::Binary, T).unwrap();
    // Velocity control (the firmware powers up with the pose controller).
    h.set_controller(liftcell_sdh::settings::SdhController::Velocity).unwrap();
    h.power(true).unwrap();
    let mut v = [0.0; 7];
    v[1] = 10.0;
    h.set("v", &v).unwrap();
    assert!(world.status().unwrap().power.iter().all(|&p| p));
    // The link drops mid-grasp.
    drop(h);
    let lost = Instant::now();
    loop {
        let s = world.status().unwrap();
        if s.target_velocity_deg_s.iter().all(|&v| v == 0.0) && s.power.iter().all(|&p| !p) {
            break;
        }
        assert!(lost.elapsed() < Duration::from_millis(100), "still moving 100 ms after link loss: {s:?}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_silent_control_loop_is_stopped_by_the_dead_man_then_powered_off() {
    let _serial = serial();
    use liftcell_sdh::safety::{DeadMan, Stopper};
    let emu = emulator(false, Faults::default());
    let mut world = WorldClient::connect(emu.world_port, T).unwrap();
    let mut h = HandClient::connect(&tcp(emu.hand_port), SdhProtocol::Ascii, T).unwrap();
    // Velocity control (the firmware powers up with the pose controller).
    h.set_controller(liftcell_sdh::settings::SdhController::Velocity).unwrap();
    h.power(true).unwrap();
    struct S(liftcell_sdh::link::Link);
    impl Stopper for S {
        fn stop(&mut self) {
            let _ = self.0.send(b"v=0,0,0,0,0,0,0\r\n");
        }
        fn power_off(&mut self) {
            let _ = self.0.send(b"power=0,0,0,0,0,0,0\r\n");
        }
    }
    let dm = DeadMan::start(Duration::from_millis(100), Duration::from_millis(200), S(h.clone_link().unwrap()));
    let mut v = [0.0; 7];
    v[1] = 10.0;
    h.set("v", &v).unwrap();
    dm.feed();
    let silent = Instant::now();
    // The loop falls silent: velocity zero after ~100 ms, power off ~200 ms later.
    let (mut stopped, mut off) = (None, None);
    while off.is_none() && silent.elapsed() < Duration::from_secs(3) {
        let s = world.status().unwrap();
        if stopped.is_none() && s.target_velocity_deg_s.iter().all(|&x| x == 0.0) {
            stopped = Some(silent.elapsed());
        }
        if s.power.iter().all(|&p| !p) {
            off = Some(silent.elapsed());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let (stopped, off) = (stopped.expect("never stopped"), off.expect("never powered off"));
    assert!(stopped < off);
    // Not before the dead-man time; soon after it (generous bounds for a busy machine).
    assert!(stopped >= Duration::from_millis(90) && stopped < Duration::from_millis(1500), "stopped after {stopped:?}");
    assert!(off >= Duration::from_millis(290) && off < Duration::from_millis(2500), "powered off after {off:?}");
}

/// The real-world scene pointed at an in-process emulator.
fn real_scene(emu: &Emulator, timeout_ms: u64) -> (Arc<Scene>, Vec<FeedType>) {
    let (mut s, feed) = scene("courgette_real.ron");
    let mut sdh = SdhPlugin::scene_settings(&s).expect("courgette_real.ron selects the SDH");
    sdh.hand = tcp(emu.hand_port);
    sdh.tactile = tcp(emu.tactile_port);
    sdh.operator = Operator::Emulator { port: emu.world_port };
    sdh.reply_timeout_ms = timeout_ms;
    SdhPlugin::set_settings(&mut s, &sdh);
    (Arc::new(s), feed)
}

fn sdh_backend(s: &Scene) -> Box<BackendInstaller> {
    backends().installer(s).unwrap()
}

#[test]
fn the_real_world_protocol_runs_end_to_end_against_the_emulator() {
    let _serial = serial();
    let emu = emulator(true, Faults::default());
    let (s, feed) = real_scene(&emu, 500);
    let r = RolloutPlan { scene: &s, feed: &feed, algorithm: Algorithm::Lift, episodes: 6, seed: 2019, backend: sdh_backend(&s).as_ref() }.rollouts(1, &|_| {});
    assert!(r.stopped.is_empty(), "{:?}", r.stopped);
    assert_eq!(r.records.len(), 6);
    assert!(r.records.iter().filter(|e| e.success).count() >= 4, "{:?}", r.records.iter().map(|e| e.reason).collect::<Vec<_>>());
    // The emulator saw the cell's commands: the hand moved and is powered off at the end.
    // A status longer than one SDH line (1,024 bytes: it carries every event) still arrives.
    let st = WorldClient::connect(emu.world_port, T).unwrap().status().unwrap();
    assert!(serde_json::to_string(&st).unwrap().len() > 1024);
    assert!(st.ticks > 100);
    assert!(st.events.iter().any(|e| e.1.starts_with("placed courgette")));
}

#[test]
fn a_link_lost_mid_run_ends_the_run_with_a_failed_episode_and_the_records_kept() {
    let _serial = serial();
    // The hand connection closes after N commands (a few episodes in). Depending on N the loss
    // falls mid-grasp (the episode fails as link_lost) or while the hand opens (the episode
    // was already judged); over a handful of N both happen.
    let mut mid_grasp = 0;
    for n in [1500u64, 1580, 1660, 1740, 1820, 1900] {
        let emu = emulator(true, Faults { disconnect_after: Some(n), ..Faults::default() });
        let (s, feed) = real_scene(&emu, 200);
        let start = Instant::now();
        let r = RolloutPlan { scene: &s, feed: &feed, algorithm: Algorithm::Lift, episodes: 50, seed: 2019, backend: sdh_backend(&s).as_ref() }
            .rollouts(2, &|_| {});
        assert!(start.elapsed() < Duration::from_secs(60), "the run hung");
        assert_eq!(r.stopped.len(), 1, "the fault stops the study");
        assert!(r.stopped[0].1.contains("hand"), "{:?}", r.stopped);
        assert!(r.records.len() > 1 && r.records.len() < 50, "the episodes before the fault are kept");
        let last = r.records.last().unwrap();
        mid_grasp += usize::from(last.reason == liftcell_core::control::EndReason::LinkLost);
        assert!(r.records[..r.records.len() - 1].iter().all(|e| e.reason != liftcell_core::control::EndReason::LinkLost));
        let st = WorldClient::connect(emu.world_port, T).unwrap().status().unwrap();
        assert!(st.power.iter().all(|&p| !p));
        // The learner of the stopped roll-out is kept, with what it learned.
        assert_eq!(r.learners.len(), 1, "no second roll-out after the fault");
        let saved = serde_json::to_value(&r.learners[0][0]).unwrap();
        assert!(saved["q0"]["entries"].as_array().is_some_and(|e| !e.is_empty()), "the outer table learned nothing?");
    }
    assert!(mid_grasp >= 1, "no loss fell mid-grasp");
}

#[test]
fn over_temperature_and_a_blocked_axis_are_answers_not_panics() {
    let _serial = serial();
    let emu = emulator(true, Faults { over_temperature: true, ..Faults::default() });
    let (s, feed) = real_scene(&emu, 200);
    let r = RolloutPlan { scene: &s, feed: &feed, algorithm: Algorithm::Lift, episodes: 3, seed: 1, backend: sdh_backend(&s).as_ref() }.rollouts(1, &|_| {});
    assert_eq!(r.stopped.len(), 1);
    assert!(r.stopped[0].1.contains("E29"), "{:?}", r.stopped);

    // Finger 0's proximal axis (thesis F1) blocked: it stays where it is while the cell runs
    // its episodes (the other finger may still press the object against it, an anvil): the
    // episodes end with ordinary verdicts, nothing stops.
    let emu = emulator(true, Faults { blocked_axis: Some(1), ..Faults::default() });
    let (s, feed) = real_scene(&emu, 200);
    let r = RolloutPlan { scene: &s, feed: &feed, algorithm: Algorithm::Lift, episodes: 2, seed: 1, backend: sdh_backend(&s).as_ref() }.rollouts(1, &|_| {});
    assert!(r.stopped.is_empty(), "{:?}", r.stopped);
    assert_eq!(r.records.len(), 2);
    let pregrasp = liftcell_core::hand::thesis_rad_to_firmware_deg(&std::array::from_fn(|j| s.hand.pregrasp_rad[j]));
    let st = WorldClient::connect(emu.world_port, T).unwrap().status().unwrap();
    assert!((st.position_deg[1] - pregrasp[1]).abs() < 0.5, "the blocked axis moved: {} vs {}", st.position_deg[1], pregrasp[1]);
    assert!(st.events.iter().any(|(_, e)| e.contains("placed")), "{:?}", st.events);
}

#[test]
fn a_missing_hand_is_a_reported_fault() {
    // Nothing listens on this port.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let (mut s, feed) = scene("courgette_real.ron");
    let mut sdh = SdhPlugin::scene_settings(&s).unwrap();
    sdh.hand = tcp(port);
    sdh.reply_timeout_ms = 100;
    SdhPlugin::set_settings(&mut s, &sdh);
    let s = Arc::new(s);
    let r = RolloutPlan { scene: &s, feed: &feed, algorithm: Algorithm::Lift, episodes: 5, seed: 1, backend: sdh_backend(&s).as_ref() }.rollouts(3, &|_| {});
    assert!(r.records.len() <= 1);
    assert!(r.stopped[0].1.contains("cannot start the SDH backend"), "{:?}", r.stopped);
}

#[test]
fn every_controller_type_and_both_protocols_drive_the_cell() {
    let _serial = serial();
    use liftcell_sdh::settings::SdhController;
    for (protocol, controller) in
        [(SdhProtocol::Ascii, SdhController::Pose), (SdhProtocol::Ascii, SdhController::Velocity), (SdhProtocol::Binary, SdhController::Velocity)]
    {
        let emu = emulator(true, Faults::default());
        let (s, feed) = real_scene(&emu, 500);
        let mut s = (*s).clone();
        let mut sdh = SdhPlugin::scene_settings(&s).unwrap();
        sdh.protocol = protocol;
        sdh.controller = controller;
        SdhPlugin::set_settings(&mut s, &sdh);
        let s = Arc::new(s);
        let r =
            RolloutPlan { scene: &s, feed: &feed, algorithm: Algorithm::Lift, episodes: 2, seed: 5, backend: sdh_backend(&s).as_ref() }.rollouts(1, &|_| {});
        assert!(r.stopped.is_empty(), "{protocol:?}/{controller:?}: {:?}", r.stopped);
        assert_eq!(r.records.len(), 2);
        assert!(r.records.iter().any(|e| e.success), "{protocol:?}/{controller:?}: {:?}", r.records.iter().map(|e| e.reason).collect::<Vec<_>>());
    }
}

/// The world port answers every bad request with an error and keeps serving: a
/// negative radius, mass or friction, a mesh that would not fit in memory, `cell_mm: 0`, a
/// fault out of range, a request longer than the limit.
#[test]
fn the_world_port_refuses_bad_requests_and_keeps_answering() {
    use liftcell_core::food::{FoodShape, SoftBody};
    use liftcell_sdh_emulator::{PlaceObject, WorldRequest};
    let emu = emulator(false, Faults::default());
    let mut world = WorldClient::connect(emu.world_port, Duration::from_secs(5)).unwrap();
    let good = courgette_to_place();
    let tissue = SoftBody { young_modulus_kpa: 2000.0, poisson_ratio: 0.35, yield_stress_kpa: 250.0, bruise_volume_mm3: 200.0, cell_mm: 10.0 };
    let bad = [
        (PlaceObject { shape: FoodShape::Capsule { radius_m: -0.025, length_m: 0.235 }, ..good.clone() }, "radius_m"),
        (PlaceObject { mass_kg: -1.0, ..good.clone() }, "mass_kg"),
        (PlaceObject { friction: -0.5, ..good.clone() }, "friction"),
        (PlaceObject { soft: Some(SoftBody { cell_mm: 1.0, ..tissue }), ..good.clone() }, "cell_mm"),
        (PlaceObject { soft: Some(SoftBody { cell_mm: 0.0, ..tissue }), ..good.clone() }, "cell_mm"),
    ];
    for (obj, field) in bad {
        let reply = world.call(&WorldRequest::Place(obj)).unwrap();
        assert_eq!(reply["ok"], false, "{reply}");
        assert!(reply["error"].as_str().unwrap().contains(field), "{reply}");
    }
    let reply = world.call(&WorldRequest::Fault(Faults { drop_byte_probability: f64::NAN, ..Faults::default() })).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(reply["ok"], false, "{reply}");
    // An over-long line: answered, and the port still serves.
    let mut raw = std::net::TcpStream::connect(("127.0.0.1", emu.world_port)).unwrap();
    raw.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    raw.write_all(&vec![b'x'; 200_000]).unwrap();
    raw.write_all(b"\n").unwrap();
    let mut answer = Vec::new();
    let mut byte = [0u8; 1];
    while raw.read(&mut byte).unwrap() == 1 && byte[0] != b'\n' {
        answer.push(byte[0]);
    }
    assert!(String::from_utf8_lossy(&answer).contains("longer than"), "{}", String::from_utf8_lossy(&answer));
    assert_eq!(world.call(&WorldRequest::Place(good)).unwrap()["ok"], true);
    assert!(world.status().is_ok());
}

/// The emulator behaves as the vendor's SDH library expects (its documented
/// exchanges): `m` enables the axes itself and answers the move's duration from the
/// commanded velocities, all axes ending together; a move cut by a power-off is not run by
/// a later power-on; resting, unpowered axes read 0 °/s and no reference velocity stays
/// behind; `vp`, `soc` and `soc_date` are answered; any push rate > 0 gives ~30 frames/s.
#[test]
fn the_emulator_answers_as_the_vendor_library_expects() {
    let emu = emulator(false, Faults::default());
    let mut h = HandClient::connect(&tcp(emu.hand_port), SdhProtocol::Ascii, T).unwrap();
    h.ascii_exchange("con=0").unwrap();
    h.power(false).unwrap();
    let pos = h.get("pos").unwrap();
    // Axis 1 (a pinch finger's proximal joint) 10° away at 5 °/s, axis 5 2° away at 10 °/s:
    // 2 s, set by the slower.
    let mut target = pos;
    target[1] += 10.0;
    target[5] += 2.0;
    h.set("v", &[1.0, 5.0, 1.0, 1.0, 1.0, 10.0, 1.0]).unwrap();
    h.set("p", &target).unwrap();
    match h.ascii_exchange("m").unwrap() {
        AsciiLine::Reply { name, values, .. } => {
            assert_eq!(name, "M");
            assert!((values[0] - 2.0).abs() < 0.02, "duration {values:?}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(h.get("power").unwrap(), [1.0; 7], "m enables every axis");
    std::thread::sleep(Duration::from_millis(300));
    // Power off mid-move: the move is over, nothing of it runs after power-on.
    h.power(false).unwrap();
    assert_eq!(h.get("vel").unwrap(), [0.0; 7], "unpowered axes rest");
    assert_eq!(h.get("rvel").unwrap(), [0.0; 7], "no reference velocity left behind");
    let stopped = h.get("pos").unwrap();
    assert!(stopped[1] > pos[1] + 0.2 && stopped[1] < target[1] - 1.0, "axis 1 moved part of the way: {} → {}", pos[1], stopped[1]);
    h.power(true).unwrap();
    std::thread::sleep(Duration::from_millis(400));
    let after = h.get("pos").unwrap();
    assert!((after[1] - stopped[1]).abs() < 0.5, "a power-on ran the old move: {} → {}", stopped[1], after[1]);
    // Queries the library makes.
    assert_eq!(h.ascii_exchange("vp=0").unwrap(), AsciiLine::Reply { name: "VP".into(), axis: None, values: vec![0.0] });
    assert_eq!(h.ascii_exchange("vp").unwrap(), AsciiLine::Reply { name: "VP".into(), axis: None, values: vec![0.0] });
    assert!(h.ascii_exchange("soc").is_ok() && h.ascii_exchange("soc_date").is_ok());
    h.close();
    // Push mode at the vendor demos' rate word, 1: frames come at ~30 per second.
    let mut t = TactileClient::connect(&tcp(emu.tactile_port), T).unwrap();
    t.start_push(1).unwrap();
    let start = Instant::now();
    let (mut frames, mut last) = (0, None);
    while start.elapsed() < Duration::from_millis(1000) {
        if let Ok(f) = t.frame_after(last) {
            last = Some(f.timestamp_ms);
            frames += 1;
        }
    }
    // Loose on a busy machine; the old reading of the word as a rate gave one frame.
    assert!((8..=60).contains(&frames), "{frames} frames in 1 s at rate word 1");
}

/// The tactile controller's matrix info carries its full scale as an f32, and the
/// sensitivity and threshold commands answer with the lengths the vendor library reads.
#[test]
fn the_tactile_controller_answers_sensitivity_and_threshold_as_the_vendor_library_reads_them() {
    use liftcell_sdh::dsa_wire::{Packet, SensitivityInfo, id};
    let emu = emulator(false, Faults::default());
    let mut s = std::net::TcpStream::connect(("127.0.0.1", emu.tactile_port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut ask = |pkt: Packet| -> Vec<u8> {
        s.write_all(&pkt.encode()).unwrap();
        // Past anything before the preamble (the boot's `ESC [5n`), then id, len(u16),
        // payload and CRC.
        let mut run = 0;
        let mut b = [0u8; 1];
        while run < 3 {
            s.read_exact(&mut b).unwrap();
            run = if b[0] == 0xAA { run + 1 } else { 0 };
        }
        let mut head = [0u8; 3];
        s.read_exact(&mut head).unwrap();
        assert_eq!(head[0], pkt.id);
        let len = usize::from(u16::from_le_bytes([head[1], head[2]]));
        let mut rest = vec![0u8; len + 2];
        s.read_exact(&mut rest).unwrap();
        rest.truncate(len);
        rest
    };
    let info = ask(Packet::new(id::MATRIX_INFO, vec![1]));
    assert_eq!(info.len(), 52);
    assert_eq!(f32::from_le_bytes([info[47], info[48], info[49], info[50]]), 4095.0);
    let sens = ask(Packet::new(id::GET_SENSITIVITY, vec![1]));
    assert_eq!(sens.len(), 11);
    let parsed = SensitivityInfo::decode(&sens).unwrap();
    assert!(parsed.error == 0 && (0.0..=1.0).contains(&parsed.current), "{parsed:?}");
    let mut set = vec![0u8, 1];
    set.extend_from_slice(&0.7f32.to_le_bytes());
    assert_eq!(ask(Packet::new(id::SET_SENSITIVITY, set)), vec![0, 0]);
    assert_eq!(ask(Packet::new(id::GET_THRESHOLD, vec![1])).len(), 4);
    assert_eq!(ask(Packet::new(id::SET_THRESHOLD, vec![0, 1, 10, 0])), vec![0, 0]);
}

/// The emulated pads send counts at the real DSA's 71.4 Pa per
/// count, so a cell reading them with `PadCalibration::DSA` (as `courgette_real.ron` does)
/// reads the force the simulation applies, and one reading them at the simulated cell's 400
/// Pa per count would read 5.6 times too much.
#[test]
fn the_emulated_pads_send_counts_at_the_real_dsa_scale() {
    use liftcell_core::hand::{Finger, PadCalibration, PadPart, pad_index};
    let _serial = serial();
    // Lockstep: each velocity command runs one physics tick, whose frame the controller then
    // pushes, so the frame and the status describe the same tick.
    let emu = emulator(true, Faults::default());
    emu.place(&courgette_to_place());
    let mut h = HandClient::connect(&tcp(emu.hand_port), SdhProtocol::Binary, T).unwrap();
    // Velocity control (the firmware powers up with the pose controller).
    h.set_controller(liftcell_sdh::settings::SdhController::Velocity).unwrap();
    let mut t = TactileClient::connect(&tcp(emu.tactile_port), T).unwrap();
    t.start_push(1).unwrap();
    h.power(true).unwrap();
    // Close both pinch fingers' proximal joints until the pads squeeze the courgette.
    let mut v = [0.0; 7];
    v[1] = 20.0;
    v[5] = 20.0;
    let dsa = PadCalibration::DSA;
    let pads = [pad_index(Finger::F1, PadPart::Distal), pad_index(Finger::F3, PadPart::Distal)];
    let mut last = None;
    let mut squeezes = Vec::new();
    for _ in 0..600 {
        h.set("v", &v).unwrap();
        let frame = t.frame_after(last).unwrap();
        last = Some(frame.timestamp_ms);
        let read: f64 = pads.iter().map(|&p| dsa.pad_force_n(&frame.pads[p])).sum();
        let truth: f64 = pads.iter().map(|&p| emu.status().pad_force_n[p]).sum();
        if truth > 2.0 {
            squeezes.push((read, truth));
            if squeezes.len() == 10 {
                break;
            }
        }
    }
    assert_eq!(squeezes.len(), 10, "the pads never squeezed the courgette");
    let (read, truth) = squeezes[9];
    h.set("v", &[0.0; 7]).unwrap();
    h.close();
    t.stop();
    eprintln!("pads read {read:.3} N, the simulation applies {truth:.3} N");
    assert!((read / truth - 1.0).abs() < 0.05, "the DSA reading {read:.2} N of a {truth:.2} N squeeze");
    let at_sim = read * PadCalibration::default().pressure_pa_per_count / dsa.pressure_pa_per_count;
    assert!(at_sim > 4.0 * truth, "read at 400 Pa per count: {at_sim:.2} N");
}

/// The camera's view of the support through the world port, as a camera node reads it: the
/// empty support at first, the object lying there from `place` (at a spot and yaw of its
/// own, the same for the same placement), and empty again after `clear` (`"clear"` on the
/// wire).
#[test]
fn the_support_a_camera_sees_follows_place_and_clear() {
    use liftcell_sdh_emulator::WorldRequest;
    let emu = emulator(true, Faults::default());
    let watch = emu.support_watch();
    assert_eq!(watch.view(), None, "the support starts empty");
    let mut world = WorldClient::connect(emu.world_port, Duration::from_secs(5)).unwrap();
    let obj = courgette_to_place();
    assert_eq!(world.call(&WorldRequest::Place(obj.clone())).unwrap()["ok"], true);
    let v = watch.view().expect("the placed object is in view");
    assert_eq!(v.shape, obj.shape);
    assert!(v.x_m.abs() <= 0.03 && v.y_m.abs() <= 0.03 && v.yaw_rad.abs() <= std::f64::consts::FRAC_PI_2);
    assert_eq!(serde_json::to_string(&WorldRequest::Clear).unwrap(), "\"clear\"");
    assert_eq!(world.call(&WorldRequest::Clear).unwrap()["ok"], true);
    assert_eq!(watch.view(), None, "cleared");
    // The next placement lies elsewhere (its own draw).
    assert_eq!(world.call(&WorldRequest::Place(obj)).unwrap()["ok"], true);
    assert_ne!(watch.view().map(|v| v.x_m), Some(v.x_m));
}

/// The middle courgette of the real-world protocol, as a world-port `place` request.
#[allow(clippy::approx_constant, reason = "0.318 kg is the courgette's mass, not 1/π")]
fn courgette_to_place() -> liftcell_sdh_emulator::PlaceObject {
    use liftcell_core::food::{Compliance, FoodShape};
    liftcell_sdh_emulator::PlaceObject {
        food: "courgette".into(),
        shape: FoodShape::Capsule { radius_m: 0.025, length_m: 0.235 },
        mass_kg: 0.318,
        friction: 0.6,
        compliance: Compliance { stiffness_n_per_m: 4000.0, damping_ratio: 1.0 },
        damage_pressure_kpa: 60.0,
        soft: None,
    }
}
