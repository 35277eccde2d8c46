//! The DSACON32m tactile controller's wire format (docs/sdh_protocol.md §2): framing with the quirky
//! CRC16, the info packets, acquisition setup, and full frames with or without run-length
//! encoding. [`FrameDecoder`] takes the byte stream in any pieces, re-synchronises on the
//! `AA AA AA` preamble, and counts (then drops) frames whose CRC is wrong.

use crate::crc;
/// Number of tactile matrices (pads) on the SDH.
pub const NUM_PADS: usize = 6;

/// Texel grid `(cells_x, cells_y)` of matrix `m` (= finger·2 + part): proximal 6×14, distal
/// 6×13 (docs/sdh_protocol.md §2).
pub const fn pad_cells(m: usize) -> (usize, usize) {
    if m.is_multiple_of(2) { (6, 14) } else { (6, 13) }
}

/// The preamble of every frame.
pub const PREAMBLE: [u8; 3] = [0xAA, 0xAA, 0xAA];
/// Largest payload accepted (a full frame of 486 texels is under 1 kB).
pub const MAX_PAYLOAD: usize = 4096;
/// Total texels of the six matrices.
pub const NUM_TEXELS: usize = 486;
/// Largest texel value (12 bits).
pub const TEXEL_MAX: u16 = 4095;

/// Packet ids.
pub mod id {
    /// Full frame.
    pub const FULL_FRAME: u8 = 0x00;
    /// Controller info.
    pub const CONTROLLER_INFO: u8 = 0x01;
    /// Sensor info.
    pub const SENSOR_INFO: u8 = 0x02;
    /// Configure acquisition.
    pub const CONFIGURE_ACQUISITION: u8 = 0x03;
    /// Loop.
    pub const LOOP: u8 = 0x06;
    /// State.
    pub const STATE: u8 = 0x0A;
    /// Matrix info (payload: matrix index).
    pub const MATRIX_INFO: u8 = 0x0B;
    /// Set sensitivity.
    pub const SET_SENSITIVITY: u8 = 0x0F;
    /// Get sensitivity.
    pub const GET_SENSITIVITY: u8 = 0x12;
    /// Set threshold.
    pub const SET_THRESHOLD: u8 = 0x13;
    /// Get threshold.
    pub const GET_THRESHOLD: u8 = 0x14;
}

/// Acquisition flags (packet 0x03).
pub mod flags {
    /// Acquire frames.
    pub const ACQUIRE: u8 = 1 << 7;
    /// One frame only.
    pub const SINGLE_SHOT: u8 = 1 << 6;
    /// Run-length encode frames.
    pub const RLE: u8 = 1 << 0;
}

/// One frame: an id and its payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// Packet id.
    pub id: u8,
    /// Payload bytes.
    pub payload: Vec<u8>,
}

impl Packet {
    /// A packet.
    pub fn new(id: u8, payload: Vec<u8>) -> Self {
        Self { id, payload }
    }

    /// Wire bytes: preamble, id, length, payload and (when there is a payload) the CRC over
    /// id, length and payload.
    pub fn encode(&self) -> Vec<u8> {
        let len = self.payload.len() as u16;
        let mut out = Vec::with_capacity(8 + self.payload.len());
        out.extend_from_slice(&PREAMBLE);
        out.push(self.id);
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&self.payload);
        if len > 0 {
            let c = crc::crc16(&out[3..]);
            out.extend_from_slice(&c.to_le_bytes());
        }
        out
    }
}

/// Streaming frame decoder.
#[derive(Debug, Default, Clone)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    /// Frames dropped because their CRC was wrong.
    pub crc_errors: u64,
    /// Bytes skipped while looking for a preamble.
    pub skipped_bytes: u64,
}

