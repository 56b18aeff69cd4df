//! Sensor metadata: the JSON a sensor reports about itself (`/api/v1/sensor/metadata`) turned
//! into one typed `SensorInfo`, whatever the firmware generation wrote (flat, nested, reduced),
//! and written back in the nested form.

mod builder;
mod defaults;
mod emit;
mod flat;
mod json;
mod nested;

use std::fmt;

use thiserror::Error;

pub use builder::{SensorInfoBuilder, shifts_for_azimuths};
pub use defaults::{
    default_imu_to_sensor_transform, default_lidar_origin_to_beam_origin_mm,
    default_lidar_to_sensor_transform, default_pixel_shift_by_row,
};

/// Why metadata could not be read. Every variant names the key path (`a.b.c`), because a
/// wrong or stale metadata file is the usual cause and the user must find the line to fix.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum MetadataError {
    #[error("metadata is not valid JSON: {0}")]
    Json(String),
    #[error("metadata key `{key}` is missing")]
    Missing { key: String },
    #[error("metadata key `{key}` is invalid: {reason}")]
    Invalid { key: String, reason: String },
    #[error("metadata key `{key}` names an unsupported profile `{value}`")]
    UnknownProfile { key: String, value: String },
}

impl MetadataError {
    /// The key path the error is about (empty for a JSON syntax error).
    pub fn key(&self) -> &str {
        match self {
            MetadataError::Json(_) => "",
            MetadataError::Missing { key }
            | MetadataError::Invalid { key, .. }
            | MetadataError::UnknownProfile { key, .. } => key,
        }
    }
}

/// `lidar_mode`, e.g. `1024x10`: columns per revolution and revolutions per second.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LidarMode {
    pub columns: u32,
    pub fps: u32,
}

impl LidarMode {
    /// Parses `"<columns>x<fps>"`.
    pub fn parse(text: &str) -> Option<LidarMode> {
        let (c, f) = text.split_once('x')?;
        let columns: u32 = c.parse().ok()?;
        let fps: u32 = f.parse().ok()?;
        (columns > 0 && fps > 0).then_some(LidarMode { columns, fps })
    }
}

impl fmt::Display for LidarMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.columns, self.fps)
    }
}

/// `udp_profile_lidar`: the pixel layout of lidar packets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LidarProfile {
    Legacy,
    Rng19Rfl8Sig16Nir16,
    Rng19Rfl8Sig16Nir16Dual,
    Rng15Rfl8Nir8,
    Rng15Rfl8Nir8Dual,
    FusaRng15Rfl8Nir8Dual,
}

impl LidarProfile {
    pub const ALL: [LidarProfile; 6] = [
        LidarProfile::Legacy,
        LidarProfile::Rng19Rfl8Sig16Nir16,
        LidarProfile::Rng19Rfl8Sig16Nir16Dual,
        LidarProfile::Rng15Rfl8Nir8,
        LidarProfile::Rng15Rfl8Nir8Dual,
        LidarProfile::FusaRng15Rfl8Nir8Dual,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            LidarProfile::Legacy => "LEGACY",
            LidarProfile::Rng19Rfl8Sig16Nir16 => "RNG19_RFL8_SIG16_NIR16",
            LidarProfile::Rng19Rfl8Sig16Nir16Dual => "RNG19_RFL8_SIG16_NIR16_DUAL",
            LidarProfile::Rng15Rfl8Nir8 => "RNG15_RFL8_NIR8",
            LidarProfile::Rng15Rfl8Nir8Dual => "RNG15_RFL8_NIR8_DUAL",
            LidarProfile::FusaRng15Rfl8Nir8Dual => "FUSA_RNG15_RFL8_NIR8_DUAL",
        }
    }

    pub fn from_name(name: &str) -> Option<LidarProfile> {
        LidarProfile::ALL.into_iter().find(|p| p.as_str() == name)
    }

    /// Whether the profile carries a second return (range2, reflectivity2, ...).
    pub fn is_dual(self) -> bool {
        matches!(
            self,
            LidarProfile::Rng19Rfl8Sig16Nir16Dual
                | LidarProfile::Rng15Rfl8Nir8Dual
                | LidarProfile::FusaRng15Rfl8Nir8Dual
        )
    }
}

/// `udp_profile_imu`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ImuProfile {
    Legacy,
    Accel32Gyro32Nmea,
}

impl ImuProfile {
    pub fn as_str(self) -> &'static str {
        match self {
            ImuProfile::Legacy => "LEGACY",
            ImuProfile::Accel32Gyro32Nmea => "ACCEL32_GYRO32_NMEA",
        }
    }

    pub fn from_name(name: &str) -> Option<ImuProfile> {
        [ImuProfile::Legacy, ImuProfile::Accel32Gyro32Nmea]
            .into_iter()
            .find(|p| p.as_str() == name)
    }
}

