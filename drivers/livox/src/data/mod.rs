//! SDK 1 point and IMU data packets: the 18-byte header view ([`DataPacket`], [`DataHeader`]),
//! sensor timestamps with their clock kind ([`time`]), the point kernels (`kernel`) that fill
//! caller-owned buffers ([`points`]), raw samples for round trips and the emulator ([`raw`]),
//! IMU samples ([`imu`]) and the emit side ([`emit`]).

pub mod emit;
pub mod imu;
pub(crate) mod kernel;
pub mod points;
pub mod raw;
pub mod time;

use crate::error::PacketError;
use crate::status::StatusCode;

/// Bytes before the first sample.
pub const HEADER_LEN: usize = 18;
/// The only data packet version of SDK 1.
pub const VERSION: u8 = 5;

mod field {
    use core::ops::Range;
    pub const VERSION: usize = 0;
    pub const SLOT: usize = 1;
    pub const LIDAR_ID: usize = 2;
    pub const RESERVED: usize = 3;
    pub const STATUS: Range<usize> = 4..8;
    pub const TIMESTAMP_TYPE: usize = 8;
    pub const DATA_TYPE: usize = 9;
    pub const TIMESTAMP: Range<usize> = 10..18;
}

/// Byte 9: the sample layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DataType {
    /// 0: x, y, z i32 mm, reflectivity (Mid only).
    Cartesian,
    /// 1: depth u32 mm, theta, phi u16 0.01 deg, reflectivity (Mid only).
    Spherical,
    /// 2: cartesian + tag.
    ExtendedCartesian,
    /// 3: spherical + tag.
    ExtendedSpherical,
    /// 4: two extended cartesian returns per sample.
    DualCartesian,
    /// 5: shared theta/phi, two (depth, reflectivity, tag) returns.
    DualSpherical,
    /// 6: one IMU sample.
    Imu,
    /// 7: three extended cartesian returns per sample.
    TripleCartesian,
    /// 8: shared theta/phi, three (depth, reflectivity, tag) returns.
    TripleSpherical,
    Unknown(u8),
}

/// Layout facts of one data type (livox.md (b) table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    pub sample_size: usize,
    /// Samples in a full packet (what LVX packages always hold).
    pub nominal_samples: usize,
    /// Returns per sample.
    pub echoes: usize,
    pub spherical: bool,
    pub has_tag: bool,
}

impl Layout {
    /// UDP payload of a full packet.
    pub fn packet_len(&self) -> usize {
        HEADER_LEN + self.sample_size * self.nominal_samples
    }
}

impl From<u8> for DataType {
    fn from(v: u8) -> Self {
        match v {
            0 => DataType::Cartesian,
            1 => DataType::Spherical,
            2 => DataType::ExtendedCartesian,
            3 => DataType::ExtendedSpherical,
            4 => DataType::DualCartesian,
            5 => DataType::DualSpherical,
            6 => DataType::Imu,
            7 => DataType::TripleCartesian,
            8 => DataType::TripleSpherical,
            v => DataType::Unknown(v),
        }
    }
}

impl From<DataType> for u8 {
    fn from(d: DataType) -> u8 {
        match d {
            DataType::Cartesian => 0,
            DataType::Spherical => 1,
            DataType::ExtendedCartesian => 2,
            DataType::ExtendedSpherical => 3,
            DataType::DualCartesian => 4,
            DataType::DualSpherical => 5,
            DataType::Imu => 6,
            DataType::TripleCartesian => 7,
            DataType::TripleSpherical => 8,
            DataType::Unknown(v) => v,
        }
    }
}

impl DataType {
    /// `None` for unknown types.
    pub const fn layout(self) -> Option<Layout> {
        let (sample_size, nominal_samples, echoes, spherical, has_tag) = match self {
            DataType::Cartesian => (13, 100, 1, false, false),
            DataType::Spherical => (9, 100, 1, true, false),
            DataType::ExtendedCartesian => (14, 96, 1, false, true),
            DataType::ExtendedSpherical => (10, 96, 1, true, true),
            DataType::DualCartesian => (28, 48, 2, false, true),
            DataType::DualSpherical => (16, 48, 2, true, true),
            DataType::Imu => (24, 1, 1, false, false),
            DataType::TripleCartesian => (42, 30, 3, false, true),
            DataType::TripleSpherical => (22, 30, 3, true, true),
            DataType::Unknown(_) => return None,
        };
        Some(Layout {
            sample_size,
            nominal_samples,
            echoes,
            spherical,
            has_tag,
        })
    }

    pub fn is_imu(self) -> bool {
        self == DataType::Imu
    }
}

