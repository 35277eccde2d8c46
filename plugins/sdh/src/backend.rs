//! The real-hand backend: the same contract as the simulation (see `liftcell_core::cell`),
//! over the SDH2 and DSACON32m drivers.
//!
//! * `Sense`: actual angles and velocities (`pos`, `vel`, degrees, firmware axes) become the
//!   hand's `JointState` (radians, thesis order, through the one tested mapping of
//!   `liftcell_core::hand`); the latest tactile frame becomes its `TactileFrame`.
//! * `Act`: the `JointCommand` becomes target velocities (and accelerations for
//!   `VelocityAcceleration`) in °/s, firmware order, clamped to the configured limits; a
//!   position command is followed by the driver's own loop (`velocity = gain × error`). A
//!   non-finite command is never sent: the hand is stopped and the episode ends as a fault.
//! * `Step`: real-time pacing waits for the next 1/30 s tick; lockstep returns at once (the
//!   emulator steps when it gets the velocities).
//! * `Spawn`: the operator places the new object (the emulator's world port, or a person).
//!
//! A lost link (closed connection, no reply after the retries) stops the hand as far as it
//! can still be reached and reports a [`BackendFault`]: the cell fails the episode, keeps its
//! records and learner, and ends the run. Reconnecting is explicit: run again.

use crate::hand::{HandClient, HandError};
use crate::link::Link;
use crate::safety::{ANGLE_LIMITS_DEG, DeadMan, Limits, Stopper};
use crate::sdh_wire::{self, BinaryRequest, NUM_AXES, code};
use crate::settings::{Operator, SdhController, SdhProtocol, SdhSettings, Timing};
use crate::tactile::TactileClient;
use crate::world::{PlaceObject, WorldClient, WorldRequest};
use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;
use liftcell_core::backend::{Backend, BackendFault, Load, ManualOperator, ObjectDue};
use liftcell_core::error::Issues;
use liftcell_core::hand::{JointCommand, JointMode, JointState, NUM_JOINTS, TactileFrame, firmware_deg_to_thesis_rad, thesis_rad_to_firmware_deg};
use liftcell_core::scene::Scene;
use liftcell_core::schedule::{CellSystems, Hand, SceneConfig, Tick};
use std::time::{Duration, Instant};

/// Slowest speed a pose move is asked for, °/s: an axis with nothing to do still gets a
/// speed, since the firmware times a move by its slowest axis.
const MIN_POSE_SPEED_DEG_S: f64 = 1.0;

/// The rate word sent to start the tactile push: the DSACON32m reads any value > 0 as "as
/// fast as possible" (about 30 frames per second, the vendor library's documentation), so
/// this is a request for push mode, not a rate; the backend never assumes more frames than
/// arrive.
pub const TACTILE_RATE: u16 = 30;

/// The backend plugin. Connecting happens in the cell's first tick, so a missing hand is a
/// reported fault, not a panic.
#[derive(Clone)]
pub struct SdhPlugin {
    settings: SdhSettings,
}

impl SdhPlugin {
    /// The plugin for checked settings.
    pub fn new(settings: SdhSettings) -> Self {
        Self { settings }
    }

    /// The settings it runs with.
    pub fn settings(&self) -> &SdhSettings {
        &self.settings
    }
}

/// The connected drivers.
pub struct Driver {
    hand: HandClient,
    tactile: TactileClient,
    limits: Limits,
    dead_man: DeadMan,
    world: Option<WorldClient>,
    last_frame_ms: Option<u32>,
    position_deg: [f64; NUM_AXES],
}

/// The backend's state in the cell.
#[derive(Resource)]
pub struct SdhBackend {
    settings: SdhSettings,
    rate_hz: f64,
    // A Mutex only to make the resource `Sync` (a serial port is `Send`, not `Sync`); the
    // systems hold `&mut` and never block on it.
    driver: std::sync::Mutex<Option<Driver>>,
    tried: bool,
    next_tick: Option<Instant>,
}

impl SdhBackend {
    fn driver(&mut self) -> &mut Option<Driver> {
        self.driver.get_mut().unwrap_or_else(|p| p.into_inner())
    }
}

