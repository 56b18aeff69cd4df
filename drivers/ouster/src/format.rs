//! The lidar packet layout as ONE table of field offsets computed from the metadata: sizes,
//! and for every field its byte offset, width, mask and shift. Parsing, emitting and frame
//! assembly all read this table, so there is no per-profile decoder (ouster.md sections 2-3).

use crate::error::FormatError;
use crate::metadata::{HeaderType, ImuProfile, LidarProfile, SensorInfo};

/// Largest UDP payload over IPv4.
const MAX_UDP_PAYLOAD: usize = 65507;
/// Encoder ticks per revolution in LEGACY packets.
pub const ENCODER_TICKS_PER_REV: u32 = 90112;
/// Footer bytes FW 2.3/2.4 send instead of a CRC (`de c0 00 00 ef be ad de`).
pub const FOOTER_FILLER: u64 = 0xdead_beef_0000_c0de;

/// One field: `((le_read(offset, width) >> shift) & mask) << upshift`.
/// `offset` is relative to the start of the pixel block, column or packet it belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    pub offset: usize,
    /// Bytes read little-endian: 1, 2, 3, 4, 5 or 8.
    pub width: u8,
    pub shift: u8,
    pub mask: u64,
    /// Unit of the raw value as a power of two (RNG15 range: 3 = 8 mm units).
    pub upshift: u8,
}

impl Field {
    const fn new(offset: usize, width: u8, mask: u64) -> Field {
        Field {
            offset,
            width,
            shift: 0,
            mask,
            upshift: 0,
        }
    }

    const fn up(self, upshift: u8) -> Field {
        Field { upshift, ..self }
    }

    /// Reads the field of the block starting at `base`; 0 if the bytes are not there.
    #[inline]
    pub fn read(&self, buf: &[u8], base: usize) -> u64 {
        let start = base + self.offset;
        let w = usize::from(self.width);
        // One 8-byte load where the packet has the bytes (every field but those in its last
        // 7 bytes): a copy of `w` bytes is a call to memcpy, and the assembler reads a few
        // fields per column (4 % of decode + XYZ in the ouster_decode bench).
        if let Some(word) = buf.get(start..).and_then(|b| b.first_chunk::<8>())
            && w <= 8
        {
            let low = if w == 8 { u64::MAX } else { (1 << (8 * w)) - 1 };
            return (((u64::from_le_bytes(*word) & low) >> self.shift) & self.mask) << self.upshift;
        }
        match buf.get(start..start + w) {
            Some(bytes) => {
                let mut le = [0u8; 8];
                le[..w].copy_from_slice(bytes);
                ((u64::from_le_bytes(le) >> self.shift) & self.mask) << self.upshift
            }
            None => 0,
        }
    }

    /// Stores `value` (in output units) into the field, quantised to the field's unit
    /// (rounded to nearest) and clamped to its mask; other bits of the bytes are kept.
    pub fn write(&self, buf: &mut [u8], base: usize, value: u64) {
        let start = base + self.offset;
        let w = usize::from(self.width);
        let Some(bytes) = buf.get_mut(start..start + w) else {
            return;
        };
        let raw = if self.upshift == 0 {
            value
        } else {
            value.saturating_add(1 << (self.upshift - 1)) >> self.upshift
        }
        .min(self.mask);
        let mut le = [0u8; 8];
        le[..w].copy_from_slice(bytes);
        let mut word = u64::from_le_bytes(le);
        word = (word & !(self.mask << self.shift)) | (raw << self.shift);
        bytes.copy_from_slice(&word.to_le_bytes()[..w]);
    }

    /// Largest value the field can hold, in output units.
    pub fn max_value(&self) -> u64 {
        self.mask << self.upshift
    }
}

/// Fields of one pixel block; absent ones are `None` for the profile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelLayout {
    pub range: Field,
    pub reflectivity: Field,
    pub near_ir: Field,
    pub signal: Option<Field>,
    pub range2: Option<Field>,
    pub reflectivity2: Option<Field>,
    pub signal2: Option<Field>,
}

/// Fields of one column (offsets from the column start).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ColumnLayout {
    pub timestamp: Field,
    pub measurement_id: Field,
    /// Bit 0 = column valid (LEGACY: 0xFFFFFFFF good, 0 bad; profiles: status bit 0).
    pub status: Field,
    /// LEGACY only: per-column frame_id and encoder count.
    pub frame_id: Option<Field>,
    pub encoder: Option<Field>,
}

/// Fields of the 32-byte packet header (STANDARD or FUSA layout).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HeaderLayout {
    pub packet_type: Field,
    pub frame_id: Field,
    pub init_id: Field,
    pub prod_sn: Field,
    pub alert_flags: Field,
    pub countdown_thermal_shutdown: Field,
    pub countdown_shot_limiting: Field,
    pub thermal_shutdown: Field,
    pub shot_limiting: Field,
}

