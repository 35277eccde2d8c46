//! liftcell-sdh-wire: the wire formats of docs/sdh_protocol.md, without I/O.
//!
//! [`crc`] (the DSA CRC16), [`errors`] (error codes and axis states), [`sdh_wire`] (the SDH2's
//! ASCII and binary protocols) and [`dsa_wire`] (the DSACON32m's framing, packets and RLE).
//! Small on purpose: the drivers, the emulator and the fuzz targets (`fuzz/`) share it.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod crc;
pub mod dsa_wire;
pub mod errors;
pub mod sdh_wire;
