//! LVX2 v2.0 (Livox Viewer 2, SDK 2 devices such as Mid-360 and HAP): device blocks (63
//! bytes), then frames of packages, each a 27-byte package header and `length` bytes of
//! points (type 1: i32 mm, type 2: i16 cm; both + reflectivity + tag).

use super::{FRAME_HEADER_LEN, FrameHeader, FrameWalk, LvxExtrinsic, need, sn, u32_at, u64_at};
use crate::data::points::PointBuffer;
use crate::data::time::{ClockKind, SensorTime};
use crate::data::{DataHeader, DataType, HEADER_LEN, TimestampType};
use crate::device::PointTiming;
use crate::error::{EmitError, LvxError, PackageFault};
use crate::status::StatusCode;

/// Bytes of one SDK 1 extended cartesian sample (data type 2).
const SDK1_SAMPLE: usize = 14;

const VERSION: [u8; 4] = [2, 0, 0, 0];
pub const DEVICE_INFO_LEN: usize = 63;
pub const PACKAGE_HEADER_LEN: usize = 27;

/// One recorded SDK 2 device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceInfo {
    pub lidar_sn: [u8; 16],
    pub hub_sn: [u8; 16],
    pub lidar_id: u32,
    pub lidar_type: u8,
    /// SDK 2 device type: 9 Mid-360, 10 HAP (industrial), 15 HAP, ...
    pub device_type: u8,
    pub extrinsic: LvxExtrinsic,
}

/// File headers and device blocks.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub frame_duration_ms: u32,
    pub devices: Vec<DeviceInfo>,
    pub data_start: u64,
}

impl Header {
    pub fn parse(buf: &[u8]) -> Result<Header, LvxError> {
        let (frame_duration_ms, count) = super::parse_file_start(buf, VERSION)?;
        let start = super::PUBLIC_HEADER_LEN + super::PRIVATE_HEADER_LEN;
        let all = need(buf, start, usize::from(count) * DEVICE_INFO_LEN, 0)?;
        let devices = all
            .chunks_exact(DEVICE_INFO_LEN)
            .map(|d| DeviceInfo {
                lidar_sn: sn(&d[0..16]),
                hub_sn: sn(&d[16..32]),
                lidar_id: u32_at(d, 32),
                lidar_type: d[36],
                device_type: d[37],
                extrinsic: LvxExtrinsic::read(&d[38..63]),
            })
            .collect();
        Ok(Header {
            frame_duration_ms,
            devices,
            data_start: (start + all.len()) as u64,
        })
    }
}

/// Point layout of a package.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointType {
    /// 1: x, y, z i32 mm, reflectivity, tag (14 bytes).
    CartesianHigh,
    /// 2: x, y, z i16 cm, reflectivity, tag (8 bytes).
    CartesianLow,
    Unknown(u8),
}

impl PointType {
    pub fn point_size(self) -> Option<usize> {
        match self {
            PointType::CartesianHigh => Some(14),
            PointType::CartesianLow => Some(8),
            PointType::Unknown(_) => None,
        }
    }
}

impl From<u8> for PointType {
    fn from(v: u8) -> Self {
        match v {
            1 => PointType::CartesianHigh,
            2 => PointType::CartesianLow,
            v => PointType::Unknown(v),
        }
    }
}

/// One package: header fields and the point bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Package<'a> {
    pub offset: u64,
    pub version: u8,
    pub lidar_id: u32,
    pub lidar_type: u8,
    /// 0 none, 1 gPTP/PTP, 2 GPS.
    pub timestamp_type: u8,
    pub timestamp_ns: u64,
    pub udp_counter: u16,
    pub point_type: PointType,
    pub frame_counter: u8,
    pub points: &'a [u8],
}

impl Package<'_> {
    /// The package time with its clock kind (SDK 2 stamps are plain ns for every type).
    pub fn time(&self) -> SensorTime {
        let clock = match self.timestamp_type {
            0 => ClockKind::FreeRunning,
            1 => ClockKind::Ptp,
            2 => ClockKind::GpsUtc,
            v => ClockKind::Unknown(v),
        };
        SensorTime {
            ns: self.timestamp_ns,
            clock,
        }
    }

    pub fn point_count(&self) -> usize {
        self.point_type
            .point_size()
            .map_or(0, |s| self.points.len() / s)
    }

    /// Appends the points with times `timestamp + i * interval`, lines `i % lines`.
    pub fn append_points(&self, timing: PointTiming, out: &mut PointBuffer) {
        let Some(size) = self.point_type.point_size() else {
            return;
        };
        out.push_span(
            self.points.len() / size,
            self.timestamp_ns,
            timing.interval_ps,
            1,
            timing.lines,
        );
        for p in self.points.chunks_exact(size) {
            let (x, y, z) = if size == 14 {
                let v = |o: usize| i32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]]) as f32;
                (v(0), v(4), v(8))
            } else {
                let v = |o: usize| f32::from(i16::from_le_bytes([p[o], p[o + 1]])) * 10.0;
                (v(0), v(2), v(4))
            };
            out.x_mm.push(x);
            out.y_mm.push(y);
            out.z_mm.push(z);
            out.reflectivity.push(p[size - 2]);
            out.tag.push(p[size - 1]);
        }
    }
}

