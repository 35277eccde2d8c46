//! A wire-level emulator of the SDH2 hand controller and the DSACON32m tactile controller,
//! with the rapier simulation as its physics.
//!
//! Three TCP listeners on 127.0.0.1: the hand port speaks the SDH2's ASCII and binary
//! protocols, the tactile port the DSACON32m's framed protocol with push mode, and a world
//! port (JSON lines, emulator-only) where a test harness or the cell's `Operator::Emulator`
//! places each episode's object, injects faults and reads the emulator's status.
//!
//! Timing: in real-time mode a physics thread advances one control tick every 1/30 s of wall
//! time; with `lockstep` the physics advances one tick each time the host sets the target
//! velocities (`v`, binary V or TVAV), so a learning run goes as fast as both sides can.
//! Like the real hand, the emulated one powers every axis off when its connection closes.
//!
//! Faults (from the command line or the world port): dropped reply bytes, corrupted tactile
//! CRCs, delayed replies, a stall, a disconnect after N commands, over-temperature (E29 on
//! motion commands), a blocked axis.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod hand_port;
mod model;
mod tactile_port;
mod world_port;

use hand_port::serve_hand;
use tactile_port::serve_tactile;
use world_port::serve_world;

use liftcell_core::hand::{
    Finger, JointMode, NUM_JOINTS, NUM_PADS, PadCalibration, PadPart, TactileFrame, firmware_deg_to_thesis_rad, pad_cells, pad_index,
    thesis_rad_to_firmware_deg,
};
use liftcell_core::scene::Scene;
use liftcell_sdh::dsa_wire::{self, ControllerInfo, FrameDecoder, FullFrame, MatrixInfo, Packet, SensorInfo, id};
use liftcell_sdh::errors::{AxisState, ErrorCode};
use liftcell_sdh::safety::ANGLE_LIMITS_DEG;
use liftcell_sdh::sdh_wire::{BinaryRequest, BinaryResponse, LineBuffer, NUM_AXES, code};
pub use liftcell_sdh::world::{Faults, MAX_WORLD_REQUEST, PlaceObject, Status, WorldClient, WorldRequest};
use liftcell_sim_rapier::SimSettings;
use liftcell_sim_rapier::model::HandModel;
use liftcell_sim_rapier::world::SimWorld;
use rand::{Rng, SeedableRng};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// The firmware version the emulator reports.
pub const FIRMWARE: &str = "0.0.3.2-emulated";
/// Velocity limits the emulated firmware reports (`vlim`), °/s: the SDH2's.
pub const VLIM: [f64; NUM_AXES] = liftcell_sdh::safety::VELOCITY_LIMITS_DEG_S;
/// Acceleration limits (`alim`), °/s².
pub const ALIM: [f64; NUM_AXES] = liftcell_sdh::safety::ACCELERATION_LIMITS_DEG_S2;

/// Frames per second the emulated DSACON32m pushes for any requested rate > 0.
pub const PUSH_FPS: f64 = 30.0;

/// One of the firmware's grasps (`selgrip=N`, then `grip=close,velocity`; the vendor
/// library's `GripHand`). The SDH2 firmware's own postures are not public: these are this
/// project's (docs/sdh_protocol.md §1 "Grasps"), firmware axis order, degrees.
#[derive(Debug, Clone, Copy)]
struct Grasp {
    name: &'static str,
    /// Close ratio 0.
    open: [f64; NUM_AXES],
    /// Close ratio 1.
    closed: [f64; NUM_AXES],
}

