//! What the vendor's own demo programs (SDHLibrary-CPP 0.0.2.10, `scripts/vendor_demos.py`)
//! found in the emulator, each behaviour as a byte-level exchange: the ASCII lines a client
//! writes and the exact lines the emulator answers.
//!
//! - every axis moves, whatever joints the scene's own cell fuses (`demo-simple3` waited for
//!   axis 3 for ever);
//! - `stop` keeps the pose controller's target velocities (`demo-simple2` moved again after a
//!   stop and got E24);
//! - the firmware powers up with the pose controller at 40 °/s, and `con=N` sets each
//!   controller's defaults (`demo-simple-withtiming` sets no velocity at all);
//! - `selgrip`/`grip`, the grasps of `GripHand` (`demo-griphand` got E13);
//! - a person's fingertip on a pad (`demo-contact-grasping` waits for one).

use liftcell_core::backend::Backend;
use liftcell_core::hand::PadCalibration;
use liftcell_sdh::settings::Endpoint;
use liftcell_sdh::tactile::TactileClient;
use liftcell_sdh::world::Press;
use liftcell_sdh_emulator::{Emulator, EmulatorConfig, Faults, WorldClient, WorldRequest};
use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn emulator(lockstep: bool) -> Emulator {
    let mut registry = liftcell_core::food::FoodRegistry::new();
    registry.register(Arc::new(liftcell_food_courgette::Courgette));
    let backends = liftcell_core::backend::Backends::default().with::<liftcell_sdh::SdhPlugin>().with::<liftcell_sim_rapier::SimRapierPlugin>();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/courgette_sim.ron");
    let (scene, _) = backends.load_scene(&path, &mut registry).unwrap();
    // The scene's own cell fuses the joints a pinch does not use; the emulator must not.
    assert!(liftcell_sim_rapier::SimRapierPlugin::from_scene(&scene).unwrap().settings().lock_idle_joints);
    Emulator::start(EmulatorConfig {
        scene: Arc::new(scene),
        pads: PadCalibration::DSA,
        hand_port: 0,
        tactile_port: 0,
        world_port: 0,
        lockstep,
        faults: Faults::default(),
        seed: 1,
    })
    .unwrap()
}

/// A raw ASCII connection to the hand port.
struct Wire {
    out: TcpStream,
    lines: BufReader<TcpStream>,
}

impl Wire {
    fn connect(port: u16) -> Self {
        let out = TcpStream::connect(("127.0.0.1", port)).unwrap();
        out.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
        Self { lines: BufReader::new(out.try_clone().unwrap()), out }
    }

    /// Writes `command` and CR LF; returns the reply line with its CR LF.
    fn say(&mut self, command: &str) -> String {
        self.out.write_all(format!("{command}\r\n").as_bytes()).unwrap();
        let mut line = String::new();
        self.lines.read_line(&mut line).unwrap();
        assert!(line.ends_with("\r\n"), "{command:?} answered {line:?}");
        line
    }

    /// The values of a `NAME=a,b,…` reply.
    fn values(&mut self, command: &str) -> Vec<f64> {
        let line = self.say(command);
        let (_, list) = line.trim_end().split_once('=').unwrap_or_else(|| panic!("{command:?} answered {line:?}"));
        list.split(',').map(|x| x.parse().unwrap()).collect()
    }

