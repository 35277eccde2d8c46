//! The SDH2 hand-controller client: connection handshake, ASCII and binary commands with the
//! vendor library's three retries and re-synchronisation, and the emergency stop.

use crate::errors::ErrorCode;
use crate::link::Link;
use crate::sdh_wire::{self, AsciiLine, BinaryRequest, BinaryResponse, LineBuffer, NUM_AXES, WireError, code};
use crate::settings::{Endpoint, SdhController, SdhProtocol};
use std::time::{Duration, Instant};

/// Attempts per command (the vendor library's three retries).
pub const ATTEMPTS: usize = 3;

/// What a look at the received bytes found, for [`HandClient::exchange`].
enum Parsed<T> {
    /// The answer (a reply, or the controller's error).
    Done(Result<T, HandError>),
    /// Nothing complete yet: read more.
    NeedMore,
    /// Garbage or a wrong reply: resynchronise and send again.
    Retry(String),
}

/// What went wrong talking to the hand.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HandError {
    /// The link failed or closed.
    #[error("link: {0}")]
    Link(String),
    /// No valid reply within the timeout, after every retry.
    #[error("no reply to `{command}` after {ATTEMPTS} attempts")]
    Timeout {
        /// The command.
        command: String,
    },
    /// The controller answered with an error code.
    #[error("`{command}`: the hand answered {code}")]
    Controller {
        /// The command.
        command: String,
        /// Its error.
        code: ErrorCode,
    },
    /// Replies that never made sense, after every retry.
    #[error("`{command}`: {reason}")]
    Protocol {
        /// The command.
        command: String,
        /// The last problem.
        reason: String,
    },
}

/// Counters of the link's health.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Commands retried.
    pub retries: u64,
    /// Re-synchronisations.
    pub resyncs: u64,
    /// Messages dropped for a bad CRC or format.
    pub bad_messages: u64,
}

/// A connected SDH2.
#[derive(Debug)]
pub struct HandClient {
    link: Link,
    lines: LineBuffer,
    protocol: SdhProtocol,
    timeout: Duration,
    /// Link health.
    pub stats: LinkStats,
    /// The firmware version from the handshake.
    pub firmware: String,
}

impl HandClient {
    /// Connects and performs the vendor library's handshake (`" \r\n"`, flush, `ver`).
    pub fn connect(endpoint: &Endpoint, protocol: SdhProtocol, timeout: Duration) -> Result<Self, HandError> {
        let link = Link::open(endpoint, timeout).map_err(|e| HandError::Link(format!("cannot connect to the hand at {endpoint:?}: {e}")))?;
        Self::over(link, protocol, timeout)
    }

    /// The handshake over an open link.
    pub fn over(link: Link, protocol: SdhProtocol, timeout: Duration) -> Result<Self, HandError> {
        let mut c = Self { link, lines: LineBuffer::default(), protocol, timeout, stats: LinkStats::default(), firmware: String::new() };
        c.send(b" \r\n")?;
        c.flush_input(Duration::from_millis(20))?;
        c.firmware = match c.ascii_exchange("ver")? {
            AsciiLine::Text { text, .. } => text,
            AsciiLine::Reply { values, .. } => values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join("."),
            other => format!("{other:?}"),
        };
        Ok(c)
    }

    /// A second link for the dead-man timer.
    pub fn clone_link(&self) -> Result<Link, HandError> {
        self.link.try_clone().map_err(|e| HandError::Link(e.to_string()))
    }

    fn send(&mut self, bytes: &[u8]) -> Result<(), HandError> {
        self.link.send(bytes).map_err(|e| HandError::Link(e.to_string()))
    }

    /// Reads and discards input until the link has been quiet for `quiet`.
    fn flush_input(&mut self, quiet: Duration) -> Result<(), HandError> {
        let mut buf = [0u8; 512];
        let mut last = Instant::now();
        while last.elapsed() < quiet {
            let n = self.link.read_some(&mut buf).map_err(|e| HandError::Link(e.to_string()))?;
            if n > 0 {
                last = Instant::now();
            }
        }
        self.lines.clear();
        Ok(())
    }

