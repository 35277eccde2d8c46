//! The SDH2 binary request and response decoders on arbitrary bytes, with and without CRC:
//! no panic, and what decodes re-encodes to the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use liftcell_sdh_wire::sdh_wire::{BinaryRequest, BinaryResponse};

fuzz_target!(|data: &[u8]| {
    for crc in [false, true] {
        if let Ok(Some((req, used))) = BinaryRequest::decode(data, crc) {
            assert!(used <= data.len());
            // Re-encoding what decoded gives bytes that decode to the same bytes again
            // (compared as bytes: NaN values are not equal to themselves).
            let again = req.encode(crc);
            let back = BinaryRequest::decode(&again, crc).ok().flatten().map(|x| x.0);
            assert_eq!(back.map(|r| r.encode(crc)), Some(again));
        }
        if let Ok(Some((resp, used))) = BinaryResponse::decode(data, crc) {
            assert!(used <= data.len());
            let again = resp.encode(crc);
            let back = BinaryResponse::decode(&again, crc).ok().flatten().map(|x| x.0);
            // NaN payloads compare unequal; compare the bytes instead.
            assert_eq!(back.map(|r| r.encode(crc)), Some(again));
        }
    }
});
