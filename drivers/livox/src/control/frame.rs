//! Checked wire view of one SDK 1 control frame (SOF 0xAA, version, length, cmd type, seq,
//! header CRC-16, cmd set/id, payload, frame CRC-32) and `FrameRepr`, its parse/emit pair.

use crate::crc::{frame_crc, header_crc};
use crate::error::{EmitError, FrameError};

/// Start-of-frame byte.
pub const SOF: u8 = 0xAA;
/// Protocol version the SDK writes (its `kSdkVer0`, whose value is 1).
pub const VERSION: u8 = 1;
/// Bytes before the payload (9-byte preamble + cmd_set + cmd_id).
pub const PAYLOAD_OFFSET: usize = 11;
/// Smallest frame: preamble, cmd set/id and CRC-32, no payload.
pub const MIN_FRAME_LEN: usize = PAYLOAD_OFFSET + 4;
/// Longest frame the protocol allows (Livox wiki table).
pub const MAX_FRAME_LEN: usize = 1400;

mod field {
    use core::ops::Range;
    pub const SOF: usize = 0;
    pub const VERSION: usize = 1;
    pub const LENGTH: Range<usize> = 2..4;
    pub const CMD_TYPE: usize = 4;
    pub const SEQ: Range<usize> = 5..7;
    pub const HEADER_CRC: Range<usize> = 7..9;
    pub const CMD_SET: usize = 9;
    pub const CMD_ID: usize = 10;
}

/// Byte 4: whether a frame asks for an answer, is one, or is a push.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CmdType {
    /// Request; the receiver answers with an ACK of the same seq.
    Cmd,
    Ack,
    /// Push (broadcast, abnormal status), no reply.
    Msg,
    Unknown(u8),
}

impl From<u8> for CmdType {
    fn from(v: u8) -> Self {
        match v {
            0 => CmdType::Cmd,
            1 => CmdType::Ack,
            2 => CmdType::Msg,
            v => CmdType::Unknown(v),
        }
    }
}

impl From<CmdType> for u8 {
    fn from(c: CmdType) -> u8 {
        match c {
            CmdType::Cmd => 0,
            CmdType::Ack => 1,
            CmdType::Msg => 2,
            CmdType::Unknown(v) => v,
        }
    }
}

/// A control frame whose length is checked (at least 15 bytes, SOF 0xAA, `length` equal to
/// the buffer); the CRCs are checked by [`ControlFrame::check_crc`].
#[derive(Clone, Copy, Debug)]
pub struct ControlFrame<T: AsRef<[u8]>> {
    buf: T,
}

impl<T: AsRef<[u8]>> ControlFrame<T> {
    /// Wraps `buf` without any check (for building a frame in place).
    pub fn new_unchecked(buf: T) -> Self {
        ControlFrame { buf }
    }

    /// Checks the minimum length, the SOF byte and that `length` is the buffer length.
    pub fn new_checked(buf: T) -> Result<Self, FrameError> {
        let b = buf.as_ref();
        if b.len() < MIN_FRAME_LEN {
            return Err(FrameError::Truncated {
                needed: MIN_FRAME_LEN,
                available: b.len(),
            });
        }
        let frame = ControlFrame { buf };
        if frame.sof() != SOF {
            return Err(FrameError::Sof { found: frame.sof() });
        }
        let declared = usize::from(frame.length());
        let actual = frame.buf.as_ref().len();
        if declared > actual {
            return Err(FrameError::Truncated {
                needed: declared,
                available: actual,
            });
        }
        if declared != actual {
            return Err(FrameError::Length { declared, actual });
        }
        Ok(frame)
    }

    fn b(&self) -> &[u8] {
        self.buf.as_ref()
    }

    fn u16_at(&self, r: core::ops::Range<usize>) -> u16 {
        let b = self.b();
        u16::from_le_bytes([b[r.start], b[r.start + 1]])
    }

    pub fn sof(&self) -> u8 {
        self.b()[field::SOF]
    }
    pub fn version(&self) -> u8 {
        self.b()[field::VERSION]
    }
    /// Whole frame length including both CRCs.
    pub fn length(&self) -> u16 {
        self.u16_at(field::LENGTH)
    }
    pub fn cmd_type(&self) -> CmdType {
        self.b()[field::CMD_TYPE].into()
    }
    pub fn seq(&self) -> u16 {
        self.u16_at(field::SEQ)
    }
    pub fn header_crc(&self) -> u16 {
        self.u16_at(field::HEADER_CRC)
    }
    pub fn cmd_set(&self) -> u8 {
        self.b()[field::CMD_SET]
    }
    pub fn cmd_id(&self) -> u8 {
        self.b()[field::CMD_ID]
    }
    pub fn payload(&self) -> &[u8] {
        let b = self.b();
        &b[PAYLOAD_OFFSET..b.len() - 4]
    }
    pub fn frame_crc(&self) -> u32 {
        let b = self.b();
        let n = b.len();
        u32::from_le_bytes([b[n - 4], b[n - 3], b[n - 2], b[n - 1]])
    }

    /// Header CRC-16 over bytes 0..7, then frame CRC-32 over all but the last 4 bytes.
    pub fn check_crc(&self) -> Result<(), FrameError> {
        let b = self.b();
        let computed = header_crc(&b[..field::HEADER_CRC.start]);
        if computed != self.header_crc() {
            return Err(FrameError::HeaderCrc {
                computed,
                found: self.header_crc(),
            });
        }
        let offset = b.len() - 4;
        let computed = frame_crc(&b[..offset]);
        if computed != self.frame_crc() {
            return Err(FrameError::FrameCrc {
                offset,
                computed,
                found: self.frame_crc(),
            });
        }
        Ok(())
    }

