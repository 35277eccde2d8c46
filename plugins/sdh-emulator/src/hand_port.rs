//! The hand port: the SDH2's ASCII and binary protocols, each request answered from and
//! applied to the emulated hand.

use super::*;

pub(crate) enum Reply {
    Bytes(Vec<u8>),
    Close,
}

pub(crate) fn serve_hand(mut stream: TcpStream, shared: Arc<Shared>) {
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
pub(crate) fn count_command(shared: &Shared) -> Result<(), ()> {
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

pub(crate) fn is_motion(name: &str) -> bool {
    matches!(name, "v" | "p" | "m" | "a" | "tpap" | "tvav")
}

/// Applies a set command to the hand; returns the echoed values or an error code.
pub(crate) fn apply_set(shared: &Shared, name: &str, values: &[f64; NUM_AXES]) -> Result<[f64; NUM_AXES], ErrorCode> {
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
pub(crate) fn wait_move(shared: &Shared) -> Result<(), ErrorCode> {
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
pub(crate) fn lockstep_move(shared: &Shared) {
    if shared.lockstep {
        shared.lock().step();
        shared.ticked.notify_all();
    }
}

pub(crate) fn get_values(h: &Hand, name: &str) -> Option<[f64; NUM_AXES]> {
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

pub(crate) fn format_values(name: &str, v: &[f64]) -> String {
    let list: Vec<String> = v.iter().map(|x| format!("{x:.3}")).collect();
    format!("{}={}\r\n", name.to_ascii_uppercase(), list.join(","))
}

pub(crate) fn handle_ascii(shared: &Shared, line: &str) -> Reply {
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

pub(crate) fn handle_binary(shared: &Shared, req: &BinaryRequest) -> Reply {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn ask(e: &Emulator, line: &str) -> String {
        match handle_ascii(&e.shared, line) {
            Reply::Bytes(b) => String::from_utf8(b).unwrap(),
            Reply::Close => "<closed>".into(),
        }
    }

    fn error(c: ErrorCode) -> String {
        format!("E{}\r\n", c.0)
    }

    #[test]
    fn the_hand_port_answers_its_identity_and_refuses_what_it_cannot_do_with_the_firmware_codes() {
        let e = test_emulator();
        assert_eq!(ask(&e, "ver"), format!("VER={FIRMWARE}\r\n"));
        assert_eq!(ask(&e, "numaxis"), "NUMAXIS=7\r\n");
        assert_eq!(ask(&e, "sn"), "SN=4242\r\n");
        // Power-up runs the pose controller; `con=N` switches and is read back.
        assert_eq!(ask(&e, "con"), "CON=0\r\n");
        assert_eq!(ask(&e, "con=1"), "CON=1\r\n");
        assert_eq!(ask(&e, "con"), "CON=1\r\n");
        assert_eq!(ask(&e, "con=9"), error(ErrorCode::RANGE));
        assert_eq!(ask(&e, "con=x"), error(ErrorCode::COMMAND_FORMAT));
        assert_eq!(ask(&e, "vp=2"), error(ErrorCode::RANGE));
        // An axis index past the seventh, or not a number.
        assert_eq!(ask(&e, "p(7)"), error(ErrorCode::INDEX_OUT_OF_BOUNDS));
        assert_eq!(ask(&e, "p(x)"), error(ErrorCode::COMMAND_FORMAT));
        // A grip needs both its close ratio and its velocity.
        assert_eq!(ask(&e, "grip=0.5"), error(ErrorCode::NOT_ENOUGH_PARAMETERS));
        assert_eq!(ask(&e, ""), "", "an empty line is no command");
    }
}