    fn resync(&mut self) -> Result<(), HandError> {
        self.stats.resyncs += 1;
        self.flush_input(Duration::from_millis(10))
    }

    fn fill(&mut self, deadline: Instant) -> Result<bool, HandError> {
        let mut buf = [0u8; 512];
        while Instant::now() < deadline {
            let n = self.link.read_some(&mut buf).map_err(|e| HandError::Link(e.to_string()))?;
            if n > 0 {
                self.lines.push(&buf[..n]);
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Sends `bytes` and parses what comes back until `parse` has an answer, resynchronising
    /// and resending up to [`ATTEMPTS`] times when it asks for a retry or the reply is late.
    fn exchange<T>(&mut self, command: &str, bytes: &[u8], mut parse: impl FnMut(&mut Self) -> Parsed<T>) -> Result<T, HandError> {
        let mut last_problem = String::from("timeout");
        for attempt in 0..ATTEMPTS {
            if attempt > 0 {
                self.stats.retries += 1;
                self.resync()?;
            }
            self.send(bytes)?;
            let deadline = Instant::now() + self.timeout;
            loop {
                match parse(self) {
                    Parsed::Done(result) => return result,
                    Parsed::Retry(problem) => {
                        last_problem = problem;
                        break;
                    }
                    Parsed::NeedMore => {}
                }
                if !self.fill(deadline)? {
                    last_problem = "timeout".into();
                    break;
                }
            }
        }
        if last_problem == "timeout" {
            Err(HandError::Timeout { command: command.to_owned() })
        } else {
            Err(HandError::Protocol { command: command.to_owned(), reason: last_problem })
        }
    }

    /// One ASCII command and its reply line (debug lines skipped), with retries.
    pub fn ascii_exchange(&mut self, command: &str) -> Result<AsciiLine, HandError> {
        // The reply names the command: `p(3)=…` → `P(3)=…`, `con=2` → `CON=2`.
        let expected = command.split(['=', '(']).next().unwrap_or("").trim().to_ascii_uppercase();
        self.exchange(command, format!("{command}\r\n").as_bytes(), |this| {
            while let Some(line) = this.lines.next_line() {
                match sdh_wire::parse_ascii_line(&line) {
                    Ok(AsciiLine::Debug(_)) => {}
                    Ok(AsciiLine::Error(code)) => return Parsed::Done(Err(HandError::Controller { command: command.to_owned(), code })),
                    Ok(AsciiLine::Reply { ref name, .. } | AsciiLine::Text { ref name, .. }) if *name != expected => {
                        // A late reply to an earlier command (or to the dead-man's stop).
                        this.stats.bad_messages += 1;
                    }
                    Ok(reply) => return Parsed::Done(Ok(reply)),
                    Err(e) => {
                        this.stats.bad_messages += 1;
                        return Parsed::Retry(e.to_string());
                    }
                }
            }
            Parsed::NeedMore
        })
    }

    /// One binary request and its response, with retries.
    pub fn binary_exchange(&mut self, req: &BinaryRequest) -> Result<BinaryResponse, HandError> {
        let with_crc = self.link.is_serial();
        let name = code::name(req.code).unwrap_or("?").to_owned();
        self.exchange(&name, &req.encode(with_crc), |this| {
            loop {
                match BinaryResponse::decode(this.lines.pending(), with_crc) {
                    Ok(Some((resp, used))) => {
                        this.lines.take(used);
                        if resp.code != req.code {
                            this.stats.bad_messages += 1;
                            return Parsed::Retry(format!("response to {:#04x} instead of {:#04x}", resp.code, req.code));
                        }
                        if resp.status != ErrorCode::SUCCESS {
                            return Parsed::Done(Err(HandError::Controller { command: name.clone(), code: resp.status }));
                        }
                        return Parsed::Done(Ok(resp));
                    }
                    Ok(None) => return Parsed::NeedMore,
                    Err(WireError::UnknownCode(b)) if b < 0x80 => {
                        // Text where a binary response was due: an ASCII error line?
                        let Some(line) = this.lines.next_line() else { return Parsed::NeedMore };
                        if let Ok(AsciiLine::Error(code)) = sdh_wire::parse_ascii_line(&line) {
                            return Parsed::Done(Err(HandError::Controller { command: name.clone(), code }));
                        }
                    }
                    Err(e) => {
                        this.stats.bad_messages += 1;
                        return Parsed::Retry(e.to_string());
                    }
                }
            }
        })
    }

    fn values_of(command: &str, line: AsciiLine) -> Result<[f64; NUM_AXES], HandError> {
        match line {
            AsciiLine::Reply { values, .. } if values.len() == NUM_AXES => Ok(std::array::from_fn(|i| values[i])),
            other => Err(HandError::Protocol { command: command.to_owned(), reason: format!("expected 7 values, got {other:?}") }),
        }
    }

    /// Reads a per-axis quantity (`pos`, `vel`, `state`, …) for all axes.
    pub fn get(&mut self, name: &str) -> Result<[f64; NUM_AXES], HandError> {
        match (self.protocol, code::of(name)) {
            (SdhProtocol::Binary, Some(c)) => {
                let r = self.binary_exchange(&BinaryRequest::read(c))?;
                Ok(r.values.map(f64::from))
            }
            _ => {
                let line = self.ascii_exchange(name)?;
                Self::values_of(name, line)
            }
        }
    }

    /// Sets a per-axis quantity (`v`, `a`, `p`, `power`, `ilim`) on all axes; returns the
    /// values the hand echoes.
    pub fn set(&mut self, name: &str, values: &[f64; NUM_AXES]) -> Result<[f64; NUM_AXES], HandError> {
        if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            // Belt and braces: the safety layer refuses these before they get here.
            return Err(HandError::Protocol { command: name.to_owned(), reason: format!("refusing to send non-finite value {v} for axis {i}") });
        }
        match (self.protocol, code::of(name)) {
            (SdhProtocol::Binary, Some(c)) => {
                let r = self.binary_exchange(&BinaryRequest::set(c, values.map(|v| v as f32)))?;
                Ok(r.values.map(f64::from))
            }
            _ => {
                let line = self.ascii_exchange(sdh_wire::ascii_set_all(name, values).trim_end())?;
                Self::values_of(name, line)
            }
        }
    }

    /// Sets the controller type (`con`).
    pub fn set_controller(&mut self, c: SdhController) -> Result<(), HandError> {
        let n = match c {
            SdhController::Pose => 0.0,
            SdhController::Velocity => 1.0,
            SdhController::VelocityAcceleration => 2.0,
        };
        self.ascii_exchange(sdh_wire::ascii_set_scalar("con", n).trim_end()).map(|_| ())
    }

    /// Starts a move to the target angles (`m`).
    pub fn move_to_targets(&mut self) -> Result<(), HandError> {
        match self.protocol {
            SdhProtocol::Binary => self.binary_exchange(&BinaryRequest::scalar(code::M, 0.0)).map(|_| ()),
            SdhProtocol::Ascii => self.ascii_exchange("m").map(|_| ()),
        }
    }

    /// Powers axes on or off.
    pub fn power(&mut self, on: bool) -> Result<(), HandError> {
        self.set("power", &[if on { 1.0 } else { 0.0 }; NUM_AXES]).map(|_| ())
    }

    /// The vendor library's emergency stop: power off, read the angles, clamp them to the
    /// limits, write them back as targets.
    pub fn emergency_stop(&mut self, limits: &crate::safety::Limits) -> Result<(), HandError> {
        self.power(false)?;
        let pos = self.get("pos")?;
        let target = limits.clamp_angles(&pos).unwrap_or(pos);
        self.set("p", &target).map(|_| ())
    }

    /// Closes the connection (the hand powers its axes off when it does).
    pub fn close(&mut self) {
        let _ = self.power(false);
        self.link.shutdown();
    }
}
