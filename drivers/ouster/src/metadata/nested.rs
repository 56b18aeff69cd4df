//! The nested metadata of FW >= 2.4 (`sensor_info`, `beam_intrinsics`, `lidar_data_format`,
//! `config_params`, ...), which is also what ouster-sdk writes since release 20230403.

use serde_json::{Map, Value};

use super::defaults::{
    self, DEFAULT_UDP_PORT_IMU, DEFAULT_UDP_PORT_LIDAR, FormatSources,
    default_beam_to_lidar_transform, default_lidar_origin_to_beam_origin_mm,
};
use super::json::Obj;
use super::{LidarMode, MetadataError, SensorInfo, TimestampMode};

/// The SDK's test: all five sections present means nested.
const REQUIRED_SECTIONS: [&str; 5] = [
    "sensor_info",
    "beam_intrinsics",
    "imu_intrinsics",
    "lidar_intrinsics",
    "config_params",
];

pub(super) fn is_nested(map: &Map<String, Value>) -> bool {
    REQUIRED_SECTIONS.iter().all(|k| map.contains_key(*k))
}

pub(super) fn parse(map: &Map<String, Value>) -> Result<SensorInfo, MetadataError> {
    let root = Obj::root(map);
    let sensor_info = root.req_section("sensor_info")?;
    let sensor_info = sensor_info.obj();
    let beams = root.req_section("beam_intrinsics")?;
    let beams = beams.obj();
    let imu = root.req_section("imu_intrinsics")?;
    let lidar = root.req_section("lidar_intrinsics")?;
    let config = root.req_section("config_params")?;
    let config = config.obj();
    let data_format = root.section("lidar_data_format")?;
    let data_format = data_format.as_ref().map(|s| s.obj());
    let imu_format = root.section("imu_data_format")?;

    let prod_line = sensor_info.string("prod_line")?;
    let lidar_mode = match config.str("lidar_mode")? {
        Some(text) => LidarMode::parse(text).ok_or_else(|| MetadataError::Invalid {
            key: config.key("lidar_mode"),
            reason: format!("`{text}` is not <columns>x<fps>"),
        })?,
        // FW 3.2+ also states columns and fps in lidar_data_format.
        None => match data_format {
            Some(df) => {
                let columns = df
                    .u32("columns_per_frame")?
                    .ok_or_else(|| config.missing("lidar_mode"))?;
                let fps = df.u32("fps")?.ok_or_else(|| config.missing("lidar_mode"))?;
                LidarMode { columns, fps }
            }
            None => return Err(config.missing("lidar_mode")),
        },
    };
    let lidar_mode = match data_format.map(|df| df.u32("fps")).transpose()?.flatten() {
        Some(fps) if fps > 0 => LidarMode {
            columns: lidar_mode.columns,
            fps,
        },
        _ => lidar_mode,
    };

    let format = defaults::build_format(&FormatSources {
        data_format,
        fallback: Some(config),
        imu_format: imu_format.as_ref().map(|s| s.obj()),
        prod_line: &prod_line,
        lidar_mode,
    })?;

    let n = beams
        .f64("lidar_origin_to_beam_origin_mm")?
        .unwrap_or_else(|| default_lidar_origin_to_beam_origin_mm(&prod_line));

    Ok(SensorInfo {
        prod_sn: sensor_info.serial("prod_sn")?,
        fw_rev: sensor_info.string("build_rev")?,
        image_rev: sensor_info.string("image_rev")?,
        init_id: sensor_info.u32("initialization_id")?.unwrap_or(0),
        lidar_mode,
        format,
        beam_altitude_angles: beams.req_f64_vec("beam_altitude_angles")?,
        beam_azimuth_angles: beams.req_f64_vec("beam_azimuth_angles")?,
        beam_to_lidar_transform: beams
            .mat4("beam_to_lidar_transform")?
            .unwrap_or_else(|| default_beam_to_lidar_transform(n)),
        lidar_to_sensor_transform: lidar
            .obj()
            .mat4("lidar_to_sensor_transform")?
            .unwrap_or_else(defaults::default_lidar_to_sensor_transform),
        imu_to_sensor_transform: imu
            .obj()
            .mat4("imu_to_sensor_transform")?
            .unwrap_or_else(defaults::default_imu_to_sensor_transform),
        lidar_origin_to_beam_origin_mm: n,
        timestamp_mode: TimestampMode::from_name(config.str("timestamp_mode")?.unwrap_or("")),
        udp_port_lidar: config
            .u16("udp_port_lidar")?
            .unwrap_or(DEFAULT_UDP_PORT_LIDAR),
        udp_port_imu: config.u16("udp_port_imu")?.unwrap_or(DEFAULT_UDP_PORT_IMU),
        udp_dest: config.string("udp_dest")?,
        prod_line,
    })
}
