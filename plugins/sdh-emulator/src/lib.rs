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

impl Hand {
    fn event(&mut self, what: impl Into<String>) {
        let t = self.start.elapsed().as_secs_f64();
        self.events.push((t, what.into()));
        if self.events.len() > 1000 {
            self.events.remove(0);
        }
    }

    fn positions_deg(&self) -> [f64; NUM_AXES] {
        thesis_rad_to_firmware_deg(&self.world.joint_state().0)
    }

    /// Measured velocities; an unpowered axis rests (the SDH's gears are self-locking), so
    /// it reads 0 rather than the simulation's residual joint motion.
    fn velocities_deg(&self) -> [f64; NUM_AXES] {
        let v = thesis_rad_to_firmware_deg(&self.world.joint_state().1);
        std::array::from_fn(|a| if self.power[a] { v[a] } else { 0.0 })
    }

    fn states(&self) -> [f64; NUM_AXES] {
        std::array::from_fn(|a| {
            let s = if !self.power[a] {
                AxisState::Disabled
            } else if self.faults.blocked_axis == Some(a) {
                AxisState::CwBlocked
            } else if self.pose_move {
                AxisState::Positioning
            } else if self.ref_v[a] != 0.0 {
                AxisState::SpeedMode
            } else {
                AxisState::Idle
            };
            f64::from(s.code())
        })
    }

    /// `m`, as the firmware does it: every axis is enabled, the move's duration is that of
    /// the axis that takes longest at its commanded velocity (`v`), and every other axis is
    /// slowed so all begin and end together. Returns the duration, s, or an error: an axis
    /// asked to move at 0 °/s would never arrive (not in the vendor's documents; refused
    /// here with a range error rather than run at a made-up speed).
    fn begin_move(&mut self) -> Result<f64, ErrorCode> {
        let v = self.target_v;
        let t = self.plan_move(&v)?;
        if !self.power.iter().all(|&p| p) {
            self.event("m: enabling all axes");
        }
        self.power = [true; NUM_AXES];
        Ok(t)
    }

    /// Starts a coordinated move from the measured angles to `target_p`, each axis at most at
    /// its speed in `v_deg_s`, all ending together. Returns its duration, s.
    fn plan_move(&mut self, v_deg_s: &[f64; NUM_AXES]) -> Result<f64, ErrorCode> {
        if self.faults.over_temperature {
            return Err(ErrorCode::OVER_TEMPERATURE);
        }
        let q = self.positions_deg();
        let mut t: f64 = 0.0;
        for a in 0..NUM_AXES {
            let d = (self.target_p[a] - q[a]).abs();
            if d < 1e-6 {
                continue;
            }
            let v = v_deg_s[a].abs();
            if v < 1e-9 {
                return Err(ErrorCode::RANGE);
            }
            t = t.max(d / v);
        }
        self.move_v = std::array::from_fn(|a| if t > 0.0 { (self.target_p[a] - q[a]).abs() / t } else { 0.0 });
        self.pose_move = t > 0.0;
        self.stop_on_contact = false;
        Ok(t)
    }

    /// `selgrip=N`: every axis on, a move to grasp N's open posture, then the base rotation
    /// (axis 0) off: its self-locking gear holds it while the fingers grip. Returns the move's
    /// duration, s; the caller answers once it has ended.
    fn select_grasp(&mut self, n: usize) -> Result<f64, ErrorCode> {
        let grasp = GRASPS.get(n).ok_or(ErrorCode::RANGE)?;
        self.target_p = grasp.open;
        let t = self.plan_move(&[SELGRIP_VELOCITY_DEG_S; NUM_AXES])?;
        self.power = [true; NUM_AXES];
        self.grasp = Some(n);
        self.event(format!("selgrip {} ({})", n, grasp.name));
        Ok(t)
    }

    /// `grip=close,velocity`: the finger axes on, a move of the fingers to the selected
    /// grasp's posture at `close` (0 open … 1 closed, interpolated axis by axis), the fastest
    /// axis at `velocity` °/s, each finger stopping where one of its pads first touches.
    fn grip(&mut self, close: f64, velocity: f64) -> Result<f64, ErrorCode> {
        // Before any selgrip the centrical grasp is selected.
        let n = self.grasp.unwrap_or(0);
        if !(close.is_finite() && (0.0..=1.0).contains(&close) && velocity.is_finite() && velocity > 0.0 && velocity <= GRIP_MAX_VELOCITY_DEG_S) {
            return Err(ErrorCode::RANGE);
        }
        let g = GRASPS[n];
        let q = self.positions_deg();
        // The base rotation stays where selgrip put it.
        self.target_p = std::array::from_fn(|a| if a == 0 { q[0] } else { g.open[a] + close * (g.closed[a] - g.open[a]) });
        let t = self.plan_move(&[velocity; NUM_AXES])?;
        self.stop_on_contact = true;
        for p in &mut self.power[1..] {
            *p = true;
        }
        self.event(format!("grip {close:.2} at {velocity:.1} deg/s"));
        Ok(t)
    }

    /// Ends a pose move (reached, stopped, powered off): nothing of it is left to run later,
    /// and no reference velocity of it stays behind.
    fn end_move(&mut self) {
        self.cancel_move();
        self.ref_v = [0.0; NUM_AXES];
    }

