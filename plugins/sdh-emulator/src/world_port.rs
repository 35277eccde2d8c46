//! The world port (JSON lines, emulator-only): place and remove objects, press a pad,
//! inject faults and read the emulator's status.

use super::*;

pub(crate) fn serve_world(mut stream: TcpStream, shared: Arc<Shared>) {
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
            replies.push(world_reply(&shared, &line));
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

/// The answer to one request line of the world port (JSON in, JSON out): `{"ok": true}`, the
/// status, or `{"ok": false, "error": …}` naming what is wrong.
pub(crate) fn world_reply(shared: &Shared, line: &str) -> serde_json::Value {
    match serde_json::from_str::<WorldRequest>(line) {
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_world_port_applies_good_requests_and_names_the_field_of_a_bad_one() {
        let e = test_emulator();
        let ok = serde_json::json!({ "ok": true });
        assert_eq!(world_reply(&e.shared, r#"{"press": {"pad": 1, "force_n": 10}}"#), ok);
        assert_eq!(e.shared.lock().press_n[1], 10.0);
        let bad = world_reply(&e.shared, r#"{"press": {"pad": 9, "force_n": 10}}"#);
        assert_eq!(bad["ok"], false);
        assert!(bad["error"].as_str().unwrap().contains("press.pad"), "{bad}");
        assert_eq!(world_reply(&e.shared, r#"{"load": {"released": true}}"#), ok);
        assert!(e.shared.lock().host_loads);
        assert_eq!(world_reply(&e.shared, r#""clear""#), ok);
        let status = world_reply(&e.shared, r#""status""#);
        assert!(status.get("ticks").is_some(), "{status}");
        let unknown = world_reply(&e.shared, r#"{"fly": {}}"#);
        assert_eq!(unknown["ok"], false);
        assert!(unknown["error"].as_str().unwrap().contains("fly"), "{unknown}");
    }
}
