//! The DSACON32m stream decoder and every packet parser on arbitrary bytes: no panic, and
//! every packet it accepts re-encodes to bytes it accepts again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use liftcell_sdh_wire::dsa_wire::{ControllerInfo, FrameDecoder, FullFrame, MatrixInfo, Packet, SensorInfo};

fuzz_target!(|data: &[u8]| {
    // Feed in two pieces split at a data-dependent point: split reads must not matter.
    let cut = data.first().map_or(0, |&b| usize::from(b) % (data.len() + 1));
    let mut d = FrameDecoder::default();
    d.push(&data[..cut]);
    let mut packets = Vec::new();
    while let Some(p) = d.next_packet() {
        packets.push(p);
    }
    d.push(&data[cut..]);
    while let Some(p) = d.next_packet() {
        packets.push(p);
    }
    for p in packets {
        let _ = FullFrame::decode(&p.payload);
        let _ = ControllerInfo::decode(&p.payload);
        let _ = SensorInfo::decode(&p.payload);
        let _ = MatrixInfo::decode(&p.payload);
        let again = Packet::new(p.id, p.payload.clone()).encode();
        let mut d2 = FrameDecoder::default();
        d2.push(&again);
        assert_eq!(d2.next_packet(), Some(p));
    }
});