/// The four grasps, in the library's `eGraspId` order. With the library's finger geometry
/// (86.5 and 68.5 mm links, the bases 38.1 mm from the palm's centre) the closed postures
/// leave 7–19 mm between the fingertips, never crossing them.
const GRASPS: [Grasp; 4] = [
    // Centrical: base rotation 60°, all three fingers point at the palm's centre; the
    // fingertips meet there, 7 mm short of it.
    Grasp { name: "centrical", open: [60.0, -30.0, 30.0, -30.0, 30.0, -30.0, 30.0], closed: [60.0, 5.0, 15.0, 5.0, 15.0, 5.0, 15.0] },
    // Parallel: rotation 0°, fingers 1 and 3 side by side against the thumb; proximal and
    // distal turn by equal and opposite angles, so the distal pads stay upright and parallel.
    Grasp { name: "parallel", open: [0.0, -30.0, 30.0, -30.0, 30.0, -30.0, 30.0], closed: [0.0, 16.0, -16.0, 16.0, -16.0, 16.0, -16.0] },
    // Cylindrical: rotation 0°, the distal links bent in to wrap a cylinder about 2 cm across.
    Grasp { name: "cylindrical", open: [0.0, -40.0, 40.0, -40.0, 40.0, -40.0, 40.0], closed: [0.0, -10.0, 40.0, -10.0, 40.0, -10.0, 40.0] },
    // Spherical: rotation 60°, the fingers wrap towards the centre.
    Grasp { name: "spherical", open: [60.0, -40.0, 40.0, -40.0, 40.0, -40.0, 40.0], closed: [60.0, -10.0, 50.0, -10.0, 50.0, -10.0, 50.0] },
];

/// The speed of `selgrip`'s move to the grasp's open posture, °/s (the library gives none).
const SELGRIP_VELOCITY_DEG_S: f64 = 50.0;
/// The fastest `grip` (the library's `grip_max_velocity`), °/s.
const GRIP_MAX_VELOCITY_DEG_S: f64 = 100.0;
/// A blocking move (`selgrip`, `grip`) that has not ended after this long answers E6.
const GRIP_TIMEOUT: Duration = Duration::from_secs(30);

fn issues_reply(issues: &liftcell_core::error::Issues) -> serde_json::Value {
    serde_json::json!({ "ok": false, "error": issues.iter().map(|(f, m)| format!("{f}: {m}")).collect::<Vec<_>>().join("; ") })
}

/// The emulator's configuration.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// A simulation scene: its `Sim` backend settings and hand are the emulated hardware.
    pub scene: Arc<Scene>,
    /// The emulated tactile pads' calibration: how a simulated pressure becomes raw counts on
    /// the wire. The real DSA's (`PadCalibration::DSA`) unless told otherwise; the scene's own
    /// pad calibration is that of the *simulated* cell and is not used here.
    pub pads: PadCalibration,
    /// Hand port (0 = any free port).
    pub hand_port: u16,
    /// Tactile port (0 = any free port).
    pub tactile_port: u16,
    /// World port (0 = any free port).
    pub world_port: u16,
    /// Lockstep timing (see the module docs).
    pub lockstep: bool,
    /// Faults from the start.
    pub faults: Faults,
    /// Seed of the fault generator.
    pub seed: u64,
}

/// The firmware's controller type (`con`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Controller {
    /// 0: moves to targets on `m`.
    Pose = 0,
    /// 1: follows the target velocities at once.
    Velocity = 1,
    /// 2: follows the target velocities through the acceleration limits.
    VelocityAcceleration = 2,
}

/// The pose controller's default target velocity, °/s, and every controller's default
/// target acceleration, °/s² (the vendor library's documentation of `SetController`).
const POSE_DEFAULT_VELOCITY_DEG_S: f64 = 40.0;
const DEFAULT_ACCELERATION_DEG_S2: f64 = 100.0;

impl Controller {
    fn from_code(c: u8) -> Option<Self> {
        match c {
            0 => Some(Self::Pose),
            1 => Some(Self::Velocity),
            2 => Some(Self::VelocityAcceleration),
            _ => None,
        }
    }
}

