//! liftcell-sdh: the real SCHUNK SDH2 hand and its DSACON32m tactile controller.
//!
//! * [`crc`], [`sdh_wire`], [`dsa_wire`], [`errors`]: the wire formats of SDH_PROTOCOL.md,
//!   both directions, with streaming decoders (split and merged reads) and every number a
//!   named constant.
//! * [`link`]: TCP (`TCP_NODELAY`) and RS232 (115200 8N1) byte links with timeouts.
//! * [`hand`], [`tactile`]: the drivers — handshake, ASCII and binary commands with three
//!   retries and re-synchronisation, emergency stop; info packets, layout check, push mode.
//! * [`safety`]: command clamping to joint, velocity, acceleration and current limits,
//!   refusal of non-finite values, the dead-man timer.
//! * [`backend`]: the liftcell backend plugin over both drivers (the same contract as the
//!   simulation: one line of the scene switches).
//! * [`emulator`]: both controllers on 127.0.0.1, byte for byte, with the rapier simulation as
//!   physics and fault injection.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod backend;
pub mod crc;
pub mod dsa_wire;
pub mod emulator;
pub mod errors;
pub mod hand;
pub mod link;
pub mod safety;
pub mod sdh_wire;
pub mod tactile;

pub use backend::SdhPlugin;
