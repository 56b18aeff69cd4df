//! LVX v1.1: device blocks (59 bytes) after the file headers, then 50 ms frames of packages,
//! each a device index followed by one SDK 1 data packet of its type's full length, so the
//! packets go through the same [`crate::decoder::PointDecoder`] as live datagrams.

use super::{FRAME_HEADER_LEN, FrameHeader, FrameWalk, LvxExtrinsic, need, sn};
use crate::data::{DataType, HEADER_LEN};
use crate::device::DeviceType;
use crate::error::{LvxError, PackageFault};

const VERSION: [u8; 4] = [1, 1, 0, 0];
pub const DEVICE_INFO_LEN: usize = 59;

/// One recorded device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceInfo {
    pub lidar_sn: [u8; 16],
    /// Empty (all NUL) when the LiDAR was not behind a hub.
    pub hub_sn: [u8; 16],
    pub device_index: u8,
    pub device_type: DeviceType,
    pub extrinsic: LvxExtrinsic,
}

/// File headers and device blocks.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub frame_duration_ms: u32,
    pub devices: Vec<DeviceInfo>,
    /// File offset of the first frame header.
    pub data_start: u64,
}

impl Header {
    /// Parses the start of the file (`Incomplete` tells how much more to read).
    pub fn parse(buf: &[u8]) -> Result<Header, LvxError> {
        let (frame_duration_ms, count) = super::parse_file_start(buf, VERSION)?;
        let start = super::PUBLIC_HEADER_LEN + super::PRIVATE_HEADER_LEN;
        let all = need(buf, start, usize::from(count) * DEVICE_INFO_LEN, 0)?;
        let devices = all
            .chunks_exact(DEVICE_INFO_LEN)
            .map(|d| DeviceInfo {
                lidar_sn: sn(&d[0..16]),
                hub_sn: sn(&d[16..32]),
                device_index: d[32],
                device_type: d[33].into(),
                extrinsic: LvxExtrinsic::read(&d[34..59]),
            })
            .collect();
        Ok(Header {
            frame_duration_ms,
            devices,
            data_start: (start + all.len()) as u64,
        })
    }
}

/// One package: the device it came from and its SDK 1 data packet bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Package<'a> {
    /// File offset of the package's device-index byte.
    pub offset: u64,
    pub device_index: u8,
    pub packet: &'a [u8],
}

/// Packages of one frame body, in file order. An unknown data type or a package running past
/// the frame ends the frame with an error (the next package's start is unknowable).
pub struct Packages<'a> {
    body: &'a [u8],
    pos: usize,
    base: u64,
    failed: bool,
}

impl<'a> Packages<'a> {
    /// `body` is the frame after its header; `base` is the body's file offset.
    pub fn new(body: &'a [u8], base: u64) -> Packages<'a> {
        Packages {
            body,
            pos: 0,
            base,
            failed: false,
        }
    }
}

impl<'a> Iterator for Packages<'a> {
    type Item = Result<Package<'a>, LvxError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.pos >= self.body.len() {
            return None;
        }
        let offset = self.base + self.pos as u64;
        let fail = |kind| LvxError::Package { offset, kind };
        let rest = &self.body[self.pos..];
        let r = match rest.get(1 + 9) {
            None => Err(fail(PackageFault::PastFrameEnd)),
            Some(&dt) => match DataType::from(dt).layout() {
                None => Err(fail(PackageFault::UnknownDataType(dt))),
                Some(layout) => {
                    let len = layout.packet_len();
                    match rest.get(1..1 + len) {
                        Some(packet) if len >= HEADER_LEN => {
                            self.pos += 1 + len;
                            Ok(Package {
                                offset,
                                device_index: rest[0],
                                packet,
                            })
                        }
                        _ => Err(fail(PackageFault::PastFrameEnd)),
                    }
                }
            },
        };
        self.failed = r.is_err();
        Some(r)
    }
}

/// A whole LVX v1.1 file image.
pub struct LvxFile<'a> {
    buf: &'a [u8],
    pub header: Header,
}

impl<'a> LvxFile<'a> {
    pub fn parse(buf: &'a [u8]) -> Result<LvxFile<'a>, LvxError> {
        Ok(LvxFile {
            buf,
            header: Header::parse(buf)?,
        })
    }

    /// Every frame with its packages. A broken frame chain ends the walk with its error.
    pub fn frames(&self) -> impl Iterator<Item = Result<(FrameHeader, Packages<'a>), LvxError>> {
        FrameWalk {
            buf: self.buf,
            pos: self.header.data_start,
            done: false,
        }
        .map(|r| {
            r.map(|(h, body)| {
                (
                    h,
                    Packages::new(body, h.current_offset + FRAME_HEADER_LEN as u64),
                )
            })
        })
    }
}