    /// `con=N`: a new controller type with its default targets, as the vendor library
    /// documents for firmware ≥ 0.0.2.7: the pose controller 40 °/s, 100 °/s² and target
    /// angles 0°; the velocity controllers 0 °/s (and 100 °/s² with acceleration). A running
    /// move ends.
    fn set_controller(&mut self, c: Controller) {
        self.end_move();
        self.controller = c;
        match c {
            Controller::Pose => {
                self.target_v = [POSE_DEFAULT_VELOCITY_DEG_S; NUM_AXES];
                self.target_a = [DEFAULT_ACCELERATION_DEG_S2; NUM_AXES];
                self.target_p = [0.0; NUM_AXES];
            }
            Controller::Velocity => self.target_v = [0.0; NUM_AXES],
            Controller::VelocityAcceleration => {
                self.target_v = [0.0; NUM_AXES];
                self.target_a = [DEFAULT_ACCELERATION_DEG_S2; NUM_AXES];
            }
        }
        self.event(format!("controller {c:?}"));
    }

    /// `stop`: "stop movement of all axes but keep controllers on" (the vendor library's
    /// words). The axes stay powered and every move ends. Under the pose controller the target
    /// velocities are the speed of the next `m`, so they stay as set: the vendor's demo
    /// `demo-simple2` sets them once, stops a move half-way and moves again without setting
    /// them anew. Under the velocity controllers the target velocities *are* the motion, so a
    /// stop sets them to zero (with acceleration limits the axes brake at those limits).
    fn stop(&mut self) {
        self.cancel_move();
        if self.controller == Controller::Pose {
            self.ref_v = [0.0; NUM_AXES];
        } else {
            self.target_v = [0.0; NUM_AXES];
        }
        self.event("stop");
    }

    /// Drops a pose move without touching the reference velocity (a velocity command takes
    /// over from the current motion).
    fn cancel_move(&mut self) {
        self.pose_move = false;
        self.stop_on_contact = false;
        self.move_v = [0.0; NUM_AXES];
    }

    fn place(&mut self, obj: &PlaceObject) {
        self.world = SimWorld::build(&self.model, &self.settings, self.rate_hz, &self.pregrasp, Some(&obj.sample()));
        // Its own stream per placement: the camera's view never moves the physics' noise.
        let mut view_rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0x5EE_0000 + self.placements);
        self.placements += 1;
        use rand::Rng;
        self.on_support = Some(SupportView {
            shape: obj.shape,
            x_m: view_rng.random_range(-0.03..0.03),
            y_m: view_rng.random_range(-0.03..0.03),
            yaw_rad: view_rng.random_range(-std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2),
        });
        self.host_loads = false;
        self.press_n = [0.0; NUM_PADS];
        self.ref_v = [0.0; NUM_AXES];
        self.target_v = [0.0; NUM_AXES];
        self.event(format!("placed {} ({:.3} kg)", obj.food, obj.mass_kg));
    }

    /// One control tick of physics.
    fn step(&mut self) {
        let dt = 1.0 / self.rate_hz;
        let q = self.positions_deg();
        let mut v_fw = [0.0; NUM_AXES];
        for a in 0..NUM_AXES {
            let target = if self.pose_move {
                let err = self.target_p[a] - q[a];
                (err / dt).clamp(-self.move_v[a], self.move_v[a])
            } else if self.controller == Controller::Pose {
                // The pose controller moves only on `m`: `v` is the speed of the next move.
                0.0
            } else {
                self.target_v[a]
            };
            self.ref_v[a] = if self.controller == Controller::VelocityAcceleration {
                let step = self.target_a[a].abs() * dt;
                self.ref_v[a] + (target - self.ref_v[a]).clamp(-step, step)
            } else {
                target
            };
            let blocked = self.faults.blocked_axis == Some(a);
            v_fw[a] = if self.power[a] && !blocked { self.ref_v[a] } else { 0.0 };
        }
        if self.pose_move && (0..NUM_AXES).all(|a| (self.target_p[a] - q[a]).abs() < 0.5) {
            // Arrived (this tick still carries the last bit of the move).
            self.cancel_move();
        }
        let v_thesis = firmware_deg_to_thesis_rad(&v_fw);
        let cmd: [JointMode; NUM_JOINTS] = std::array::from_fn(|j| JointMode::Velocity { velocity_rad_s: v_thesis[j], acceleration_rad_s2: None });
        self.world.command(&cmd);
        self.world.step_tick();
        self.world.read_texels(&self.cal, &mut self.texels.pads);
        self.apply_presses();
        if self.pose_move && self.stop_on_contact {
            // A gripping finger stops where it touches: its target becomes where it is.
            let q = self.positions_deg();
            for f in 0..3 {
                if self.cal.in_contact(&self.texels.pads[2 * f]) || self.cal.in_contact(&self.texels.pads[2 * f + 1]) {
                    for a in [1 + 2 * f, 2 + 2 * f] {
                        self.target_p[a] = q[a];
                    }
                }
            }
        }
        // Without a host that says when (WorldRequest::Load), the support is taken away once
        // both fingertips hold the object.
        let touching = |p: usize| self.cal.in_contact(&self.texels.pads[p]);
        if !self.host_loads && touching(pad_index(Finger::F1, PadPart::Distal)) && touching(pad_index(Finger::F3, PadPart::Distal)) {
            self.world.set_gravity(true);
        }
        self.ticks += 1;
    }

    /// Adds each pressing fingertip to its pad's texels: a disc of `PRESS_DIAMETER_MM` in
    /// the pad's middle, the force spread over the texels whose centres lie inside it.
    fn apply_presses(&mut self) {
        for (p, &force) in self.press_n.iter().enumerate() {
            if force <= 0.0 {
                continue;
            }
            let (nx, ny) = pad_cells(p);
            let (w, h) = (self.cal.texel_width_mm, self.cal.texel_height_mm);
            let r = liftcell_sdh::world::PRESS_DIAMETER_MM / 2.0;
            let inside = |x: usize, y: usize| {
                let dx = (x as f64 + 0.5 - nx as f64 / 2.0) * w;
                let dy = (y as f64 + 0.5 - ny as f64 / 2.0) * h;
                dx * dx + dy * dy <= r * r
            };
            let n = (0..ny).flat_map(|y| (0..nx).map(move |x| (x, y))).filter(|&(x, y)| inside(x, y)).count().max(1);
            let raw = self.cal.force_to_raw(force / n as f64);
            let pad = &mut self.texels.pads[p];
            for y in 0..ny {
                for x in 0..nx {
                    if inside(x, y) {
                        let t = &mut pad[y * nx + x];
                        *t = t.saturating_add(raw).min(dsa_wire::TEXEL_MAX);
                    }
                }
            }
        }
    }

    fn timestamp_ms(&self) -> u32 {
        (self.ticks as f64 * 1000.0 / self.rate_hz).round() as u32
    }

    fn frame(&self) -> FullFrame {
        FullFrame { timestamp_ms: self.timestamp_ms(), pads: self.texels.pads.clone() }
    }

    /// The host's connection closed: every move ends and every axis is powered off. Under
    /// the velocity controllers the target velocities are the motion, so they become zero
    /// (a later power-on does not move); under the pose controller they are the speed of the
    /// next `m` and stay, as on `stop`.
    fn disconnect(&mut self) {
        self.power = [false; NUM_AXES];
        self.end_move();
        if self.controller != Controller::Pose {
            self.target_v = [0.0; NUM_AXES];
        }
        self.connected = false;
        self.event("connection closed: motion stopped, power off");
    }

    fn status(&self) -> Status {
        Status {
            ticks: self.ticks,
            power: self.power,
            target_velocity_deg_s: self.target_v,
            position_deg: self.positions_deg(),
            connected: self.connected,
            since_last_command_ms: self.last_command.elapsed().as_millis() as u64,
            events: self.events.clone(),
            pad_force_n: std::array::from_fn(|p| self.world.pad_force_n(p)),
        }
    }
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

