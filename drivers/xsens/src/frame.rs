//! One Xbus message on the wire (MT0101P 5.1): `Frame` is a length- and checksum-checked
//! view over any `AsRef<[u8]>`; `FrameRepr` writes one back. Normal length is one byte
//! (0..=254); 0xFF announces a two-byte big-endian extended length.

use crate::error::{EmitError, FrameError};
use crate::mid::MessageId;

pub const PREAMBLE: u8 = 0xFA;
/// Bus id of the master device; the MT uses it for everything it sends unprompted.
pub const BUS_ID_MASTER: u8 = 0xFF;
/// Length byte value that announces the two-byte extended length.
pub const EXTENDED_LENGTH: u8 = 0xFF;
/// Largest payload the protocol allows (MT0101P: extended length 255..=2048).
pub const MAX_PAYLOAD: usize = 2048;
/// Preamble, bus id, MID, length byte.
pub const HEADER_LEN: usize = 4;
/// Header of a message with extended length.
pub const EXTENDED_HEADER_LEN: usize = 6;
/// Largest whole message: extended header, payload, checksum.
pub const MAX_FRAME: usize = EXTENDED_HEADER_LEN + MAX_PAYLOAD + 1;

mod field {
    pub const PREAMBLE: usize = 0;
    pub const BUS_ID: usize = 1;
    pub const MID: usize = 2;
    pub const LEN: usize = 3;
    pub const EXT_LEN: core::ops::Range<usize> = 4..6;
}

/// Whether the byte after a preamble can be a bus id: 0xFF (master, all MT-generated
/// messages) or 0x01 (first device, echoed in replies when addressed so). Anything else
/// marks a 0xFA inside data, so the deframer skips it without a checksum error.
pub(crate) fn plausible_bus_id(bid: u8) -> bool {
    bid == BUS_ID_MASTER || bid == 0x01
}

/// What the first bytes of a candidate message say about its size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Header {
    /// Fewer bytes than the header itself; at least this many are needed to know more.
    Incomplete { need: usize },
    /// Header length and payload length.
    Sized { header: usize, payload: usize },
    /// Extended length above `MAX_PAYLOAD`.
    TooLong { payload: usize },
}

/// Reads the header of the message starting at `buf[0]` (which must be the preamble).
pub(crate) fn read_header(buf: &[u8]) -> Header {
    let Some(&len) = buf.get(field::LEN) else {
        return Header::Incomplete { need: HEADER_LEN };
    };
    if len != EXTENDED_LENGTH {
        return Header::Sized {
            header: HEADER_LEN,
            payload: usize::from(len),
        };
    }
    match buf.get(field::EXT_LEN) {
        None => Header::Incomplete {
            need: EXTENDED_HEADER_LEN,
        },
        Some(&[hi, lo]) => {
            let payload = usize::from(u16::from_be_bytes([hi, lo]));
            if payload > MAX_PAYLOAD {
                Header::TooLong { payload }
            } else {
                Header::Sized {
                    header: EXTENDED_HEADER_LEN,
                    payload,
                }
            }
        }
        Some(_) => Header::Incomplete {
            need: EXTENDED_HEADER_LEN,
        },
    }
}

/// Sum of every byte after the preamble; 0 for an intact message.
pub(crate) fn checksum_residue(msg: &[u8]) -> u8 {
    msg.iter().skip(1).fold(0u8, |acc, &b| acc.wrapping_add(b))
}

/// A complete Xbus message whose length and checksum were checked.
#[derive(Clone, Copy, Debug)]
pub struct Frame<T: AsRef<[u8]>> {
    buf: T,
    header: usize,
}