impl FrameDecoder {
    /// Appends bytes read from the link.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete, CRC-checked packet, if any.
    pub fn next_packet(&mut self) -> Option<Packet> {
        loop {
            // Find the preamble.
            let start = self.buf.windows(3).position(|w| w == PREAMBLE);
            match start {
                Some(0) => {}
                Some(n) => {
                    self.skipped_bytes += n as u64;
                    self.buf.drain(..n);
                }
                None => {
                    // Keep up to two trailing 0xAA that may start a preamble.
                    let keep = self.buf.iter().rev().take(2).take_while(|&&b| b == 0xAA).count();
                    let n = self.buf.len() - keep;
                    self.skipped_bytes += n as u64;
                    self.buf.drain(..n);
                    return None;
                }
            }
            // A fourth 0xAA means the preamble starts one byte later (ids are never 0xAA).
            if self.buf.len() >= 4 && self.buf[3] == 0xAA {
                self.buf.remove(0);
                self.skipped_bytes += 1;
                continue;
            }
            if self.buf.len() < 6 {
                return None;
            }
            let id = self.buf[3];
            let len = usize::from(u16::from_le_bytes([self.buf[4], self.buf[5]]));
            if len > MAX_PAYLOAD {
                self.buf.drain(..1);
                self.skipped_bytes += 1;
                continue;
            }
            let total = 6 + len + if len > 0 { 2 } else { 0 };
            if self.buf.len() < total {
                return None;
            }
            if len > 0 {
                let got = u16::from_le_bytes([self.buf[total - 2], self.buf[total - 1]]);
                if crc::crc16(&self.buf[3..6 + len]) != got {
                    self.crc_errors += 1;
                    // Drop this preamble and look for the next one.
                    self.buf.drain(..1);
                    continue;
                }
            }
            let payload = self.buf[6..6 + len].to_vec();
            self.buf.drain(..total);
            return Some(Packet { id, payload });
        }
    }
}

/// Run-length encodes texels: each unit is a u16 with the value in bits 0–11 and the repeat
/// count (1–15) in bits 12–15.
pub fn rle_encode(texels: &[u16]) -> Vec<u16> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < texels.len() {
        let v = texels[i].min(TEXEL_MAX);
        let mut n = 1;
        while i + n < texels.len() && n < 15 && texels[i + n].min(TEXEL_MAX) == v {
            n += 1;
        }
        out.push(v | ((n as u16) << 12));
        i += n;
    }
    out
}

/// Why a DSACON32m payload does not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// A reply shorter than its layout.
    #[error("{what} of {got} bytes, expected {expected}")]
    Short {
        /// Which reply.
        what: &'static str,
        /// Its length, bytes.
        got: usize,
        /// Its layout's length, bytes.
        expected: usize,
    },
    /// A full frame's payload that is not a header and whole texel words.
    #[error("full frame payload of {0} bytes")]
    FramePayload(usize),
    /// A full frame with another texel count than the six pads have.
    #[error("full frame with {got} texels, expected {expected}")]
    TexelCount {
        /// Texels sent.
        got: usize,
        /// Texels of the six pads.
        expected: usize,
    },
    /// A texel above the 12-bit range.
    #[error("texel value {0} above 12 bits")]
    TexelRange(u16),
    /// A run-length unit that repeats nothing.
    #[error("RLE unit with a repeat count of 0")]
    RleZeroRun,
    /// Run-length data past the texel count.
    #[error("RLE data decodes to more than {0} texels")]
    RleOverflow(usize),
    /// Run-length data short of the texel count.
    #[error("RLE data decodes to {got} texels, expected {expected}")]
    RleShort {
        /// Texels decoded.
        got: usize,
        /// Texels expected.
        expected: usize,
    },
}

/// Decodes run-length units into exactly `expected` texels, or says why not.
pub fn rle_decode(units: &[u16], expected: usize) -> Result<Vec<u16>, DecodeError> {
    let mut out = Vec::with_capacity(expected);
    for &u in units {
        let n = usize::from(u >> 12);
        if n == 0 {
            return Err(DecodeError::RleZeroRun);
        }
        if out.len() + n > expected {
            return Err(DecodeError::RleOverflow(expected));
        }
        out.extend(std::iter::repeat_n(u & TEXEL_MAX, n));
    }
    if out.len() != expected {
        return Err(DecodeError::RleShort { got: out.len(), expected });
    }
    Ok(out)
}

/// Texel offset of each matrix in a full frame (matrix index = finger·2 + part).
pub fn matrix_offsets() -> [usize; NUM_PADS] {
    let mut off = [0; NUM_PADS];
    let mut at = 0;
    for (m, o) in off.iter_mut().enumerate() {
        *o = at;
        let (x, y) = pad_cells(m);
        at += x * y;
    }
    off
}

