//! The recording reader on arbitrary bytes as `ticks.jsonl`: the bounded line reader, the
//! tick records' parsing and the shape checks `view`, `export` and `replay` share answer with
//! an error that names the line, or ticks that pass every check — no panic, no hang.
#![no_main]

use libfuzzer_sys::fuzz_target;
use liftcell_core::record::{TickRecord, check_ticks, jsonl_from};

fuzz_target!(|data: &[u8]| {
    if let Ok(ticks) = jsonl_from::<TickRecord, _>(data, "ticks.jsonl") {
        let _ = check_ticks(&ticks);
    }
});
