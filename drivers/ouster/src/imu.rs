//! IMU packets (ouster.md section 4): the 48-byte LEGACY packet (g, deg/s, three timestamps)
//! and ACCEL32_GYRO32_NMEA (header, NMEA block, N measurements, CRC footer), decoded to SI
//! units without allocating, and written back for the simulator.

use crate::error::{EmitError, PacketError};
use crate::format::HeaderLayout;
use crate::metadata::{HeaderType, ImuProfile, SensorInfo};
use crate::packet::{CRC64, CrcStatus, HeaderRepr, PACKET_TYPE_IMU, check_crc};

/// Standard gravity: LEGACY accelerations are in g (SDK packet.cpp uses the same factor).
pub const STANDARD_GRAVITY: f64 = 9.80665;
const LEGACY_SIZE: usize = 48;
const HEADER: usize = 32;
const NMEA_BLOCK: usize = 100;
const NMEA_SENTENCE: usize = 85;
const MEASUREMENT: usize = 36;
const FOOTER: usize = 32;

/// Shape of one sensor's IMU packets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImuFormat {
    pub profile: ImuProfile,
    /// ACCEL32_GYRO32_NMEA only; LEGACY packets hold one measurement.
    pub measurements_per_packet: usize,
}

impl ImuFormat {
    pub fn new(profile: ImuProfile, measurements_per_packet: usize) -> ImuFormat {
        ImuFormat {
            profile,
            measurements_per_packet,
        }
    }

    pub fn from_info(info: &SensorInfo) -> ImuFormat {
        ImuFormat::new(
            info.format.udp_profile_imu,
            info.format.imu_measurements_per_packet,
        )
    }

    /// 48 (LEGACY) or 32 + 100 + 36 N + 32.
    pub fn packet_size(&self) -> usize {
        match self.profile {
            ImuProfile::Legacy => LEGACY_SIZE,
            ImuProfile::Accel32Gyro32Nmea => {
                HEADER + NMEA_BLOCK + MEASUREMENT * self.measurements_per_packet + FOOTER
            }
        }
    }

    fn measurements(&self) -> usize {
        match self.profile {
            ImuProfile::Legacy => 1,
            ImuProfile::Accel32Gyro32Nmea => self.measurements_per_packet,
        }
    }

    /// Writes one IMU packet. LEGACY: `sys_timestamp_ns` and `samples[0]` (accel/gyro times,
    /// converted back to g and deg/s). ACCEL32_GYRO32_NMEA: the header, an empty NMEA block
    /// with `sys_timestamp_ns` as its timestamp, `samples` and a CRC-64 footer.
    pub fn emit(
        &self,
        header: &HeaderRepr,
        sys_timestamp_ns: u64,
        samples: &[ImuSample],
        out: &mut [u8],
    ) -> Result<(), EmitError> {
        if out.len() != self.packet_size() {
            return Err(EmitError::BufferSize {
                expected: self.packet_size(),
                actual: out.len(),
            });
        }
        if samples.len() != self.measurements() {
            return Err(EmitError::ColumnCount {
                expected: self.measurements(),
                actual: samples.len(),
            });
        }
        out.fill(0);
        let put = |out: &mut [u8], at: usize, bytes: &[u8]| {
            out[at..at + bytes.len()].copy_from_slice(bytes);
        };
        match self.profile {
            ImuProfile::Legacy => {
                let s = &samples[0];
                put(out, 0, &sys_timestamp_ns.to_le_bytes());
                put(out, 8, &s.accel_timestamp_ns.to_le_bytes());
                put(out, 16, &s.gyro_timestamp_ns.to_le_bytes());
                for i in 0..3 {
                    let a = (s.accel_mps2[i] / STANDARD_GRAVITY) as f32;
                    let g = s.gyro_radps[i].to_degrees() as f32;
                    put(out, 24 + 4 * i, &a.to_le_bytes());
                    put(out, 36 + 4 * i, &g.to_le_bytes());
                }
            }
            ImuProfile::Accel32Gyro32Nmea => {
                let hl = HeaderLayout::new(HeaderType::Standard);
                hl.packet_type.write(out, 0, u64::from(PACKET_TYPE_IMU));
                hl.frame_id.write(out, 0, u64::from(header.frame_id));
                hl.init_id.write(out, 0, u64::from(header.init_id));
                hl.prod_sn.write(out, 0, header.prod_sn);
                hl.alert_flags.write(out, 0, u64::from(header.alert_flags));
                put(out, HEADER, &sys_timestamp_ns.to_le_bytes());
                for (i, s) in samples.iter().enumerate() {
                    let b = HEADER + NMEA_BLOCK + i * MEASUREMENT;
                    put(out, b, &s.timestamp_ns.to_le_bytes());
                    put(out, b + 8, &s.measurement_id.to_le_bytes());
                    put(out, b + 10, &u16::from(s.valid).to_le_bytes());
                    for k in 0..3 {
                        put(out, b + 12 + 4 * k, &(s.accel_mps2[k] as f32).to_le_bytes());
                        put(out, b + 24 + 4 * k, &(s.gyro_radps[k] as f32).to_le_bytes());
                    }
                }
                let n = out.len();
                let crc = CRC64.checksum(&out[..n - 8]);
                put(out, n - 8, &crc.to_le_bytes());
            }
        }
        Ok(())
    }
}

