//! The SDH2 binary request and response decoders on arbitrary bytes, with and without CRC:
//! no panic, and what decodes re-encodes to the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use liftcell_sdh_wire::sdh_wire::{BinaryRequest, BinaryResponse};

fuzz_target!(|data: &[u8]| {
    for crc in [false, true] {
        if let Ok(Some((req, used))) = BinaryRequest::decode(data, crc) {
            assert!(used <= data.len());
            if req.values.is_some() || req.n_valid == 0 {
                let again = req.encode(crc);
                assert_eq!(BinaryRequest::decode(&again, crc).ok().flatten().map(|x| x.0), Some(req));
            }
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
