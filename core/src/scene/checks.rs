//! The scene's value checks: every field against its bound, each problem at its field path
//! (located in the file by [`Scene::issue_at`]).

use super::*;

impl Scene {
    pub(crate) fn value_issues(&self) -> Vec<SceneIssue> {
        self.check().into_iter().map(|(field, message)| self.issue_at(&field, format!("{field}: {message}"))).collect()
    }

    /// Every value check, as `(field path, message)`.
    fn check(&self) -> Issues {
        let mut out = Issues::new();
        self.check_hand_and_camera(&mut out);
        self.check_controller(&mut out);
        self.check_feed(&mut out);
        self.learner.check(&mut out);
        self.experiment.check(&mut out);
        self.check_arm(&mut out);
        out
    }

    /// `arm:`: its values, then its URDF's chain, home posture and the trip it plans.
    fn check_arm(&self, bad: &mut Issues) {
        let Some(arm) = &self.arm else { return };
        let before = bad.len();
        arm.check(bad);
        if bad.len() > before {
            return;
        }
        let robot = match crate::kinematics::read_urdf(&arm.urdf) {
            Ok(robot) => robot,
            Err(e) => return bad.push("arm.urdf", e.to_string()),
        };
        if !robot.links.iter().any(|l| l.name == arm.tool_link) {
            let links: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
            bad.push("arm.tool_link", format!("{} has no link `{}`; its links: {}", arm.urdf.display(), arm.tool_link, links.join(", ")));
            return;
        }
        match crate::arm::ArmModel::from_robot(&robot, &arm.urdf.display().to_string(), &arm.tool_link) {
            Err(e) => bad.push("arm.urdf", e.to_string()),
            Ok(model) if model.dof() != arm.home_rad.len() => {
                bad.push("arm.home_rad", format!("expected {} angles, one per joint of {}, got {}", model.dof(), arm.urdf.display(), arm.home_rad.len()))
            }
            Ok(model) => {
                // The trip must be possible and over before the hold ends (the hand opens
                // then), with a second for the head to settle where it was set down.
                let pick = crate::kinematics::palm_mount();
                for place in crate::arm::config::checked_places(arm, &pick) {
                    match crate::arm::path::plan_trip(&model, arm, &pick, &place) {
                        Err(e) => {
                            bad.push("arm.place", e.to_string());
                            return;
                        }
                        Ok(trip) if trip.duration_s() + 1.0 > self.controller.hold_s => {
                            let p = place.translation.vector;
                            bad.push(
                                "controller.hold_s",
                                format!(
                                    "the arm's trip to ({:.3}, {:.3}, {:.3}) takes {:.2} s: the hold must last at least a second longer",
                                    p.x,
                                    p.y,
                                    p.z,
                                    trip.duration_s()
                                ),
                            );
                            return;
                        }
                        Ok(_) => {}
                    }
                }
            }
        }
    }

