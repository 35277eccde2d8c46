//! The SDH2 hand controller's wire formats (docs/sdh_protocol.md §1): the ASCII line protocol and the
//! binary protocol, both directions, with streaming decoders that accept any split or merge
//! of the byte stream (TCP delivers no message boundaries).
//!
//! The first byte tells the two apart: binary command codes are ≥ 0x80, ASCII text is below.

use crate::crc;
use crate::errors::ErrorCode;

/// Axes of the SDH.
pub const NUM_AXES: usize = 7;

/// Binary command codes.
pub mod code {
    /// Set target velocities.
    pub const V: u8 = 0x80;
    /// Read actual velocities.
    pub const VEL: u8 = 0x81;
    /// Read reference velocities.
    pub const RVEL: u8 = 0x82;
    /// Read actual angles.
    pub const POS: u8 = 0x83;
    /// Read axis states.
    pub const STATE: u8 = 0x84;
    /// Set target angles.
    pub const P: u8 = 0x85;
    /// Set target accelerations.
    pub const A: u8 = 0x86;
    /// Start a move to the targets.
    pub const M: u8 = 0x87;
    /// Stop a move.
    pub const STOP: u8 = 0x88;
    /// Velocity profile.
    pub const VP: u8 = 0x89;
    /// Controller type.
    pub const CON: u8 = 0x8A;
    /// Set target angles and read actual angles in one exchange.
    pub const TPAP: u8 = 0x8B;
    /// Set target velocities and read actual velocities in one exchange.
    pub const TVAV: u8 = 0x8C;
    /// Current limits.
    pub const ILIM: u8 = 0xA3;
    /// Axis power.
    pub const POWER: u8 = 0xA4;
    /// Every code, with its ASCII name.
    pub const ALL: [(u8, &str); 15] = [
        (V, "v"),
        (VEL, "vel"),
        (RVEL, "rvel"),
        (POS, "pos"),
        (STATE, "state"),
        (P, "p"),
        (A, "a"),
        (M, "m"),
        (STOP, "stop"),
        (VP, "vp"),
        (CON, "con"),
        (TPAP, "tpap"),
        (TVAV, "tvav"),
        (ILIM, "ilim"),
        (POWER, "power"),
    ];

    /// The ASCII name of a binary code.
    pub fn name(c: u8) -> Option<&'static str> {
        ALL.iter().find(|(k, _)| *k == c).map(|(_, n)| *n)
    }

    /// The binary code of an ASCII command name.
    pub fn of(name: &str) -> Option<u8> {
        ALL.iter().find(|(_, n)| *n == name).map(|(k, _)| *k)
    }
}

/// Size of a binary response without / with CRC.
pub const RESPONSE_LEN: usize = 32;
/// Size of a binary response with CRC (RS232).
pub const RESPONSE_LEN_CRC: usize = 34;

/// A malformed message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// An ASCII reply that is not `NAME=values`, `E<n>` or `@…`.
    #[error("malformed reply `{0}`")]
    Malformed(String),
    /// A binary message with a bad CRC.
    #[error("CRC mismatch (got {got:#06x}, computed {computed:#06x})")]
    Crc {
        /// On the wire.
        got: u16,
        /// Over the bytes.
        computed: u16,
    },
    /// An unknown binary command code.
    #[error("unknown binary command code {0:#04x}")]
    UnknownCode(u8),
    /// A binary length byte that does not fit the format.
    #[error("bad binary length {0}")]
    BadLength(u8),
}

// ---------------------------------------------------------------- ASCII

/// One ASCII line from the hand, classified.
#[derive(Debug, Clone, PartialEq)]
pub enum AsciiLine {
    /// `@…` debug output (to be skipped).
    Debug(String),
    /// `E<n>`.
    Error(ErrorCode),
    /// `NAME=v0,v1,…`, `NAME(i)=v` or a bare `NAME`.
    Reply {
        /// Upper-case command name.
        name: String,
        /// The axis index of a per-axis reply.
        axis: Option<usize>,
        /// The values (a unit suffix such as `s` in `M=4.51s` is dropped).
        values: Vec<f64>,
    },
    /// Free text (`ver` dates, ids): the raw line after `=`.
    Text {
        /// Upper-case name.
        name: String,
        /// The value as written.
        text: String,
    },
}