struct Hand {
    world: SimWorld,
    model: Arc<HandModel>,
    settings: SimSettings,
    pregrasp: [f64; NUM_JOINTS],
    rate_hz: f64,
    cal: PadCalibration,
    /// A host drives the load release (WorldRequest::Load) for the placed object.
    host_loads: bool,
    power: [bool; NUM_AXES],
    controller: Controller,
    target_v: [f64; NUM_AXES],
    target_a: [f64; NUM_AXES],
    ref_v: [f64; NUM_AXES],
    target_p: [f64; NUM_AXES],
    pose_move: bool,
    /// Per-axis speed of the running pose move, °/s (all axes end together).
    move_v: [f64; NUM_AXES],
    /// The running pose move stops each finger at its first contact (a `grip`).
    stop_on_contact: bool,
    /// The grasp `selgrip` selected (`None`: none yet, the centrical is used).
    grasp: Option<usize>,
    /// A person's fingertip on each pad, N (WorldRequest::Press).
    press_n: [f64; NUM_PADS],
    /// The velocity profile (`vp`): 0 sin², 1 ramp.
    vp: u8,
    ilim: [f64; NUM_AXES],
    ticks: u64,
    texels: TactileFrame,
    faults: Faults,
    commands: u64,
    stalled: bool,
    last_command: Instant,
    connected: bool,
    events: Vec<(f64, String)>,
    start: Instant,
    rng: rand_chacha::ChaCha8Rng,
    /// What a camera over the support sees: the placed object lying there (shape, x, y, yaw),
    /// from `Place` until `Clear`.
    on_support: Option<SupportView>,
    /// Objects placed so far (the support pose of each is drawn from its own stream).
    placements: u64,
}

/// Reads what a camera over the emulator's support sees, from any thread.
#[derive(Clone)]
pub struct SupportWatch(Arc<Shared>);

impl SupportWatch {
    /// The placed object lying on the support, or `None` for the empty support.
    pub fn view(&self) -> Option<SupportView> {
        self.0.lock().on_support
    }
}

/// The object lying on the support as a camera above it sees it (the simulated protocol:
/// the object in view at a random spot, ±3 cm, and yaw, before it goes into the hand).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportView {
    /// The object's shape (scaled).
    pub shape: liftcell_core::food::FoodShape,
    /// Position on the support, m.
    pub x_m: f64,
    /// Position on the support, m.
    pub y_m: f64,
    /// Yaw about the vertical, rad.
    pub yaw_rad: f64,
}

