//! `liftcell trip`: the arm's planned trip with a head, sampled, as CSV, JSON and a figure
//! (docs/arm.md, "The trip").

use crate::error::StudyError;
use crate::plots::{Chart, Series, write_chart};
use liftcell_core::arm::ArmModel;
use liftcell_core::arm::config::place_pose;
use liftcell_core::arm::path::{TripRow, peaks, plan_trip};
use liftcell_core::scene::Scene;
use rand::SeedableRng;
use serde::Serialize;
use std::path::Path;

/// Sampling rate of `trip.csv` and of the figures, Hz.
pub const TRIP_RATE_HZ: f64 = 1000.0;

/// What a trip asks of the grasp.
#[derive(Debug, Clone, Serialize)]
pub struct TripSummary {
    /// Where the palm is set down, m, and its turn about the vertical, rad.
    pub place_m: [f64; 3],
    /// The turn about the vertical, rad.
    pub place_yaw_rad: f64,
    /// The approach before the grasp (from above the pick down to it), s: not part of the
    /// trip's time line, which starts at the lift.
    pub approach_s: f64,
    /// The whole trip, s.
    pub duration_s: f64,
    /// Each segment's duration, s: lift, transport, place.
    pub segment_s: [f64; 3],
    /// How much each segment was slowed for the tool's speed limit (1 = not at all).
    pub time_scale: [f64; 3],
    /// The palm's top speed, m/s.
    pub peak_speed_m_s: f64,
    /// The palm's largest acceleration, m/s².
    pub peak_acceleration_m_s2: f64,
    /// The largest `|g − a| / g` the head feels in the hand: the factor on the friction it
    /// needs (1 on a fixed frame).
    pub peak_load_factor: f64,
    /// The joints' rest postures: pick, above the pick, above the place, place (rad).
    pub waypoints_rad: Vec<Vec<f64>>,
}

/// Plans the scene's trip (its place drawn with `seed` when it is a region) and writes
/// `trip.csv`, `trip.json` and `trip.svg`/`.png` into `out`.
pub fn write_trip(scene: &Scene, seed: u64, out: &Path) -> Result<TripSummary, StudyError> {
    let arm = scene.arm.as_ref().ok_or_else(|| StudyError::Refused(crate::study::Refusal::new("scene", "has no `arm:` section")))?;
    let model = ArmModel::from_urdf(&arm.urdf, &arm.tool_link)?;
    let pick = liftcell_core::kinematics::palm_mount();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (place, yaw) = place_pose(arm, &pick, &mut rng);
    let path = plan_trip(&model, arm, &pick, &place)?;
    let rows = path.sampled(&model, TRIP_RATE_HZ);
    let g = scene_gravity(scene);
    let (peak_acceleration_m_s2, peak_load_factor) = peaks(&rows, g);
    let summary = TripSummary {
        place_m: place.translation.vector.into(),
        place_yaw_rad: yaw,
        approach_s: path.approach.duration_s,
        duration_s: path.duration_s(),
        segment_s: std::array::from_fn(|i| path.segments[i].duration_s),
        time_scale: std::array::from_fn(|i| path.segments[i].time_scale),
        peak_speed_m_s: rows.iter().map(|r| r.velocity.norm()).fold(0.0, f64::max),
        peak_acceleration_m_s2,
        peak_load_factor,
        waypoints_rad: path.waypoints.clone(),
    };
    std::fs::create_dir_all(out).map_err(|source| StudyError::Io { path: out.to_owned(), source })?;
    let names: Vec<String> = model.joints.iter().map(|j| j.name.clone()).collect();
    let mut text = format!("t_s,phase,{},palm_x_m,palm_y_m,palm_z_m,palm_speed_m_s,palm_acceleration_m_s2,load_factor\n", names.join(","));
    for r in &rows {
        let q: Vec<String> = r.q.iter().map(|x| format!("{x:.6}")).collect();
        let (p, a) = (&r.palm_m, &r.acceleration);
        let load = r.load_factor(g);
        text += &format!("{:.3},{:?},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}\n", r.t_s, r.phase, q.join(","), p.x, p.y, p.z, r.velocity.norm(), a.norm(), load);
    }
    crate::results::write_text_atomic(&out.join("trip.csv"), &text)?;
    crate::results::write_json_atomic(&out.join("trip.json"), &summary)?;
    let series =
        |label: &str, f: &dyn Fn(&TripRow) -> f64| Series { label: label.into(), points: rows.iter().step_by(10).map(|r| (r.t_s, f(r), 0.0)).collect() };
    write_chart(
        &out.join("trip"),
        &Chart {
            title: "The arm's trip: the palm's speed and acceleration, and the load on the grasp",
            x_label: "time (s)",
            y_label: "m/s, m/s², ×g",
            y_range: None,
            x_decimals: 1,
        },
        &[
            series("palm speed (m/s)", &|r| r.velocity.norm()),
            series("palm acceleration (m/s²)", &|r| r.acceleration.norm()),
            series("|g − a| / g", &|r| r.load_factor(g)),
        ],
    )?;
    Ok(summary)
}

/// The scene's gravity (the simulation's setting, standard gravity otherwise).
fn scene_gravity(scene: &Scene) -> f64 {
    use liftcell_core::backend::Backend;
    liftcell_sim_rapier::SimRapierPlugin::scene_settings(scene).map_or(9.81, |s| s.gravity_m_s2)
}
