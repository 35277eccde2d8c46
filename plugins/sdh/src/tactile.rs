//! The DSACON32m tactile-controller client: info queries, acquisition setup, push-mode frames.

use crate::dsa_wire::{ControllerInfo, FrameDecoder, FullFrame, MatrixInfo, Packet, SensorInfo, flags, id};
use crate::link::Link;
use crate::settings::Endpoint;
use liftcell_core::hand::{NUM_PADS, pad_cells};
use std::time::{Duration, Instant};

/// What went wrong with the tactile controller.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TactileError {
    /// The link failed or closed.
    #[error("tactile link: {0}")]
    Link(String),
    /// No reply or frame within the timeout.
    #[error("tactile controller: no {what} within {ms} ms")]
    Timeout {
        /// What was awaited.
        what: String,
        /// The timeout.
        ms: u64,
    },
    /// A reply that does not make sense.
    #[error("tactile controller: {0}")]
    Protocol(String),
    /// A reply that does not decode.
    #[error("tactile controller: {0}")]
    Decode(#[from] liftcell_sdh_wire::dsa_wire::DecodeError),
}

/// A connected DSACON32m.
#[derive(Debug)]
pub struct TactileClient {
    link: Link,
    decoder: FrameDecoder,
    latest: Option<FullFrame>,
    timeout: Duration,
    /// Full frames received.
    pub frames: u64,
}

impl TactileClient {
    /// Connects.
    pub fn connect(endpoint: &Endpoint, timeout: Duration) -> Result<Self, TactileError> {
        let link = Link::open(endpoint, timeout).map_err(|e| TactileError::Link(format!("cannot connect to the tactile controller at {endpoint:?}: {e}")))?;
        Ok(Self { link, decoder: FrameDecoder::default(), latest: None, timeout, frames: 0 })
    }

    /// Frames dropped for a bad CRC.
    pub fn crc_errors(&self) -> u64 {
        self.decoder.crc_errors
    }