impl Backend for SdhPlugin {
    const NAME: &'static str = "Sdh";
    const EXCLUSIVE: bool = true;
    type Settings = SdhSettings;

    fn check(settings: &SdhSettings, scene: &Scene) -> Issues {
        crate::settings::check(settings, scene)
    }

    fn from_settings(settings: SdhSettings, scene: &Scene) -> Result<Self, liftcell_core::backend::BackendError> {
        if scene.arm.is_some() {
            // liftcell has no driver for a real arm (docs/arm.md).
            return Err(liftcell_core::backend::BackendError::Field {
                field: "arm".into(),
                message: "the real cell has no arm driver: the SDH backend runs the fixed-frame cell only".into(),
            });
        }
        Ok(Self::new(settings))
    }
}

impl Plugin for SdhPlugin {
    fn build(&self, app: &mut App) {
        let rate_hz = app.world().resource::<SceneConfig>().0.controller.rate_hz;
        app.insert_resource(SdhBackend { settings: self.settings.clone(), rate_hz, driver: std::sync::Mutex::new(None), tried: false, next_tick: None });
        if matches!(self.settings.operator, Operator::Manual) {
            app.insert_resource(ManualOperator);
        }
        app.add_systems(
            Tick,
            (
                sense.in_set(CellSystems::Sense),
                act.in_set(CellSystems::Act),
                step.in_set(CellSystems::Step),
                clear_support.in_set(CellSystems::Episode).after(liftcell_core::cell::systems::start_episode),
                spawn.in_set(CellSystems::Spawn),
            ),
        );
    }
}

/// Sends stop and power-off on a second link when the control loop falls silent. Fire and
/// forget: the replies are read (and skipped) by the main client.
struct LinkStopper {
    link: Link,
    protocol: SdhProtocol,
}

impl LinkStopper {
    fn send_all(&mut self, name: &str, values: [f64; NUM_AXES]) {
        let bytes = match (self.protocol, code::of(name)) {
            (SdhProtocol::Binary, Some(c)) => BinaryRequest::set(c, values.map(|v| v as f32)).encode(self.link.is_serial()),
            _ => sdh_wire::ascii_set_all(name, &values).into_bytes(),
        };
        let _ = self.link.send(&bytes);
    }
}

impl Stopper for LinkStopper {
    /// `stop` ends a pose move under every controller (the pose controller's `v` is only the
    /// speed of the next move, and `stop` keeps it); `v = 0` then stops the velocity
    /// controllers' motion on a firmware that did not take the `stop`.
    fn stop(&mut self) {
        let stop = match self.protocol {
            SdhProtocol::Binary => BinaryRequest::scalar(code::STOP, 0.0).encode(self.link.is_serial()),
            SdhProtocol::Ascii => b"stop\r\n".to_vec(),
        };
        let _ = self.link.send(&stop);
        self.send_all("v", [0.0; NUM_AXES]);
    }
    fn power_off(&mut self) {
        self.send_all("power", [0.0; NUM_AXES]);
    }
}

fn limits_of(s: &SdhSettings) -> Limits {
    let arr = |v: &[f64]| -> [f64; NUM_AXES] { std::array::from_fn(|i| v.get(i).copied().unwrap_or(0.0)) };
    Limits {
        angle_deg: ANGLE_LIMITS_DEG,
        velocity_deg_s: arr(&s.max_velocity_deg_s),
        acceleration_deg_s2: arr(&s.max_acceleration_deg_s2),
        current_a: s.current_limit_a,
    }
}