/// A decoded full frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FullFrame {
    /// Controller timestamp, ms.
    pub timestamp_ms: u32,
    /// Six matrices of raw texels, row-major.
    pub pads: [Vec<u16>; NUM_PADS],
}

impl FullFrame {
    /// The payload of packet 0x00.
    pub fn encode(&self, rle: bool) -> Vec<u8> {
        let mut out = Vec::with_capacity(5 + 2 * NUM_TEXELS);
        out.extend_from_slice(&self.timestamp_ms.to_le_bytes());
        out.push(u8::from(rle));
        let all: Vec<u16> = self.pads.iter().flatten().map(|&v| v.min(TEXEL_MAX)).collect();
        let units = if rle { rle_encode(&all) } else { all };
        for u in units {
            out.extend_from_slice(&u.to_le_bytes());
        }
        out
    }

    /// Decodes packet 0x00's payload.
    pub fn decode(payload: &[u8]) -> Result<Self, DecodeError> {
        if payload.len() < 5 || !(payload.len() - 5).is_multiple_of(2) {
            return Err(DecodeError::FramePayload(payload.len()));
        }
        let timestamp_ms = u32::from_le_bytes([payload[0], payload[1], payload[2], payload[3]]);
        let rle = payload[4] & 1 != 0;
        let words: Vec<u16> = payload[5..].chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect();
        let texels = if rle {
            rle_decode(&words, NUM_TEXELS)?
        } else if words.len() == NUM_TEXELS {
            words
        } else {
            return Err(DecodeError::TexelCount { got: words.len(), expected: NUM_TEXELS });
        };
        if let Some(v) = texels.iter().find(|&&v| v > TEXEL_MAX) {
            return Err(DecodeError::TexelRange(*v));
        }
        let off = matrix_offsets();
        let pads = std::array::from_fn(|m| {
            let (x, y) = pad_cells(m);
            texels[off[m]..off[m] + x * y].to_vec()
        });
        Ok(Self { timestamp_ms, pads })
    }
}

/// Controller info (packet 0x01), 18 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerInfo {
    /// Error code.
    pub error: u16,
    /// Serial number.
    pub serial: u32,
    /// Hardware version.
    pub hw_version: u8,
    /// Software version.
    pub sw_version: u16,
    /// Status flags.
    pub status: u8,
    /// Feature flags.
    pub features: u8,
    /// Sensor controller type.
    pub senscon: u8,
    /// Active interface.
    pub interface: u8,
    /// CAN baud rate.
    pub can_baud: u32,
    /// CAN id (one byte in the 18-byte layout; the field sizes are not confirmed).
    pub can_id: u8,
}

impl ControllerInfo {
    /// Payload bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut o = Vec::with_capacity(18);
        o.extend_from_slice(&self.error.to_le_bytes());
        o.extend_from_slice(&self.serial.to_le_bytes());
        o.push(self.hw_version);
        o.extend_from_slice(&self.sw_version.to_le_bytes());
        o.extend_from_slice(&[self.status, self.features, self.senscon, self.interface]);
        o.extend_from_slice(&self.can_baud.to_le_bytes());
        o.push(self.can_id);
        o
    }

    /// From payload bytes (at least 18).
    pub fn decode(p: &[u8]) -> Result<Self, DecodeError> {
        if p.len() < 18 {
            return Err(DecodeError::Short { what: "controller info", got: p.len(), expected: 18 });
        }
        Ok(Self {
            error: u16::from_le_bytes([p[0], p[1]]),
            serial: u32::from_le_bytes([p[2], p[3], p[4], p[5]]),
            hw_version: p[6],
            sw_version: u16::from_le_bytes([p[7], p[8]]),
            status: p[9],
            features: p[10],
            senscon: p[11],
            interface: p[12],
            can_baud: u32::from_le_bytes([p[13], p[14], p[15], p[16]]),
            can_id: p[17],
        })
    }
}

/// Sensor info (packet 0x02), 12 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SensorInfo {
    /// Error code.
    pub error: u16,
    /// Number of matrices (6 on the SDH).
    pub matrices: u16,
    /// Generated by.
    pub generated_by: u16,
    /// Hardware revision.
    pub hw_revision: u8,
    /// Serial number.
    pub serial: u32,
    /// Feature flags.
    pub features: u8,
}