/// `header_type`: which of the two 32-byte packet header layouts the sensor sends.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HeaderType {
    Standard,
    Fusa,
}

impl HeaderType {
    pub fn as_str(self) -> &'static str {
        match self {
            HeaderType::Standard => "STANDARD",
            HeaderType::Fusa => "FUSA",
        }
    }

    /// The SDK rule when `header_type` is absent: STANDARD, except the FUSA profile.
    pub fn default_for(profile: LidarProfile) -> HeaderType {
        match profile {
            LidarProfile::FusaRng15Rfl8Nir8Dual => HeaderType::Fusa,
            _ => HeaderType::Standard,
        }
    }
}

/// `timestamp_mode`: which clock the column and IMU timestamps count on (ouster.md section 7).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum TimestampMode {
    TimeFromInternalOsc,
    TimeFromSyncPulseIn,
    TimeFromPtp1588,
    /// Any other value, or absent (flat metadata does not store it).
    Unknown(String),
}

impl TimestampMode {
    pub fn from_name(name: &str) -> TimestampMode {
        match name {
            "TIME_FROM_INTERNAL_OSC" => TimestampMode::TimeFromInternalOsc,
            "TIME_FROM_SYNC_PULSE_IN" => TimestampMode::TimeFromSyncPulseIn,
            "TIME_FROM_PTP_1588" => TimestampMode::TimeFromPtp1588,
            other => TimestampMode::Unknown(other.to_string()),
        }
    }

    pub fn as_str(&self) -> &str {
        match self {
            TimestampMode::TimeFromInternalOsc => "TIME_FROM_INTERNAL_OSC",
            TimestampMode::TimeFromSyncPulseIn => "TIME_FROM_SYNC_PULSE_IN",
            TimestampMode::TimeFromPtp1588 => "TIME_FROM_PTP_1588",
            TimestampMode::Unknown(s) => s,
        }
    }
}

/// `lidar_data_format` (nested) / `data_format` (flat) plus the IMU packet shape.
#[derive(Clone, Debug, PartialEq)]
pub struct DataFormat {
    pub pixels_per_column: usize,
    pub columns_per_frame: usize,
    pub columns_per_packet: usize,
    /// Stagger per row, len == pixels_per_column (zero-padded as the SDK does).
    pub pixel_shift_by_row: Vec<i32>,
    /// First and last column the sensor sends, inclusive; first > last wraps through 0.
    pub column_window: (u16, u16),
    pub udp_profile_lidar: LidarProfile,
    pub udp_profile_imu: ImuProfile,
    pub header_type: HeaderType,
    /// ACCEL32_GYRO32_NMEA measurements per IMU packet (SDK default 8).
    pub imu_measurements_per_packet: usize,
    /// ACCEL32_GYRO32_NMEA IMU packets per lidar frame (SDK default 1).
    pub imu_packets_per_frame: usize,
}

/// Everything the decoder needs to know about one sensor. Transforms are row-major 4x4 with
/// translations in millimetres, angles in degrees, as in the JSON.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorInfo {
    pub prod_line: String,
    /// Serial number (a string in JSON; 0 when absent).
    pub prod_sn: u64,
    /// `build_rev`, e.g. `v2.3.0` (what ouster-sdk calls `fw_rev`).
    pub fw_rev: String,
    /// `image_rev`, e.g. `ousteros-image-prod-aries-v2.3.0+20220415163956`.
    pub image_rev: String,
    /// `initialization_id`; changes at every sensor reinit (0 when absent).
    pub init_id: u32,
    pub lidar_mode: LidarMode,
    pub format: DataFormat,
    pub beam_altitude_angles: Vec<f64>,
    pub beam_azimuth_angles: Vec<f64>,
    pub beam_to_lidar_transform: [f64; 16],
    pub lidar_to_sensor_transform: [f64; 16],
    pub imu_to_sensor_transform: [f64; 16],
    pub lidar_origin_to_beam_origin_mm: f64,
    pub timestamp_mode: TimestampMode,
    /// 0 = lidar stream off.
    pub udp_port_lidar: u16,
    /// 0 = IMU stream off.
    pub udp_port_imu: u16,
    pub udp_dest: String,
}

impl SensorInfo {
    /// Parses sensor metadata in any of the three shapes: nested (FW >= 2.4, detected as the
    /// SDK does by `sensor_info`, `beam_intrinsics`, `imu_intrinsics`, `lidar_intrinsics` and
    /// `config_params` all present), flat (FW <= 2.3) or reduced (only beam angles and
    /// `lidar_mode`, everything else from the SDK defaults).
    pub fn from_json(text: &str) -> Result<SensorInfo, MetadataError> {
        let root: serde_json::Value =
            serde_json::from_str(text).map_err(|e| MetadataError::Json(e.to_string()))?;
        let obj = root.as_object().ok_or_else(|| MetadataError::Invalid {
            key: String::new(),
            reason: "top level is not an object".into(),
        })?;
        let info = if nested::is_nested(obj) {
            nested::parse(obj)?
        } else {
            flat::parse(obj)?
        };
        info.validate()?;
        Ok(info)
    }

