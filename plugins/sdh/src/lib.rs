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
//! * [`world`]: the emulator's world port as a client sees it (the emulator itself is the
//!   `liftcell-sdh-emulator` crate, so the driver builds without the simulation).
//!
//! Feature `serial` (default): RS232 links; without it, TCP only (no serial-port dependency).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod backend;
pub mod hand;
pub mod link;
pub mod safety;
pub mod settings;
pub mod tactile;
pub mod world;

pub use backend::SdhPlugin;
pub use liftcell_sdh_wire::{crc, dsa_wire, errors, sdh_wire};
pub use settings::SdhSettings;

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
