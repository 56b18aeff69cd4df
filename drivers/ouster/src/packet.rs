//! Zero-copy view of one lidar packet (`LidarPacket` over any `AsRef<[u8]>`), checked for
//! length before anything is read, with one accessor per field of the `PacketFormat` table,
//! the CRC-64/XZ footer check, and the `*Repr` values that `emit_lidar` writes back.

use crc::{CRC_64_XZ, Crc};

use crate::error::PacketError;
use crate::format::{FOOTER_FILLER, Footer, PacketFormat};

/// CRC-64/XZ (ECMA-182 reflected, init and xorout all ones), as the sensor computes it.
pub(crate) const CRC64: Crc<u64> = Crc::<u64>::new(&CRC_64_XZ);

/// `packet_type` of lidar packets.
pub const PACKET_TYPE_LIDAR: u16 = 1;
/// `packet_type` of ACCEL32_GYRO32_NMEA IMU packets.
pub const PACKET_TYPE_IMU: u16 = 2;

/// Outcome of the footer check (ouster.md section 3.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CrcStatus {
    Valid,
    Invalid {
        expected: u64,
        found: u64,
    },
    /// No CRC to check: LEGACY, FUSA header, a zero footer or the FW 2.3/2.4 filler (unless the
    /// format requires a CRC, see `PacketFormat::crc_required`).
    Absent,
}

/// CRC-64/XZ of everything but the last 8 bytes, compared with those 8 bytes.
/// `required` turns an all-zero or filler footer into `Invalid`.
pub(crate) fn check_crc(buf: &[u8], fusa: bool, required: bool) -> CrcStatus {
    if fusa || buf.len() < 8 {
        return CrcStatus::Absent;
    }
    let (body, tail) = buf.split_at(buf.len() - 8);
    let mut le = [0u8; 8];
    le.copy_from_slice(tail);
    let found = u64::from_le_bytes(le);
    if !required && (found == 0 || found == FOOTER_FILLER) {
        return CrcStatus::Absent;
    }
    let expected = CRC64.checksum(body);
    if expected == found {
        CrcStatus::Valid
    } else {
        CrcStatus::Invalid { expected, found }
    }
}

/// Packet header values (LEGACY: frame_id of column 0, the rest 0).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HeaderRepr {
    pub frame_id: u32,
    pub init_id: u32,
    pub prod_sn: u64,
    pub alert_flags: u8,
    pub countdown_thermal_shutdown: u8,
    pub countdown_shot_limiting: u8,
    pub thermal_shutdown: u8,
    pub shot_limiting: u8,
}

/// Column header values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ColumnRepr {
    pub timestamp_ns: u64,
    pub measurement_id: u16,
    pub valid: bool,
}

/// Pixel values in output units (mm, counts); fields the profile lacks are 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PixelRepr {
    pub range_mm: u32,
    pub reflectivity: u16,
    pub signal: u16,
    pub near_ir: u16,
    pub range2_mm: u32,
    pub reflectivity2: u16,
    pub signal2: u16,
}

/// Who sent a packet, from its header (non-legacy formats only).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PacketIdentity {
    pub packet_type: u16,
    pub init_id: u32,
    pub prod_sn: u64,
}

/// Reads the header identity of a lidar or header-carrying IMU packet of `fmt`'s sensor, so a
/// receiver can tell several sensors on one port apart by serial. `None` when the format has
/// no header (LEGACY: demultiplex by source address) or the length fits neither packet size.
pub fn identify(packet: &[u8], fmt: &PacketFormat) -> Option<PacketIdentity> {
    let header = fmt.header?;
    let imu_has_header = fmt.imu_profile != crate::metadata::ImuProfile::Legacy;
    if packet.len() != fmt.packet_size && !(imu_has_header && packet.len() == fmt.imu_packet_size())
    {
        return None;
    }
    Some(PacketIdentity {
        packet_type: header.packet_type.read(packet, 0) as u16,
        init_id: header.init_id.read(packet, 0) as u32,
        prod_sn: header.prod_sn.read(packet, 0),
    })
}

/// A lidar packet whose length matches its format.
#[derive(Clone, Copy, Debug)]
pub struct LidarPacket<'f, T: AsRef<[u8]>> {
    buf: T,
    fmt: &'f PacketFormat,
}