impl<T: AsRef<[u8]>> Frame<T> {
    /// Checks preamble, length (before reading anything else) and checksum. `buf` must hold
    /// exactly one message; trailing bytes are a size error.
    pub fn new_checked(buf: T) -> Result<Self, FrameError> {
        let b = buf.as_ref();
        match b.first() {
            None => {
                return Err(FrameError::Size {
                    expected: HEADER_LEN + 1,
                    actual: 0,
                });
            }
            Some(&PREAMBLE) => {}
            Some(&found) => return Err(FrameError::Preamble { found }),
        }
        let (header, payload) = match read_header(b) {
            Header::Incomplete { need } => {
                return Err(FrameError::Size {
                    expected: need + 1,
                    actual: b.len(),
                });
            }
            Header::TooLong { payload } => {
                return Err(FrameError::Length {
                    len: payload,
                    max: MAX_PAYLOAD,
                });
            }
            Header::Sized { header, payload } => (header, payload),
        };
        let expected = header + payload + 1;
        if b.len() != expected {
            return Err(FrameError::Size {
                expected,
                actual: b.len(),
            });
        }
        let sum = checksum_residue(b);
        if sum != 0 {
            return Err(FrameError::Checksum {
                offset: expected - 1,
                sum,
            });
        }
        Ok(Frame { buf, header })
    }

    /// For slices the deframer has already checked.
    pub(crate) fn new_unchecked(buf: T, header: usize) -> Self {
        Frame { buf, header }
    }

    pub fn bus_id(&self) -> u8 {
        self.buf.as_ref()[field::BUS_ID]
    }

    pub fn mid(&self) -> MessageId {
        MessageId::from_raw(self.buf.as_ref()[field::MID])
    }

    pub fn is_extended(&self) -> bool {
        self.header == EXTENDED_HEADER_LEN
    }

    /// Bytes between the header and the checksum.
    pub fn payload(&self) -> &[u8] {
        let b = self.buf.as_ref();
        &b[self.header..b.len() - 1]
    }

    /// Byte offset of the payload inside the message (4, or 6 with extended length).
    pub fn payload_offset(&self) -> usize {
        self.header
    }

    pub fn checksum(&self) -> u8 {
        let b = self.buf.as_ref();
        b[b.len() - 1]
    }

    /// The whole message, preamble to checksum.
    pub fn as_bytes(&self) -> &[u8] {
        self.buf.as_ref()
    }

    pub fn repr(&self) -> FrameRepr<'_> {
        FrameRepr {
            bus_id: self.bus_id(),
            mid: self.mid(),
            payload: self.payload(),
        }
    }
}

/// The fields of one message, to write it with `emit`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRepr<'a> {
    pub bus_id: u8,
    pub mid: MessageId,
    pub payload: &'a [u8],
}

impl<'a> FrameRepr<'a> {
    /// A message to (or from) the master device address 0xFF.
    pub fn new(mid: MessageId, payload: &'a [u8]) -> Self {
        FrameRepr {
            bus_id: BUS_ID_MASTER,
            mid,
            payload,
        }
    }

    /// Wire size; the extended form is used from 255 payload bytes on.
    pub fn buffer_len(&self) -> usize {
        header_len_for(self.payload.len()) + self.payload.len() + 1
    }

    /// Writes the message into the front of `out` and returns its length.
    pub fn emit(&self, out: &mut [u8]) -> Result<usize, EmitError> {
        let len = self.payload.len();
        if len > MAX_PAYLOAD {
            return Err(EmitError::Length {
                len,
                max: MAX_PAYLOAD,
            });
        }
        let total = self.buffer_len();
        let available = out.len();
        let Some(msg) = out.get_mut(..total) else {
            return Err(EmitError::Buffer {
                needed: total,
                available,
            });
        };
        let header = write_header(msg, self.bus_id, self.mid, len);
        msg[header..header + len].copy_from_slice(self.payload);
        seal(msg);
        Ok(total)
    }

    /// Appends the message to `out` (commands and the simulator; not the hot path).
    pub fn emit_vec(&self, out: &mut Vec<u8>) -> Result<usize, EmitError> {
        let start = out.len();
        out.resize(start + self.buffer_len(), 0);
        let written = self.emit(&mut out[start..]);
        if written.is_err() {
            out.truncate(start);
        }
        written
    }
}

pub(crate) fn header_len_for(payload: usize) -> usize {
    if payload < usize::from(EXTENDED_LENGTH) {
        HEADER_LEN
    } else {
        EXTENDED_HEADER_LEN
    }
}