struct Shared {
    hand: Mutex<Hand>,
    ticked: Condvar,
    quit: AtomicBool,
    lockstep: bool,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Hand> {
        // A panicking thread cannot leave the hand worse than stopped: recover the data.
        self.hand.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Why the emulator could not start.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// Its scene's simulation (the emulated hardware) cannot be built.
    #[error("emulator scene: {0}")]
    Scene(#[source] liftcell_core::backend::BackendError),
    /// A port cannot be listened on (taken, or not allowed).
    #[error("{port} port {number}: {source}")]
    Listen {
        /// Which port.
        port: &'static str,
        /// Its number.
        number: u16,
        /// The cause.
        source: std::io::Error,
    },
}

/// A running emulator.
pub struct Emulator {
    shared: Arc<Shared>,
    /// The hand port it listens on.
    pub hand_port: u16,
    /// The tactile port.
    pub tactile_port: u16,
    /// The world port.
    pub world_port: u16,
    threads: Vec<std::thread::JoinHandle<()>>,
}

/// The lowest physics rate of the emulated hand, Hz.
///
/// With all seven servos simulated, 60 Hz × 16 solver sub-steps (the fixed-frame cell's, where
/// the idle joints are fused) lets a blocked or unpowered axis drift past half a degree and
/// reads a moving axis's velocity low; 120 Hz × 8 keeps each within the emulator's tests.
pub const MIN_PHYSICS_HZ: f64 = 120.0;

/// The simulation settings of the emulated hand, from the scene's: every joint simulated, and
/// a physics rate of at least [`MIN_PHYSICS_HZ`] (the smallest multiple of the control rate at
/// or above it) with the scene's solver sub-steps per second kept.
pub fn emulated_hand_settings(scene: &SimSettings, control_rate_hz: f64) -> SimSettings {
    let mut s = SimSettings { lock_idle_joints: false, ..scene.clone() };
    if s.physics_hz < MIN_PHYSICS_HZ {
        let hz = (MIN_PHYSICS_HZ / control_rate_hz).ceil() * control_rate_hz;
        let per_second = s.solver_iterations as f64 * s.physics_hz;
        s.solver_iterations = ((per_second / hz).ceil() as usize).max(1);
        s.free_solver_iterations = s.free_solver_iterations.min(s.solver_iterations);
        s.physics_hz = hz;
    }
    s
}

fn listen(port: u16) -> std::io::Result<TcpListener> {
    let l = TcpListener::bind(("127.0.0.1", port))?;
    l.set_nonblocking(true)?;
    Ok(l)
}

impl Emulator {
    /// Starts the emulator's threads.
    pub fn start(config: EmulatorConfig) -> Result<Self, EmulatorError> {
        // The emulator's physics is the simulation's: its scene must select `Sim((…))`.
        let plugin = <liftcell_sim_rapier::SimRapierPlugin as liftcell_core::backend::Backend>::from_scene(&config.scene).map_err(EmulatorError::Scene)?;
        // A real SDH moves all seven axes, whatever a pinch uses: the emulated hand simulates
        // every servo even where the scene's own cell fuses the idle joints, at no less than
        // 120 Hz (`emulated_hand_settings`).
        let rate_hz = config.scene.controller.rate_hz;
        let settings = &emulated_hand_settings(plugin.settings(), rate_hz);
        let model = Arc::new(plugin.model().clone());
        let pregrasp = config.scene.pregrasp();
        let world = SimWorld::build(&model, settings, rate_hz, &pregrasp, None);
        let now = Instant::now();
        let mut hand = Hand {
            world,
            model,
            settings: settings.clone(),
            pregrasp,
            rate_hz,
            cal: config.pads,
            host_loads: false,
            power: [false; NUM_AXES],
            // At power-up the firmware runs the pose controller with its defaults: the
            // vendor's demos that set no controller (demo-simple-withtiming) move with them.
            controller: Controller::Pose,
            target_v: [POSE_DEFAULT_VELOCITY_DEG_S; NUM_AXES],
            target_a: [DEFAULT_ACCELERATION_DEG_S2; NUM_AXES],
            ref_v: [0.0; NUM_AXES],
            target_p: [0.0; NUM_AXES],
            pose_move: false,
            move_v: [0.0; NUM_AXES],
            stop_on_contact: false,
            grasp: None,
            press_n: [0.0; NUM_PADS],
            vp: 0,
            ilim: [0.5; NUM_AXES],
            ticks: 0,
            texels: TactileFrame::default(),
            faults: config.faults.clone(),
            commands: 0,
            stalled: false,
            last_command: now,
            connected: false,
            events: Vec::new(),
            start: now,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(config.seed),
            on_support: None,
            placements: 0,
        };
        hand.target_p = hand.positions_deg();
        let shared = Arc::new(Shared { hand: Mutex::new(hand), ticked: Condvar::new(), quit: AtomicBool::new(false), lockstep: config.lockstep });
        let (lh, lt, lw) = (
            listen(config.hand_port).map_err(|source| EmulatorError::Listen { port: "hand", number: config.hand_port, source })?,
            listen(config.tactile_port).map_err(|source| EmulatorError::Listen { port: "tactile", number: config.tactile_port, source })?,
            listen(config.world_port).map_err(|source| EmulatorError::Listen { port: "world", number: config.world_port, source })?,
        );
        let port = |l: &TcpListener| l.local_addr().map(|a| a.port()).unwrap_or(0);
        let (hand_port, tactile_port, world_port) = (port(&lh), port(&lt), port(&lw));
        let mut threads = Vec::new();
        let s = shared.clone();
        threads.push(std::thread::spawn(move || accept_loop(lh, s, serve_hand)));
        let s = shared.clone();
        threads.push(std::thread::spawn(move || accept_loop(lt, s, serve_tactile)));
        let s = shared.clone();
        threads.push(std::thread::spawn(move || accept_loop(lw, s, serve_world)));
        if !config.lockstep {
            let s = shared.clone();
            threads.push(std::thread::spawn(move || {
                let period = Duration::from_secs_f64(1.0 / rate_hz);
                let mut next = Instant::now() + period;
                while !s.quit.load(Ordering::Relaxed) {
                    let now = Instant::now();
                    if now < next {
                        std::thread::sleep(next - now);
                    }
                    next += period;
                    s.lock().step();
                    s.ticked.notify_all();
                }
            }));
        }
        Ok(Self { shared, hand_port, tactile_port, world_port, threads })
    }

    /// The current status.
    pub fn status(&self) -> Status {
        self.shared.lock().status()
    }

    /// Places an object.
    pub fn place(&self, obj: &PlaceObject) {
        self.shared.lock().place(obj);
    }

    /// What a camera over the support sees now: the placed object lying there, or the empty
    /// support (before the first `Place`, and after `Clear`).
    pub fn support_view(&self) -> Option<SupportView> {
        self.shared.lock().on_support
    }

    /// A handle that reads [`Emulator::support_view`] from another thread (a camera node).
    pub fn support_watch(&self) -> SupportWatch {
        SupportWatch(self.shared.clone())
    }

    /// Stops every thread.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.quit.store(true, Ordering::Relaxed);
        self.shared.ticked.notify_all();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }

    /// Runs until the process is killed (the CLI).
    pub fn wait(self) {
        while !self.shared.quit.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>, serve: fn(TcpStream, Arc<Shared>)) {
    let mut workers: Vec<std::thread::JoinHandle<()>> = Vec::new();
    while !shared.quit.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let _ = stream.set_nonblocking(false);
                let _ = stream.set_nodelay(true);
                let _ = stream.set_read_timeout(Some(Duration::from_millis(20)));
                let s = shared.clone();
                workers.push(std::thread::spawn(move || serve(stream, s)));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
        workers.retain(|w| !w.is_finished());
    }
    for w in workers {
        let _ = w.join();
    }
}

fn read_some(stream: &mut TcpStream, buf: &mut [u8]) -> Option<usize> {
    match stream.read(buf) {
        Ok(0) => None,
        Ok(n) => Some(n),
        Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted) => Some(0),
        Err(_) => None,
    }
}