    /// Polls `state` until no axis is positioning (code 1 … the library's WaitAxis).
    fn wait_axes(&mut self, limit: Duration) {
        let start = Instant::now();
        while self.values("state").contains(&1.0) {
            assert!(start.elapsed() < limit, "still positioning after {limit:?}: pos {:?}", self.values("pos"));
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

fn list(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(",")
}

fn near(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn every_axis_moves_on_m_the_idle_ones_of_a_pinch_too() {
    let emu = emulator(false);
    let mut w = Wire::connect(emu.hand_port);
    assert_eq!(w.say("con=0"), "CON=0\r\n");
    // demo-simple3: axes 1–3 to −20°, −30°, −40°, the others where they are. Axis 3 is the
    // thumb's proximal joint, which the scene's pinch cell fuses at −90°.
    let mut target = w.values("pos");
    assert!((target[3] + 90.0).abs() < 1.0, "{target:?}");
    target[1] = -20.0;
    target[2] = -30.0;
    target[3] = -40.0;
    assert_eq!(w.say(&format!("p={}", list(&target))), format!("P={}\r\n", list(&target)));
    assert!(w.say("m").starts_with("M="));
    w.wait_axes(Duration::from_secs(20));
    let pos = w.values("pos");
    assert!(near(&pos[1..4], &target[1..4], 1.0), "{pos:?} after a move to {target:?}");
    // And every axis home to 0°, the base rotation and the thumb's distal joint too.
    assert_eq!(w.say("p=0,0,0,0,0,0,0"), "P=0.000,0.000,0.000,0.000,0.000,0.000,0.000\r\n");
    assert!(w.say("m").starts_with("M="));
    w.wait_axes(Duration::from_secs(20));
    let pos = w.values("pos");
    assert!(near(&pos, &[0.0; 7], 1.0), "{pos:?} after a move home");
}

#[test]
fn stop_keeps_the_pose_controllers_velocities_so_the_next_move_runs() {
    let emu = emulator(false);
    let mut w = Wire::connect(emu.hand_port);
    assert_eq!(w.say("con=0"), "CON=0\r\n");
    assert_eq!(w.say("v=40,40,40,40,40,40,40"), "V=40.000,40.000,40.000,40.000,40.000,40.000,40.000\r\n");
    let start = w.values("pos");
    // demo-simple2: finger 0 40° further, stopped half-way, then back.
    let mut target = start.clone();
    target[1] -= 40.0;
    target[2] -= 40.0;
    w.say(&format!("p={}", list(&target)));
    assert!(w.say("m").starts_with("M=1.00s"));
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(w.say("stop"), "STOP\r\n");
    assert_eq!(w.say("v"), "V=40.000,40.000,40.000,40.000,40.000,40.000,40.000\r\n", "stop keeps the speed of the next move");
    std::thread::sleep(Duration::from_millis(300));
    let stopped = w.values("pos");
    assert!(stopped[1] < start[1] - 2.0 && stopped[1] > target[1] + 2.0, "stopped part of the way: {stopped:?}");
    assert!(!w.values("state").contains(&1.0), "nothing positioning after stop");
    w.say(&format!("p={}", list(&start)));
    assert!(w.say("m").starts_with("M="), "the move after a stop runs");
    w.wait_axes(Duration::from_secs(20));
    assert!(near(&w.values("pos")[1..3], &start[1..3], 1.0));
    // Under a velocity controller the target velocities are the motion: stop zeroes them.
    assert_eq!(w.say("con=1"), "CON=1\r\n");
    w.say("v=0,5,0,0,0,0,0");
    assert_eq!(w.say("stop"), "STOP\r\n");
    assert_eq!(w.say("v"), "V=0.000,0.000,0.000,0.000,0.000,0.000,0.000\r\n");
}

#[test]
fn the_hand_powers_up_under_the_pose_controller_and_con_sets_each_controllers_defaults() {
    let emu = emulator(true);
    let mut w = Wire::connect(emu.hand_port);
    // demo-simple-withtiming sets neither a controller nor a velocity before its first move.
    assert_eq!(w.say("con"), "CON=0\r\n");
    assert_eq!(w.say("v"), "V=40.000,40.000,40.000,40.000,40.000,40.000,40.000\r\n");
    assert_eq!(w.say("a"), "A=100.000,100.000,100.000,100.000,100.000,100.000,100.000\r\n");
    let mut target = w.values("pos");
    target[1] -= 10.0;
    w.say(&format!("p={}", list(&target)));
    assert_eq!(w.say("m"), "M=0.25s\r\n");
    assert_eq!(w.say("con=1"), "CON=1\r\n");
    assert_eq!(w.say("v"), "V=0.000,0.000,0.000,0.000,0.000,0.000,0.000\r\n");
    w.say("a=50,50,50,50,50,50,50");
    assert_eq!(w.say("con=2"), "CON=2\r\n");
    assert_eq!(w.say("a"), "A=100.000,100.000,100.000,100.000,100.000,100.000,100.000\r\n");
    w.say("v=0,5,0,0,0,0,0");
    assert_eq!(w.say("con=0"), "CON=0\r\n");
    assert_eq!(w.say("v"), "V=40.000,40.000,40.000,40.000,40.000,40.000,40.000\r\n");
    assert_eq!(w.say("p"), "P=0.000,0.000,0.000,0.000,0.000,0.000,0.000\r\n");
    // A closed connection powers the hand off; the pose controller's speeds stay.
    w.say("v=30,30,30,30,30,30,30");
    drop(w);
    let mut world = WorldClient::connect(emu.world_port, Duration::from_secs(5)).unwrap();
    let start = Instant::now();
    while world.status().unwrap().connected {
        assert!(start.elapsed() < Duration::from_secs(5));
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut w = Wire::connect(emu.hand_port);
    assert_eq!(w.say("power"), "POWER=0.000,0.000,0.000,0.000,0.000,0.000,0.000\r\n");
    assert_eq!(w.say("v"), "V=30.000,30.000,30.000,30.000,30.000,30.000,30.000\r\n");
}

/// The emulator's grasps (docs/sdh_protocol.md §1 "Grasps"), open and closed.
const GRASPS: [([f64; 7], [f64; 7]); 4] = [
    ([60.0, -30.0, 30.0, -30.0, 30.0, -30.0, 30.0], [60.0, 5.0, 15.0, 5.0, 15.0, 5.0, 15.0]),
    ([0.0, -30.0, 30.0, -30.0, 30.0, -30.0, 30.0], [0.0, 16.0, -16.0, 16.0, -16.0, 16.0, -16.0]),
    ([0.0, -40.0, 40.0, -40.0, 40.0, -40.0, 40.0], [0.0, -10.0, 40.0, -10.0, 40.0, -10.0, 40.0]),
    ([60.0, -40.0, 40.0, -40.0, 40.0, -40.0, 40.0], [60.0, -10.0, 50.0, -10.0, 50.0, -10.0, 50.0]),
];

#[test]
fn selgrip_and_grip_take_each_grasps_posture_and_answer_when_they_have_arrived() {
    // Lockstep: the blocking commands run the physics themselves, tick by tick.
    let emu = emulator(true);
    let mut w = Wire::connect(emu.hand_port);
    let duration = |line: &str, name: &str, tail: &str| -> f64 {
        let body = line.strip_prefix(&format!("{name}=")).and_then(|b| b.strip_suffix(&format!(",{tail}\r\n"))).unwrap_or_else(|| panic!("{line:?}"));
        body.parse().unwrap()
    };
    for (n, (open, closed)) in GRASPS.iter().enumerate() {
        // GripHand: selgrip (the library forces the sin² profile first), then grip.
        assert_eq!(w.say("vp=0"), "VP=0\r\n");
        let t = duration(&w.say(&format!("selgrip={n}")), "SELGRIP", &n.to_string());
        assert!(t >= 0.0, "{t}");
        let pos = w.values("pos");
        assert!(near(&pos, open, 1.0), "grasp {n} open: {pos:?}");
        // The base rotation is set; its motor is off, the fingers' are on.
        assert_eq!(w.say("power"), "POWER=0.000,1.000,1.000,1.000,1.000,1.000,1.000\r\n");
        let t = duration(&w.say("grip=0.500000,80.000000"), "GRIP", "0.5");
        let half: Vec<f64> = open.iter().zip(closed).map(|(o, c)| o + 0.5 * (c - o)).collect();
        let longest = open.iter().zip(&half).map(|(o, h)| (h - o).abs()).fold(0.0, f64::max);
        assert!((t - longest / 80.0).abs() < 0.05, "grip at 80 °/s over {longest}° took {t} s");
        let pos = w.values("pos");
        assert!(near(&pos, &half, 1.0), "grasp {n} half closed: {pos:?}, expected {half:?}");
        assert!(w.say("grip=1,100").starts_with("GRIP="));
        assert!(near(&w.values("pos"), closed, 1.0), "grasp {n} closed");
        assert!(w.say("grip=0,40").starts_with("GRIP="));
        assert!(near(&w.values("pos"), open, 1.0), "grasp {n} reopened");
    }
    // What the library's range checks let through is still checked here.
    assert_eq!(w.say("selgrip=4"), "E24\r\n");
    assert_eq!(w.say("selgrip=x"), "E14\r\n");
    assert_eq!(w.say("grip=1.5,40"), "E24\r\n");
    assert_eq!(w.say("grip=0.5,0"), "E24\r\n");
    assert_eq!(w.say("grip=0.5,101"), "E24\r\n");
    assert_eq!(w.say("grip=0.5"), "E11\r\n");
}

#[test]
fn a_grip_stops_each_finger_where_one_of_its_pads_first_touches() {
    let emu = emulator(true);
    let mut world = WorldClient::connect(emu.world_port, Duration::from_secs(5)).unwrap();
    let mut w = Wire::connect(emu.hand_port);
    let (open, closed) = GRASPS[0];
    assert!(w.say("selgrip=0").starts_with("SELGRIP="));
    // A fingertip on finger 0's distal pad (DSA matrix 1): that finger touches at once.
    assert_eq!(world.call(&WorldRequest::Press(Press { pad: 1, force_n: 5.0 })).unwrap()["ok"], true);
    assert!(w.say("grip=1,60").starts_with("GRIP="));
    let pos = w.values("pos");
    // Within the tick that found the contact (2° at 60 °/s and 30 Hz).
    assert!(near(&pos[1..3], &open[1..3], 3.0), "finger 0 stayed where it touched: {pos:?}");
    assert!(near(&pos[3..7], &closed[3..7], 1.0), "fingers 1 and 2 closed: {pos:?}");
    // Lifted, the finger closes with the next grip.
    world.call(&WorldRequest::Press(Press { pad: 1, force_n: 0.0 })).unwrap();
    assert!(w.say("grip=1,60").starts_with("GRIP="));
    assert!(near(&w.values("pos"), &closed, 1.0));
}

#[test]
fn a_pressed_pad_reads_the_fingertips_force_over_a_disc_in_its_middle() {
    let emu = emulator(false);
    let mut world = WorldClient::connect(emu.world_port, Duration::from_secs(5)).unwrap();
    // Bad presses are refused with the field named.
    for (bad, field) in
        [(Press { pad: 6, force_n: 1.0 }, "press.pad"), (Press { pad: 0, force_n: -1.0 }, "press.force_n"), (Press { pad: 0, force_n: 51.0 }, "press.force_n")]
    {
        let reply = world.call(&WorldRequest::Press(bad)).unwrap();
        assert_eq!(reply["ok"], false, "{bad:?}");
        assert!(reply["error"].as_str().unwrap().contains(field), "{reply}");
    }
    let mut t = TactileClient::connect(&Endpoint::Tcp { host: "127.0.0.1".into(), port: emu.tactile_port }, Duration::from_millis(500)).unwrap();
    t.start_push(1).unwrap();
    world.call(&WorldRequest::Press(Press { pad: 3, force_n: 10.0 })).unwrap();
    let cal = PadCalibration::DSA;
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut last = None;
    let frame = loop {
        assert!(Instant::now() < deadline, "the press never reached a frame");
        if let Ok(f) = t.frame_after(last) {
            last = Some(f.timestamp_ms);
            if cal.in_contact(&f.pads[3]) {
                break f.clone();
            }
        }
    };
    // A 12 mm disc over 3.4 mm texels: the 8 texels whose centres lie inside it, in the
    // middle of the 6 × 13 pad; no other pad touched.
    let touched: Vec<usize> = (0..frame.pads[3].len()).filter(|&i| frame.pads[3][i] > cal.contact_threshold_raw).collect();
    assert_eq!(touched.len(), 8, "{touched:?}");
    assert!(touched.iter().all(|&i| (1..=4).contains(&(i % 6))), "{touched:?}");
    assert!(touched.iter().all(|&i| (4..=8).contains(&(i / 6))), "{touched:?}");
    let force = cal.pad_force_n(&frame.pads[3]);
    assert!((force - 10.0).abs() < 0.5, "the pad reads {force} N");
    assert!((0..6).filter(|&p| p != 3).all(|p| !cal.in_contact(&frame.pads[p])));
    world.call(&WorldRequest::Press(Press { pad: 3, force_n: 0.0 })).unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        assert!(Instant::now() < deadline, "the lifted press stayed");
        if let Ok(f) = t.frame_after(last) {
            last = Some(f.timestamp_ms);
            if !cal.in_contact(&f.pads[3]) {
                break;
            }
        }
    }
}
