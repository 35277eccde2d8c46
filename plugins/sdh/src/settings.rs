//! The real hand's scene settings: `backend: Sdh((…))`.

use crate::safety::{ACCELERATION_LIMITS_DEG_S2, VELOCITY_LIMITS_DEG_S};
use liftcell_core::error::Issues;
use liftcell_core::scene::{FeatureSource, Scene};
use serde::{Deserialize, Serialize};

/// Where a controller is connected.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Endpoint {
    /// TCP (the SDH2 on port 23, the DSACON32m on port 13000).
    Tcp {
        /// Host address (no default: it always comes from the scene).
        host: String,
        /// Port.
        port: u16,
    },
    /// RS232 at 115200 8N1.
    Serial {
        /// Device (`/dev/ttyUSB0`, `COM3`).
        path: String,
    },
}

/// Which of the SDH2's wire protocols the driver speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum SdhProtocol {
    /// The binary protocol (the vendor library's default for the per-tick commands).
    #[default]
    Binary,
    /// The ASCII line protocol.
    Ascii,
}

/// The SDH2's joint controller type (`con`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SdhController {
    /// 0: pose.
    Pose,
    /// 1: velocity.
    Velocity,
    /// 2: velocity with acceleration (what the thesis's real-world gains need).
    VelocityAcceleration,
}

/// How the driver paces its ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Timing {
    /// Wall-clock ticks at the control rate (the real hand).
    #[default]
    RealTime,
    /// One emulator physics tick per host tick, as fast as both can go (the emulator started
    /// with `--lockstep`): a learning run against the emulator in simulation time.
    Lockstep,
}

/// Who puts each episode's object between the fingers.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Operator {
    /// A person: the run waits for Enter after saying which object to place.
    Manual,
    /// The emulator's world port places the episode's object.
    Emulator {
        /// The emulator's world-control port (127.0.0.1).
        port: u16,
    },
}

/// Settings of the real-hand backend (docs/sdh_protocol.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SdhSettings {
    /// The hand controller's link.
    pub hand: Endpoint,
    /// The tactile controller's link.
    pub tactile: Endpoint,
    /// Wire protocol for the per-tick commands.
    #[serde(default)]
    pub protocol: SdhProtocol,
    /// Joint controller type.
    pub controller: SdhController,
    /// Tick pacing.
    #[serde(default)]
    pub timing: Timing,
    /// Who places the objects.
    pub operator: Operator,
    /// Dead-man time: with no command for this long the driver commands zero velocity, ms.
    pub dead_man_ms: u64,
    /// After the stop, power the axes off this much later if the loop is still silent, ms.
    pub power_off_ms: u64,
    /// How long to wait for a reply before a retry, ms.
    pub reply_timeout_ms: u64,
    /// Velocity limit per firmware axis, °/s (the firmware's `vlim` may be lower).
    pub max_velocity_deg_s: Vec<f64>,
    /// Acceleration limit per firmware axis, °/s².
    pub max_acceleration_deg_s2: Vec<f64>,
    /// Motor current limit for moving and gripping, A (0–1).
    pub current_limit_a: f64,
    /// Gain of the driver's position loop (opening back to the pre-grasp in a velocity
    /// controller mode): velocity = gain × angle error, 1/s.
    pub position_gain_per_s: f64,
}

/// Every value check of the settings against the scene, as `(field path, message)`: limits
/// inside the SDH's own (docs/sdh_protocol.md §1).
pub fn check(sdh: &SdhSettings, scene: &Scene) -> Issues {
    let mut out = Issues::new();
    let bad = &mut out;

    for (name, e) in [("backend.hand", &sdh.hand), ("backend.tactile", &sdh.tactile)] {
        match e {
            Endpoint::Tcp { host, port } => {
                if host.trim().is_empty() {
                    bad.push(name, "a TCP endpoint needs a host address");
                }
                if *port == 0 {
                    bad.push(name, "port 0 is not a port");
                }
            }
            Endpoint::Serial { path } if path.trim().is_empty() => bad.push(name, "a serial endpoint needs a device path"),
            Endpoint::Serial { .. } => {}
        }
    }
    for (name, v, hw) in [
        ("backend.max_velocity_deg_s", &sdh.max_velocity_deg_s, VELOCITY_LIMITS_DEG_S),
        ("backend.max_acceleration_deg_s2", &sdh.max_acceleration_deg_s2, ACCELERATION_LIMITS_DEG_S2),
    ] {
        if v.len() != 7 {
            bad.push(name, format!("expected 7 values (firmware axes 0–6), got {}", v.len()));
        } else if let Some((i, x)) = v.iter().enumerate().find(|(i, x)| !(x.is_finite() && **x > 0.0 && **x <= hw[*i])) {
            bad.push(name, format!("axis {i}: {x} is outside (0, {}] (the SDH's own limit)", hw[i]));
        }
    }
    if !(sdh.current_limit_a.is_finite() && sdh.current_limit_a > 0.0 && sdh.current_limit_a <= 1.0) {
        bad.push("backend.current_limit_a", format!("must be in (0, 1] A, got {}", sdh.current_limit_a));
    }
    if sdh.dead_man_ms == 0 || sdh.dead_man_ms > 1000 {
        bad.push("backend.dead_man_ms", format!("must be in 1–1000 ms, got {}", sdh.dead_man_ms));
    }
    if sdh.power_off_ms == 0 || sdh.power_off_ms > 5000 {
        bad.push("backend.power_off_ms", format!("must be in 1–5000 ms, got {}", sdh.power_off_ms));
    }
    if sdh.reply_timeout_ms == 0 || sdh.reply_timeout_ms > 5000 {
        bad.push("backend.reply_timeout_ms", format!("must be in 1–5000 ms, got {}", sdh.reply_timeout_ms));
    }
    if !(sdh.position_gain_per_s.is_finite() && sdh.position_gain_per_s > 0.0) {
        bad.push("backend.position_gain_per_s", format!("must be positive, got {}", sdh.position_gain_per_s));
    }
    if scene.features == FeatureSource::Vision && scene.camera.source.ros2().is_none() {
        bad.push("features", "a real hand has no simulated camera: with `features: Vision` give the cell a camera, `camera: (source: Ros2((depth: \"/camera/depth/image_rect_raw\", info: \"/camera/depth/camera_info\")), …)`, or use GroundTruth (the object's size from the operator's feed)");
    }
    out
}