/// Formats a query: `p` or `p(3)`.
pub fn ascii_query(name: &str, axis: Option<usize>) -> String {
    match axis {
        Some(i) => format!("{name}({i})\r\n"),
        None => format!("{name}\r\n"),
    }
}

/// Formats a command that sets every axis: `p=1.000,2.000,…`.
pub fn ascii_set_all(name: &str, values: &[f64]) -> String {
    let list: Vec<String> = values.iter().map(|v| format!("{v:.3}")).collect();
    format!("{name}={}\r\n", list.join(","))
}

/// Formats a command that sets one axis: `p(3)=12.500`.
pub fn ascii_set_one(name: &str, axis: usize, value: f64) -> String {
    format!("{name}({axis})={value:.3}\r\n")
}

/// Formats a scalar command: `con=2`.
pub fn ascii_set_scalar(name: &str, value: f64) -> String {
    if value.fract() == 0.0 && value.abs() < 1e9 { format!("{name}={}\r\n", value as i64) } else { format!("{name}={value:.3}\r\n") }
}

/// Classifies one line (without its line ending).
pub fn parse_ascii_line(line: &str) -> Result<AsciiLine, WireError> {
    let line = line.trim_end_matches(['\r', '\n']).trim();
    if let Some(rest) = line.strip_prefix('@') {
        return Ok(AsciiLine::Debug(rest.to_owned()));
    }
    if let Some(n) = line.strip_prefix('E')
        && let Ok(code) = n.parse::<u8>()
    {
        return Ok(AsciiLine::Error(ErrorCode(code)));
    }
    let malformed = || WireError::Malformed(line.chars().take(80).collect());
    let (head, body) = match line.split_once('=') {
        Some((h, b)) => (h.trim(), Some(b.trim())),
        None => (line, None),
    };
    let (name, axis) = match head.split_once('(') {
        Some((n, rest)) => {
            let idx = rest.strip_suffix(')').ok_or_else(malformed)?;
            (n, Some(idx.trim().parse::<usize>().map_err(|_| malformed())?))
        }
        None => (head, None),
    };
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(malformed());
    }
    let name = name.to_ascii_uppercase();
    let Some(body) = body else {
        return Ok(AsciiLine::Reply { name, axis, values: Vec::new() });
    };
    let parsed: Result<Vec<f64>, ()> = body
        .split(',')
        .map(|v| {
            let v = v.trim();
            let numeric = v.trim_end_matches(|c: char| c.is_ascii_alphabetic());
            numeric.parse::<f64>().map_err(|_| ())
        })
        .collect();
    match parsed {
        Ok(values) if values.iter().all(|v| v.is_finite()) => Ok(AsciiLine::Reply { name, axis, values }),
        _ => Ok(AsciiLine::Text { name, text: body.to_owned() }),
    }
}

/// Splits a byte stream into lines; keeps a partial line for the next read.
#[derive(Debug, Default, Clone)]
pub struct LineBuffer {
    buf: Vec<u8>,
}

/// Longest ASCII line accepted; longer garbage is dropped.
pub const MAX_LINE: usize = 1024;

impl LineBuffer {
    /// Appends bytes read from the link.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete line (without `\r\n`), if any.
    pub fn next_line(&mut self) -> Option<String> {
        loop {
            let Some(end) = self.buf.iter().position(|&b| b == b'\n') else {
                if self.buf.len() > MAX_LINE {
                    self.buf.clear();
                }
                return None;
            };
            let line: Vec<u8> = self.buf.drain(..=end).collect();
            let text = String::from_utf8_lossy(&line).trim_end_matches(['\r', '\n']).to_owned();
            if line.len() <= MAX_LINE + 1 {
                return Some(text);
            }
        }
    }

    /// Bytes waiting.
    pub fn pending(&self) -> &[u8] {
        &self.buf
    }

