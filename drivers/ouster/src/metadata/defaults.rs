//! The values ouster-sdk substitutes when old or reduced metadata lacks a key (ouster.md
//! section 5, from the SDK's metadata.cpp / sensor_info.cpp / data_format.cpp), and the
//! shared code both JSON shapes use to assemble a `DataFormat` from what they found.

use super::json::Obj;
use super::{DataFormat, HeaderType, ImuProfile, LidarMode, LidarProfile, MetadataError};

/// SDK default IMU measurements per ACCEL32_GYRO32_NMEA packet.
pub(super) const DEFAULT_IMU_MEASUREMENTS_PER_PACKET: usize = 8;
/// SDK default IMU packets per lidar frame.
pub(super) const DEFAULT_IMU_PACKETS_PER_FRAME: usize = 1;
/// Ouster default destination ports (ouster.md section 1).
pub(super) const DEFAULT_UDP_PORT_LIDAR: u16 = 7502;
pub(super) const DEFAULT_UDP_PORT_IMU: u16 = 7503;
/// Columns per packet in every firmware so far.
pub(super) const DEFAULT_COLUMNS_PER_PACKET: usize = 16;

/// Beam origin offset by product line: OS-0 27.67, OS-1 15.806, OS-2 13.762, else gen-1 12.163.
pub fn default_lidar_origin_to_beam_origin_mm(prod_line: &str) -> f64 {
    if prod_line.starts_with("OS-0-") {
        27.67
    } else if prod_line.starts_with("OS-1-") {
        15.806
    } else if prod_line.starts_with("OS-2-") {
        13.762
    } else {
        12.163
    }
}

/// diag(-1, -1, 1) with z = 36.18 mm.
pub fn default_lidar_to_sensor_transform() -> [f64; 16] {
    [
        -1.0, 0.0, 0.0, 0.0, //
        0.0, -1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 36.18, //
        0.0, 0.0, 0.0, 1.0,
    ]
}

/// Identity with t = (6.253, -11.775, 7.645) mm.
pub fn default_imu_to_sensor_transform() -> [f64; 16] {
    [
        1.0, 0.0, 0.0, 6.253, //
        0.0, 1.0, 0.0, -11.775, //
        0.0, 0.0, 1.0, 7.645, //
        0.0, 0.0, 0.0, 1.0,
    ]
}

/// Identity with [0][3] = the beam origin offset, as the SDK builds it for old metadata.
pub(super) fn default_beam_to_lidar_transform(lidar_origin_to_beam_origin_mm: f64) -> [f64; 16] {
    let mut m = identity();
    m[3] = lidar_origin_to_beam_origin_mm;
    m
}

pub(super) fn identity() -> [f64; 16] {
    let mut m = [0.0; 16];
    m[0] = 1.0;
    m[5] = 1.0;
    m[10] = 1.0;
    m[15] = 1.0;
    m
}

/// The gen-1 OS1-64 stagger {18, 12, 6, 0} at 1024 columns, scaled with the column count and
/// repeated down the rows.
pub fn default_pixel_shift_by_row(columns_per_frame: usize, pixels_per_column: usize) -> Vec<i32> {
    let scale = i32::try_from(columns_per_frame / 512).unwrap_or(0);
    let base = [9 * scale, 6 * scale, 3 * scale, 0];
    (0..pixels_per_column).map(|r| base[r % 4]).collect()
}

/// Rows implied by a product line such as `OS-1-64-AH` (the third field), else 64 as the SDK.
pub(super) fn default_pixels_per_column(prod_line: &str) -> usize {
    prod_line
        .split('-')
        .nth(2)
        .and_then(|s| s.parse::<usize>().ok())
        .filter(|&h| h > 0)
        .unwrap_or(64)
}

/// The SDK zero-pads a short `pixel_shift_by_row` to H rows (and we drop extras).
pub(super) fn pad_shifts(mut shifts: Vec<i32>, pixels_per_column: usize) -> Vec<i32> {
    shifts.resize(pixels_per_column, 0);
    shifts
}

/// Where the data-format keys of one JSON shape live.
pub(super) struct FormatSources<'a> {
    /// `lidar_data_format` / `data_format`, if present.
    pub data_format: Option<Obj<'a>>,
    /// Second place to look for profile/header keys (`config_params` in nested form).
    pub fallback: Option<Obj<'a>>,
    /// `imu_data_format`, if present.
    pub imu_format: Option<Obj<'a>>,
    pub prod_line: &'a str,
    pub lidar_mode: LidarMode,
}

