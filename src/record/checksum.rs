//! The two checksums of the recording format: CRC-32 (IEEE 802.3, reflected polynomial
//! 0xEDB88320, as zlib/PNG/gzip) on every frame and on the header block, and 64-bit FNV-1a on
//! the embedded TOML texts.
//!
//! Kept hand-written on purpose (issue 8 moved other hand-written code to crates): both are
//! part of the file format, so their exact definition belongs next to it; they are a few
//! lines each and tested against the published check values (`crc32(b"123456789") ==
//! 0xCBF43926`, FNV-1a's reference vectors); and a crate would add nothing a recording needs
//! (the CRC runs on the recorder thread, far from the loop's budget). `crc32fast` is in the
//! dependency tree through `flate2` since the V2 histograms; it computes the same CRC, should
//! this one ever need to be faster.

/// Table for the byte-at-a-time CRC-32, built at compile time.
const CRC32_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// CRC-32 (IEEE) of `data`: init 0xFFFFFFFF, reflected, final XOR 0xFFFFFFFF.
/// `crc32(b"123456789") == 0xCBF43926`.
pub fn crc32(data: &[u8]) -> u32 {
    crc32_of_parts(&[data])
}

/// CRC-32 (IEEE) of the concatenation of `parts` (no copy made).
pub fn crc32_of_parts(parts: &[&[u8]]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in parts.iter().flat_map(|p| p.iter()) {
        c = CRC32_TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    c ^ 0xFFFF_FFFF
}

/// The header checksum of a file of format `version`: from format 3 on, the CRC-32 of the
/// version field's 4 bytes followed by the block (so a damaged version field is caught: the
/// header block of formats 2 and 3 is one type, and only the tick frames differ); before, of
/// the block alone.
pub fn header_crc32(version: u32, block: &[u8]) -> u32 {
    if version >= 3 {
        crc32_of_parts(&[&version.to_le_bytes(), block])
    } else {
        crc32(block)
    }
}

/// 64-bit FNV-1a of `data` (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn fnv1a64(data: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for &b in data {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_known_vectors() {
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b"a"), 0xE8B7_BE43);
        assert_eq!(
            crc32(b"The quick brown fox jumps over the lazy dog"),
            0x414F_A339
        );
        assert_eq!(crc32(&[0u8; 32]), 0x190A_55AD);
        assert_eq!(crc32(&[0xFFu8; 32]), 0xFF6C_AB0B);
    }

    #[test]
    fn the_header_crc_of_format_3_covers_the_version() {
        assert_eq!(crc32_of_parts(&[b"1234", b"", b"56789"]), 0xCBF4_3926);
        let block = b"header block";
        assert_eq!(header_crc32(2, block), crc32(block));
        let mut v3 = 3u32.to_le_bytes().to_vec();
        v3.extend_from_slice(block);
        assert_eq!(header_crc32(3, block), crc32(&v3));
        assert_ne!(header_crc32(3, block), header_crc32(2, block));
    }

    #[test]
    fn fnv1a64_known_vectors() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
