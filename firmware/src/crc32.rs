//! CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), as zlib's `crc32`.

const TABLE: [u32; 256] = make_table();

const fn make_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

/// CRC-32 of `data`.
pub fn crc32(data: &[u8]) -> u32 {
    !crc32_update(!0, data)
}

/// Feeds `data` into a running (pre-inverted) CRC register: `crc32(a ++ b) ==
/// !crc32_update(crc32_update(!0, a), b)`.
pub fn crc32_update(state: u32, data: &[u8]) -> u32 {
    data.iter().fold(state, |c, b| TABLE[((c ^ *b as u32) & 0xFF) as usize] ^ (c >> 8))
}

#[cfg(test)]
mod tests {
    #[test]
    fn matches_the_standard_check_value() {
        assert_eq!(super::crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(super::crc32(b""), 0);
        assert_eq!(!super::crc32_update(super::crc32_update(!0, b"1234"), b"56789"), 0xCBF4_3926);
    }
}
