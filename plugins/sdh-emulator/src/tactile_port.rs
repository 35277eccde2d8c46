//! The tactile port: the DSACON32m's framed protocol (requests and push mode) over the
//! emulated pads' texels.

use super::*;

pub(crate) fn matrix_info(m: usize, cal: &PadCalibration) -> MatrixInfo {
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

pub(crate) fn serve_tactile(mut stream: TcpStream, shared: Arc<Shared>) {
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
pub(crate) fn tactile_reply(p: &Packet, cal: &PadCalibration) -> Option<Packet> {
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
pub(crate) struct Pusher {
    last_sent_tick: u64,
    next_push: Instant,
}

impl Pusher {
    /// The frame to push now, if one is due: in lockstep one per physics tick, else at the
    /// DSACON32m's push rate. Waits at most about a millisecond.
    pub(crate) fn next_frame(&mut self, shared: &Shared) -> Option<FullFrame> {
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
pub(crate) fn write_nonblocking(stream: &mut TcpStream, mut bytes: &[u8]) -> std::io::Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn ask(id: u8, payload: Vec<u8>) -> Packet {
        tactile_reply(&Packet::new(id, payload), &PadCalibration::default()).expect("every request is answered")
    }

    #[test]
    fn each_pad_describes_its_own_matrix_and_a_pad_that_is_not_there_is_an_error() {
        let cal = PadCalibration::default();
        for m in 0..NUM_PADS {
            let reply = ask(id::MATRIX_INFO, vec![m as u8]);
            assert_eq!(reply.id, id::MATRIX_INFO);
            let info = MatrixInfo::decode(&reply.payload).unwrap();
            assert_eq!((usize::from(info.cells_x), usize::from(info.cells_y)), pad_cells(m), "pad {m}");
            assert_eq!(info.error, 0);
            assert_eq!(info.texel_width_mm, cal.texel_width_mm as f32);
            assert_eq!(info.full_scale, f32::from(dsa_wire::TEXEL_MAX));
        }
        let bad = ask(id::MATRIX_INFO, vec![NUM_PADS as u8]);
        assert_eq!(u16::from_le_bytes([bad.payload[0], bad.payload[1]]), 1, "matrix {NUM_PADS} does not exist");
        assert_eq!(ask(id::MATRIX_INFO, vec![]).payload[0], 1, "no matrix named");
    }

    #[test]
    fn the_controller_and_sensor_describe_six_pads_and_a_loop_echoes() {
        let s = dsa_wire::SensorInfo::decode(&ask(id::SENSOR_INFO, vec![]).payload).unwrap();
        assert_eq!(usize::from(s.matrices), NUM_PADS);
        let c = ControllerInfo::decode(&ask(id::CONTROLLER_INFO, vec![]).payload).unwrap();
        assert_eq!(c.error, 0);
        assert_eq!(ask(id::LOOP, vec![1, 2, 3]).payload, vec![1, 2, 3]);
    }

    #[test]
    fn sensitivity_and_threshold_check_the_matrix_and_unknown_requests_get_an_error_word() {
        // set = [flags, matrix, value]: a real matrix is acknowledged, another refused.
        assert_eq!(ask(id::SET_SENSITIVITY, vec![0, 2, 0, 0, 0, 63]).payload, vec![0, 0]);
        assert_eq!(ask(id::SET_SENSITIVITY, vec![0, 9, 0, 0, 0, 63]).payload, vec![1, 0]);
        assert_eq!(ask(id::SET_SENSITIVITY, vec![0, 2]).payload, vec![1, 0], "a short request is refused");
        assert_eq!(ask(id::SET_THRESHOLD, vec![0, 1, 10, 0]).payload, vec![0, 0]);
        let got = dsa_wire::SensitivityInfo::decode(&ask(id::GET_SENSITIVITY, vec![3]).payload).unwrap();
        assert_eq!((got.error, got.current), (0, 0.5));
        assert_eq!(ask(id::GET_THRESHOLD, vec![3]).payload, vec![0, 0, 10, 0]);
        assert_eq!(ask(id::GET_THRESHOLD, vec![7]).payload[0], 1);
        assert_eq!(ask(0x7E, vec![]).payload, vec![1, 0], "an id the controller does not know");
    }
}