    pub fn as_bytes(&self) -> &[u8] {
        self.b()
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> ControlFrame<T> {
    fn bm(&mut self) -> &mut [u8] {
        self.buf.as_mut()
    }
    pub fn set_sof(&mut self, v: u8) {
        self.bm()[field::SOF] = v;
    }
    pub fn set_version(&mut self, v: u8) {
        self.bm()[field::VERSION] = v;
    }
    pub fn set_length(&mut self, v: u16) {
        self.bm()[field::LENGTH].copy_from_slice(&v.to_le_bytes());
    }
    pub fn set_cmd_type(&mut self, v: CmdType) {
        self.bm()[field::CMD_TYPE] = v.into();
    }
    pub fn set_seq(&mut self, v: u16) {
        self.bm()[field::SEQ].copy_from_slice(&v.to_le_bytes());
    }
    pub fn set_cmd_set(&mut self, v: u8) {
        self.bm()[field::CMD_SET] = v;
    }
    pub fn set_cmd_id(&mut self, v: u8) {
        self.bm()[field::CMD_ID] = v;
    }
    pub fn payload_mut(&mut self) -> &mut [u8] {
        let n = self.b().len();
        &mut self.bm()[PAYLOAD_OFFSET..n - 4]
    }
    /// Writes both CRCs over the bytes as they are now.
    pub fn fill_crc(&mut self) {
        let hc = header_crc(&self.b()[..field::HEADER_CRC.start]);
        self.bm()[field::HEADER_CRC].copy_from_slice(&hc.to_le_bytes());
        let n = self.b().len();
        let fc = frame_crc(&self.b()[..n - 4]);
        self.bm()[n - 4..].copy_from_slice(&fc.to_le_bytes());
    }
}

/// The decoded fields of a control frame, payload borrowed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRepr<'a> {
    pub version: u8,
    pub cmd_type: CmdType,
    pub seq: u16,
    pub cmd_set: u8,
    pub cmd_id: u8,
    pub payload: &'a [u8],
}

impl<'a> FrameRepr<'a> {
    /// Length checks, then both CRCs, then the fields.
    pub fn parse(frame: &ControlFrame<&'a [u8]>) -> Result<FrameRepr<'a>, FrameError> {
        frame.check_crc()?;
        let b: &'a [u8] = frame.buf;
        Ok(FrameRepr {
            version: frame.version(),
            cmd_type: frame.cmd_type(),
            seq: frame.seq(),
            cmd_set: frame.cmd_set(),
            cmd_id: frame.cmd_id(),
            payload: &b[PAYLOAD_OFFSET..b.len() - 4],
        })
    }

    /// `parse` straight from datagram bytes.
    pub fn parse_bytes(bytes: &'a [u8]) -> Result<FrameRepr<'a>, FrameError> {
        Self::parse(&ControlFrame::new_checked(bytes)?)
    }

    /// Bytes `emit` writes.
    pub fn buffer_len(&self) -> usize {
        MIN_FRAME_LEN + self.payload.len()
    }

    /// Writes the frame with both CRCs into the front of `buf`; returns its length.
    pub fn emit(&self, buf: &mut [u8]) -> Result<usize, EmitError> {
        let len = self.buffer_len();
        if len > MAX_FRAME_LEN {
            return Err(EmitError::PayloadTooLong {
                len: self.payload.len(),
                max: MAX_FRAME_LEN - MIN_FRAME_LEN,
            });
        }
        let Some(out) = buf.get_mut(..len) else {
            return Err(EmitError::BufferSize {
                needed: len,
                actual: buf.len(),
            });
        };
        let mut f = ControlFrame::new_unchecked(out);
        f.set_sof(SOF);
        f.set_version(self.version);
        f.set_length(len as u16);
        f.set_cmd_type(self.cmd_type);
        f.set_seq(self.seq);
        f.set_cmd_set(self.cmd_set);
        f.set_cmd_id(self.cmd_id);
        f.payload_mut().copy_from_slice(self.payload);
        f.fill_crc();
        Ok(len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEARTBEAT: [u8; 15] = [
        0xAA, 0x01, 0x0F, 0x00, 0x00, 0x00, 0x00, 0x04, 0xD7, 0x00, 0x03, 0x38, 0xBA, 0x8D, 0x0C,
    ];

    #[test]
    fn parse_emit_round_trip() {
        let r = FrameRepr::parse_bytes(&HEARTBEAT).unwrap();
        assert_eq!(
            (r.cmd_type, r.seq, r.cmd_set, r.cmd_id),
            (CmdType::Cmd, 0, 0, 3)
        );
        let mut out = [0u8; 32];
        let n = r.emit(&mut out).unwrap();
        assert_eq!(&out[..n], &HEARTBEAT);
    }

    #[test]
    fn every_single_bit_flip_is_caught() {
        for byte in 0..HEARTBEAT.len() {
            for bit in 0..8 {
                let mut f = HEARTBEAT;
                f[byte] ^= 1 << bit;
                assert!(FrameRepr::parse_bytes(&f).is_err(), "byte {byte} bit {bit}");
            }
        }
    }

    #[test]
    fn length_and_sof_errors() {
        assert_eq!(
            FrameRepr::parse_bytes(&HEARTBEAT[..10]),
            Err(FrameError::Truncated {
                needed: 15,
                available: 10
            })
        );
        let mut long = HEARTBEAT.to_vec();
        long.push(0);
        assert_eq!(
            FrameRepr::parse_bytes(&long),
            Err(FrameError::Length {
                declared: 15,
                actual: 16
            })
        );
        let mut f = HEARTBEAT;
        f[0] = 0x55;
        assert_eq!(
            FrameRepr::parse_bytes(&f),
            Err(FrameError::Sof { found: 0x55 })
        );
    }
}