impl<'f, T: AsRef<[u8]>> LidarPacket<'f, T> {
    /// Checks the size first, then (non-legacy) that `packet_type` is lidar.
    pub fn new_checked(buf: T, fmt: &'f PacketFormat) -> Result<Self, PacketError> {
        let len = buf.as_ref().len();
        if len != fmt.packet_size {
            return Err(PacketError::Size {
                expected: fmt.packet_size,
                actual: len,
            });
        }
        let packet = LidarPacket { buf, fmt };
        let found = packet.packet_type();
        if found != PACKET_TYPE_LIDAR {
            return Err(PacketError::PacketType {
                expected: PACKET_TYPE_LIDAR,
                found,
            });
        }
        Ok(packet)
    }

    pub fn format(&self) -> &'f PacketFormat {
        self.fmt
    }

    pub fn as_bytes(&self) -> &[u8] {
        self.buf.as_ref()
    }

    pub fn into_inner(self) -> T {
        self.buf
    }

    fn header_field(
        &self,
        pick: impl Fn(&crate::format::HeaderLayout) -> crate::format::Field,
    ) -> Option<u64> {
        self.fmt.header.map(|h| pick(&h).read(self.buf.as_ref(), 0))
    }

    /// 1 for lidar; LEGACY packets have no header and report 1.
    pub fn packet_type(&self) -> u16 {
        self.header_field(|h| h.packet_type)
            .map_or(PACKET_TYPE_LIDAR, |v| v as u16)
    }

    /// Header frame_id (16 or 32 bits); LEGACY: column 0's frame_id.
    pub fn frame_id(&self) -> u32 {
        match self.header_field(|h| h.frame_id) {
            Some(v) => v as u32,
            None => self
                .column(0)
                .and_then(|c| c.frame_id())
                .map_or(0, u32::from),
        }
    }

    /// `None` for LEGACY.
    pub fn init_id(&self) -> Option<u32> {
        self.header_field(|h| h.init_id).map(|v| v as u32)
    }

    /// `None` for LEGACY.
    pub fn prod_sn(&self) -> Option<u64> {
        self.header_field(|h| h.prod_sn)
    }

    /// Alert flags (bit 7 alerts active, bit 6 cursor overflow, bits 0-5 cursor); 0 for LEGACY.
    pub fn alert_flags(&self) -> u8 {
        self.header_field(|h| h.alert_flags).unwrap_or(0) as u8
    }

    /// Seconds until thermal shutdown; 0 for LEGACY.
    pub fn countdown_thermal_shutdown(&self) -> u8 {
        self.header_field(|h| h.countdown_thermal_shutdown)
            .unwrap_or(0) as u8
    }

    /// Seconds until shot limiting; 0 for LEGACY.
    pub fn countdown_shot_limiting(&self) -> u8 {
        self.header_field(|h| h.countdown_shot_limiting)
            .unwrap_or(0) as u8
    }

    /// 0 normal, 1 shutdown imminent; 0 for LEGACY.
    pub fn thermal_shutdown(&self) -> u8 {
        self.header_field(|h| h.thermal_shutdown).unwrap_or(0) as u8
    }

    /// 0 normal, 1 imminent, 2..9 reduction steps; 0 for LEGACY.
    pub fn shot_limiting(&self) -> u8 {
        self.header_field(|h| h.shot_limiting).unwrap_or(0) as u8
    }

    /// Footer check; see `CrcStatus`.
    pub fn crc(&self) -> CrcStatus {
        match self.fmt.footer {
            Footer::None => CrcStatus::Absent,
            _ => check_crc(
                self.buf.as_ref(),
                self.fmt.header_type == crate::metadata::HeaderType::Fusa,
                self.fmt.crc_required(),
            ),
        }
    }

    /// Column `index` (0..columns_per_packet).
    pub fn column(&self, index: usize) -> Option<Column<'_>> {
        (index < self.fmt.columns_per_packet).then(|| Column {
            buf: self.buf.as_ref(),
            fmt: self.fmt,
            base: self.fmt.column_offset(index),
        })
    }

    /// Timestamp of column `index`, ns (0 past the last column).
    pub fn column_timestamp(&self, index: usize) -> u64 {
        self.column(index).map_or(0, |c| c.timestamp())
    }

    /// measurement_id (column index in the frame) of column `index`.
    pub fn column_measurement_id(&self, index: usize) -> u16 {
        self.column(index).map_or(0, |c| c.measurement_id())
    }

    /// Status bit 0 of column `index` (false past the last column).
    pub fn column_valid(&self, index: usize) -> bool {
        self.column(index).is_some_and(|c| c.valid())
    }

    pub fn columns(&self) -> impl Iterator<Item = Column<'_>> + '_ {
        (0..self.fmt.columns_per_packet).filter_map(move |i| self.column(i))
    }

    pub fn header_repr(&self) -> HeaderRepr {
        HeaderRepr {
            frame_id: self.frame_id(),
            init_id: self.init_id().unwrap_or(0),
            prod_sn: self.prod_sn().unwrap_or(0),
            alert_flags: self.alert_flags(),
            countdown_thermal_shutdown: self.countdown_thermal_shutdown(),
            countdown_shot_limiting: self.countdown_shot_limiting(),
            thermal_shutdown: self.thermal_shutdown(),
            shot_limiting: self.shot_limiting(),
        }
    }

    /// All columns and pixels as the `emit_lidar` arguments (`pixels[col * H + row]`).
    pub fn parse_into(&self, columns: &mut Vec<ColumnRepr>, pixels: &mut Vec<PixelRepr>) {
        columns.clear();
        pixels.clear();
        for c in self.columns() {
            columns.push(c.repr());
            pixels.extend((0..self.fmt.pixels_per_column).filter_map(|r| c.pixel(r)));
        }
    }
}

