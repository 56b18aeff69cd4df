//! The three frame checks of a u-blox port: UBX 8-bit Fletcher, NMEA XOR and RTCM3 CRC-24Q.
//! Fletcher and XOR are two-line loops no crate packages; CRC-24Q comes from `crc`.

use crc::{CRC_24_LTE_A, Crc};

/// CRC-24Q (poly 0x864CFB, init 0, no reflection, no xorout) is catalogued as CRC-24/LTE-A.
const CRC24Q: Crc<u32> = Crc::<u32>::new(&CRC_24_LTE_A);

/// UBX checksum over class, id, length and payload (the bytes after the two sync bytes).
pub fn ubx_fletcher(bytes: &[u8]) -> [u8; 2] {
    let (mut a, mut b) = (0u8, 0u8);
    for &x in bytes {
        a = a.wrapping_add(x);
        b = b.wrapping_add(a);
    }
    [a, b]
}

/// NMEA checksum: XOR of every character between `$` and `*`.
pub fn nmea_xor(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0, |acc, &x| acc ^ x)
}

/// RTCM3 CRC-24Q over the 3 header bytes and the payload.
pub fn rtcm_crc24q(bytes: &[u8]) -> u32 {
    CRC24Q.checksum(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc24q_check_value() {
        // The catalogue check value of CRC-24Q over "123456789".
        assert_eq!(rtcm_crc24q(b"123456789"), 0xCD_E703);
    }

    #[test]
    fn fletcher_of_ack_ack() {
        // ACK-ACK for CFG-VALSET as sent by a receiver: b5 62 05 01 02 00 06 8a 98 c1.
        assert_eq!(
            ubx_fletcher(&[0x05, 0x01, 0x02, 0x00, 0x06, 0x8A]),
            [0x98, 0xC1]
        );
    }

    #[test]
    fn nmea_xor_of_known_sentence() {
        assert_eq!(nmea_xor(b"GPGLL,4916.45,N,12311.12,W,225444,A"), 0x31);
    }
}
