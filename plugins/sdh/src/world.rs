//! The emulator's world port as a client sees it: JSON lines on 127.0.0.1 with which a test
//! harness, or the cell's `Operator::Emulator`, places each episode's object, releases its
//! load, injects faults and reads the emulator's status. The emulator itself is the
//! `liftcell-sdh-emulator` crate; these types are here so the driver needs neither it nor the
//! simulation behind it.

use crate::sdh_wire::NUM_AXES;
use liftcell_core::error::Issues;
use liftcell_core::food::{Compliance, FoodSample, FoodShape};
use liftcell_core::hand::NUM_PADS;
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

/// Faults to inject.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Faults {
    /// Probability that one byte of a hand reply is dropped.
    pub drop_byte_probability: f64,
    /// Probability that a tactile frame's CRC is corrupted.
    pub corrupt_crc_probability: f64,
    /// Delay before every hand reply, ms.
    pub delay_ms: u64,
    /// After this many hand commands, stop answering for `stall_ms` (once).
    pub stall_after: Option<u64>,
    /// Length of the stall, ms.
    pub stall_ms: u64,
    /// After this many hand commands, close the connection.
    pub disconnect_after: Option<u64>,
    /// Motion commands answer E29 and `temp` reads hot.
    pub over_temperature: bool,
    /// This firmware axis is mechanically blocked.
    pub blocked_axis: Option<usize>,
}

impl Faults {
    /// `(field, message)` for every value out of range.
    pub fn check(&self) -> Issues {
        let mut out = Issues::new();
        for (f, v) in [("drop_byte_probability", self.drop_byte_probability), ("corrupt_crc_probability", self.corrupt_crc_probability)] {
            if let Some(m) = liftcell_core::limits::PROBABILITY.check(v) {
                out.push(format!("faults.{f}"), m);
            }
        }
        if let Some(a) = self.blocked_axis.filter(|&a| a >= NUM_AXES) {
            out.push("faults.blocked_axis", format!("must be a firmware axis 0–{}, got {a}", NUM_AXES - 1));
        }
        for (f, v) in [("delay_ms", self.delay_ms), ("stall_ms", self.stall_ms)] {
            if let Some(m) = liftcell_core::limits::FAULT_DELAY_MS.check_count(v) {
                out.push(format!("faults.{f}"), m);
            }
        }
        out
    }
}

/// The longest world-port request, bytes (a place request is a few hundred).
pub const MAX_WORLD_REQUEST: usize = 65_536;

/// An object to place between the fingers (world port).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlaceObject {
    /// Food type name.
    pub food: String,
    /// Shape (scaled).
    pub shape: FoodShape,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// Flesh compliance.
    pub compliance: Compliance,
    /// Damage threshold, kPa.
    pub damage_pressure_kpa: f64,
    /// The tissue of a deformable object (absent: rigid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub soft: Option<liftcell_core::food::SoftBody>,
}

impl PlaceObject {
    /// `(field, message)` for every value the simulation cannot use (the bounds of
    /// `liftcell_core::limits`, as for a scene's food).
    pub fn check(&self) -> Issues {
        let mut out = self.shape.check("place.shape");
        let mut bad = |f: &str, m: String| out.push(format!("place.{f}"), m);
        for (f, v, range) in [("mass_kg", self.mass_kg, liftcell_core::limits::MASS_KG), ("friction", self.friction, liftcell_core::limits::FRICTION)] {
            if let Some(m) = range.check(v) {
                bad(f, m);
            }
        }
        for (f, v) in [
            ("compliance.stiffness_n_per_m", self.compliance.stiffness_n_per_m),
            ("compliance.damping_ratio", self.compliance.damping_ratio),
            ("damage_pressure_kpa", self.damage_pressure_kpa),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bad(f, format!("must be positive, got {v}"));
            }
        }
        if let Some(soft) = &self.soft {
            out.extend(soft.check("place.soft"));
            out.extend(soft.check_mesh(&self.shape, "place.soft"));
        }
        out
    }

    /// From a drawn sample.
    pub fn of(s: &FoodSample) -> Self {
        Self {
            food: s.type_name.clone(),
            shape: s.shape,
            mass_kg: s.mass_kg,
            friction: s.friction,
            compliance: s.compliance,
            damage_pressure_kpa: s.damage_pressure_kpa,
            soft: s.soft,
        }
    }

    /// The food sample the simulation builds for this object.
    pub fn sample(&self) -> FoodSample {
        FoodSample {
            type_name: self.food.clone(),
            type_index: 0,
            scale: 1.0,
            shape: self.shape,
            mass_kg: self.mass_kg,
            friction: self.friction,
            compliance: self.compliance,
            damage_pressure_kpa: self.damage_pressure_kpa,
            soft: self.soft,
        }
    }
}