/// Byte 8: what the 8 timestamp bytes mean.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TimestampType {
    /// 0: device clock since power-on.
    NoSync,
    /// 1: IEEE 1588 time of the PTP master.
    Ptp,
    /// 3: packed UTC from PPS + GPRMC.
    GpsUtc,
    /// 4: ns since the last PPS edge.
    Pps,
    /// 2 (reserved) and anything above 4.
    Unknown(u8),
}

impl From<u8> for TimestampType {
    fn from(v: u8) -> Self {
        match v {
            0 => TimestampType::NoSync,
            1 => TimestampType::Ptp,
            3 => TimestampType::GpsUtc,
            4 => TimestampType::Pps,
            v => TimestampType::Unknown(v),
        }
    }
}

impl From<TimestampType> for u8 {
    fn from(t: TimestampType) -> u8 {
        match t {
            TimestampType::NoSync => 0,
            TimestampType::Ptp => 1,
            TimestampType::GpsUtc => 3,
            TimestampType::Pps => 4,
            TimestampType::Unknown(v) => v,
        }
    }
}

/// `len / size`, with a constant divisor (a multiply) for each sample size of the table
/// instead of a hardware divide on every packet.
#[inline]
fn samples_in(len: usize, size: usize) -> usize {
    match size {
        9 => len / 9,
        10 => len / 10,
        13 => len / 13,
        14 => len / 14,
        16 => len / 16,
        22 => len / 22,
        24 => len / 24,
        28 => len / 28,
        42 => len / 42,
        s => len / s.max(1),
    }
}

/// A data packet at least as long as its header.
#[derive(Clone, Copy, Debug)]
pub struct DataPacket<T: AsRef<[u8]>> {
    buf: T,
}

impl<T: AsRef<[u8]>> DataPacket<T> {
    /// Checks only that the 18-byte header is there.
    #[inline]
    pub fn new_checked(buf: T) -> Result<Self, PacketError> {
        let actual = buf.as_ref().len();
        if actual < HEADER_LEN {
            return Err(PacketError::Truncated { actual });
        }
        Ok(DataPacket { buf })
    }

    #[inline]
    pub fn new_unchecked(buf: T) -> Self {
        DataPacket { buf }
    }

    #[inline]
    fn b(&self) -> &[u8] {
        self.buf.as_ref()
    }

    #[inline]
    pub fn version(&self) -> u8 {
        self.b()[field::VERSION]
    }
    /// Hub slot (1 when the LiDAR is wired directly).
    #[inline]
    pub fn slot(&self) -> u8 {
        self.b()[field::SLOT]
    }
    #[inline]
    pub fn lidar_id(&self) -> u8 {
        self.b()[field::LIDAR_ID]
    }
    #[inline]
    pub fn reserved(&self) -> u8 {
        self.b()[field::RESERVED]
    }
    #[inline]
    pub fn status(&self) -> StatusCode {
        let b = self.b();
        StatusCode(u32::from_le_bytes([b[4], b[5], b[6], b[7]]))
    }
    #[inline]
    pub fn timestamp_type(&self) -> TimestampType {
        self.b()[field::TIMESTAMP_TYPE].into()
    }
    #[inline]
    pub fn data_type(&self) -> DataType {
        self.b()[field::DATA_TYPE].into()
    }
    /// The 8 timestamp bytes as sent; see [`time::SensorTime::decode`].
    #[inline]
    pub fn timestamp_raw(&self) -> [u8; 8] {
        let mut t = [0u8; 8];
        t.copy_from_slice(&self.b()[field::TIMESTAMP]);
        t
    }
    /// Everything after the header.
    #[inline]
    pub fn payload(&self) -> &[u8] {
        &self.b()[HEADER_LEN..]
    }

    /// Version 5, a known data type and a payload of whole samples (at least one); returns
    /// the layout and the sample count, computed from the length as the SDK does.
    #[inline]
    pub fn check_samples(&self) -> Result<(Layout, usize), PacketError> {
        if self.version() != VERSION {
            return Err(PacketError::Version {
                found: self.version(),
            });
        }
        let dt = self.data_type();
        let Some(layout) = dt.layout() else {
            return Err(PacketError::UnknownDataType { found: dt.into() });
        };
        let len = self.payload().len();
        let n = samples_in(len, layout.sample_size);
        if n == 0 || (dt.is_imu() && n != 1) {
            return Err(PacketError::SampleCount {
                data_type: dt.into(),
                samples: n,
                actual: self.b().len(),
            });
        }
        if n * layout.sample_size != len {
            return Err(PacketError::PartialSample {
                data_type: dt.into(),
                offset: HEADER_LEN + n * layout.sample_size,
                actual: self.b().len(),
                sample_size: layout.sample_size,
            });
        }
        Ok((layout, n))
    }

