//! The emulated hand's model: its servos, controllers and grasps over the simulation's
//! world, ticked by the physics thread or in lockstep with the host.

use super::*;

impl Hand {
    pub(crate) fn event(&mut self, what: impl Into<String>) {
        let t = self.start.elapsed().as_secs_f64();
        self.events.push((t, what.into()));
        if self.events.len() > 1000 {
            self.events.remove(0);
        }
    }

    pub(crate) fn positions_deg(&self) -> [f64; NUM_AXES] {
        thesis_rad_to_firmware_deg(&self.world.joint_state().0)
    }

    /// Measured velocities; an unpowered axis rests (the SDH's gears are self-locking), so
    /// it reads 0 rather than the simulation's residual joint motion.
    pub(crate) fn velocities_deg(&self) -> [f64; NUM_AXES] {
        let v = thesis_rad_to_firmware_deg(&self.world.joint_state().1);
        std::array::from_fn(|a| if self.power[a] { v[a] } else { 0.0 })
    }

    pub(crate) fn states(&self) -> [f64; NUM_AXES] {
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
    pub(crate) fn begin_move(&mut self) -> Result<f64, ErrorCode> {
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
    pub(crate) fn plan_move(&mut self, v_deg_s: &[f64; NUM_AXES]) -> Result<f64, ErrorCode> {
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
    pub(crate) fn select_grasp(&mut self, n: usize) -> Result<f64, ErrorCode> {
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
    pub(crate) fn grip(&mut self, close: f64, velocity: f64) -> Result<f64, ErrorCode> {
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
    pub(crate) fn end_move(&mut self) {
        self.cancel_move();
        self.ref_v = [0.0; NUM_AXES];
    }

    /// `con=N`: a new controller type with its default targets, as the vendor library
    /// documents for firmware ≥ 0.0.2.7: the pose controller 40 °/s, 100 °/s² and target
    /// angles 0°; the velocity controllers 0 °/s (and 100 °/s² with acceleration). A running
    /// move ends.
    pub(crate) fn set_controller(&mut self, c: Controller) {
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
    pub(crate) fn stop(&mut self) {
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
    pub(crate) fn cancel_move(&mut self) {
        self.pose_move = false;
        self.stop_on_contact = false;
        self.move_v = [0.0; NUM_AXES];
    }

    pub(crate) fn place(&mut self, obj: &PlaceObject) {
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
    pub(crate) fn step(&mut self) {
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
    pub(crate) fn apply_presses(&mut self) {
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

    pub(crate) fn timestamp_ms(&self) -> u32 {
        (self.ticks as f64 * 1000.0 / self.rate_hz).round() as u32
    }

    pub(crate) fn frame(&self) -> FullFrame {
        FullFrame { timestamp_ms: self.timestamp_ms(), pads: self.texels.pads.clone() }
    }

    /// The host's connection closed: every move ends and every axis is powered off. Under
    /// the velocity controllers the target velocities are the motion, so they become zero
    /// (a later power-on does not move); under the pose controller they are the speed of the
    /// next `m` and stay, as on `stop`.
    pub(crate) fn disconnect(&mut self) {
        self.power = [false; NUM_AXES];
        self.end_move();
        if self.controller != Controller::Pose {
            self.target_v = [0.0; NUM_AXES];
        }
        self.connected = false;
        self.event("connection closed: motion stopped, power off");
    }

    pub(crate) fn status(&self) -> Status {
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
