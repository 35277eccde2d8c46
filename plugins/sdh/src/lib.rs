//! liftcell-sdh: the real SCHUNK SDH2 hand and its DSACON32m tactile controller.
//!
//! * [`crc`], [`sdh_wire`], [`dsa_wire`], [`errors`] (from `liftcell-sdh-wire`): the wire formats of docs/sdh_protocol.md,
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
pub mod emulator;
pub mod hand;
pub mod link;
pub mod safety;
pub mod tactile;

pub use liftcell_sdh_wire::{crc, dsa_wire, errors, sdh_wire};

#[cfg(test)]
mod tests {
    #[test]
    fn the_wire_crate_and_the_core_agree_on_the_pad_layout() {
        for m in 0..liftcell_core::hand::NUM_PADS {
            assert_eq!(crate::dsa_wire::pad_cells(m), liftcell_core::hand::pad_cells(m));
        }
        assert_eq!(crate::dsa_wire::NUM_PADS, liftcell_core::hand::NUM_PADS);
    }
}

pub use backend::SdhPlugin;