    /// Takes `n` bytes off the front (for a binary frame found in the stream).
    pub fn take(&mut self, n: usize) -> Vec<u8> {
        self.buf.drain(..n.min(self.buf.len())).collect()
    }

    /// Drops everything (re-synchronisation).
    pub fn clear(&mut self) {
        self.buf.clear();
    }
}

// ---------------------------------------------------------------- binary

/// A binary request: a command and, when it sets values, the values of the valid axes.
#[derive(Debug, Clone, PartialEq)]
pub struct BinaryRequest {
    /// Command code.
    pub code: u8,
    /// Values sent (`None` for a read); always seven slots on the wire.
    pub values: Option<[f32; NUM_AXES]>,
    /// How many of the values are valid.
    pub n_valid: u8,
}

/// A binary response.
#[derive(Debug, Clone, PartialEq)]
pub struct BinaryResponse {
    /// Command code it answers.
    pub code: u8,
    /// Valid values.
    pub n_valid: u8,
    /// Error code of the command.
    pub status: ErrorCode,
    /// Seven values.
    pub values: [f32; NUM_AXES],
}

/// Appends the CRC of everything so far (RS232 framing).
fn push_crc(out: &mut Vec<u8>) {
    let c = crc::crc16(out);
    out.extend_from_slice(&c.to_le_bytes());
}

/// The command code at the front of a binary message, once two bytes are there.
fn leading_code(bytes: &[u8]) -> Result<Option<u8>, WireError> {
    if bytes.len() < 2 {
        return Ok(None);
    }
    match code::name(bytes[0]) {
        Some(_) => Ok(Some(bytes[0])),
        None => Err(WireError::UnknownCode(bytes[0])),
    }
}

/// Checks the trailing CRC of a complete message of `total` bytes.
fn check_crc(bytes: &[u8], total: usize) -> Result<(), WireError> {
    let got = u16::from_le_bytes([bytes[total - 2], bytes[total - 1]]);
    let computed = crc::crc16(&bytes[..total - 2]);
    if got == computed { Ok(()) } else { Err(WireError::Crc { got, computed }) }
}