/// Connects both controllers and prepares them: controller type, current limits, power,
/// sensor layout check, push mode.
pub fn connect(s: &SdhSettings) -> Result<Driver, String> {
    let timeout = Duration::from_millis(s.reply_timeout_ms);
    let mut hand = HandClient::connect(&s.hand, s.protocol, timeout).map_err(|e| e.to_string())?;
    hand.set_controller(s.controller).map_err(|e| e.to_string())?;
    hand.set("ilim", &[s.current_limit_a; NUM_AXES]).map_err(|e| e.to_string())?;
    hand.set("v", &[0.0; NUM_AXES]).map_err(|e| e.to_string())?;
    hand.power(true).map_err(|e| e.to_string())?;
    let position_deg = hand.get("pos").map_err(|e| e.to_string())?;
    let mut tactile = TactileClient::connect(&s.tactile, timeout).map_err(|e| e.to_string())?;
    tactile.controller_info().map_err(|e| e.to_string())?;
    tactile.check_layout().map_err(|e| e.to_string())?;
    tactile.start_push(TACTILE_RATE).map_err(|e| e.to_string())?;
    let stopper = LinkStopper { link: hand.clone_link().map_err(|e| e.to_string())?, protocol: s.protocol };
    let dead_man = DeadMan::start(Duration::from_millis(s.dead_man_ms), Duration::from_millis(s.power_off_ms), stopper);
    let world = match &s.operator {
        Operator::Emulator { port } => Some(WorldClient::connect(*port, timeout).map_err(|e| format!("emulator world port {port}: {e}"))?),
        Operator::Manual => None,
    };
    Ok(Driver { hand, tactile, limits: limits_of(s), dead_man, world, last_frame_ms: None, position_deg })
}

impl Driver {
    /// Stops the hand as well as it can (the vendor's emergency stop), ignoring errors.
    pub fn emergency_stop(&mut self) {
        let _ = self.hand.set("v", &[0.0; NUM_AXES]);
        let _ = self.hand.emergency_stop(&self.limits);
    }

    /// Powers off and closes both links.
    pub fn close(&mut self) {
        let _ = self.hand.set("v", &[0.0; NUM_AXES]);
        self.hand.close();
        self.tactile.stop();
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        self.close();
    }
}

fn lose(backend: &mut SdhBackend, fault: &mut BackendFault, reason: String) {
    if let Some(mut d) = backend.driver().take() {
        d.emergency_stop();
    }
    if fault.0.is_none() {
        fault.0 = Some(reason);
    }
}

/// Sense: joint state and texels from the hardware.
pub fn sense(mut backend: ResMut<SdhBackend>, mut fault: ResMut<BackendFault>, mut hands: Query<(&mut JointState, &mut TactileFrame), With<Hand>>) {
    if fault.0.is_some() {
        return;
    }
    if backend.driver().is_none() {
        if backend.tried {
            return;
        }
        backend.tried = true;
        match connect(&backend.settings) {
            Ok(d) => *backend.driver() = Some(d),
            Err(e) => {
                fault.0 = Some(format!("cannot start the SDH backend: {e}"));
                return;
            }
        }
    }
    let lockstep = backend.settings.timing == Timing::Lockstep;
    let Some(d) = backend.driver().as_mut() else { return };
    let read = (|| -> Result<([f64; NUM_AXES], [f64; NUM_AXES]), HandError> { Ok((d.hand.get("pos")?, d.hand.get("vel")?)) })();
    let (pos, vel) = match read {
        Ok(x) => x,
        Err(e) => return lose(&mut backend, &mut fault, format!("hand: {e}")),
    };
    let frame = if lockstep {
        let after = d.last_frame_ms;
        d.tactile.frame_after(after).map(|f| Some(f.clone()))
    } else {
        d.tactile.latest().map(|f| f.cloned())
    };
    let frame = match frame {
        Ok(f) => f,
        Err(e) => return lose(&mut backend, &mut fault, e.to_string()),
    };
    let Some(d) = backend.driver().as_mut() else { return };
    d.position_deg = pos;
    if let Some(f) = &frame {
        d.last_frame_ms = Some(f.timestamp_ms);
    }
    for (mut joints, mut tactile) in &mut hands {
        joints.position_rad = firmware_deg_to_thesis_rad(&pos);
        joints.velocity_rad_s = firmware_deg_to_thesis_rad(&vel);
        if let Some(f) = &frame {
            tactile.pads = f.pads.clone();
        }
    }
}