impl From<&SensorInfo> for ImuFormat {
    fn from(info: &SensorInfo) -> ImuFormat {
        ImuFormat::from_info(info)
    }
}

/// One IMU measurement in SI units, IMU frame (`imu_to_sensor_transform` maps to sensor).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImuSample {
    /// The measurement's time: LEGACY the gyro read time (as ouster-sdk), profile the
    /// measurement block timestamp. Sensor clock per `timestamp_mode`.
    pub timestamp_ns: u64,
    /// LEGACY accelerometer read time; profile: same as `timestamp_ns`.
    pub accel_timestamp_ns: u64,
    /// LEGACY gyroscope read time; profile: same as `timestamp_ns`.
    pub gyro_timestamp_ns: u64,
    /// Correlated lidar column (profile); 0 for LEGACY.
    pub measurement_id: u16,
    /// Status bit 0 (profile); always true for LEGACY.
    pub valid: bool,
    pub accel_mps2: [f64; 3],
    pub gyro_radps: [f64; 3],
}

/// A length-checked IMU packet.
#[derive(Clone, Copy, Debug)]
pub struct ImuPacket<'a> {
    buf: &'a [u8],
    fmt: ImuFormat,
}

fn u64_at(buf: &[u8], at: usize) -> u64 {
    buf.get(at..at + 8)
        .and_then(|b| b.try_into().ok())
        .map_or(0, u64::from_le_bytes)
}

fn u16_at(buf: &[u8], at: usize) -> u16 {
    buf.get(at..at + 2)
        .and_then(|b| b.try_into().ok())
        .map_or(0, u16::from_le_bytes)
}

fn f32_at(buf: &[u8], at: usize) -> f64 {
    buf.get(at..at + 4)
        .and_then(|b| b.try_into().ok())
        .map_or(0.0, |b| f64::from(f32::from_le_bytes(b)))
}