/// A world-port request (one JSON object per line).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WorldRequest {
    /// Place an object between the open fingers (the hand is reset to the pre-grasp).
    Place(PlaceObject),
    /// Replace the fault set.
    Fault(Faults),
    /// The cell released the load onto the grip (`true`: the support is taken away, gravity
    /// acts on the object) or took it back (`false`). Once a host has sent this, the
    /// emulator's own rule (weight on at first contact of both fingertips, for clients that
    /// know nothing of the world port) is off until the next `place`.
    Load {
        /// Whether the object now hangs in the grip.
        released: bool,
    },
    /// The operator takes the object off the support: a camera over the support sees it
    /// empty until the next `Place` (the physics keeps its world as it is).
    Clear,
    /// A person presses one tactile pad with a fingertip, as the vendor's demo
    /// `demo-contact-grasping` asks ("press any tactile sensor"): a disc
    /// [`PRESS_DIAMETER_MM`] across in the pad's middle, the force spread evenly over it, on
    /// top of what the physics presses there. It lasts until a press of that pad with
    /// `force_n: 0` lifts it, or the next `place`.
    Press(Press),
    /// Report the status.
    Status,
}

/// The diameter of a fingertip pressing a pad ([`WorldRequest::Press`]), mm.
pub const PRESS_DIAMETER_MM: f64 = 12.0;

/// The largest force a pressing fingertip is allowed, N.
pub const PRESS_MAX_FORCE_N: f64 = 50.0;

/// A fingertip on one pad ([`WorldRequest::Press`]).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Press {
    /// The pad, DSA matrix order (0–5: finger·2 + 0 proximal, 1 distal).
    pub pad: usize,
    /// The force, N (0 lifts the fingertip).
    pub force_n: f64,
}

impl Press {
    /// Every value problem, as `(field, message)`.
    pub fn check(&self) -> Issues {
        let mut out = Issues::new();
        if self.pad >= NUM_PADS {
            out.push("press.pad".to_owned(), format!("{} is not a pad: 0 to {}", self.pad, NUM_PADS - 1));
        }
        if !(self.force_n.is_finite() && (0.0..=PRESS_MAX_FORCE_N).contains(&self.force_n)) {
            out.push("press.force_n".to_owned(), format!("{} is outside 0 to {PRESS_MAX_FORCE_N} N", self.force_n));
        }
        out
    }
}

/// The emulator's status (world port).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Status {
    /// Physics ticks run.
    pub ticks: u64,
    /// Axis power.
    pub power: [bool; NUM_AXES],
    /// Target velocities, °/s.
    pub target_velocity_deg_s: [f64; NUM_AXES],
    /// Measured angles, degrees.
    pub position_deg: [f64; NUM_AXES],
    /// A host is connected to the hand port.
    pub connected: bool,
    /// Milliseconds since the last hand command.
    pub since_last_command_ms: u64,
    /// Events with their time since start, s.
    pub events: Vec<(f64, String)>,
    /// The simulated normal force on each pad, N (the physics' own figure, not the sensor's
    /// reading; pads in DSA matrix order).
    #[serde(default)]
    pub pad_force_n: [f64; NUM_PADS],
}

/// The longest world-port reply a client takes, bytes: a status carries up to the
/// emulator's last 1,000 events (about 60 KB).
pub const MAX_WORLD_REPLY: usize = 4 << 20;

/// A client of the world port (the cell's emulator operator, tests).
pub struct WorldClient {
    stream: TcpStream,
    pending: Vec<u8>,
}

impl WorldClient {
    /// Connects to the world port on 127.0.0.1.
    pub fn connect(port: u16, timeout: Duration) -> std::io::Result<Self> {
        let stream = TcpStream::connect_timeout(&std::net::SocketAddr::from(([127, 0, 0, 1], port)), timeout)?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_nodelay(true)?;
        Ok(Self { stream, pending: Vec::new() })
    }

    /// One request, one JSON reply (one line, of any length up to [`MAX_WORLD_REPLY`]).
    pub fn call(&mut self, req: &WorldRequest) -> std::io::Result<serde_json::Value> {
        let text = serde_json::to_string(req).map_err(std::io::Error::other)?;
        self.stream.write_all(format!("{text}\n").as_bytes())?;
        let mut buf = [0u8; 8192];
        loop {
            if let Some(end) = self.pending.iter().position(|&b| b == b'\n') {
                let line: Vec<u8> = self.pending.drain(..=end).collect();
                return serde_json::from_slice(&line).map_err(std::io::Error::other);
            }
            if self.pending.len() > MAX_WORLD_REPLY {
                return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, format!("a world-port reply longer than {MAX_WORLD_REPLY} bytes")));
            }
            let n = self.stream.read(&mut buf)?;
            if n == 0 {
                return Err(std::io::Error::new(std::io::ErrorKind::ConnectionAborted, "emulator closed the world port"));
            }
            self.pending.extend_from_slice(&buf[..n]);
        }
    }

    /// The emulator's status.
    pub fn status(&mut self) -> std::io::Result<Status> {
        let v = self.call(&WorldRequest::Status)?;
        serde_json::from_value(v).map_err(std::io::Error::other)
    }
}
