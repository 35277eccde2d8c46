//! Byte links to the controllers: TCP (with `TCP_NODELAY`) or RS232 at 115200 8N1, both
//! with read timeouts so that a silent controller is an error, never a hang.

use crate::settings::Endpoint;
use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// RS232 speed of both controllers.
pub const BAUD: u32 = 115_200;

/// An open link.
pub enum Link {
    /// A TCP connection.
    Tcp(TcpStream),
    /// A serial port.
    #[cfg(feature = "serial")]
    Serial(Box<dyn serialport::SerialPort>),
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Link::Tcp(s) => write!(f, "Tcp({:?})", s.peer_addr().ok()),
            #[cfg(feature = "serial")]
            Link::Serial(p) => write!(f, "Serial({:?})", p.name()),
        }
    }
}

impl Link {
    /// Opens `endpoint`, giving up after `timeout`.
    pub fn open(endpoint: &Endpoint, timeout: Duration) -> io::Result<Link> {
        match endpoint {
            Endpoint::Tcp { host, port } => {
                let addr = (host.as_str(), *port)
                    .to_socket_addrs()?
                    .next()
                    .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, format!("{host}:{port} resolves to no address")))?;
                let s = TcpStream::connect_timeout(&addr, timeout)?;
                s.set_nodelay(true)?;
                s.set_read_timeout(Some(Duration::from_millis(5)))?;
                s.set_write_timeout(Some(timeout))?;
                Ok(Link::Tcp(s))
            }
            #[cfg(not(feature = "serial"))]
            Endpoint::Serial { path } => {
                Err(io::Error::new(io::ErrorKind::Unsupported, format!("{path}: liftcell-sdh was built without its `serial` feature (TCP only)")))
            }
            #[cfg(feature = "serial")]
            Endpoint::Serial { path } => {
                let p = serialport::new(path, BAUD)
                    .data_bits(serialport::DataBits::Eight)
                    .parity(serialport::Parity::None)
                    .stop_bits(serialport::StopBits::One)
                    .flow_control(serialport::FlowControl::None)
                    .timeout(Duration::from_millis(5))
                    .open()
                    .map_err(|e| io::Error::other(format!("{path}: {e}")))?;
                Ok(Link::Serial(p))
            }
        }
    }

    /// True for RS232 (whose binary messages carry a CRC).
    pub fn is_serial(&self) -> bool {
        !matches!(self, Link::Tcp(_))
    }

    /// Reads what is there within the link's short poll timeout: `Ok(0)` when nothing came,
    /// an error when the link is gone.
    pub fn read_some(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let r = match self {
            Link::Tcp(s) => s.read(buf),
            #[cfg(feature = "serial")]
            Link::Serial(p) => p.read(buf),
        };
        match r {
            Ok(0) if matches!(self, Link::Tcp(_)) => Err(io::Error::new(io::ErrorKind::ConnectionAborted, "the controller closed the connection")),
            Ok(n) => Ok(n),
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted) => Ok(0),
            Err(e) => Err(e),
        }
    }

    /// Reads what has already arrived, without waiting: `Ok(0)` when nothing is there (the
    /// same answers as [`Link::read_some`]).
    #[allow(irrefutable_let_patterns, reason = "a TCP-only build has no other link")]
    pub fn read_available(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self {
            Link::Tcp(s) => s.set_nonblocking(true)?,
            #[cfg(feature = "serial")]
            Link::Serial(p) => {
                let waiting = p.bytes_to_read().map_err(|e| io::Error::other(e.to_string()))? as usize;
                let n = waiting.min(buf.len());
                return if n == 0 { Ok(0) } else { self.read_some(&mut buf[..n]) };
            }
        }
        let r = self.read_some(buf);
        if let Link::Tcp(s) = self {
            s.set_nonblocking(false)?;
        }
        r
    }

    /// Writes all of `bytes`.
    pub fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self {
            Link::Tcp(s) => s.write_all(bytes).and_then(|_| s.flush()),
            #[cfg(feature = "serial")]
            Link::Serial(p) => p.write_all(bytes).and_then(|_| p.flush()),
        }
    }

    /// A second handle on the same link (for the dead-man timer's stop commands).
    pub fn try_clone(&self) -> io::Result<Link> {
        match self {
            Link::Tcp(s) => Ok(Link::Tcp(s.try_clone()?)),
            #[cfg(feature = "serial")]
            Link::Serial(p) => Ok(Link::Serial(p.try_clone().map_err(|e| io::Error::other(e.to_string()))?)),
        }
    }

    /// Closes the link (TCP: both directions).
    #[allow(irrefutable_let_patterns, reason = "a TCP-only build has no other link")]
    pub fn shutdown(&mut self) {
        if let Link::Tcp(s) = self {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
    }
}
