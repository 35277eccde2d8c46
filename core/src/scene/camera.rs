//! The camera above the support, where its frames come from (the backend's simulated camera
//! or a ROS 2 driver), and the cell live on ROS 2.

use super::*;

/// Where the learner's visual features come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FeatureSource {
    /// The spawned object's true size (debugging; explicit, never a silent fallback).
    GroundTruth,
    /// The vision pipeline on the camera's reference and object depth frames.
    Vision,
}

/// Camera presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CameraModel {
    /// Intel RealSense D435, 640×480 depth (the simulated cell, docs/design.md §7).
    RealSenseD435,
    /// Asus Xtion, 640×480 (the real cell).
    AsusXtion,
}

/// What a depth sensor model delivers: image size, intrinsics, usable range and noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSpec {
    /// Image width, px.
    pub width: usize,
    /// Image height, px.
    pub height: usize,
    /// Intrinsics.
    pub intrinsics: crate::vision::Intrinsics,
    /// Nearest valid depth, m.
    pub min_range_m: f64,
    /// Farthest valid depth, m.
    pub max_range_m: f64,
    /// Depth noise standard deviation at 1 m, m; it grows with the distance squared.
    pub noise_at_1m_m: f64,
    /// Probability that a background pixel beside a foreground edge (more than 20 mm behind
    /// its horizontal neighbour: the stereo occlusion shadow) reads 0.
    pub edge_dropout: f64,
}

impl CameraModel {
    /// The sensor's datasheet-level model.
    pub fn spec(self) -> CameraSpec {
        use crate::vision::Intrinsics;
        match self {
            // D435 depth at 640×480: ≈ 87°×58° field of view, minimum range 0.3 m. Stereo
            // RMS error z²·σ_sub/(f·B) with Intel's typical sub-pixel error 0.08 px,
            // f = 385 px and the 50 mm baseline: 4.2 mm at 1 m.
            CameraModel::RealSenseD435 => CameraSpec {
                width: 640,
                height: 480,
                intrinsics: Intrinsics { fx: 385.0, fy: 385.0, cx: 320.0, cy: 240.0 },
                min_range_m: 0.3,
                max_range_m: 10.0,
                noise_at_1m_m: 0.0042,
                edge_dropout: 0.5,
            },
            // Asus Xtion (the real cell): 58°×45°, usable range 0.8–3.5 m (docs/design.md §7).
            // Structured light like the Kinect v1, whose random error grows from a few mm
            // at 1 m to ≈ 4 cm at 5 m (Khoshelham & Elberink 2012): ≈ 1.5 mm·z².
            CameraModel::AsusXtion => CameraSpec {
                width: 640,
                height: 480,
                intrinsics: Intrinsics { fx: 570.3, fy: 570.3, cx: 319.5, cy: 239.5 },
                min_range_m: 0.8,
                max_range_m: 3.5,
                noise_at_1m_m: 0.0015,
                edge_dropout: 0.7,
            },
        }
    }
}

/// The depth camera above the object's support.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Sensor model.
    pub model: CameraModel,
    /// Camera position in the world, m (x, y, z).
    pub position_m: Vec<f64>,
    /// Point the optical axis goes through, m (x, y, z).
    pub look_at_m: Vec<f64>,
    /// Where the depth frames come from: the backend's simulated camera (`Simulated`, the
    /// default) or a ROS 2 camera driver (`Ros2(…)`, on any backend).
    #[serde(default)]
    pub source: CameraSource,
}

/// Where the cell's depth frames come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub enum CameraSource {
    /// The backend renders them (the simulation's camera model above the support).
    #[default]
    Simulated,
    /// A ROS 2 camera driver: `sensor_msgs/Image` depth frames (16UC1 in mm or 32FC1 in m,
    /// REP 118) and their `sensor_msgs/CameraInfo` (the intrinsics come from its K).
    Ros2(Ros2Camera),
}

impl CameraSource {
    /// The ROS 2 camera, if the frames come from one.
    pub fn ros2(&self) -> Option<&Ros2Camera> {
        match self {
            CameraSource::Ros2(r) => Some(r),
            CameraSource::Simulated => None,
        }
    }
}

/// A ROS 2 depth camera (docs/ros2.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Camera {
    /// The depth image topic, e.g. `/camera/depth/image_rect_raw`.
    pub depth: String,
    /// Its CameraInfo topic, e.g. `/camera/depth/camera_info`.
    pub info: String,
    /// The DDS domain; absent: `ROS_DOMAIN_ID`, else 0, as the ROS 2 tools read it.
    #[serde(default)]
    pub domain: Option<u16>,
    /// A frame whose time stamp is older than this when it is used is not used, s.
    #[serde(default = "default_max_age_s")]
    pub max_age_s: f64,
    /// How long the cell waits for a usable frame before the camera counts as lost (the
    /// episode ends as a fault, the study keeps what it has), s.
    #[serde(default = "default_camera_timeout_s")]
    pub timeout_s: f64,
}

fn default_max_age_s() -> f64 {
    0.5
}

fn default_camera_timeout_s() -> f64 {
    5.0
}

/// The cell live on ROS 2 (`live: Some((…))`): its joint states, transforms, pads, forces,
/// phase and episodes published while it runs (docs/ros2.md lists the topics).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LiveConfig {
    /// The DDS domain; absent: `ROS_DOMAIN_ID`, else 0.
    #[serde(default)]
    pub domain: Option<u16>,
}

/// The DDS domain a ROS 2 tool would use: the scene's, else `ROS_DOMAIN_ID`, else 0. An
/// unreadable `ROS_DOMAIN_ID` is an error naming it.
pub fn ros_domain(scene_domain: Option<u16>) -> Result<u16, String> {
    if let Some(d) = scene_domain {
        return Ok(d);
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => v.trim().parse::<u16>().ok().filter(|d| *d <= 232).ok_or_else(|| format!("ROS_DOMAIN_ID={v}: expected a domain id 0–232")),
        Err(_) => Ok(0),
    }
}

/// A ROS 2 topic name as the cell accepts it: absolute, of `[A-Za-z0-9_/]`, no empty or
/// digit-led token (the ROS 2 name rules, without substitutions).
pub fn check_ros_topic(topic: &str) -> Result<(), String> {
    let ok = topic.starts_with('/')
        && topic.len() > 1
        && !topic.ends_with('/')
        && topic
            .split('/')
            .skip(1)
            .all(|t| !t.is_empty() && !t.starts_with(|c: char| c.is_ascii_digit()) && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
    if ok { Ok(()) } else { Err(format!("`{topic}` is not an absolute ROS 2 topic name (for example /camera/depth/image_rect_raw)")) }
}