    /// Writes the nested form (the one FW >= 2.4 and ouster-sdk emit);
    /// `from_json(&info.to_json()) == Ok(info)`.
    pub fn to_json(&self) -> String {
        emit::to_json(self)
    }

    /// Firmware version `(major, minor, patch)` found in `fw_rev` or `image_rev`
    /// (`v2.5.2`, `ousteros-image-prod-bootes-v3.2.0+...`); None for bare build hashes.
    pub fn firmware_version(&self) -> Option<(u32, u32, u32)> {
        parse_version(&self.fw_rev).or_else(|| parse_version(&self.image_rev))
    }

    /// Checks the cross-field invariants every later stage relies on.
    fn validate(&self) -> Result<(), MetadataError> {
        let f = &self.format;
        let h = f.pixels_per_column;
        let invalid = |key: &str, reason: String| MetadataError::Invalid {
            key: key.to_string(),
            reason,
        };
        if h == 0 || h > 4096 {
            return Err(invalid(
                "lidar_data_format.pixels_per_column",
                format!("{h} is out of range"),
            ));
        }
        if f.columns_per_frame == 0 || f.columns_per_frame > 65536 {
            return Err(invalid(
                "lidar_data_format.columns_per_frame",
                format!("{} is out of range", f.columns_per_frame),
            ));
        }
        if f.columns_per_packet == 0 || !f.columns_per_frame.is_multiple_of(f.columns_per_packet) {
            return Err(invalid(
                "lidar_data_format.columns_per_packet",
                format!(
                    "{} does not divide columns_per_frame {}",
                    f.columns_per_packet, f.columns_per_frame
                ),
            ));
        }
        let (a, b) = f.column_window;
        if usize::from(a) >= f.columns_per_frame || usize::from(b) >= f.columns_per_frame {
            return Err(invalid(
                "lidar_data_format.column_window",
                format!("[{a}, {b}] outside 0..{}", f.columns_per_frame),
            ));
        }
        if self.beam_altitude_angles.len() != h {
            return Err(invalid(
                "beam_intrinsics.beam_altitude_angles",
                format!("{} angles for {h} rows", self.beam_altitude_angles.len()),
            ));
        }
        if self.beam_azimuth_angles.len() != h {
            return Err(invalid(
                "beam_intrinsics.beam_azimuth_angles",
                format!("{} angles for {h} rows", self.beam_azimuth_angles.len()),
            ));
        }
        if f.pixel_shift_by_row.len() != h {
            return Err(invalid(
                "lidar_data_format.pixel_shift_by_row",
                format!("{} shifts for {h} rows", f.pixel_shift_by_row.len()),
            ));
        }
        Ok(())
    }
}

/// Finds the first `vX.Y.Z` (or bare `X.Y.Z` for the whole string) in a revision string.
fn parse_version(text: &str) -> Option<(u32, u32, u32)> {
    let candidates = text
        .match_indices('v')
        .map(|(i, _)| &text[i + 1..])
        .chain(std::iter::once(text));
    for rest in candidates {
        let mut parts = rest.splitn(3, '.');
        let major = parts.next().and_then(|p| p.parse().ok());
        let minor = parts.next().and_then(|p| p.parse().ok());
        let patch = parts.next().and_then(|p| {
            let digits: String = p.chars().take_while(|c| c.is_ascii_digit()).collect();
            digits.parse().ok()
        });
        if let (Some(a), Some(b), Some(c)) = (major, minor, patch) {
            return Some((a, b, c));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions() {
        assert_eq!(parse_version("v2.5.2"), Some((2, 5, 2)));
        assert_eq!(
            parse_version("ousteros-image-prod-bootes-v3.2.0+20260204221027"),
            Some((3, 2, 0))
        );
        assert_eq!(parse_version("v2.2.0-rc.2-17-gbc0879e"), Some((2, 2, 0)));
        assert_eq!(
            parse_version("344c8e24f25cbdf96c69ac9852c5721b3c30c484"),
            None
        );
    }

    #[test]
    fn lidar_modes() {
        assert_eq!(
            LidarMode::parse("1024x10"),
            Some(LidarMode {
                columns: 1024,
                fps: 10
            })
        );
        assert_eq!(LidarMode::parse("1024"), None);
        assert_eq!(LidarMode::parse("0x10"), None);
        assert_eq!(LidarMode::parse("axb"), None);
    }
}
