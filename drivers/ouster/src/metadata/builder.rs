//! Building a `SensorInfo` in code, for simulators and tests that emit packets for a sensor
//! that does not exist: start from `SensorInfo::os1(h, mode, profile)`, override what matters,
//! `build()` checks it exactly as `from_json` would.

use super::defaults::{
    DEFAULT_COLUMNS_PER_PACKET, DEFAULT_IMU_MEASUREMENTS_PER_PACKET, DEFAULT_IMU_PACKETS_PER_FRAME,
    DEFAULT_UDP_PORT_IMU, DEFAULT_UDP_PORT_LIDAR, default_beam_to_lidar_transform,
    default_imu_to_sensor_transform, default_lidar_origin_to_beam_origin_mm,
    default_lidar_to_sensor_transform,
};
use super::{
    DataFormat, HeaderType, ImuProfile, LidarMode, LidarProfile, MetadataError, SensorInfo,
    TimestampMode,
};

/// A `SensorInfo` under construction; see [`SensorInfo::os1`].
#[derive(Clone, Debug)]
pub struct SensorInfoBuilder {
    info: SensorInfo,
}

impl SensorInfo {
    /// Starts an OS1 description with `pixels_per_column` beams spread evenly from +21 deg to
    /// -22 deg (the OS1 Rev7 span), an OS1-like 4-column azimuth pattern (+-1.4 / +-4.2 deg)
    /// with the matching `pixel_shift_by_row`, 16 columns per packet, full column window,
    /// STANDARD header (FUSA for the FUSA profile), firmware `v3.1.0` (so non-legacy packets
    /// carry a CRC-64 footer), serial 0, init_id 0, ports 7502/7503, internal oscillator.
    pub fn os1(
        pixels_per_column: usize,
        lidar_mode: LidarMode,
        profile: LidarProfile,
    ) -> SensorInfoBuilder {
        let h = pixels_per_column;
        let w = lidar_mode.columns as usize;
        let altitude: Vec<f64> = (0..h)
            .map(|r| {
                if h > 1 {
                    21.0 - 43.0 * r as f64 / (h - 1) as f64
                } else {
                    0.0
                }
            })
            .collect();
        let pattern = [4.2, 1.4, -1.4, -4.2];
        let azimuth: Vec<f64> = (0..h).map(|r| pattern[r % 4]).collect();
        let shifts = shifts_for_azimuths(&azimuth, w);
        let prod_line = format!("OS-1-{h}");
        let n = default_lidar_origin_to_beam_origin_mm(&prod_line);
        let last = u16::try_from(w.saturating_sub(1)).unwrap_or(u16::MAX);
        SensorInfoBuilder {
            info: SensorInfo {
                prod_line,
                prod_sn: 0,
                fw_rev: "v3.1.0".into(),
                image_rev: "twinfuse-synthetic-v3.1.0".into(),
                init_id: 0,
                lidar_mode,
                format: DataFormat {
                    pixels_per_column: h,
                    columns_per_frame: w,
                    columns_per_packet: DEFAULT_COLUMNS_PER_PACKET,
                    pixel_shift_by_row: shifts,
                    column_window: (0, last),
                    udp_profile_lidar: profile,
                    udp_profile_imu: ImuProfile::Legacy,
                    header_type: HeaderType::default_for(profile),
                    imu_measurements_per_packet: DEFAULT_IMU_MEASUREMENTS_PER_PACKET,
                    imu_packets_per_frame: DEFAULT_IMU_PACKETS_PER_FRAME,
                },
                beam_altitude_angles: altitude,
                beam_azimuth_angles: azimuth,
                beam_to_lidar_transform: default_beam_to_lidar_transform(n),
                lidar_to_sensor_transform: default_lidar_to_sensor_transform(),
                imu_to_sensor_transform: default_imu_to_sensor_transform(),
                lidar_origin_to_beam_origin_mm: n,
                timestamp_mode: TimestampMode::TimeFromInternalOsc,
                udp_port_lidar: DEFAULT_UDP_PORT_LIDAR,
                udp_port_imu: DEFAULT_UDP_PORT_IMU,
                udp_dest: String::new(),
            },
        }
    }
}

/// Destagger shifts that line columns up for the given beam azimuth offsets:
/// a beam `az` degrees off fires at column `v` but looks at `v + az * W / 360`.
pub fn shifts_for_azimuths(azimuth_deg: &[f64], columns_per_frame: usize) -> Vec<i32> {
    azimuth_deg
        .iter()
        .map(|az| (az * columns_per_frame as f64 / 360.0).round() as i32)
        .collect()
}

impl SensorInfoBuilder {
    /// Beam elevation and azimuth per row, degrees; also resets `pixel_shift_by_row` to match.
    pub fn beam_angles(mut self, altitude_deg: Vec<f64>, azimuth_deg: Vec<f64>) -> Self {
        self.info.format.pixel_shift_by_row =
            shifts_for_azimuths(&azimuth_deg, self.info.format.columns_per_frame);
        self.info.beam_altitude_angles = altitude_deg;
        self.info.beam_azimuth_angles = azimuth_deg;
        self
    }

    pub fn pixel_shift_by_row(mut self, shifts: Vec<i32>) -> Self {
        self.info.format.pixel_shift_by_row = shifts;
        self
    }

    pub fn prod_sn(mut self, serial: u64) -> Self {
        self.info.prod_sn = serial;
        self
    }

    pub fn init_id(mut self, init_id: u32) -> Self {
        self.info.init_id = init_id & 0xFF_FFFF;
        self
    }

    pub fn prod_line(mut self, prod_line: impl Into<String>) -> Self {
        self.info.prod_line = prod_line.into();
        self
    }

    /// `build_rev`; decides whether the packets carry a CRC (see `PacketFormat::footer`).
    pub fn fw_rev(mut self, fw_rev: impl Into<String>) -> Self {
        self.info.fw_rev = fw_rev.into();
        self
    }

    pub fn column_window(mut self, first: u16, last: u16) -> Self {
        self.info.format.column_window = (first, last);
        self
    }

    pub fn header_type(mut self, header_type: HeaderType) -> Self {
        self.info.format.header_type = header_type;
        self
    }

    pub fn imu_profile(mut self, profile: ImuProfile, measurements_per_packet: usize) -> Self {
        self.info.format.udp_profile_imu = profile;
        self.info.format.imu_measurements_per_packet = measurements_per_packet;
        self
    }

    pub fn timestamp_mode(mut self, mode: TimestampMode) -> Self {
        self.info.timestamp_mode = mode;
        self
    }

    pub fn ports(mut self, lidar: u16, imu: u16) -> Self {
        self.info.udp_port_lidar = lidar;
        self.info.udp_port_imu = imu;
        self
    }

    pub fn lidar_to_sensor_transform(mut self, m: [f64; 16]) -> Self {
        self.info.lidar_to_sensor_transform = m;
        self
    }

    /// Beam origin offset; also rebuilds `beam_to_lidar_transform` from it.
    pub fn lidar_origin_to_beam_origin_mm(mut self, mm: f64) -> Self {
        self.info.lidar_origin_to_beam_origin_mm = mm;
        self.info.beam_to_lidar_transform = default_beam_to_lidar_transform(mm);
        self
    }

    /// Checks the same invariants as `SensorInfo::from_json`.
    pub fn build(self) -> Result<SensorInfo, MetadataError> {
        self.info.validate()?;
        Ok(self.info)
    }
}
