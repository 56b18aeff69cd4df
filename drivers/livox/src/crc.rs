//! The two checksums of SDK 1 control frames, as the Livox SDK computes them (FastCRC seeded
//! with 0x4C49 / 0x564F580A), expressed as `crc` crate algorithms.

use crc::{Algorithm, Crc};

/// CRC-16 over the 7 preamble bytes. FastCRC's MCRF4XX routine with its register seeded to
/// 0x4C49; the `crc` crate reflects the init of a reflected algorithm, so the catalogue init
/// is the bit-reverse 0x9232 (passing 0x4C49 gives wrong values, livox.md "Pitfall").
pub const CRC16_SDK1: Algorithm<u16> = Algorithm {
    width: 16,
    poly: 0x1021,
    init: 0x4C49u16.reverse_bits(),
    refin: true,
    refout: true,
    xorout: 0x0000,
    check: 0xAB4E,
    residue: 0x0000,
};

/// CRC-32 over everything before the trailing 4 bytes: the zlib CRC-32 continued from a
/// previous value of 0x564F580A, i.e. a register of 0x564F580A ^ 0xFFFFFFFF (reflected init).
pub const CRC32_SDK1: Algorithm<u32> = Algorithm {
    width: 32,
    poly: 0x04C1_1DB7,
    init: (0x564F_580Au32 ^ 0xFFFF_FFFF).reverse_bits(),
    refin: true,
    refout: true,
    xorout: 0xFFFF_FFFF,
    check: 0xB08D_B5B1,
    residue: 0xDEBB_20E3,
};

pub(crate) const CRC16: Crc<u16> = Crc::<u16>::new(&CRC16_SDK1);
pub(crate) const CRC32: Crc<u32> = Crc::<u32>::new(&CRC32_SDK1);

/// Header CRC-16 of the first 7 bytes of a frame.
pub fn header_crc(preamble: &[u8]) -> u16 {
    CRC16.checksum(preamble)
}

/// Frame CRC-32 of everything before the trailing CRC.
pub fn frame_crc(body: &[u8]) -> u32 {
    CRC32.checksum(body)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Complete frames hard-coded in OpenPyLivox (livox.md section (a)), known to work with
    /// real devices.
    const KNOWN_GOOD: &[&[u8]] = &[
        &[
            0xAA, 0x01, 0x0F, 0x00, 0x00, 0x00, 0x00, 0x04, 0xD7, 0x00, 0x03, 0x38, 0xBA, 0x8D,
            0x0C,
        ],
        &[
            0xAA, 0x01, 0x10, 0x00, 0x00, 0x00, 0x00, 0xB8, 0x09, 0x00, 0x04, 0x01, 0x22, 0x8D,
            0x53, 0x07,
        ],
        &[
            0xAA, 0x01, 0x0F, 0x00, 0x00, 0x00, 0x00, 0x04, 0xD7, 0x00, 0x02, 0xAE, 0x8A, 0x8A,
            0x7B,
        ],
        &[
            0xAA, 0x01, 0x17, 0x00, 0x00, 0x00, 0x00, 0x64, 0x39, 0x01, 0x0A, 0x14, 0x09, 0x0A,
            0x11, 0x00, 0xE9, 0xA4, 0x35, 0xD0, 0x33, 0x79, 0x94,
        ],
    ];

    #[test]
    fn known_frames_verify() {
        for f in KNOWN_GOOD {
            let hc = u16::from_le_bytes([f[7], f[8]]);
            assert_eq!(header_crc(&f[..7]), hc, "{f:02x?}");
            let n = f.len();
            let fc = u32::from_le_bytes([f[n - 4], f[n - 3], f[n - 2], f[n - 1]]);
            assert_eq!(frame_crc(&f[..n - 4]), fc, "{f:02x?}");
        }
    }

    #[test]
    fn header_crc_residue_is_zero() {
        let f = KNOWN_GOOD[0];
        assert_eq!(header_crc(&f[..9]), 0);
    }

    #[test]
    fn seed_pitfall_gives_wrong_value() {
        let wrong = Crc::<u16>::new(&crc::CRC_16_MCRF4XX);
        let mut d = wrong.digest_with_initial(0x4C49);
        d.update(&KNOWN_GOOD[0][..7]);
        assert_ne!(d.finalize(), 0xD704);
    }
}
