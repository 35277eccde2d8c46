//! The DSA CRC16 (docs/sdh_protocol.md §2): the table of the MSB-first polynomial 0x1021, applied
//! reflected (`crc = (crc >> 8) ^ T[(crc ^ byte) & 0xFF]`), initial value 0xFFFF, no final
//! XOR. Not a textbook CRC-16; the SDH2's binary protocol uses the same one over RS232.

/// Polynomial of the table (MSB-first).
pub const POLYNOMIAL: u16 = 0x1021;
/// Initial register value.
pub const INIT: u16 = 0xFFFF;

const TABLE: [u16; 256] = table();

const fn table() -> [u16; 256] {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 { (crc << 1) ^ POLYNOMIAL } else { crc << 1 };
            bit += 1;
        }
        t[i] = crc;
        i += 1;
    }
    t
}

/// The CRC of `bytes`, continuing from `crc` (start with [`INIT`]).
pub fn update(mut crc: u16, bytes: &[u8]) -> u16 {
    for &b in bytes {
        crc = (crc >> 8) ^ TABLE[usize::from((crc ^ u16::from(b)) & 0xFF)];
    }
    crc
}

/// The CRC of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    update(INIT, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vendor_test_vectors_hold() {
        assert_eq!(crc16(b"123456789"), 0x6EB4);
        // Set frame rate (0, RLE, no acquisition): AA AA AA 03 03 00 01 00 00 2F 6A.
        assert_eq!(crc16(&[0x03, 0x03, 0x00, 0x01, 0x00, 0x00]).to_le_bytes(), [0x2F, 0x6A]);
        // Acknowledge: AA AA AA 03 02 00 00 00 4B B9.
        assert_eq!(crc16(&[0x03, 0x02, 0x00, 0x00, 0x00]).to_le_bytes(), [0x4B, 0xB9]);
        // Query matrix info for matrix 0: AA AA AA 0B 01 00 00 CB FB.
        assert_eq!(crc16(&[0x0B, 0x01, 0x00, 0x00]).to_le_bytes(), [0xCB, 0xFB]);
    }

    #[test]
    fn updating_in_pieces_equals_one_pass() {
        let data = b"liftcell tactile frame";
        assert_eq!(update(update(INIT, &data[..7]), &data[7..]), crc16(data));
    }
}
