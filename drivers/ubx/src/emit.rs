//! Framing on the way out: a UBX frame around a payload (tests, simulators and replaying
//! synthetic epochs use it with each message's `emit`).

use crate::checksum::ubx_fletcher;
use crate::demux::UBX_MAX_PAYLOAD;

/// Appends `B5 62 class id len payload CK_A CK_B` to `out`; None (nothing written) when the
/// payload is longer than a UBX frame can carry.
pub fn write_ubx_frame(class: u8, id: u8, payload: &[u8], out: &mut Vec<u8>) -> Option<usize> {
    if payload.len() > UBX_MAX_PAYLOAD {
        return None;
    }
    let len = payload.len() as u16;
    let start = out.len();
    out.extend_from_slice(&[0xB5, 0x62, class, id]);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(payload);
    let ck = ubx_fletcher(out.get(start + 2..).unwrap_or_default());
    out.extend_from_slice(&ck);
    Some(out.len() - start)
}
