//! The SDH2 ASCII line splitter and reply parser on arbitrary bytes: no panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use liftcell_sdh_wire::sdh_wire::{LineBuffer, parse_ascii_line};

fuzz_target!(|data: &[u8]| {
    let mut b = LineBuffer::default();
    for chunk in data.chunks(7) {
        b.push(chunk);
        while let Some(line) = b.next_line() {
            let _ = parse_ascii_line(&line);
        }
    }
});