impl SensorInfo {
    /// Payload bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut o = Vec::with_capacity(12);
        o.extend_from_slice(&self.error.to_le_bytes());
        o.extend_from_slice(&self.matrices.to_le_bytes());
        o.extend_from_slice(&self.generated_by.to_le_bytes());
        o.push(self.hw_revision);
        o.extend_from_slice(&self.serial.to_le_bytes());
        o.push(self.features);
        o
    }

    /// From payload bytes.
    pub fn decode(p: &[u8]) -> Result<Self, DecodeError> {
        if p.len() < 12 {
            return Err(DecodeError::Short { what: "sensor info", got: p.len(), expected: 12 });
        }
        Ok(Self {
            error: u16::from_le_bytes([p[0], p[1]]),
            matrices: u16::from_le_bytes([p[2], p[3]]),
            generated_by: u16::from_le_bytes([p[4], p[5]]),
            hw_revision: p[6],
            serial: u32::from_le_bytes([p[7], p[8], p[9], p[10]]),
            features: p[11],
        })
    }
}

/// Matrix info (packet 0x0B), 52 bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatrixInfo {
    /// Error code.
    pub error: u16,
    /// Texel width, mm.
    pub texel_width_mm: f32,
    /// Texel height, mm.
    pub texel_height_mm: f32,
    /// Cells across.
    pub cells_x: u16,
    /// Cells along.
    pub cells_y: u16,
    /// Unique id.
    pub uid: [u8; 6],
    /// Hardware revision.
    pub hw_revision: u8,
    /// Matrix centre, mm.
    pub centre: [f32; 3],
    /// Matrix orientation, deg.
    pub theta: [f32; 3],
    /// Full scale of a texel (4095 for the 12-bit pads), sent as an f32: the vendor's C++
    /// library declares it a float (its Python library reads the same four bytes as an
    /// unsigned integer; the two disagree, and the C++ one is what a host links).
    pub full_scale: f32,
    /// Feature flags.
    pub features: u8,
}

impl MatrixInfo {
    /// Payload bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut o = Vec::with_capacity(52);
        o.extend_from_slice(&self.error.to_le_bytes());
        o.extend_from_slice(&self.texel_width_mm.to_le_bytes());
        o.extend_from_slice(&self.texel_height_mm.to_le_bytes());
        o.extend_from_slice(&self.cells_x.to_le_bytes());
        o.extend_from_slice(&self.cells_y.to_le_bytes());
        o.extend_from_slice(&self.uid);
        o.extend_from_slice(&[0, 0]);
        o.push(self.hw_revision);
        for v in self.centre.iter().chain(&self.theta) {
            o.extend_from_slice(&v.to_le_bytes());
        }
        o.extend_from_slice(&self.full_scale.to_le_bytes());
        o.push(self.features);
        o
    }

    /// From payload bytes.
    pub fn decode(p: &[u8]) -> Result<Self, DecodeError> {
        if p.len() < 52 {
            return Err(DecodeError::Short { what: "matrix info", got: p.len(), expected: 52 });
        }
        let f = |i: usize| f32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]);
        Ok(Self {
            error: u16::from_le_bytes([p[0], p[1]]),
            texel_width_mm: f(2),
            texel_height_mm: f(6),
            cells_x: u16::from_le_bytes([p[10], p[11]]),
            cells_y: u16::from_le_bytes([p[12], p[13]]),
            uid: [p[14], p[15], p[16], p[17], p[18], p[19]],
            hw_revision: p[22],
            centre: [f(23), f(27), f(31)],
            theta: [f(35), f(39), f(43)],
            full_scale: f(47),
            features: p[51],
        })
    }
}

/// The sensitivity of one matrix (reply to [`id::GET_SENSITIVITY`], 11 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensitivityInfo {
    /// Error code.
    pub error: u16,
    /// Adjustment flags.
    pub flags: u8,
    /// The sensitivity set now, 0–1.
    pub current: f32,
    /// The factory sensitivity, 0–1.
    pub factory: f32,
}

impl SensitivityInfo {
    /// Payload bytes: error u16, flags u8, current f32, factory f32 (the vendor library's
    /// `GetMatrixSensitivity` reads exactly these 11).
    pub fn encode(&self) -> Vec<u8> {
        let mut o = Vec::with_capacity(11);
        o.extend_from_slice(&self.error.to_le_bytes());
        o.push(self.flags);
        o.extend_from_slice(&self.current.to_le_bytes());
        o.extend_from_slice(&self.factory.to_le_bytes());
        o
    }