/// The commands in firmware order and units: target velocities (°/s) and accelerations.
pub fn firmware_commands(
    cmd: &[JointMode; NUM_JOINTS],
    position_deg: &[f64; NUM_AXES],
    gain_per_s: f64,
    default_accel_deg_s2: &[f64; NUM_AXES],
) -> ([f64; NUM_AXES], [f64; NUM_AXES]) {
    let q = firmware_deg_to_thesis_rad(position_deg);
    let mut v_thesis = [0.0; NUM_JOINTS];
    let mut a_thesis = [f64::NAN; NUM_JOINTS];
    for j in 0..NUM_JOINTS {
        match cmd[j] {
            JointMode::Velocity { velocity_rad_s, acceleration_rad_s2 } => {
                v_thesis[j] = velocity_rad_s;
                if let Some(a) = acceleration_rad_s2 {
                    a_thesis[j] = a;
                }
            }
            JointMode::Position { position_rad } => v_thesis[j] = gain_per_s * (position_rad - q[j]),
        }
    }
    let v = thesis_rad_to_firmware_deg(&v_thesis);
    let a_fw = thesis_rad_to_firmware_deg(&a_thesis);
    let a = std::array::from_fn(|i| if a_fw[i].is_nan() && !cmd.iter().any(|m| !m.is_finite()) { default_accel_deg_s2[i] } else { a_fw[i] });
    (v, a)
}

/// Act: the load release to the operator, then the commands to the hand, through the
/// safety clamp.
pub fn act(mut backend: ResMut<SdhBackend>, mut fault: ResMut<BackendFault>, hands: Query<&JointCommand, With<Hand>>, mut load: MessageReader<Load>) {
    if fault.0.is_some() {
        return;
    }
    for &m in load.read() {
        release_load(&mut backend, &mut fault, m);
    }
    if fault.0.is_some() {
        return;
    }
    let gain = backend.settings.position_gain_per_s;
    let controller = backend.settings.controller;
    let dt = 1.0 / backend.rate_hz;
    let Some(d) = backend.driver().as_mut() else { return };
    let Ok(cmd) = hands.single() else { return };
    let (v, a) = firmware_commands(&cmd.joints, &d.position_deg, gain, &d.limits.acceleration_deg_s2);
    let clamped = d.limits.clamp_velocities(&v, &d.position_deg).and_then(|v| d.limits.clamp_accelerations(&a).map(|a| (v, a)));
    let (v, a) = match clamped {
        Ok(x) => x,
        Err(refusal) => {
            // A non-finite command never reaches a motor.
            let msg = format!("command refused: {refusal}");
            return lose(&mut backend, &mut fault, msg);
        }
    };
    d.dead_man.feed();
    let sent = (|| -> Result<(), HandError> {
        match controller {
            SdhController::VelocityAcceleration => {
                d.hand.set("a", &a)?;
                d.hand.set("v", &v)?;
            }
            SdhController::Velocity => {
                d.hand.set("v", &v)?;
            }
            // The pose controller moves to targets: one tick of the velocity ahead. The
            // firmware runs a pose move at the commanded velocities (`v`), all axes ending
            // together, and enables the axes itself; so the speed that covers this tick's step
            // is sent first (never 0 °/s: such an axis would never arrive), within the limits.
            SdhController::Pose => {
                let ahead: [f64; NUM_AXES] = std::array::from_fn(|i| d.position_deg[i] + v[i] * dt);
                let target = d.limits.clamp_angles(&ahead).unwrap_or(d.position_deg);
                let speed: [f64; NUM_AXES] = std::array::from_fn(|i| {
                    ((target[i] - d.position_deg[i]).abs() / dt).clamp(MIN_POSE_SPEED_DEG_S, d.limits.velocity_deg_s[i].max(MIN_POSE_SPEED_DEG_S))
                });
                d.hand.set("v", &speed)?;
                d.hand.set("p", &target)?;
                d.hand.move_to_targets()?;
            }
        }
        Ok(())
    })();
    if let Err(e) = sent {
        lose(&mut backend, &mut fault, format!("hand: {e}"));
    }
}

/// The operator's half of the load release: the emulator switches the object's weight on or
/// off before this tick's motion; a person at a real cell is told to take the support away.
fn release_load(backend: &mut SdhBackend, fault: &mut BackendFault, load: Load) {
    let manual = matches!(backend.settings.operator, Operator::Manual);
    let Some(d) = backend.driver().as_mut() else { return };
    if manual {
        if load == Load::Released {
            eprintln!("take the support away: the hand holds the object now");
        }
        return;
    }
    let Some(w) = d.world.as_mut() else { return };
    if let Err(e) = w.call(&WorldRequest::Load { released: load == Load::Released }) {
        lose(backend, fault, format!("emulator world port: {e}"));
    }
}