    fn pump(&mut self, deadline: Instant) -> Result<Option<Packet>, TactileError> {
        let mut buf = [0u8; 2048];
        loop {
            if let Some(p) = self.decoder.next_packet() {
                return Ok(Some(p));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            let n = self.link.read_some(&mut buf).map_err(|e| TactileError::Link(e.to_string()))?;
            self.decoder.push(&buf[..n]);
        }
    }

    fn keep_frame(&mut self, p: &Packet) {
        if p.id == id::FULL_FRAME
            && let Ok(f) = FullFrame::decode(&p.payload)
        {
            self.frames += 1;
            self.latest = Some(f);
        }
    }

    /// Sends a request and waits for the packet with the same id (frames arriving meanwhile
    /// are kept).
    pub fn request(&mut self, packet_id: u8, payload: Vec<u8>) -> Result<Packet, TactileError> {
        self.link.send(&Packet::new(packet_id, payload).encode()).map_err(|e| TactileError::Link(e.to_string()))?;
        let deadline = Instant::now() + self.timeout;
        while let Some(p) = self.pump(deadline)? {
            if p.id == packet_id {
                return Ok(p);
            }
            self.keep_frame(&p);
        }
        Err(TactileError::Timeout { what: format!("reply to packet {packet_id:#04x}"), ms: self.timeout.as_millis() as u64 })
    }

    /// Controller info.
    pub fn controller_info(&mut self) -> Result<ControllerInfo, TactileError> {
        let p = self.request(id::CONTROLLER_INFO, Vec::new())?;
        ControllerInfo::decode(&p.payload).map_err(TactileError::Decode)
    }

    /// Sensor info.
    pub fn sensor_info(&mut self) -> Result<SensorInfo, TactileError> {
        let p = self.request(id::SENSOR_INFO, Vec::new())?;
        SensorInfo::decode(&p.payload).map_err(TactileError::Decode)
    }

    /// Matrix info of matrix `m`.
    pub fn matrix_info(&mut self, m: u8) -> Result<MatrixInfo, TactileError> {
        let p = self.request(id::MATRIX_INFO, vec![m])?;
        MatrixInfo::decode(&p.payload).map_err(TactileError::Decode)
    }

    /// Checks the sensor layout against the six pads liftcell expects.
    pub fn check_layout(&mut self) -> Result<(), TactileError> {
        let s = self.sensor_info()?;
        if usize::from(s.matrices) != NUM_PADS {
            return Err(TactileError::Protocol(format!("{} tactile matrices, expected {NUM_PADS}", s.matrices)));
        }
        for m in 0..NUM_PADS {
            let info = self.matrix_info(m as u8)?;
            let (x, y) = pad_cells(m);
            if (usize::from(info.cells_x), usize::from(info.cells_y)) != (x, y) {
                return Err(TactileError::Protocol(format!("matrix {m} is {}×{}, expected {x}×{y}", info.cells_x, info.cells_y)));
            }
        }
        Ok(())
    }

    /// Starts push mode, RLE-encoded. Any `rate` > 0 asks for frames as fast as the
    /// controller can (about 30 per second); 0 would mean one frame. Errors carry the
    /// controller's error code.
    pub fn start_push(&mut self, rate: u16) -> Result<(), TactileError> {
        let mut payload = vec![flags::ACQUIRE | flags::RLE];
        payload.extend_from_slice(&rate.to_le_bytes());
        let p = self.request(id::CONFIGURE_ACQUISITION, payload)?;
        match p.payload.as_slice() {
            [0, 0, ..] => Ok(()),
            [a, b, ..] => Err(TactileError::Protocol(format!("configure acquisition answered error {}", u16::from_le_bytes([*a, *b])))),
            _ => Err(TactileError::Protocol("short acknowledge".into())),
        }
    }

    /// Stops acquisition (what the vendor's close does: frame rate 0).
    pub fn stop(&mut self) {
        let _ = self.link.send(&Packet::new(id::CONFIGURE_ACQUISITION, vec![0, 0, 0]).encode());
        self.link.shutdown();
    }

    /// Reads whatever frames have arrived and returns the latest (real-time pacing). It reads
    /// the link without waiting: everything the controller has pushed since the last call.
    pub fn latest(&mut self) -> Result<Option<&FullFrame>, TactileError> {
        let mut buf = [0u8; 4096];
        loop {
            while let Some(p) = self.decoder.next_packet() {
                self.keep_frame(&p);
            }
            let n = self.link.read_available(&mut buf).map_err(|e| TactileError::Link(e.to_string()))?;
            if n == 0 {
                break;
            }
            self.decoder.push(&buf[..n]);
        }
        Ok(self.latest.as_ref())
    }

    /// Waits for a frame newer than the one stamped `after` (any frame when `None`):
    /// lockstep pacing, where the emulator pushes one frame per physics tick.
    pub fn frame_after(&mut self, after: Option<u32>) -> Result<&FullFrame, TactileError> {
        let deadline = Instant::now() + self.timeout;
        let fresh = |f: &FullFrame| after.is_none_or(|t| f.timestamp_ms > t);
        loop {
            if self.latest.as_ref().is_some_and(fresh) {
                break;
            }
            match self.pump(deadline)? {
                Some(p) => self.keep_frame(&p),
                None => return Err(TactileError::Timeout { what: "tactile frame".into(), ms: self.timeout.as_millis() as u64 }),
            }
        }
        self.latest.as_ref().ok_or_else(|| TactileError::Protocol("no frame".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// Real-time pacing reads the link: frames the controller pushed between two control ticks
    /// are all taken, the newest kept, without waiting for one more.
    #[test]
    fn latest_takes_every_pushed_frame_without_waiting() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let mut t = TactileClient::connect(&Endpoint::Tcp { host: "127.0.0.1".into(), port }, Duration::from_secs(2)).unwrap();
        let (mut controller, _) = listener.accept().unwrap();
        assert!(t.latest().unwrap().is_none(), "nothing pushed yet");
        let frame = |ms: u32| {
            let mut f = FullFrame { timestamp_ms: ms, pads: std::array::from_fn(|i| vec![0; pad_cells(i).0 * pad_cells(i).1]) };
            f.pads[1][7] = 3500;
            Packet::new(id::FULL_FRAME, f.encode(true)).encode()
        };
        // The power-up noise, then two frames pushed before the host looks.
        controller.write_all(b"\x1b[5n").unwrap();
        controller.write_all(&[frame(33), frame(66)].concat()).unwrap();
        controller.flush().unwrap();
        let deadline = Instant::now() + Duration::from_secs(2);
        while t.frames < 2 {
            assert!(Instant::now() < deadline, "frames pushed but never read");
            t.latest().unwrap();
        }
        let f = t.latest().unwrap().unwrap();
        assert_eq!((f.timestamp_ms, f.pads[1][7]), (66, 3500));
        // Nothing new: the same frame, at once.
        let start = Instant::now();
        assert_eq!(t.latest().unwrap().unwrap().timestamp_ms, 66);
        assert!(start.elapsed() < Duration::from_millis(500));
    }
}