fn push_values(out: &mut Vec<u8>, values: &[f32; NUM_AXES]) {
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

fn read_values(bytes: &[u8]) -> [f32; NUM_AXES] {
    std::array::from_fn(|i| f32::from_le_bytes([bytes[4 * i], bytes[4 * i + 1], bytes[4 * i + 2], bytes[4 * i + 3]]))
}

impl BinaryRequest {
    /// A read request.
    pub fn read(code: u8) -> Self {
        Self { code, values: None, n_valid: 0 }
    }

    /// A request setting all seven axes.
    pub fn set(code: u8, values: [f32; NUM_AXES]) -> Self {
        Self { code, values: Some(values), n_valid: NUM_AXES as u8 }
    }

    /// A scalar command (`con`, `vp`, `m`, `stop`): the value in slot 0.
    pub fn scalar(code: u8, value: f32) -> Self {
        let mut v = [0.0; NUM_AXES];
        v[0] = value;
        Self { code, values: Some(v), n_valid: 1 }
    }

    /// Wire bytes; `with_crc` on RS232.
    pub fn encode(&self, with_crc: bool) -> Vec<u8> {
        let n_data = 1 + if self.values.is_some() { 4 * NUM_AXES } else { 0 } + if with_crc { 2 } else { 0 };
        let mut out = vec![self.code, n_data as u8, self.n_valid];
        if let Some(v) = &self.values {
            push_values(&mut out, v);
        }
        if with_crc {
            push_crc(&mut out);
        }
        out
    }

    /// Decodes one request from the front of `bytes`: `Ok(Some((request, used)))`,
    /// `Ok(None)` when more bytes are needed.
    pub fn decode(bytes: &[u8], with_crc: bool) -> Result<Option<(Self, usize)>, WireError> {
        let Some(code) = leading_code(bytes)? else { return Ok(None) };
        let n_data = bytes[1] as usize;
        let crc_len = if with_crc { 2 } else { 0 };
        let has_values = match n_data.checked_sub(crc_len) {
            Some(1) => false,
            Some(29) => true,
            _ => return Err(WireError::BadLength(bytes[1])),
        };
        let total = 2 + n_data;
        if bytes.len() < total {
            return Ok(None);
        }
        if with_crc {
            check_crc(bytes, total)?;
        }
        let values = has_values.then(|| read_values(&bytes[3..3 + 4 * NUM_AXES]));
        Ok(Some((Self { code, values, n_valid: bytes[2] }, total)))
    }
}

impl BinaryResponse {
    /// Wire bytes.
    pub fn encode(&self, with_crc: bool) -> Vec<u8> {
        let n = 2 + 4 * NUM_AXES + if with_crc { 2 } else { 0 };
        let mut out = vec![self.code, n as u8, self.n_valid, self.status.0];
        push_values(&mut out, &self.values);
        if with_crc {
            push_crc(&mut out);
        }
        out
    }

    /// Decodes one response from the front of `bytes` (see [`BinaryRequest::decode`]).
    pub fn decode(bytes: &[u8], with_crc: bool) -> Result<Option<(Self, usize)>, WireError> {
        let Some(code) = leading_code(bytes)? else { return Ok(None) };
        let expected = 2 + 4 * NUM_AXES + if with_crc { 2 } else { 0 };
        if bytes[1] as usize != expected {
            return Err(WireError::BadLength(bytes[1]));
        }
        let total = 2 + expected;
        if bytes.len() < total {
            return Ok(None);
        }
        if with_crc {
            check_crc(bytes, total)?;
        }
        Ok(Some((Self { code, n_valid: bytes[2], status: ErrorCode(bytes[3]), values: read_values(&bytes[4..4 + 4 * NUM_AXES]) }, total)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Replies as the vendor's SDH library documents them for firmware ≥ 0.0.3.1 (its
    /// `sdhserial` comments show the exchanges), and the older firmware's `@` lines before
    /// them: the driver parses every one.
    #[test]
    fn replies_as_the_vendor_library_documents_them_parse() {
        let reply = |l: &str| parse_ascii_line(l).unwrap();
        assert_eq!(reply("M=4.51s\r\n"), AsciiLine::Reply { name: "M".into(), axis: None, values: vec![4.51] });
        assert_eq!(reply("GET_DURATION=4.51"), AsciiLine::Reply { name: "GET_DURATION".into(), axis: None, values: vec![4.51] });
        assert_eq!(reply("VP=0"), AsciiLine::Reply { name: "VP".into(), axis: None, values: vec![0.0] });
        assert_eq!(reply("CON=1"), AsciiLine::Reply { name: "CON".into(), axis: None, values: vec![1.0] });
        assert_eq!(reply("SELGRIP=0.0,1"), AsciiLine::Reply { name: "SELGRIP".into(), axis: None, values: vec![0.0, 1.0] });
        assert_eq!(reply("GRIP=0.42,0.1"), AsciiLine::Reply { name: "GRIP".into(), axis: None, values: vec![0.42, 0.1] });
        assert!(matches!(reply("@Enabling all axis"), AsciiLine::Debug(_)));
        assert!(matches!(reply("@max distance=45.06, T=4.51s, num_points: 451"), AsciiLine::Debug(_)));
        assert!(matches!(reply("SOC=emulated"), AsciiLine::Text { .. } | AsciiLine::Reply { .. }));
    }

    #[test]
    fn ascii_replies_of_every_form_parse() {
        assert_eq!(
            parse_ascii_line("P=1.5,2,3,4,5,6,-7.25\r").unwrap(),
            AsciiLine::Reply { name: "P".into(), axis: None, values: vec![1.5, 2.0, 3.0, 4.0, 5.0, 6.0, -7.25] }
        );
        assert_eq!(parse_ascii_line("P(3)=12.5").unwrap(), AsciiLine::Reply { name: "P".into(), axis: Some(3), values: vec![12.5] });
        assert_eq!(parse_ascii_line("M=4.51s").unwrap(), AsciiLine::Reply { name: "M".into(), axis: None, values: vec![4.51] });
        assert_eq!(parse_ascii_line("E24").unwrap(), AsciiLine::Error(ErrorCode::RANGE));
        assert_eq!(parse_ascii_line("@debug text").unwrap(), AsciiLine::Debug("debug text".into()));
        assert_eq!(parse_ascii_line("STOP").unwrap(), AsciiLine::Reply { name: "STOP".into(), axis: None, values: vec![] });
        assert_eq!(parse_ascii_line("VER=0.0.3.2").unwrap(), AsciiLine::Text { name: "VER".into(), text: "0.0.3.2".into() });
        assert_eq!(parse_ascii_line("NUMAXIS=7").unwrap(), AsciiLine::Reply { name: "NUMAXIS".into(), axis: None, values: vec![7.0] });
        for bad in ["P(x)=1", "=3", "P(3=1", "p q=1"] {
            assert!(parse_ascii_line(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn ascii_commands_are_formatted_like_the_vendor_library() {
        assert_eq!(ascii_query("pos", None), "pos\r\n");
        assert_eq!(ascii_query("p", Some(3)), "p(3)\r\n");
        assert_eq!(ascii_set_all("power", &[0.0; 7]), "power=0.000,0.000,0.000,0.000,0.000,0.000,0.000\r\n");
        assert_eq!(ascii_set_one("v", 2, -12.5), "v(2)=-12.500\r\n");
        assert_eq!(ascii_set_scalar("con", 2.0), "con=2\r\n");
    }

    #[test]
    fn lines_survive_split_and_merged_reads() {
        let mut b = LineBuffer::default();
        b.push(b"P=1,2,3,4,5,6,7\r\nPO");
        assert_eq!(b.next_line().unwrap(), "P=1,2,3,4,5,6,7");
        assert_eq!(b.next_line(), None);
        b.push(b"S=0,0,0,0,0,0,0\r\n@x\r\nE13\r\n");
        assert_eq!(b.next_line().unwrap(), "POS=0,0,0,0,0,0,0");
        assert_eq!(b.next_line().unwrap(), "@x");
        assert_eq!(b.next_line().unwrap(), "E13");
    }

    #[test]
    fn binary_messages_round_trip_with_and_without_crc() {
        for with_crc in [false, true] {
            let req = BinaryRequest::set(code::V, [1.0, -2.0, 3.5, 0.0, 0.25, -8.0, 9.0]);
            let bytes = req.encode(with_crc);
            assert_eq!(bytes.len(), 3 + 28 + if with_crc { 2 } else { 0 });
            assert_eq!(BinaryRequest::decode(&bytes, with_crc).unwrap(), Some((req.clone(), bytes.len())));
            let read = BinaryRequest::read(code::POS);
            assert_eq!(read.encode(with_crc).len(), 3 + if with_crc { 2 } else { 0 });
            let resp = BinaryResponse { code: code::POS, n_valid: 7, status: ErrorCode::SUCCESS, values: [0.5; 7] };
            let rb = resp.encode(with_crc);
            assert_eq!(rb.len(), if with_crc { RESPONSE_LEN_CRC } else { RESPONSE_LEN });
            assert_eq!(BinaryResponse::decode(&rb, with_crc).unwrap(), Some((resp, rb.len())));
            // Short input asks for more; every prefix is "need more", never an error.
            for cut in 0..rb.len() {
                assert_eq!(BinaryResponse::decode(&rb[..cut], with_crc).unwrap(), None);
            }
        }
    }

    #[test]
    fn a_corrupted_binary_crc_is_detected() {
        let mut b = BinaryResponse { code: code::VEL, n_valid: 7, status: ErrorCode::SUCCESS, values: [1.0; 7] }.encode(true);
        b[10] ^= 0x40;
        assert!(matches!(BinaryResponse::decode(&b, true), Err(WireError::Crc { .. })));
        assert!(matches!(BinaryResponse::decode(&[0x42, 30], false), Err(WireError::UnknownCode(0x42))));
    }
}