impl<'a> ImuPacket<'a> {
    /// Checks the size, then (profile) that `packet_type` is 2.
    /// `fmt` is an `ImuFormat` or the `&SensorInfo` it comes from.
    pub fn new_checked(
        buf: &'a [u8],
        fmt: impl Into<ImuFormat>,
    ) -> Result<ImuPacket<'a>, PacketError> {
        let fmt = fmt.into();
        if buf.len() != fmt.packet_size() {
            return Err(PacketError::Size {
                expected: fmt.packet_size(),
                actual: buf.len(),
            });
        }
        let p = ImuPacket { buf, fmt };
        if let Some(found) = p.header().map(|h| h.0)
            && found != PACKET_TYPE_IMU
        {
            return Err(PacketError::PacketType {
                expected: PACKET_TYPE_IMU,
                found,
            });
        }
        Ok(p)
    }

    /// (packet_type, HeaderRepr) of a profile packet; `None` for LEGACY.
    fn header(&self) -> Option<(u16, HeaderRepr)> {
        if self.fmt.profile == ImuProfile::Legacy {
            return None;
        }
        let hl = HeaderLayout::new(HeaderType::Standard);
        let b = self.buf;
        Some((
            hl.packet_type.read(b, 0) as u16,
            HeaderRepr {
                frame_id: hl.frame_id.read(b, 0) as u32,
                init_id: hl.init_id.read(b, 0) as u32,
                prod_sn: hl.prod_sn.read(b, 0),
                alert_flags: hl.alert_flags.read(b, 0) as u8,
                countdown_thermal_shutdown: hl.countdown_thermal_shutdown.read(b, 0) as u8,
                countdown_shot_limiting: hl.countdown_shot_limiting.read(b, 0) as u8,
                thermal_shutdown: hl.thermal_shutdown.read(b, 0) as u8,
                shot_limiting: hl.shot_limiting.read(b, 0) as u8,
            },
        ))
    }

    /// Header values (frame_id, init_id, serial); `None` for LEGACY.
    pub fn header_repr(&self) -> Option<HeaderRepr> {
        self.header().map(|h| h.1)
    }

    /// LEGACY diagnostic system time (monotonic since boot); profile: the NMEA timestamp.
    pub fn sys_timestamp(&self) -> u64 {
        match self.fmt.profile {
            ImuProfile::Legacy => u64_at(self.buf, 0),
            ImuProfile::Accel32Gyro32Nmea => u64_at(self.buf, HEADER),
        }
    }

    /// The NMEA sentence bytes up to the first NUL (profile only).
    pub fn nmea_sentence(&self) -> Option<&'a [u8]> {
        if self.fmt.profile == ImuProfile::Legacy {
            return None;
        }
        let s = self.buf.get(HEADER + 8..HEADER + 8 + NMEA_SENTENCE)?;
        let end = s.iter().position(|&b| b == 0).unwrap_or(s.len());
        Some(&s[..end])
    }

    /// Footer check (profile packets carry a CRC-64; LEGACY none).
    pub fn crc(&self) -> CrcStatus {
        match self.fmt.profile {
            ImuProfile::Legacy => CrcStatus::Absent,
            ImuProfile::Accel32Gyro32Nmea => check_crc(self.buf, false, true),
        }
    }

    pub fn len(&self) -> usize {
        self.fmt.measurements()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Measurement `i` in SI units.
    pub fn sample(&self, i: usize) -> Option<ImuSample> {
        if i >= self.len() {
            return None;
        }
        let b = self.buf;
        Some(match self.fmt.profile {
            ImuProfile::Legacy => {
                let accel_t = u64_at(b, 8);
                let gyro_t = u64_at(b, 16);
                let g = |k: usize| f32_at(b, 24 + 4 * k) * STANDARD_GRAVITY;
                let w = |k: usize| f32_at(b, 36 + 4 * k).to_radians();
                ImuSample {
                    timestamp_ns: gyro_t,
                    accel_timestamp_ns: accel_t,
                    gyro_timestamp_ns: gyro_t,
                    measurement_id: 0,
                    valid: true,
                    accel_mps2: [g(0), g(1), g(2)],
                    gyro_radps: [w(0), w(1), w(2)],
                }
            }
            ImuProfile::Accel32Gyro32Nmea => {
                // Units: the FW 3.2 capture reads ~9.78 at rest, i.e. already m/s^2 and rad/s
                // (ouster.md section 4 discrepancy; the SDK agrees with the capture).
                let at = HEADER + NMEA_BLOCK + i * MEASUREMENT;
                let t = u64_at(b, at);
                let f = |k: usize| f32_at(b, at + k);
                ImuSample {
                    timestamp_ns: t,
                    accel_timestamp_ns: t,
                    gyro_timestamp_ns: t,
                    measurement_id: u16_at(b, at + 8),
                    valid: u16_at(b, at + 10) & 1 == 1,
                    accel_mps2: [f(12), f(16), f(20)],
                    gyro_radps: [f(24), f(28), f(32)],
                }
            }
        })
    }

    /// All measurements, without allocating.
    pub fn samples(&self) -> impl Iterator<Item = ImuSample> + '_ {
        (0..self.len()).filter_map(move |i| self.sample(i))
    }
}