/// Writes preamble, bus id, MID and the length field; returns the header length.
/// `msg` must be at least `header_len_for(payload)` long and `payload <= MAX_PAYLOAD`.
pub(crate) fn write_header(msg: &mut [u8], bus_id: u8, mid: MessageId, payload: usize) -> usize {
    msg[field::PREAMBLE] = PREAMBLE;
    msg[field::BUS_ID] = bus_id;
    msg[field::MID] = mid.raw();
    if payload < usize::from(EXTENDED_LENGTH) {
        msg[field::LEN] = payload as u8;
        HEADER_LEN
    } else {
        msg[field::LEN] = EXTENDED_LENGTH;
        msg[field::EXT_LEN].copy_from_slice(&(payload as u16).to_be_bytes());
        EXTENDED_HEADER_LEN
    }
}

/// Sets the last byte so that everything after the preamble sums to 0.
pub(crate) fn seal(msg: &mut [u8]) {
    if let Some((last, body)) = msg.split_last_mut() {
        *last = 0;
        *last = checksum_residue(body).wrapping_neg();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn documented_command_bytes() {
        let mut out = [0u8; 8];
        for (mid, bytes) in [
            (MessageId::ReqDid, [0xFA, 0xFF, 0x00, 0x00, 0x01]),
            (MessageId::GoToMeasurement, [0xFA, 0xFF, 0x10, 0x00, 0xF1]),
            (MessageId::GoToConfig, [0xFA, 0xFF, 0x30, 0x00, 0xD1]),
            (MessageId::WakeUpAck, [0xFA, 0xFF, 0x3F, 0x00, 0xC2]),
            (
                MessageId::OutputConfiguration,
                [0xFA, 0xFF, 0xC0, 0x00, 0x41],
            ),
            (MessageId::Reset, [0xFA, 0xFF, 0x40, 0x00, 0xC1]),
        ] {
            let n = FrameRepr::new(mid, &[]).emit(&mut out).unwrap();
            assert_eq!(&out[..n], &bytes, "{mid:?}");
            let f = Frame::new_checked(&out[..n]).unwrap();
            assert_eq!(f.mid(), mid);
            assert!(f.payload().is_empty());
        }
    }

    #[test]
    fn extended_length_round_trip() {
        let payload: Vec<u8> = (0..300u32).map(|i| i as u8).collect();
        let mut out = Vec::new();
        let n = FrameRepr::new(MessageId::MtData2, &payload)
            .emit_vec(&mut out)
            .unwrap();
        assert_eq!(n, 6 + 300 + 1);
        assert_eq!(&out[3..6], &[0xFF, 0x01, 0x2C]);
        let f = Frame::new_checked(&out[..]).unwrap();
        assert!(f.is_extended());
        assert_eq!(f.payload(), &payload[..]);
        assert_eq!(f.repr(), FrameRepr::new(MessageId::MtData2, &payload));
    }

    #[test]
    fn checked_view_rejects_bad_input() {
        assert!(matches!(
            Frame::new_checked(&[][..]),
            Err(FrameError::Size { .. })
        ));
        assert_eq!(
            Frame::new_checked(&[0xFB, 0xFF, 0x30, 0x00, 0xD1][..]).unwrap_err(),
            FrameError::Preamble { found: 0xFB }
        );
        assert_eq!(
            Frame::new_checked(&[0xFA, 0xFF, 0x30, 0x00, 0xD2][..]).unwrap_err(),
            FrameError::Checksum { offset: 4, sum: 1 }
        );
        assert_eq!(
            Frame::new_checked(&[0xFA, 0xFF, 0x30, 0x01, 0xD1][..]).unwrap_err(),
            FrameError::Size {
                expected: 6,
                actual: 5
            }
        );
        assert_eq!(
            Frame::new_checked(&[0xFA, 0xFF, 0x36, 0xFF, 0x08, 0x01, 0x00][..]).unwrap_err(),
            FrameError::Length {
                len: 0x801,
                max: MAX_PAYLOAD
            }
        );
        let too_long = vec![0u8; MAX_PAYLOAD + 1];
        assert!(matches!(
            FrameRepr::new(MessageId::MtData2, &too_long).emit_vec(&mut Vec::new()),
            Err(EmitError::Length { .. })
        ));
        let mut small = [0u8; 4];
        assert_eq!(
            FrameRepr::new(MessageId::GoToConfig, &[])
                .emit(&mut small)
                .unwrap_err(),
            EmitError::Buffer {
                needed: 5,
                available: 4
            }
        );
    }
}