    #[inline]
    pub fn header(&self) -> DataHeader {
        DataHeader {
            version: self.version(),
            slot: self.slot(),
            lidar_id: self.lidar_id(),
            reserved: self.reserved(),
            status: self.status(),
            timestamp_type: self.timestamp_type(),
            data_type: self.data_type(),
            timestamp_raw: self.timestamp_raw(),
        }
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> DataPacket<T> {
    /// Writes every header field.
    pub fn set_header(&mut self, h: &DataHeader) {
        let b = self.buf.as_mut();
        b[field::VERSION] = h.version;
        b[field::SLOT] = h.slot;
        b[field::LIDAR_ID] = h.lidar_id;
        b[field::RESERVED] = h.reserved;
        b[field::STATUS].copy_from_slice(&h.status.0.to_le_bytes());
        b[field::TIMESTAMP_TYPE] = h.timestamp_type.into();
        b[field::DATA_TYPE] = h.data_type.into();
        b[field::TIMESTAMP].copy_from_slice(&h.timestamp_raw);
    }
}

/// Header fields of a data packet (the `Repr` of the 18 bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct DataHeader {
    pub version: u8,
    pub slot: u8,
    pub lidar_id: u8,
    pub reserved: u8,
    pub status: StatusCode,
    pub timestamp_type: TimestampType,
    pub data_type: DataType,
    pub timestamp_raw: [u8; 8],
}

impl DataHeader {
    /// The header a single-LiDAR device writes (slot 1, LiDAR id 1, the current version):
    /// what the emulators and LVX2 conversion send.
    pub fn single_lidar(
        status: StatusCode,
        timestamp_type: TimestampType,
        data_type: DataType,
        timestamp_raw: [u8; 8],
    ) -> DataHeader {
        DataHeader {
            version: VERSION,
            slot: 1,
            lidar_id: 1,
            reserved: 0,
            status,
            timestamp_type,
            data_type,
            timestamp_raw,
        }
    }

    pub fn parse(bytes: &[u8]) -> Result<DataHeader, PacketError> {
        Ok(DataPacket::new_checked(bytes)?.header())
    }

    /// Writes the 18 header bytes into the front of `buf`.
    pub fn emit(&self, buf: &mut [u8]) -> Result<(), crate::error::EmitError> {
        let Some(head) = buf.get_mut(..HEADER_LEN) else {
            return Err(crate::error::EmitError::BufferSize {
                needed: HEADER_LEN,
                actual: buf.len(),
            });
        };
        DataPacket::new_unchecked(head).set_header(self);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packet_lengths_match_the_table() {
        let lens: Vec<usize> = (0..=8u8)
            .map(|t| DataType::from(t).layout().unwrap().packet_len())
            .collect();
        assert_eq!(lens, [1318, 918, 1362, 978, 1362, 786, 42, 1278, 678]);
        assert_eq!(DataType::from(9).layout(), None);
        for v in 0..=255u8 {
            assert_eq!(u8::from(DataType::from(v)), v);
            assert_eq!(u8::from(TimestampType::from(v)), v);
        }
    }

    #[test]
    fn sample_checks_name_the_fault() {
        let mut p = vec![0u8; 1362];
        p[0] = VERSION;
        p[9] = 2;
        assert_eq!(
            DataPacket::new_checked(&p[..]).unwrap().check_samples(),
            Ok((DataType::ExtendedCartesian.layout().unwrap(), 96))
        );
        assert_eq!(
            DataPacket::new_checked(&p[..17]).unwrap_err(),
            PacketError::Truncated { actual: 17 }
        );
        assert_eq!(
            DataPacket::new_checked(&p[..1000]).unwrap().check_samples(),
            Err(PacketError::PartialSample {
                data_type: 2,
                offset: 18 + 70 * 14,
                actual: 1000,
                sample_size: 14
            })
        );
        assert_eq!(
            DataPacket::new_checked(&p[..20]).unwrap().check_samples(),
            Err(PacketError::SampleCount {
                data_type: 2,
                samples: 0,
                actual: 20
            })
        );
        p[9] = 9;
        assert_eq!(
            DataPacket::new_checked(&p[..]).unwrap().check_samples(),
            Err(PacketError::UnknownDataType { found: 9 })
        );
        p[9] = 2;
        p[0] = 4;
        assert_eq!(
            DataPacket::new_checked(&p[..]).unwrap().check_samples(),
            Err(PacketError::Version { found: 4 })
        );
    }
}