/// One column of a checked packet.
#[derive(Clone, Copy, Debug)]
pub struct Column<'a> {
    buf: &'a [u8],
    fmt: &'a PacketFormat,
    base: usize,
}

impl<'a> Column<'a> {
    /// Byte offset of this column in the packet.
    pub fn offset(&self) -> usize {
        self.base
    }

    pub fn timestamp(&self) -> u64 {
        self.fmt.column.timestamp.read(self.buf, self.base)
    }

    pub fn measurement_id(&self) -> u16 {
        self.fmt.column.measurement_id.read(self.buf, self.base) as u16
    }

    /// Raw status word (LEGACY 32-bit, profiles 16-bit).
    pub fn status(&self) -> u32 {
        self.fmt.column.status.read(self.buf, self.base) as u32
    }

    /// Status bit 0, as the SDK tests it.
    pub fn valid(&self) -> bool {
        self.status() & 1 == 1
    }

    /// LEGACY per-column frame_id.
    pub fn frame_id(&self) -> Option<u16> {
        self.fmt
            .column
            .frame_id
            .map(|f| f.read(self.buf, self.base) as u16)
    }

    /// LEGACY encoder count (0..90111).
    pub fn encoder(&self) -> Option<u32> {
        self.fmt
            .column
            .encoder
            .map(|f| f.read(self.buf, self.base) as u32)
    }

    pub fn repr(&self) -> ColumnRepr {
        ColumnRepr {
            timestamp_ns: self.timestamp(),
            measurement_id: self.measurement_id(),
            valid: self.valid(),
        }
    }

    /// Pixel `row` in output units.
    pub fn pixel(&self, row: usize) -> Option<PixelRepr> {
        if row >= self.fmt.pixels_per_column {
            return None;
        }
        let base = self.base + self.fmt.col_header_size + row * self.fmt.pixel_size;
        let p = &self.fmt.pixel;
        let get = |f: Option<crate::format::Field>| f.map_or(0, |f| f.read(self.buf, base));
        Some(PixelRepr {
            range_mm: p.range.read(self.buf, base) as u32,
            reflectivity: p.reflectivity.read(self.buf, base) as u16,
            signal: get(p.signal) as u16,
            near_ir: p.near_ir.read(self.buf, base) as u16,
            range2_mm: get(p.range2) as u32,
            reflectivity2: get(p.reflectivity2) as u16,
            signal2: get(p.signal2) as u16,
        })
    }
}
