//! Livox Viewer recordings as sans-IO parsers over bytes: LVX v1.1 ([`v1`], SDK 1 packets
//! inside) and LVX2 v2.0 ([`v2`], SDK 2 point packages). Both share the 24-byte public
//! header, the 5-byte private header and the 24-byte frame header that chains frames by
//! absolute file offset; this module holds those shared pieces.

pub mod v1;
pub mod v2;
pub mod v2_write;

use crate::error::LvxError;

pub const PUBLIC_HEADER_LEN: usize = 24;
pub const PRIVATE_HEADER_LEN: usize = 5;
pub const FRAME_HEADER_LEN: usize = 24;
pub(crate) const SIGNATURE: &[u8; 16] = b"livox_tech\0\0\0\0\0\0";
pub(crate) const MAGIC: u32 = 0xAC0E_A767;

/// `Incomplete` unless `buf` holds `n` bytes from `at`; `base` is the file offset of `buf[0]`.
pub(crate) fn need(buf: &[u8], at: usize, n: usize, base: u64) -> Result<&[u8], LvxError> {
    buf.get(at..at.saturating_add(n))
        .ok_or(LvxError::Incomplete {
            offset: base + at as u64,
            needed: n,
            available: buf.len().saturating_sub(at),
        })
}

pub(crate) fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

pub(crate) fn u64_at(b: &[u8], i: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[i..i + 8]);
    u64::from_le_bytes(a)
}

pub(crate) fn f32_at(b: &[u8], i: usize) -> f32 {
    f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

pub(crate) fn sn(b: &[u8]) -> [u8; 16] {
    let mut a = [0u8; 16];
    a.copy_from_slice(&b[..16]);
    a
}

/// Text of a NUL-padded serial field (up to the first NUL; lossy on non-UTF-8).
pub fn serial_str(sn: &[u8; 16]) -> &str {
    let end = sn.iter().position(|&c| c == 0).unwrap_or(16);
    core::str::from_utf8(&sn[..end]).unwrap_or("")
}

/// Checks the public header and returns (version, frame_duration_ms, device_count).
pub(crate) fn parse_file_start(buf: &[u8], expected: [u8; 4]) -> Result<(u32, u8), LvxError> {
    let b = need(buf, 0, PUBLIC_HEADER_LEN + PRIVATE_HEADER_LEN, 0)?;
    if &b[..16] != SIGNATURE || u32_at(b, 20) != MAGIC {
        return Err(LvxError::Signature);
    }
    let mut version = [0u8; 4];
    version.copy_from_slice(&b[16..20]);
    if version != expected {
        return Err(LvxError::Version {
            found: version,
            expected,
        });
    }
    Ok((u32_at(b, 24), b[28]))
}

/// Mounting pose recorded in a device block (LVX unit: degrees and metres).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LvxExtrinsic {
    pub enabled: bool,
    pub roll_deg: f32,
    pub pitch_deg: f32,
    pub yaw_deg: f32,
    pub x_m: f32,
    pub y_m: f32,
    pub z_m: f32,
}

impl LvxExtrinsic {
    /// From `enable` u8 followed by six f32.
    pub(crate) fn read(b: &[u8]) -> LvxExtrinsic {
        LvxExtrinsic {
            enabled: b[0] != 0,
            roll_deg: f32_at(b, 1),
            pitch_deg: f32_at(b, 5),
            yaw_deg: f32_at(b, 9),
            x_m: f32_at(b, 13),
            y_m: f32_at(b, 17),
            z_m: f32_at(b, 21),
        }
    }
}

/// The 24-byte header of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameHeader {
    /// Absolute file offset of this header.
    pub current_offset: u64,
    /// Absolute file offset of the next frame (the file length for the last one).
    pub next_offset: u64,
    pub index: u64,
}

impl FrameHeader {
    /// Parses the header at file offset `offset` from `buf` (which starts there) and checks
    /// it chains: current_offset is `offset` and next_offset lies after the header.
    pub fn parse(buf: &[u8], offset: u64) -> Result<FrameHeader, LvxError> {
        let b = need(buf, 0, FRAME_HEADER_LEN, offset)?;
        let h = FrameHeader {
            current_offset: u64_at(b, 0),
            next_offset: u64_at(b, 8),
            index: u64_at(b, 16),
        };
        if h.current_offset != offset || h.next_offset < offset + FRAME_HEADER_LEN as u64 {
            return Err(LvxError::FrameOffsets {
                offset,
                current: h.current_offset,
                next: h.next_offset,
                index: h.index,
            });
        }
        Ok(h)
    }

    /// Bytes of packages after the header.
    pub fn body_len(&self) -> u64 {
        self.next_offset - self.current_offset - FRAME_HEADER_LEN as u64
    }
}

/// Cuts the frames out of a whole file image, starting at `data_start`; each item is the
/// header and its body. After a broken frame header the walk stops (the chain is lost).
pub(crate) struct FrameWalk<'a> {
    pub buf: &'a [u8],
    pub pos: u64,
    pub done: bool,
}

impl<'a> Iterator for FrameWalk<'a> {
    type Item = Result<(FrameHeader, &'a [u8]), LvxError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done || self.pos >= self.buf.len() as u64 {
            return None;
        }
        let at = self.pos as usize;
        let r = FrameHeader::parse(&self.buf[at..], self.pos).and_then(|h| {
            let body = need(
                self.buf,
                at + FRAME_HEADER_LEN,
                usize::try_from(h.body_len()).unwrap_or(usize::MAX),
                0,
            )?;
            Ok((h, body))
        });
        match &r {
            Ok((h, _)) => self.pos = h.next_offset,
            Err(_) => self.done = true,
        }
        Some(r)
    }
}