    /// The URDF, the pre-grasp posture, the pads' calibration and the camera's placement.
    fn check_hand_and_camera(&self, bad: &mut Issues) {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let urdf = self.urdf_path();
        if !urdf.is_file() {
            bad.push("hand.urdf", format!("no URDF file at {} (paths are relative to the file that names them)", urdf.display()));
        }
        if self.hand.pregrasp_rad.len() != NUM_JOINTS {
            bad.push("hand.pregrasp_rad", format!("expected {NUM_JOINTS} joint angles (thesis order θ0…θ6), got {}", self.hand.pregrasp_rad.len()));
        }
        if self.hand.pregrasp_rad.iter().any(|v| !v.is_finite()) {
            bad.push("hand.pregrasp_rad", "every angle must be finite");
        }
        for (name, v) in [("camera.position_m", &self.camera.position_m), ("camera.look_at_m", &self.camera.look_at_m)] {
            if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                bad.push(name, format!("expected 3 finite coordinates [x, y, z] in metres, got {v:?}"));
            }
        }
        if let Some(r) = self.camera.source.ros2() {
            for (name, topic) in [("camera.source.depth", &r.depth), ("camera.source.info", &r.info)] {
                if let Err(m) = check_ros_topic(topic) {
                    bad.push(name, m);
                }
            }
            if r.depth == r.info {
                bad.push("camera.source.info", "must be another topic than the depth image's");
            }
            for (name, v) in [("camera.source.max_age_s", r.max_age_s), ("camera.source.timeout_s", r.timeout_s)] {
                if let Some(m) = crate::limits::CAMERA_WAIT_S.check(v) {
                    bad.push(name, m);
                }
            }
            if matches!(r.domain, Some(d) if d > 232) {
                bad.push("camera.source.domain", format!("must be a DDS domain id 0–232, got {}", r.domain.unwrap_or_default()));
            }
        }
        if let Some(LiveConfig { domain: Some(d) }) = &self.live
            && *d > 232
        {
            bad.push("live.domain", format!("must be a DDS domain id 0–232, got {d}"));
        }
        let pads = &self.hand.pads;
        for (name, v) in [("hand.pads.texel_width_mm", pads.texel_width_mm), ("hand.pads.texel_height_mm", pads.texel_height_mm)] {
            if !positive(v) {
                bad.push(name, format!("must be positive, got {v}"));
            }
        }
        // The same bound as `sdh-emulator --pa-per-count`.
        if let Some(m) = crate::limits::PAD_PA_PER_COUNT.check(pads.pressure_pa_per_count) {
            bad.push("hand.pads.pressure_pa_per_count", m);
        }
    }

    /// Rates, durations, gains, the load release, and the kinematics a preshape needs.
    fn check_controller(&self, bad: &mut Issues) {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let urdf = self.urdf_path();
        let c = &self.controller;
        if let Some(m) = crate::limits::CONTROL_RATE_HZ.check(c.rate_hz) {
            bad.push("controller.rate_hz", m);
        }
        for (name, v) in [
            ("controller.hold_s", c.hold_s),
            ("controller.closing_timeout_s", c.closing_timeout_s),
            ("controller.contact_lost_s", c.contact_lost_s),
            ("controller.opening_timeout_s", c.opening_timeout_s),
        ] {
            if let Some(m) = crate::limits::DURATION_S.check(v) {
                bad.push(name, m);
            }
        }
        for (name, v) in [
            ("controller.v_close_rad_s", c.v_close_rad_s),
            ("controller.kv_open", c.kv_open),
            ("controller.kv_close", c.kv_close),
            ("controller.opening_tolerance_rad", c.opening_tolerance_rad),
            ("controller.max_joint_velocity_rad_s", c.max_joint_velocity_rad_s),
        ] {
            if !positive(v) {
                bad.push(name, format!("must be positive, got {v}"));
            }
        }
        if let LoadRelease::AfterSettle { tolerance, ticks } = c.load_release
            && (!positive(tolerance) || ticks == 0)
        {
            bad.push("controller.load_release", "AfterSettle needs tolerance > 0 and ticks ≥ 1");
        }
        if c.preshape == crate::control::Preshape::ParallelPads
            && urdf.is_file()
            && let Err(e) = crate::kinematics::HandKinematics::cached(&urdf)
        {
            bad.push("controller.preshape", format!("ParallelPads needs the hand's kinematics: {e}"));
        }
    }

    /// The feed's entries (their types are checked against the registry later).
    fn check_feed(&self, bad: &mut Issues) {
        if self.food.types.is_empty() {
            bad.push("food.types", "the feed needs at least one food type");
        }
        for (i, t) in self.food.types.iter().enumerate() {
            if !(t.weight.is_finite() && t.weight > 0.0) {
                bad.push(format!("food.types[{i}].weight"), format!("must be positive, got {}", t.weight));
            }
            if self.food.types[..i].iter().any(|u| u.food_type == t.food_type) {
                bad.push(format!("food.types[{i}]"), format!("`{}` is listed twice", t.food_type));
            }
        }
    }
}