/// An emulator of the courgette cell in lockstep on free ports, for the ports' unit tests
/// (requests go straight to each port's handler; the wire itself is the integration tests').
#[cfg(test)]
pub(crate) fn test_emulator() -> Emulator {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/courgette_sim.ron");
    let (scene, _) = liftcell_study::load_scene_unprobed(&path).unwrap();
    let config = EmulatorConfig {
        scene: Arc::new(scene),
        pads: PadCalibration::DSA,
        hand_port: 0,
        tactile_port: 0,
        world_port: 0,
        lockstep: true,
        faults: Faults::default(),
        seed: 1,
    };
    Emulator::start(config).unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_emulated_hand_steps_at_no_less_than_120_hz_with_every_joint() {
        let cell = SimSettings { physics_hz: 60.0, solver_iterations: 16, lock_idle_joints: true, ..SimSettings::default() };
        let s = emulated_hand_settings(&cell, 30.0);
        assert_eq!((s.physics_hz, s.solver_iterations, s.lock_idle_joints), (120.0, 8, false));
        assert_eq!(s.free_solver_iterations, cell.free_solver_iterations.min(8));
        // A finer scene is kept as it is; a control rate that 120 does not divide rounds up.
        let fine = SimSettings { physics_hz: 240.0, solver_iterations: 16, ..SimSettings::default() };
        assert_eq!(emulated_hand_settings(&fine, 30.0).physics_hz, 240.0);
        assert_eq!(emulated_hand_settings(&SimSettings { physics_hz: 50.0, ..cell }, 25.0).physics_hz, 125.0);
    }
}