impl HeaderLayout {
    pub fn new(header_type: HeaderType) -> HeaderLayout {
        let common = |packet_type, frame_id, init_id, prod_sn, alert_flags| HeaderLayout {
            packet_type,
            frame_id,
            init_id,
            prod_sn,
            alert_flags,
            countdown_thermal_shutdown: Field::new(16, 1, 0xFF),
            countdown_shot_limiting: Field::new(17, 1, 0xFF),
            thermal_shutdown: Field::new(18, 1, 0x0F),
            shot_limiting: Field::new(19, 1, 0x0F),
        };
        match header_type {
            HeaderType::Standard => common(
                Field::new(0, 2, 0xFFFF),
                Field::new(2, 2, 0xFFFF),
                Field::new(4, 3, 0xFF_FFFF),
                Field::new(7, 5, 0xFF_FFFF_FFFF),
                Field::new(12, 1, 0xFF),
            ),
            HeaderType::Fusa => common(
                Field::new(0, 1, 0xFF),
                Field::new(4, 4, 0xFFFF_FFFF),
                Field::new(1, 3, 0xFF_FFFF),
                Field::new(11, 5, 0xFF_FFFF_FFFF),
                Field::new(8, 1, 0xFF),
            ),
        }
    }
}

/// What the last 8 bytes of a non-legacy packet hold, by firmware (ouster.md section 3.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Footer {
    /// LEGACY: no footer at all.
    None,
    /// FW 2.2 and FUSA headers: zeros.
    Zero,
    /// FW 2.3 / 2.4: the constant `FOOTER_FILLER`.
    Filler,
    /// FW >= 2.5 STANDARD (and builds whose version cannot be read): CRC-64/XZ.
    Crc64,
}

/// The complete byte layout of one sensor's lidar packets.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PacketFormat {
    pub profile: LidarProfile,
    pub header_type: HeaderType,
    pub pixels_per_column: usize,
    pub columns_per_packet: usize,
    pub columns_per_frame: usize,
    pub header_size: usize,
    pub col_header_size: usize,
    pub pixel_size: usize,
    /// LEGACY column status word after the pixels (4), else 0.
    pub col_footer_size: usize,
    /// col_header_size + H * pixel_size + col_footer_size.
    pub column_size: usize,
    pub footer_size: usize,
    pub packet_size: usize,
    /// `None` for LEGACY.
    pub header: Option<HeaderLayout>,
    pub column: ColumnLayout,
    pub pixel: PixelLayout,
    pub footer: Footer,
    /// Bits of frame_id (16, FUSA 32): the modulus of frame_id arithmetic.
    pub frame_id_bits: u32,
    pub imu_profile: ImuProfile,
    pub imu_measurements_per_packet: usize,
}

impl PacketFormat {
    pub fn new(info: &SensorInfo) -> Result<PacketFormat, FormatError> {
        let f = &info.format;
        let (h, w, cpp) = (
            f.pixels_per_column,
            f.columns_per_frame,
            f.columns_per_packet,
        );
        if h == 0 || w == 0 || cpp == 0 || !w.is_multiple_of(cpp) {
            return Err(FormatError::Geometry {
                rows: h,
                columns: w,
                per_packet: cpp,
            });
        }
        let profile = f.udp_profile_lidar;
        let legacy = profile == LidarProfile::Legacy;
        let pixel = pixel_layout(profile);
        let pixel_size = pixel_size(profile);
        let (header_size, col_header_size, col_footer_size, footer_size) = if legacy {
            (0, 16, 4, 0)
        } else {
            (32, 12, 0, 32)
        };
        let column_size = col_header_size + h * pixel_size + col_footer_size;
        let packet_size = header_size + cpp * column_size + footer_size;
        if packet_size > MAX_UDP_PAYLOAD {
            return Err(FormatError::PacketTooLarge { size: packet_size });
        }
        let column = if legacy {
            ColumnLayout {
                timestamp: Field::new(0, 8, u64::MAX),
                measurement_id: Field::new(8, 2, 0xFFFF),
                status: Field::new(col_header_size + h * pixel_size, 4, 0xFFFF_FFFF),
                frame_id: Some(Field::new(10, 2, 0xFFFF)),
                encoder: Some(Field::new(12, 4, 0xFFFF_FFFF)),
            }
        } else {
            ColumnLayout {
                timestamp: Field::new(0, 8, u64::MAX),
                measurement_id: Field::new(8, 2, 0xFFFF),
                status: Field::new(10, 2, 0xFFFF),
                frame_id: None,
                encoder: None,
            }
        };
        let header_type = f.header_type;
        let footer = if legacy {
            Footer::None
        } else if header_type == HeaderType::Fusa {
            Footer::Zero
        } else {
            match info.firmware_version() {
                Some(v) if v < (2, 3, 0) => Footer::Zero,
                Some(v) if v < (2, 5, 0) => Footer::Filler,
                _ => Footer::Crc64,
            }
        };
        Ok(PacketFormat {
            profile,
            header_type,
            pixels_per_column: h,
            columns_per_packet: cpp,
            columns_per_frame: w,
            header_size,
            col_header_size,
            pixel_size,
            col_footer_size,
            column_size,
            footer_size,
            packet_size,
            header: (!legacy).then(|| HeaderLayout::new(header_type)),
            column,
            pixel,
            footer,
            frame_id_bits: if header_type == HeaderType::Fusa && !legacy {
                32
            } else {
                16
            },
            imu_profile: f.udp_profile_imu,
            imu_measurements_per_packet: f.imu_measurements_per_packet,
        })
    }