/// Builds the `DataFormat`. When the data-format section is present its geometry keys are
/// required; when absent, everything comes from the defaults (reduced metadata).
pub(super) fn build_format(src: &FormatSources<'_>) -> Result<DataFormat, MetadataError> {
    let lookup_profile = |k: &str| -> Result<Option<LidarProfile>, MetadataError> {
        if let Some(df) = src.data_format
            && let Some(p) = df.named(k, LidarProfile::from_name)?
        {
            return Ok(Some(p));
        }
        match src.fallback {
            Some(fb) => fb.named(k, LidarProfile::from_name),
            None => Ok(None),
        }
    };
    let profile = lookup_profile("udp_profile_lidar")?.unwrap_or(LidarProfile::Legacy);

    let mut imu_profile = None;
    let mut header_type = None;
    for o in [src.data_format, src.fallback].into_iter().flatten() {
        if imu_profile.is_none() {
            imu_profile = o.named("udp_profile_imu", ImuProfile::from_name)?;
        }
        if header_type.is_none() {
            header_type = o.named("header_type", |s| match s {
                "STANDARD" => Some(HeaderType::Standard),
                "FUSA" => Some(HeaderType::Fusa),
                _ => None,
            })?;
        }
    }

    let (h, w, cpp, shifts, window) = match src.data_format {
        Some(df) => {
            let h = df.req_usize("pixels_per_column")?;
            let w = df.req_usize("columns_per_frame")?;
            let cpp = match df.usize("columns_per_packet")? {
                Some(c) => c,
                None => match src.fallback {
                    Some(fb) => fb.usize("columns_per_packet")?,
                    None => None,
                }
                .unwrap_or(DEFAULT_COLUMNS_PER_PACKET),
            };
            let shifts = df
                .i32_vec("pixel_shift_by_row")?
                .ok_or_else(|| df.missing("pixel_shift_by_row"))?;
            let last = u16::try_from(w.saturating_sub(1)).unwrap_or(u16::MAX);
            let window = df.u16_pair("column_window")?.unwrap_or((0, last));
            (h, w, cpp, pad_shifts(shifts, h), window)
        }
        None => {
            let h = default_pixels_per_column(src.prod_line);
            let w = src.lidar_mode.columns as usize;
            let last = u16::try_from(w.saturating_sub(1)).unwrap_or(u16::MAX);
            let shifts = default_pixel_shift_by_row(w, h);
            (h, w, DEFAULT_COLUMNS_PER_PACKET, shifts, (0, last))
        }
    };

    let mut per_packet = None;
    let mut per_frame = None;
    for o in [src.imu_format, src.fallback].into_iter().flatten() {
        if per_packet.is_none() {
            per_packet = o.usize("imu_measurements_per_packet")?;
        }
        if per_frame.is_none() {
            per_frame = o.usize("imu_packets_per_frame")?;
        }
    }

    Ok(DataFormat {
        pixels_per_column: h,
        columns_per_frame: w,
        columns_per_packet: cpp,
        pixel_shift_by_row: shifts,
        column_window: window,
        udp_profile_lidar: profile,
        udp_profile_imu: imu_profile.unwrap_or(ImuProfile::Legacy),
        header_type: header_type.unwrap_or(HeaderType::default_for(profile)),
        imu_measurements_per_packet: per_packet.unwrap_or(DEFAULT_IMU_MEASUREMENTS_PER_PACKET),
        imu_packets_per_frame: per_frame.unwrap_or(DEFAULT_IMU_PACKETS_PER_FRAME),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shift_pattern_scales_with_width() {
        assert_eq!(
            default_pixel_shift_by_row(1024, 8),
            [18, 12, 6, 0, 18, 12, 6, 0]
        );
        assert_eq!(default_pixel_shift_by_row(512, 4), [9, 6, 3, 0]);
        assert_eq!(default_pixel_shift_by_row(2048, 4), [36, 24, 12, 0]);
        assert_eq!(default_pixel_shift_by_row(4096, 4), [72, 48, 24, 0]);
    }

    #[test]
    fn rows_from_product_line() {
        assert_eq!(default_pixels_per_column("OS-1-32-G"), 32);
        assert_eq!(default_pixels_per_column("OS-0-128"), 128);
        assert_eq!(default_pixels_per_column(""), 64);
    }
}