/// Step: real-time pacing.
pub fn step(mut backend: ResMut<SdhBackend>) {
    if backend.settings.timing == Timing::Lockstep {
        return;
    }
    let period = Duration::from_secs_f64(1.0 / backend.rate_hz);
    let now = Instant::now();
    let next = backend.next_tick.unwrap_or(now + period);
    if next > now {
        std::thread::sleep(next - now);
    }
    // After a long stall do not try to catch up.
    backend.next_tick = Some(if Instant::now() > next + period { Instant::now() + period } else { next + period });
}

/// Episode: before a camera source takes a new episode's reference frame, the emulator's
/// operator takes the last object off the support (`Clear` on the world port), so the frame
/// shows the empty support (the thesis's protocol: a reference frame without the object,
/// then the object arrives). A person (`operator: Manual`) is asked by the camera source.
pub fn clear_support(scene: Res<SceneConfig>, mut backend: ResMut<SdhBackend>, mut fault: ResMut<BackendFault>, mut due: MessageReader<ObjectDue>) {
    if due.read().last().is_none()
        || fault.0.is_some()
        || scene.0.camera.source.ros2().is_none()
        || scene.0.features != liftcell_core::scene::FeatureSource::Vision
    {
        return;
    }
    let Some(d) = backend.driver().as_mut() else { return };
    let Some(w) = d.world.as_mut() else { return };
    if let Err(e) = w.call(&WorldRequest::Clear) {
        lose(&mut backend, &mut fault, format!("emulator world port: {e}"));
    }
}

/// Spawn: the operator places the episode's object.
pub fn spawn(mut backend: ResMut<SdhBackend>, mut fault: ResMut<BackendFault>, mut due: MessageReader<ObjectDue>) {
    let Some(object) = due.read().last() else { return };
    if fault.0.is_some() {
        return;
    }
    let sample = &object.sample;
    let manual = matches!(backend.settings.operator, Operator::Manual);
    let Some(d) = backend.driver().as_mut() else { return };
    if manual {
        eprintln!("episode {}: place a {} ({:.0} g) between the open fingers, then press Enter", object.episode, sample.type_name, sample.mass_kg * 1e3);
        let mut line = String::new();
        if std::io::stdin().read_line(&mut line).is_err() {
            lose(&mut backend, &mut fault, "the operator's input closed".into());
        }
        return;
    }
    let Some(w) = d.world.as_mut() else { return };
    // Placed on its support: the cell says when the support goes (`Load`), not the emulator's
    // first-contact rule.
    let placed = w.call(&WorldRequest::Place(PlaceObject::of(sample))).and_then(|_| w.call(&WorldRequest::Load { released: false }));
    if let Err(e) = placed {
        lose(&mut backend, &mut fault, format!("emulator world port: {e}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_map_to_firmware_axes_and_units() {
        // Thesis joint 3 (F1 proximal) is firmware axis 1; joint 5 (F3 proximal) is axis 5.
        let mut cmd = [JointMode::HOLD; NUM_JOINTS];
        cmd[3] = JointMode::Velocity { velocity_rad_s: 0.4, acceleration_rad_s2: Some(1.0) };
        cmd[5] = JointMode::Velocity { velocity_rad_s: -0.4, acceleration_rad_s2: None };
        let (v, a) = firmware_commands(&cmd, &[0.0; 7], 2.0, &[100.0; 7]);
        assert!((v[1] - 0.4f64.to_degrees()).abs() < 1e-9);
        assert!((v[5] + 0.4f64.to_degrees()).abs() < 1e-9);
        assert_eq!(v[0], 0.0);
        assert!((a[1] - 1f64.to_degrees()).abs() < 1e-9);
        assert_eq!(a[5], 100.0, "no acceleration given: the default");
        // A position command is followed with velocity = gain × error.
        let mut cmd = [JointMode::HOLD; NUM_JOINTS];
        cmd[0] = JointMode::Position { position_rad: 0.5 };
        let (v, _) = firmware_commands(&cmd, &[0.0; 7], 2.0, &[100.0; 7]);
        assert!((v[0] - 1f64.to_degrees()).abs() < 1e-9);
    }
}