fn listen(port: u16) -> std::io::Result<TcpListener> {
    let l = TcpListener::bind(("127.0.0.1", port))?;
    l.set_nonblocking(true)?;
    Ok(l)
}

impl Emulator {
    /// Starts the emulator's threads.
    pub fn start(config: EmulatorConfig) -> Result<Self, String> {
        // The emulator's physics is the simulation's: its scene must select `Sim((…))`.
        let plugin =
            <liftcell_sim_rapier::SimRapierPlugin as liftcell_core::backend::Backend>::from_scene(&config.scene).map_err(|e| format!("emulator scene: {e}"))?;
        // A real SDH moves all seven axes, whatever a pinch uses: the emulated hand simulates
        // every servo even where the scene's own cell fuses the idle joints.
        let settings = &SimSettings { lock_idle_joints: false, ..plugin.settings().clone() };
        let model = Arc::new(plugin.model().clone());
        let pregrasp = config.scene.pregrasp();
        let rate_hz = config.scene.controller.rate_hz;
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
            listen(config.hand_port).map_err(|e| format!("hand port {}: {e}", config.hand_port))?,
            listen(config.tactile_port).map_err(|e| format!("tactile port {}: {e}", config.tactile_port))?,
            listen(config.world_port).map_err(|e| format!("world port {}: {e}", config.world_port))?,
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

// ------------------------------------------------------------------ hand port

enum Reply {
    Bytes(Vec<u8>),
    Close,
}

fn serve_hand(mut stream: TcpStream, shared: Arc<Shared>) {
    {
        let mut h = shared.lock();
        h.connected = true;
        h.stalled = false;
        h.commands = 0;
        h.event("host connected");
    }
    let mut lines = LineBuffer::default();
    let mut buf = [0u8; 1024];
    'conn: while !shared.quit.load(Ordering::Relaxed) {
        let Some(n) = read_some(&mut stream, &mut buf) else { break };
        lines.push(&buf[..n]);
        loop {
            let pending = lines.pending();
            if pending.is_empty() {
                break;
            }
            let reply = if pending[0] >= 0x80 {
                match BinaryRequest::decode(pending, false) {
                    Ok(Some((req, used))) => {
                        lines.take(used);
                        handle_binary(&shared, &req)
                    }
                    Ok(None) => break,
                    Err(_) => {
                        // Unknown code or bad length: drop the byte and answer nothing, as a
                        // confused controller would; the host re-synchronises.
                        lines.take(1);
                        continue;
                    }
                }
            } else {
                match lines.next_line() {
                    Some(line) => handle_ascii(&shared, line.trim()),
                    None => break,
                }
            };
            match reply {
                Reply::Close => break 'conn,
                Reply::Bytes(b) if b.is_empty() => {}
                Reply::Bytes(mut b) => {
                    let (delay, drop_byte) = {
                        let mut h = shared.lock();
                        let p = h.faults.drop_byte_probability;
                        let drop = p > 0.0 && h.rng.random::<f64>() < p;
                        let at = if drop { Some(h.rng.random_range(0..b.len())) } else { None };
                        (h.faults.delay_ms, at)
                    };
                    if let Some(i) = drop_byte {
                        b.remove(i);
                    }
                    if delay > 0 {
                        std::thread::sleep(Duration::from_millis(delay));
                    }
                    if stream.write_all(&b).is_err() {
                        break 'conn;
                    }
                }
            }
        }
    }
    let _ = stream.shutdown(std::net::Shutdown::Both);
    shared.lock().disconnect();
    shared.ticked.notify_all();
}

/// Bookkeeping of every command: counts, stall and disconnect faults. `Err` = close now.
fn count_command(shared: &Shared) -> Result<(), ()> {
    let stall = {
        let mut h = shared.lock();
        h.commands += 1;
        h.last_command = Instant::now();
        if h.faults.disconnect_after.is_some_and(|n| h.commands > n) {
            h.event("fault: disconnect");
            return Err(());
        }
        let stall = h.faults.stall_after.is_some_and(|n| h.commands > n) && !h.stalled;
        if stall {
            h.stalled = true;
            h.event("fault: stall");
        }
        stall.then_some(h.faults.stall_ms)
    };
    if let Some(ms) = stall {
        std::thread::sleep(Duration::from_millis(ms));
    }
    Ok(())
}

fn is_motion(name: &str) -> bool {
    matches!(name, "v" | "p" | "m" | "a" | "tpap" | "tvav")
}

/// Applies a set command to the hand; returns the echoed values or an error code.
fn apply_set(shared: &Shared, name: &str, values: &[f64; NUM_AXES]) -> Result<[f64; NUM_AXES], ErrorCode> {
    let mut step = false;
    let out = {
        let mut h = shared.lock();
        if h.faults.over_temperature && is_motion(name) {
            return Err(ErrorCode::OVER_TEMPERATURE);
        }
        if values.iter().any(|v| !v.is_finite()) {
            return Err(ErrorCode::INVALID_PARAMETER);
        }
        match name {
            "v" | "tvav" => {
                for a in 0..NUM_AXES {
                    if values[a].abs() > VLIM[a] + 1e-6 {
                        return Err(ErrorCode::RANGE);
                    }
                }
                h.target_v = *values;
                // In velocity modes a velocity command is the motion (and ends a pose move);
                // under the pose controller it is only the speed of the next `m`.
                // In lockstep the motion command advances the physics one tick: `v` under the
                // velocity controllers, `m` under the pose controller.
                if h.controller != Controller::Pose {
                    h.cancel_move();
                    step = shared.lockstep;
                }
                if name == "tvav" { h.velocities_deg() } else { h.target_v }
            }
            "a" => {
                for a in 0..NUM_AXES {
                    if values[a].abs() > ALIM[a] + 1e-6 {
                        return Err(ErrorCode::RANGE);
                    }
                }
                h.target_a = *values;
                *values
            }
            "p" | "tpap" => {
                for a in 0..NUM_AXES {
                    let (lo, hi) = ANGLE_LIMITS_DEG[a];
                    if values[a] < lo - 1e-6 || values[a] > hi + 1e-6 {
                        return Err(ErrorCode::RANGE);
                    }
                }
                // Targets only: the move starts with `m` (tpap answers the actual angles).
                h.target_p = *values;
                if name == "tpap" { h.positions_deg() } else { *values }
            }
            "power" => {
                let on = values.map(|v| v != 0.0);
                if on != h.power {
                    let what = if on.iter().all(|&x| x) {
                        "power on".to_owned()
                    } else if on.iter().all(|&x| !x) {
                        "power off".to_owned()
                    } else {
                        format!("power {on:?}")
                    };
                    h.event(what);
                }
                h.power = on;
                if !on.iter().all(|&x| x) {
                    // A move cut by a power-off is over: a later power-on must not run it.
                    h.end_move();
                }
                if !on.iter().any(|&x| x) {
                    h.target_v = [0.0; NUM_AXES];
                }
                values.map(|v| if v != 0.0 { 1.0 } else { 0.0 })
            }
            "ilim" | "igrip" | "ihold" => {
                if values.iter().any(|v| !(0.0..=1.0).contains(v)) {
                    return Err(ErrorCode::RANGE);
                }
                h.ilim = *values;
                *values
            }
            _ => return Err(ErrorCode::UNKNOWN_COMMAND),
        }
    };
    if step {
        let v_zero = out.iter().all(|&v| v == 0.0);
        {
            let mut h = shared.lock();
            h.step();
            if v_zero && h.events.last().is_none_or(|e| e.1 != "velocity zero") {
                h.event("velocity zero");
            }
        }
        shared.ticked.notify_all();
    } else if name == "v" && out.iter().all(|&v| v == 0.0) {
        let mut h = shared.lock();
        if h.events.last().is_none_or(|e| e.1 != "velocity zero") {
            h.event("velocity zero");
        }
    }
    Ok(out)
}

/// Waits for the running pose move to end, as the firmware does before it answers `selgrip`
/// and `grip` (the vendor library calls them sequential whatever its caller asks). In
/// lockstep this thread runs the physics itself, tick by tick. E6 (timeout) after
/// `GRIP_TIMEOUT`, and the move is dropped.
fn wait_move(shared: &Shared) -> Result<(), ErrorCode> {
    let deadline = Instant::now() + GRIP_TIMEOUT;
    let mut h = shared.lock();
    while h.pose_move {
        if shared.quit.load(Ordering::Relaxed) || Instant::now() > deadline {
            h.end_move();
            h.event("blocking move: timeout");
            return Err(ErrorCode::TIMEOUT);
        }
        if shared.lockstep {
            h.step();
            shared.ticked.notify_all();
        } else {
            h = shared.ticked.wait_timeout(h, Duration::from_millis(100)).map(|(g, _)| g).unwrap_or_else(|p| p.into_inner().0);
        }
    }
    Ok(())
}

/// In lockstep, a pose move (`m`) of the pose controller advances the physics one tick, as
/// a velocity command does for the velocity controllers.
fn lockstep_move(shared: &Shared) {
    if shared.lockstep {
        shared.lock().step();
        shared.ticked.notify_all();
    }
}

fn get_values(h: &Hand, name: &str) -> Option<[f64; NUM_AXES]> {
    Some(match name {
        "pos" => h.positions_deg(),
        "vel" => h.velocities_deg(),
        "rvel" => h.ref_v,
        "state" => h.states(),
        "p" => h.target_p,
        "v" => h.target_v,
        "a" => h.target_a,
        "power" => h.power.map(|p| if p { 1.0 } else { 0.0 }),
        "ilim" | "igrip" | "ihold" => h.ilim,
        "vlim" => VLIM,
        "alim" => ALIM,
        "p_min" => ANGLE_LIMITS_DEG.map(|l| l.0),
        "p_max" => ANGLE_LIMITS_DEG.map(|l| l.1),
        _ => return None,
    })
}

fn format_values(name: &str, v: &[f64]) -> String {
    let list: Vec<String> = v.iter().map(|x| format!("{x:.3}")).collect();
    format!("{}={}\r\n", name.to_ascii_uppercase(), list.join(","))
}

fn handle_ascii(shared: &Shared, line: &str) -> Reply {
    if line.is_empty() {
        return Reply::Bytes(Vec::new());
    }
    if count_command(shared).is_err() {
        return Reply::Close;
    }
    let err = |c: ErrorCode| Reply::Bytes(format!("E{}\r\n", c.0).into_bytes());
    let text = |s: String| Reply::Bytes(s.into_bytes());
    let (head, body) = match line.split_once('=') {
        Some((h, b)) => (h.trim(), Some(b.trim())),
        None => (line, None),
    };
    let (name, axis) = match head.split_once('(') {
        Some((n, rest)) => match rest.strip_suffix(')').and_then(|i| i.trim().parse::<usize>().ok()) {
            Some(i) if i < NUM_AXES => (n.trim().to_ascii_lowercase(), Some(i)),
            Some(_) => return err(ErrorCode::INDEX_OUT_OF_BOUNDS),
            None => return err(ErrorCode::COMMAND_FORMAT),
        },
        None => (head.to_ascii_lowercase(), None),
    };
    match (name.as_str(), body) {
        ("ver", None) => text(format!("VER={FIRMWARE}\r\n")),
        ("ver_date", None) => text("VER_DATE=emulated\r\n".into()),
        ("id" | "sn", None) => text(format!("{}=4242\r\n", name.to_ascii_uppercase())),
        ("numaxis", None) => text("NUMAXIS=7\r\n".into()),
        ("temp", None) => {
            let t = if shared.lock().faults.over_temperature { 75.0 } else { 38.0 };
            text(format_values("temp", &[t; 9]))
        }
        ("con", None) => text(format!("CON={}\r\n", shared.lock().controller as u8)),
        ("con", Some(b)) => match b.parse::<u8>() {
            Ok(c) if let Some(con) = Controller::from_code(c) => {
                shared.lock().set_controller(con);
                text(format!("CON={c}\r\n"))
            }
            Ok(_) => err(ErrorCode::RANGE),
            Err(_) => err(ErrorCode::COMMAND_FORMAT),
        },
        ("vp", Some(b)) => match b.parse::<u8>() {
            Ok(v @ 0..=1) => {
                shared.lock().vp = v;
                text(format!("VP={v}\r\n"))
            }
            _ => err(ErrorCode::RANGE),
        },
        ("m", None) => {
            let t = match shared.lock().begin_move() {
                Ok(t) => t,
                Err(c) => return err(c),
            };
            lockstep_move(shared);
            text(format!("M={t:.2}s\r\n"))
        }
        ("selgrip", Some(b)) => {
            let Ok(n) = b.parse::<usize>() else { return err(ErrorCode::COMMAND_FORMAT) };
            let started = shared.lock().select_grasp(n);
            match started.and_then(|t| wait_move(shared).map(|()| t)) {
                Ok(t) => {
                    let mut h = shared.lock();
                    // The grasp's base rotation is set: its gear holds it, its motor is off.
                    h.power[0] = false;
                    h.event("selgrip done: axis 0 off");
                    text(format!("SELGRIP={t:.2},{n}\r\n"))
                }
                Err(c) => err(c),
            }
        }
        ("grip", Some(b)) => {
            let parsed: Result<Vec<f64>, _> = b.split(',').map(|x| x.trim().parse::<f64>()).collect();
            let (close, velocity) = match parsed.as_deref() {
                Ok([c, v]) => (*c, *v),
                Ok([_]) => return err(ErrorCode::NOT_ENOUGH_PARAMETERS),
                _ => return err(ErrorCode::COMMAND_FORMAT),
            };
            let started = shared.lock().grip(close, velocity);
            match started.and_then(|t| wait_move(shared).map(|()| t)) {
                Ok(t) => text(format!("GRIP={t:.2},{close}\r\n")),
                Err(c) => err(c),
            }
        }
        ("stop", None) => {
            shared.lock().stop();
            text("STOP\r\n".into())
        }
        ("vp", None) => text(format!("VP={}\r\n", shared.lock().vp)),
        ("soc", None) => text("SOC=emulated\r\n".into()),
        ("soc_date", None) => text("SOC_DATE=emulated\r\n".into()),
        (n, None) => match get_values(&shared.lock(), n) {
            Some(v) => match axis {
                Some(i) => text(format!("{}({i})={:.3}\r\n", n.to_ascii_uppercase(), v[i])),
                None => text(format_values(n, &v)),
            },
            None => err(ErrorCode::UNKNOWN_COMMAND),
        },
        (n, Some(b)) => {
            let parsed: Result<Vec<f64>, _> = b.split(',').map(|x| x.trim().parse::<f64>()).collect();
            let Ok(vals) = parsed else { return err(ErrorCode::COMMAND_FORMAT) };
            let mut all = match get_values(&shared.lock(), n) {
                Some(v) => v,
                None => return err(ErrorCode::UNKNOWN_COMMAND),
            };
            match (axis, vals.len()) {
                (Some(i), 1) => all[i] = vals[0],
                (None, NUM_AXES) => all.copy_from_slice(&vals),
                (None, k) if k < NUM_AXES => return err(ErrorCode::NOT_ENOUGH_PARAMETERS),
                _ => return err(ErrorCode::COMMAND_FORMAT),
            }
            match apply_set(shared, n, &all) {
                Ok(v) => match axis {
                    Some(i) => text(format!("{}({i})={:.3}\r\n", n.to_ascii_uppercase(), v[i])),
                    None => text(format_values(n, &v)),
                },
                Err(c) => err(c),
            }
        }
    }
}

fn handle_binary(shared: &Shared, req: &BinaryRequest) -> Reply {
    if count_command(shared).is_err() {
        return Reply::Close;
    }
    let name = code::name(req.code).unwrap_or("");
    let respond = |status: ErrorCode, values: [f64; NUM_AXES]| {
        Reply::Bytes(BinaryResponse { code: req.code, n_valid: NUM_AXES as u8, status, values: values.map(|v| v as f32) }.encode(false))
    };
    match (req.code, req.values) {
        (code::M, _) => {
            let t = match shared.lock().begin_move() {
                Ok(t) => t,
                Err(c) => return respond(c, [0.0; NUM_AXES]),
            };
            lockstep_move(shared);
            respond(ErrorCode::SUCCESS, [t; NUM_AXES])
        }
        (code::STOP, _) => {
            shared.lock().stop();
            respond(ErrorCode::SUCCESS, [0.0; NUM_AXES])
        }
        (code::CON, Some(v)) => {
            let c = v[0].round();
            let Some(con) = (0.0..=2.0).contains(&c).then(|| Controller::from_code(c as u8)).flatten() else {
                return respond(ErrorCode::RANGE, [0.0; NUM_AXES]);
            };
            shared.lock().set_controller(con);
            respond(ErrorCode::SUCCESS, [f64::from(c); NUM_AXES])
        }
        (code::VP, Some(_)) => respond(ErrorCode::SUCCESS, [0.0; NUM_AXES]),
        (_, Some(v)) => {
            let vals = v.map(f64::from);
            match apply_set(shared, name, &vals) {
                Ok(out) => respond(ErrorCode::SUCCESS, out),
                Err(c) => respond(c, [0.0; NUM_AXES]),
            }
        }
        (_, None) => match get_values(&shared.lock(), name) {
            Some(v) => respond(ErrorCode::SUCCESS, v),
            None => respond(ErrorCode::UNKNOWN_COMMAND, [0.0; NUM_AXES]),
        },
    }
}

// ------------------------------------------------------------------ tactile port

fn matrix_info(m: usize, cal: &PadCalibration) -> MatrixInfo {
    let (x, y) = pad_cells(m);
    MatrixInfo {
        error: 0,
        texel_width_mm: cal.texel_width_mm as f32,
        texel_height_mm: cal.texel_height_mm as f32,
        cells_x: x as u16,
        cells_y: y as u16,
        uid: [0x4C, 0x43, 0, 0, 0, m as u8],
        hw_revision: 1,
        centre: [0.0; 3],
        theta: [0.0; 3],
        full_scale: f32::from(dsa_wire::TEXEL_MAX),
        features: 0,
    }
}

fn serve_tactile(mut stream: TcpStream, shared: Arc<Shared>) {
    // Requests are rare once frames are pushed: poll for them without blocking (a socket read
    // timeout is rounded up to the kernel's tick, 4 ms here, which in lockstep delayed every
    // frame by that much), then push; the waits are on the tick condvar or a short sleep.
    if stream.set_nonblocking(true).is_err() {
        return;
    }
    // What the controller prints after power-up; the host's decoder must skip it.
    let _ = write_nonblocking(&mut stream, b"\x1b[5n\x1b[5n\x1b[5n");
    let mut decoder = FrameDecoder::default();
    let mut buf = [0u8; 1024];
    let (mut acquiring, mut rle, mut rate) = (false, true, 0u16);
    let mut pusher = Pusher { last_sent_tick: u64::MAX, next_push: Instant::now() };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    while !shared.quit.load(Ordering::Relaxed) {
        let Some(n) = read_some(&mut stream, &mut buf) else { break };
        decoder.push(&buf[..n]);
        while let Some(p) = decoder.next_packet() {
            let reply = match p.id {
                id::CONFIGURE_ACQUISITION => {
                    let f = p.payload.first().copied().unwrap_or(0);
                    rate = p.payload.get(1..3).map_or(0, |r| u16::from_le_bytes([r[0], r[1]]));
                    rle = f & dsa_wire::flags::RLE != 0;
                    acquiring = f & dsa_wire::flags::ACQUIRE != 0;
                    let single = acquiring && (rate == 0 || f & dsa_wire::flags::SINGLE_SHOT != 0);
                    let ack = Packet::new(id::CONFIGURE_ACQUISITION, vec![0, 0]).encode();
                    if write_nonblocking(&mut stream, &ack).is_err() {
                        return;
                    }
                    if single {
                        acquiring = false;
                        let frame = shared.lock().frame();
                        if write_nonblocking(&mut stream, &Packet::new(id::FULL_FRAME, frame.encode(rle)).encode()).is_err() {
                            return;
                        }
                    }
                    None
                }
                _ => tactile_reply(&p, &shared.lock().cal),
            };
            if let Some(r) = reply
                && write_nonblocking(&mut stream, &r.encode()).is_err()
            {
                return;
            }
        }
        if !acquiring || rate == 0 {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        }
        let Some(frame) = pusher.next_frame(&shared) else { continue };
        let mut bytes = Packet::new(id::FULL_FRAME, frame.encode(rle)).encode();
        let p = shared.lock().faults.corrupt_crc_probability;
        if p > 0.0 && rng.random::<f64>() < p {
            let last = bytes.len() - 1;
            bytes[last] ^= 0x5A;
        }
        if write_nonblocking(&mut stream, &bytes).is_err() {
            return;
        }
    }
}

/// The DSACON32m's answer to a request that changes no acquisition state: the info packets,
/// loop-back, sensitivity and threshold, and an error for an unknown id.
fn tactile_reply(p: &Packet, cal: &PadCalibration) -> Option<Packet> {
    match p.id {
        id::CONTROLLER_INFO => Some(Packet::new(
            id::CONTROLLER_INFO,
            ControllerInfo {
                error: 0,
                serial: 4242,
                hw_version: 1,
                sw_version: 0x0302,
                status: 0,
                features: 1,
                senscon: 2,
                interface: 1,
                can_baud: 1_000_000,
                can_id: 0x2A,
            }
            .encode(),
        )),
        id::SENSOR_INFO => Some(Packet::new(
            id::SENSOR_INFO,
            SensorInfo { error: 0, matrices: NUM_PADS as u16, generated_by: 0, hw_revision: 1, serial: 4242, features: 0 }.encode(),
        )),
        id::MATRIX_INFO => match p.payload.first().map(|&m| usize::from(m)) {
            Some(m) if m < NUM_PADS => Some(Packet::new(id::MATRIX_INFO, matrix_info(m, cal).encode())),
            _ => Some(Packet::new(id::MATRIX_INFO, {
                let mut e = vec![0u8; 52];
                e[0] = 1;
                e
            })),
        },
        id::LOOP => Some(Packet::new(id::LOOP, p.payload.clone())),
        // Sensitivity and threshold, as the vendor library sends and reads them:
        // set = [flags, matrix, f32 | u16] answered by an error code; get = [matrix]
        // answered by error u16, flags u8, current f32, factory f32 (11 bytes) or
        // error u16, threshold u16.
        id::SET_SENSITIVITY | id::SET_THRESHOLD => Some(Packet::new(p.id, {
            let ok = p.payload.len() >= if p.id == id::SET_SENSITIVITY { 6 } else { 4 } && usize::from(p.payload[1]) < NUM_PADS;
            // The same error word the matrix-info reply uses for a bad index.
            if ok { vec![0, 0] } else { vec![0x01, 0x00] }
        })),
        id::GET_SENSITIVITY => Some(Packet::new(
            id::GET_SENSITIVITY,
            match p.payload.first().map(|&m| usize::from(m)) {
                Some(m) if m < NUM_PADS => dsa_wire::SensitivityInfo { error: 0, flags: 0, current: 0.5, factory: 0.5 }.encode(),
                _ => dsa_wire::SensitivityInfo { error: 1, flags: 0, current: 0.0, factory: 0.0 }.encode(),
            },
        )),
        id::GET_THRESHOLD => Some(Packet::new(
            id::GET_THRESHOLD,
            match p.payload.first().map(|&m| usize::from(m)) {
                Some(m) if m < NUM_PADS => vec![0, 0, 10, 0],
                _ => vec![0x01, 0, 0, 0],
            },
        )),
        _ => Some(Packet::new(p.id, vec![0x01, 0x00])),
    }
}

/// When the next pushed frame is due.
struct Pusher {
    last_sent_tick: u64,
    next_push: Instant,
}

impl Pusher {
    /// The frame to push now, if one is due: in lockstep one per physics tick, else at the
    /// DSACON32m's push rate. Waits at most about a millisecond.
    fn next_frame(&mut self, shared: &Shared) -> Option<FullFrame> {
        if shared.lockstep {
            let h = shared.lock();
            let h = if h.ticks == self.last_sent_tick {
                shared.ticked.wait_timeout(h, Duration::from_millis(1)).map(|(g, _)| g).unwrap_or_else(|p| p.into_inner().0)
            } else {
                h
            };
            if h.ticks == self.last_sent_tick {
                return None;
            }
            self.last_sent_tick = h.ticks;
            Some(h.frame())
        } else {
            let now = Instant::now();
            if now < self.next_push {
                std::thread::sleep((self.next_push - now).min(Duration::from_millis(1)));
                return None;
            }
            // The DSACON32m reads any rate > 0 as "as fast as possible", about 30 frames
            // per second (the vendor library's documentation); the number is not a rate.
            self.next_push += Duration::from_secs_f64(1.0 / PUSH_FPS);
            Some(shared.lock().frame())
        }
    }
}

/// `write_all` on a non-blocking socket: waits out a full send buffer (a slow reader) for up
/// to two seconds before giving up on the connection.
fn write_nonblocking(stream: &mut TcpStream, mut bytes: &[u8]) -> std::io::Result<()> {
    let deadline = Instant::now() + Duration::from_secs(2);
    while !bytes.is_empty() {
        match stream.write(bytes) {
            Ok(0) => return Err(std::io::ErrorKind::WriteZero.into()),
            Ok(n) => bytes = &bytes[n..],
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted) => {
                if Instant::now() >= deadline {
                    return Err(std::io::ErrorKind::TimedOut.into());
                }
                std::thread::sleep(Duration::from_micros(100));
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

// ------------------------------------------------------------------ world port

fn serve_world(mut stream: TcpStream, shared: Arc<Shared>) {
    let mut pending: Vec<u8> = Vec::new();
    // Set while the rest of an over-long request is skipped up to its newline.
    let mut skipping = false;
    let mut buf = [0u8; 4096];
    while !shared.quit.load(Ordering::Relaxed) {
        let Some(n) = read_some(&mut stream, &mut buf) else { return };
        pending.extend_from_slice(&buf[..n]);
        let mut replies: Vec<serde_json::Value> = Vec::new();
        while let Some(end) = pending.iter().position(|&b| b == b'\n') {
            let raw: Vec<u8> = pending.drain(..=end).collect();
            if std::mem::take(&mut skipping) || raw.len() > MAX_WORLD_REQUEST {
                replies.push(serde_json::json!({ "ok": false, "error": format!("request longer than {MAX_WORLD_REQUEST} bytes") }));
                continue;
            }
            let line = String::from_utf8_lossy(&raw).trim().to_owned();
            if line.is_empty() {
                continue;
            }
            replies.push(match serde_json::from_str::<WorldRequest>(&line) {
                Ok(WorldRequest::Place(obj)) => {
                    let issues = obj.check();
                    if issues.is_empty() {
                        shared.lock().place(&obj);
                        serde_json::json!({ "ok": true })
                    } else {
                        issues_reply(&issues)
                    }
                }
                Ok(WorldRequest::Fault(f)) => {
                    let issues = f.check();
                    if issues.is_empty() {
                        let mut h = shared.lock();
                        h.event(format!("faults set: {f:?}"));
                        h.stalled = false;
                        h.faults = f;
                        serde_json::json!({ "ok": true })
                    } else {
                        issues_reply(&issues)
                    }
                }
                Ok(WorldRequest::Load { released }) => {
                    let mut h = shared.lock();
                    h.host_loads = true;
                    h.world.set_gravity(released);
                    h.event(format!("load {}", if released { "released" } else { "supported" }));
                    serde_json::json!({ "ok": true })
                }
                Ok(WorldRequest::Clear) => {
                    let mut h = shared.lock();
                    h.on_support = None;
                    h.event("support cleared");
                    serde_json::json!({ "ok": true })
                }
                Ok(WorldRequest::Press(press)) => {
                    let issues = press.check();
                    if issues.is_empty() {
                        let mut h = shared.lock();
                        h.press_n[press.pad] = press.force_n;
                        h.event(format!("press pad {} with {:.1} N", press.pad, press.force_n));
                        serde_json::json!({ "ok": true })
                    } else {
                        issues_reply(&issues)
                    }
                }
                Ok(WorldRequest::Status) => serde_json::to_value(shared.lock().status()).unwrap_or_default(),
                Err(e) => serde_json::json!({ "ok": false, "error": e.to_string() }),
            });
        }
        if pending.len() > MAX_WORLD_REQUEST {
            // No newline yet and already too long: answer once the request ends.
            pending.clear();
            skipping = true;
        }
        for reply in replies {
            if stream.write_all(format!("{reply}\n").as_bytes()).is_err() {
                return;
            }
        }
    }
}