    /// Same as the field; for callers that prefer accessors.
    pub fn columns_per_packet(&self) -> usize {
        self.columns_per_packet
    }

    pub fn pixels_per_column(&self) -> usize {
        self.pixels_per_column
    }

    pub fn columns_per_frame(&self) -> usize {
        self.columns_per_frame
    }

    pub fn lidar_packet_size(&self) -> usize {
        self.packet_size
    }

    /// IMU packet size for the metadata's IMU profile (48 for LEGACY).
    pub fn imu_packet_size(&self) -> usize {
        crate::imu::ImuFormat::new(self.imu_profile, self.imu_measurements_per_packet).packet_size()
    }

    /// Byte offset of column `col` (0-based within the packet).
    #[inline]
    pub fn column_offset(&self, col: usize) -> usize {
        self.header_size + col * self.column_size
    }

    /// Byte offset of pixel `row` of column `col`.
    #[inline]
    pub fn pixel_offset(&self, col: usize, row: usize) -> usize {
        self.column_offset(col) + self.col_header_size + row * self.pixel_size
    }

    /// Whether a CRC-64 is expected in every packet (a zero footer is then an error).
    pub fn crc_required(&self) -> bool {
        self.footer == Footer::Crc64
    }

    /// frame_id modulus mask (0xFFFF or 0xFFFF_FFFF).
    pub fn frame_id_mask(&self) -> u32 {
        if self.frame_id_bits >= 32 {
            u32::MAX
        } else {
            (1u32 << self.frame_id_bits) - 1
        }
    }

    /// Signed distance `a - b` in frame_id space (half-range rule, as the SDK).
    pub fn frame_id_difference(&self, a: u32, b: u32) -> i64 {
        let mask = self.frame_id_mask();
        let d = a.wrapping_sub(b) & mask;
        let half = u64::from(mask).div_ceil(2);
        if u64::from(d) >= half {
            i64::from(d) - (i64::from(mask) + 1)
        } else {
            i64::from(d)
        }
    }
}

pub(crate) const fn pixel_size(profile: LidarProfile) -> usize {
    match profile {
        LidarProfile::Legacy | LidarProfile::Rng19Rfl8Sig16Nir16 => 12,
        LidarProfile::Rng19Rfl8Sig16Nir16Dual => 16,
        LidarProfile::Rng15Rfl8Nir8 => 4,
        LidarProfile::Rng15Rfl8Nir8Dual | LidarProfile::FusaRng15Rfl8Nir8Dual => 8,
    }
}