    /// From payload bytes.
    pub fn decode(p: &[u8]) -> Result<Self, DecodeError> {
        if p.len() < 11 {
            return Err(DecodeError::Short { what: "sensitivity info", got: p.len(), expected: 11 });
        }
        let f = |i: usize| f32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]);
        Ok(Self { error: u16::from_le_bytes([p[0], p[1]]), flags: p[2], current: f(3), factory: f(7) })
    }
}

/// The vendor library's default calibration (docs/sdh_protocol.md §2, "Pressure scale"):
/// `calib_pressure` 0.000473 N/mm² at `calib_voltage` 592.1 counts, the ratio its own
/// calibration routine writes for a known force F pressed onto n loaded texels of area A:
/// F/(n²·A) over the mean count. The ROS driver uses the same ratio per texel.
pub const VENDOR_N_PER_MM2_PER_COUNT: f64 = 0.000473 / 592.1;

/// A pad's force as the vendor library computes it from a frame: the pressure of each loaded
/// texel (`VENDOR_N_PER_MM2_PER_COUNT` per count) summed, times the loaded area (loaded texels
/// × texel area). Quadratic in the patch: it reads the true force only on a patch the size of
/// its calibration patch.
pub fn vendor_pad_force_n(texels: &[u16], texel_area_mm2: f64) -> f64 {
    let loaded = texels.iter().filter(|&&v| v > 0).count() as f64;
    let pressure: f64 = texels.iter().map(|&v| f64::from(v) * VENDOR_N_PER_MM2_PER_COUNT).sum();
    pressure * loaded * texel_area_mm2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vendor_formula_is_quadratic_in_the_patch() {
        // The vendor's own calibration: 10 N on 84 loaded texels of 3.4 mm reading a mean c.
        let (n, area) = (84usize, 3.4 * 3.4);
        let c = 10.0 / (n as f64 * area) / n as f64 / VENDOR_N_PER_MM2_PER_COUNT;
        let patch = vec![c.round() as u16; n];
        let f = vendor_pad_force_n(&patch, area);
        assert!((f / 10.0 - 1.0).abs() < 0.01, "reads its calibration force on its calibration patch: {f}");
        // The same pressure on half the texels: half the true force, a quarter in the formula.
        let half = vendor_pad_force_n(&patch[..n / 2], area);
        assert!((half / f - 0.25).abs() < 1e-3, "{half} vs {f}");
    }

    /// The layouts the vendor library reads (its `_ReadMatrixInfo` and
    /// `GetMatrixSensitivity`): the full scale at bytes 47–50 as an f32, the sensitivity
    /// reply's 11 bytes.
    #[test]
    fn matrix_info_and_sensitivity_bytes_are_as_the_vendor_library_reads_them() {
        let m = MatrixInfo {
            error: 0,
            texel_width_mm: 3.4,
            texel_height_mm: 3.4,
            cells_x: 6,
            cells_y: 13,
            uid: [0; 6],
            hw_revision: 1,
            centre: [0.0; 3],
            theta: [0.0; 3],
            full_scale: 4095.0,
            features: 0,
        };
        let bytes = m.encode();
        assert_eq!(bytes.len(), 52);
        assert_eq!(f32::from_le_bytes([bytes[47], bytes[48], bytes[49], bytes[50]]), 4095.0, "read as a float it is 4095, not 5.7e-42");
        let s = SensitivityInfo { error: 0, flags: 0, current: 0.5, factory: 0.5 };
        let b = s.encode();
        assert_eq!(b.len(), 11);
        assert_eq!(&b[3..7], &0.5f32.to_le_bytes());
        assert_eq!(SensitivityInfo::decode(&b).unwrap(), s);
    }

    #[test]
    fn frames_encode_to_the_vendor_bytes() {
        assert_eq!(Packet::new(id::CONFIGURE_ACQUISITION, vec![0x01, 0x00, 0x00]).encode(), [0xAA, 0xAA, 0xAA, 0x03, 0x03, 0x00, 0x01, 0x00, 0x00, 0x2F, 0x6A]);
        assert_eq!(Packet::new(id::CONFIGURE_ACQUISITION, vec![0, 0]).encode(), [0xAA, 0xAA, 0xAA, 0x03, 0x02, 0x00, 0x00, 0x00, 0x4B, 0xB9]);
        assert_eq!(Packet::new(id::MATRIX_INFO, vec![0]).encode(), [0xAA, 0xAA, 0xAA, 0x0B, 0x01, 0x00, 0x00, 0xCB, 0xFB]);
        // No payload, no CRC.
        assert_eq!(Packet::new(id::CONTROLLER_INFO, vec![]).encode(), [0xAA, 0xAA, 0xAA, 0x01, 0x00, 0x00]);
    }

    fn frame(seed: u16) -> FullFrame {
        FullFrame {
            timestamp_ms: 1234 + u32::from(seed),
            pads: std::array::from_fn(|m| {
                let (x, y) = pad_cells(m);
                (0..x * y).map(|i| if (i / 6) % 3 == 0 { (i as u16 * 37 + seed) % 4096 } else { 0 }).collect()
            }),
        }
    }

    #[test]
    fn rle_and_raw_frames_round_trip() {
        for rle in [false, true] {
            let f = frame(3);
            let payload = f.encode(rle);
            assert_eq!(FullFrame::decode(&payload).unwrap(), f);
        }
        let zeros = vec![0u16; NUM_TEXELS];
        let units = rle_encode(&zeros);
        assert_eq!(units.len(), NUM_TEXELS.div_ceil(15), "long runs compress 15:1");
        assert_eq!(rle_decode(&units, NUM_TEXELS).unwrap(), zeros);
        assert_eq!(rle_decode(&[0x0005], 10), Err(DecodeError::RleZeroRun));
        assert_eq!(rle_decode(&[0xF005], 10), Err(DecodeError::RleOverflow(10)));
        assert_eq!(rle_decode(&[0x2005], 10), Err(DecodeError::RleShort { got: 2, expected: 10 }));
    }

    #[test]
    fn the_decoder_handles_split_merged_and_corrupted_streams() {
        let a = Packet::new(id::FULL_FRAME, frame(1).encode(true)).encode();
        let b = Packet::new(id::FULL_FRAME, frame(2).encode(false)).encode();
        let mut bad = Packet::new(id::FULL_FRAME, frame(3).encode(true)).encode();
        bad[20] ^= 0x10;
        let mut stream = vec![0x13, 0x37, 0xAA];
        stream.extend(&a);
        stream.extend(&bad);
        stream.extend(&b);
        // Byte by byte, and all at once.
        for chunk in [1, 7, stream.len()] {
            let mut d = FrameDecoder::default();
            let mut got = Vec::new();
            for piece in stream.chunks(chunk) {
                d.push(piece);
                while let Some(p) = d.next_packet() {
                    got.push(FullFrame::decode(&p.payload).unwrap().timestamp_ms);
                }
            }
            assert_eq!(got, [1235, 1236], "chunk {chunk}");
            assert_eq!(d.crc_errors, 1, "chunk {chunk}");
        }
    }

    #[test]
    fn info_packets_round_trip() {
        let c = ControllerInfo {
            error: 0,
            serial: 1234,
            hw_version: 1,
            sw_version: 0x0302,
            status: 0,
            features: 1,
            senscon: 2,
            interface: 1,
            can_baud: 1_000_000,
            can_id: 0x2A,
        };
        assert_eq!(c.encode().len(), 18);
        assert_eq!(ControllerInfo::decode(&c.encode()).unwrap(), c);
        let s = SensorInfo { error: 0, matrices: 6, generated_by: 1, hw_revision: 2, serial: 99, features: 0 };
        assert_eq!(s.encode().len(), 12);
        assert_eq!(SensorInfo::decode(&s.encode()).unwrap(), s);
        let m = MatrixInfo {
            error: 0,
            texel_width_mm: 3.4,
            texel_height_mm: 3.4,
            cells_x: 6,
            cells_y: 14,
            uid: [1, 2, 3, 4, 5, 6],
            hw_revision: 1,
            centre: [1.0, 2.0, 3.0],
            theta: [0.0, 90.0, 0.0],
            full_scale: 4095.0,
            features: 0,
        };
        assert_eq!(m.encode().len(), 52);
        assert_eq!(MatrixInfo::decode(&m.encode()).unwrap(), m);
    }
}