impl Package<'_> {
    /// Bytes of [`Self::to_sdk1_packet`]'s output.
    pub fn sdk1_packet_len(&self) -> usize {
        HEADER_LEN + self.point_count() * SDK1_SAMPLE
    }

    /// The package as the SDK 1 point packet (data type 2, extended cartesian) a directly
    /// wired device would have sent, so replay decodes it like any other: type-1 points
    /// are the same 14 bytes, type-2 points are widened from cm to mm (exact). Timestamp
    /// types: none -> 0, PTP -> 1, GPS -> 3 in SDK 1's packed UTC form (microsecond
    /// resolution, the sub-microsecond part is lost), others -> 2 (reserved, counted as
    /// unknown). LVX2 keeps no status code: it is 0. Returns the packet length.
    pub fn to_sdk1_packet(&self, buf: &mut [u8]) -> Result<usize, EmitError> {
        let fault = |reason| EmitError::Samples {
            data_type: u8::from(DataType::ExtendedCartesian),
            reason,
        };
        let size = self
            .point_type
            .point_size()
            .ok_or(fault("unknown LVX2 point type"))?;
        let len = self.sdk1_packet_len();
        let actual = buf.len();
        let out = buf.get_mut(..len).ok_or(EmitError::BufferSize {
            needed: len,
            actual,
        })?;
        let timestamp_type = match self.timestamp_type {
            0 => TimestampType::NoSync,
            1 => TimestampType::Ptp,
            2 => TimestampType::GpsUtc,
            _ => TimestampType::Unknown(2),
        };
        let time = SensorTime {
            ns: self.timestamp_ns,
            clock: ClockKind::Unknown(0),
        };
        let timestamp_raw = time
            .encode(timestamp_type)
            .ok_or(fault("GPS time outside the UTC format's years 2000..=2255"))?;
        let (head, samples) = out.split_at_mut(HEADER_LEN);
        DataHeader::single_lidar(
            StatusCode(0),
            timestamp_type,
            DataType::ExtendedCartesian,
            timestamp_raw,
        )
        .emit(head)?;
        for (s, p) in samples
            .chunks_exact_mut(SDK1_SAMPLE)
            .zip(self.points.chunks_exact(size))
        {
            if size == SDK1_SAMPLE {
                s.copy_from_slice(p);
                continue;
            }
            for axis in 0..3 {
                let cm = i16::from_le_bytes([p[2 * axis], p[2 * axis + 1]]);
                let mm = i32::from(cm) * 10;
                s[4 * axis..4 * axis + 4].copy_from_slice(&mm.to_le_bytes());
            }
            s[12] = p[6];
            s[13] = p[7];
        }
        Ok(len)
    }
}

/// Packages of one frame body.
pub struct Packages<'a> {
    body: &'a [u8],
    pos: usize,
    base: u64,
    failed: bool,
}

impl<'a> Packages<'a> {
    pub fn new(body: &'a [u8], base: u64) -> Packages<'a> {
        Packages {
            body,
            pos: 0,
            base,
            failed: false,
        }
    }

    fn cut(&mut self) -> Result<Package<'a>, LvxError> {
        let offset = self.base + self.pos as u64;
        let fail = |kind| LvxError::Package { offset, kind };
        let rest = &self.body[self.pos..];
        let h = rest
            .get(..PACKAGE_HEADER_LEN)
            .ok_or(fail(PackageFault::PastFrameEnd))?;
        let length = u32_at(h, 18);
        let point_type = PointType::from(h[17]);
        let size = point_type
            .point_size()
            .ok_or(fail(PackageFault::UnknownDataType(h[17])))?;
        if !(length as usize).is_multiple_of(size) {
            return Err(fail(PackageFault::PointLength {
                length,
                point_size: size,
            }));
        }
        let points = rest
            .get(PACKAGE_HEADER_LEN..PACKAGE_HEADER_LEN + length as usize)
            .ok_or(fail(PackageFault::PastFrameEnd))?;
        self.pos += PACKAGE_HEADER_LEN + length as usize;
        Ok(Package {
            offset,
            version: h[0],
            lidar_id: u32_at(h, 1),
            lidar_type: h[5],
            timestamp_type: h[6],
            timestamp_ns: u64_at(h, 7),
            udp_counter: u16::from_le_bytes([h[15], h[16]]),
            point_type,
            frame_counter: h[22],
            points,
        })
    }
}

impl<'a> Iterator for Packages<'a> {
    type Item = Result<Package<'a>, LvxError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.pos >= self.body.len() {
            return None;
        }
        let r = self.cut();
        self.failed = r.is_err();
        Some(r)
    }
}

/// A whole LVX2 file image.
pub struct Lvx2File<'a> {
    buf: &'a [u8],
    pub header: Header,
}

impl<'a> Lvx2File<'a> {
    pub fn parse(buf: &'a [u8]) -> Result<Lvx2File<'a>, LvxError> {
        Ok(Lvx2File {
            buf,
            header: Header::parse(buf)?,
        })
    }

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