/// The table of ouster.md sections 2 and 3.4.
pub(crate) const fn pixel_layout(profile: LidarProfile) -> PixelLayout {
    const RNG19: u64 = 0x7FFFF;
    const RNG15: u64 = 0x7FFF;
    match profile {
        LidarProfile::Legacy => PixelLayout {
            range: Field::new(0, 4, 0xFFFFF),
            // 16 bits: FW <= 2.0 sends 16-bit reflectivity, later firmware 0..255 in byte 4.
            reflectivity: Field::new(4, 2, 0xFFFF),
            signal: Some(Field::new(6, 2, 0xFFFF)),
            near_ir: Field::new(8, 2, 0xFFFF),
            range2: None,
            reflectivity2: None,
            signal2: None,
        },
        LidarProfile::Rng19Rfl8Sig16Nir16 => PixelLayout {
            range: Field::new(0, 4, RNG19),
            reflectivity: Field::new(4, 1, 0xFF),
            signal: Some(Field::new(6, 2, 0xFFFF)),
            near_ir: Field::new(8, 2, 0xFFFF),
            range2: None,
            reflectivity2: None,
            signal2: None,
        },
        LidarProfile::Rng19Rfl8Sig16Nir16Dual => PixelLayout {
            range: Field::new(0, 4, RNG19),
            reflectivity: Field::new(3, 1, 0xFF),
            range2: Some(Field::new(4, 4, RNG19)),
            reflectivity2: Some(Field::new(7, 1, 0xFF)),
            signal: Some(Field::new(8, 2, 0xFFFF)),
            signal2: Some(Field::new(10, 2, 0xFFFF)),
            near_ir: Field::new(12, 2, 0xFFFF),
        },
        LidarProfile::Rng15Rfl8Nir8 => PixelLayout {
            range: Field::new(0, 2, RNG15).up(3),
            reflectivity: Field::new(2, 1, 0xFF),
            near_ir: Field::new(3, 1, 0xFF).up(4),
            signal: None,
            range2: None,
            reflectivity2: None,
            signal2: None,
        },
        LidarProfile::Rng15Rfl8Nir8Dual | LidarProfile::FusaRng15Rfl8Nir8Dual => PixelLayout {
            range: Field::new(0, 2, RNG15).up(3),
            reflectivity: Field::new(2, 1, 0xFF),
            near_ir: Field::new(3, 1, 0xFF).up(4),
            range2: Some(Field::new(4, 2, RNG15).up(3)),
            reflectivity2: Some(Field::new(6, 1, 0xFF)),
            signal: None,
            signal2: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metadata::LidarMode;

    /// The one-load read and the byte copy near a buffer's end give the same value, and
    /// both equal the field read byte by byte, for every width, shift and position.
    #[test]
    fn field_reads_agree_at_every_offset_and_width() {
        let buf: Vec<u8> = (0..40u32).map(|i| (i * 37 + 11) as u8).collect();
        for width in [1u8, 2, 3, 4, 5, 8] {
            for shift in [0u8, 3] {
                let f = Field {
                    offset: 1,
                    width,
                    shift,
                    mask: 0x3_FFFF,
                    upshift: 2,
                };
                for base in 0..buf.len() {
                    let start = base + 1;
                    let expected = buf.get(start..start + usize::from(width)).map_or(0, |b| {
                        let v = b.iter().rev().fold(0u64, |v, &x| (v << 8) | u64::from(x));
                        ((v >> shift) & 0x3_FFFF) << 2
                    });
                    assert_eq!(f.read(&buf, base), expected, "width {width} base {base}");
                }
            }
        }
    }

    fn fmt(h: usize, profile: LidarProfile) -> PacketFormat {
        let mode = LidarMode {
            columns: 1024,
            fps: 10,
        };
        let info = SensorInfo::os1(h, mode, profile).build().unwrap();
        PacketFormat::new(&info).unwrap()
    }

    #[test]
    fn sizes_match_the_table() {
        use LidarProfile::*;
        let table = [
            (16, [3392, 3328, 4352, 1280, 2304, 2304]),
            (32, [6464, 6400, 8448, 2304, 4352, 4352]),
            (64, [12608, 12544, 16640, 4352, 8448, 8448]),
            (128, [24896, 24832, 33024, 8448, 16640, 16640]),
        ];
        let profiles = [
            Legacy,
            Rng19Rfl8Sig16Nir16,
            Rng19Rfl8Sig16Nir16Dual,
            Rng15Rfl8Nir8,
            Rng15Rfl8Nir8Dual,
            FusaRng15Rfl8Nir8Dual,
        ];
        for (h, sizes) in table {
            for (p, size) in profiles.iter().zip(sizes) {
                assert_eq!(fmt(h, *p).lidar_packet_size(), size, "{h} {p:?}");
            }
        }
    }

    #[test]
    fn field_write_quantises_and_clamps() {
        let f = Field::new(0, 2, 0x7FFF).up(3);
        let mut buf = [0xFFu8; 2];
        f.write(&mut buf, 0, 1003);
        assert_eq!(f.read(&buf, 0), 1000); // 1003 mm -> 125 units of 8 mm
        f.write(&mut buf, 0, 5);
        assert_eq!(f.read(&buf, 0), 8);
        f.write(&mut buf, 0, u64::MAX);
        assert_eq!(f.read(&buf, 0), 0x7FFF << 3);
        assert_eq!(buf[1] & 0x80, 0x80, "bit 15 (flag) kept");
    }

    #[test]
    fn frame_id_difference_wraps() {
        let f = fmt(16, LidarProfile::Rng19Rfl8Sig16Nir16);
        assert_eq!(f.frame_id_difference(0, 65535), 1);
        assert_eq!(f.frame_id_difference(65535, 0), -1);
        assert_eq!(f.frame_id_difference(10, 5), 5);
        let fusa = fmt(16, LidarProfile::FusaRng15Rfl8Nir8Dual);
        assert_eq!(fusa.frame_id_bits, 32);
        assert_eq!(fusa.frame_id_difference(0, u32::MAX), 1);
        assert_eq!(fusa.frame_id_difference(70000, 65535), 4465);
    }
}
