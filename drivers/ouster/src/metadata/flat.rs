//! The flat metadata of FW <= 2.3 (`data_format` and the calibration at the top level), and
//! the reduced form (only beam angles and `lidar_mode`), which is flat metadata with most keys
//! missing and the SDK defaults filling in.

use serde_json::{Map, Value};

use super::defaults::{
    self, DEFAULT_UDP_PORT_IMU, DEFAULT_UDP_PORT_LIDAR, FormatSources,
    default_beam_to_lidar_transform, default_lidar_origin_to_beam_origin_mm,
};
use super::json::Obj;
use super::{LidarMode, MetadataError, SensorInfo, TimestampMode};

pub(super) fn parse(map: &Map<String, Value>) -> Result<SensorInfo, MetadataError> {
    let root = Obj::root(map);
    let prod_line = root.string("prod_line")?;
    let mode_key = "lidar_mode";
    let mode_text = root.req_str(mode_key)?;
    let lidar_mode = LidarMode::parse(mode_text).ok_or_else(|| MetadataError::Invalid {
        key: mode_key.into(),
        reason: format!("`{mode_text}` is not <columns>x<fps>"),
    })?;

    let data_format = root.section("data_format")?;
    let format = defaults::build_format(&FormatSources {
        data_format: data_format.as_ref().map(|s| s.obj()),
        fallback: None,
        imu_format: None,
        prod_line: &prod_line,
        lidar_mode,
    })?;

    let n = root
        .f64("lidar_origin_to_beam_origin_mm")?
        .unwrap_or_else(|| default_lidar_origin_to_beam_origin_mm(&prod_line));

    Ok(SensorInfo {
        prod_sn: root.serial("prod_sn")?,
        fw_rev: root.string("build_rev")?,
        image_rev: root.string("image_rev")?,
        init_id: root.u32("initialization_id")?.unwrap_or(0),
        lidar_mode,
        format,
        beam_altitude_angles: root.req_f64_vec("beam_altitude_angles")?,
        beam_azimuth_angles: root.req_f64_vec("beam_azimuth_angles")?,
        beam_to_lidar_transform: root
            .mat4("beam_to_lidar_transform")?
            .unwrap_or_else(|| default_beam_to_lidar_transform(n)),
        lidar_to_sensor_transform: root
            .mat4("lidar_to_sensor_transform")?
            .unwrap_or_else(defaults::default_lidar_to_sensor_transform),
        imu_to_sensor_transform: root
            .mat4("imu_to_sensor_transform")?
            .unwrap_or_else(defaults::default_imu_to_sensor_transform),
        lidar_origin_to_beam_origin_mm: n,
        timestamp_mode: TimestampMode::from_name(root.str("timestamp_mode")?.unwrap_or("")),
        udp_port_lidar: root
            .u16("udp_port_lidar")?
            .unwrap_or(DEFAULT_UDP_PORT_LIDAR),
        udp_port_imu: root.u16("udp_port_imu")?.unwrap_or(DEFAULT_UDP_PORT_IMU),
        udp_dest: match root.str("udp_dest")? {
            Some(s) => s.to_string(),
            None => root.string("udp_ip")?,
        },
        prod_line,
    })
}
