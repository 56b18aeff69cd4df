//! Writes a `SensorInfo` as nested metadata JSON (FW >= 2.4 shape), so a simulator or a
//! recorder can store the metadata that belongs to its packets and read it back unchanged.

use serde_json::{Value, json};

use super::SensorInfo;

pub(super) fn to_json(info: &SensorInfo) -> String {
    let f = &info.format;
    let value = json!({
        "sensor_info": {
            "prod_line": info.prod_line,
            "prod_sn": info.prod_sn.to_string(),
            "build_rev": info.fw_rev,
            "image_rev": info.image_rev,
            "initialization_id": info.init_id,
            "status": "RUNNING",
        },
        "beam_intrinsics": {
            "beam_altitude_angles": info.beam_altitude_angles,
            "beam_azimuth_angles": info.beam_azimuth_angles,
            "beam_to_lidar_transform": info.beam_to_lidar_transform.to_vec(),
            "lidar_origin_to_beam_origin_mm": info.lidar_origin_to_beam_origin_mm,
        },
        "lidar_intrinsics": {
            "lidar_to_sensor_transform": info.lidar_to_sensor_transform.to_vec(),
        },
        "imu_intrinsics": {
            "imu_to_sensor_transform": info.imu_to_sensor_transform.to_vec(),
        },
        "lidar_data_format": {
            "pixels_per_column": f.pixels_per_column,
            "columns_per_frame": f.columns_per_frame,
            "columns_per_packet": f.columns_per_packet,
            "pixel_shift_by_row": f.pixel_shift_by_row,
            "column_window": [f.column_window.0, f.column_window.1],
            "udp_profile_lidar": f.udp_profile_lidar.as_str(),
            "udp_profile_imu": f.udp_profile_imu.as_str(),
            "header_type": f.header_type.as_str(),
            "fps": info.lidar_mode.fps,
        },
        "imu_data_format": {
            "imu_measurements_per_packet": f.imu_measurements_per_packet,
            "imu_packets_per_frame": f.imu_packets_per_frame,
        },
        "config_params": {
            "lidar_mode": info.lidar_mode.to_string(),
            "udp_profile_lidar": f.udp_profile_lidar.as_str(),
            "udp_profile_imu": f.udp_profile_imu.as_str(),
            "header_type": f.header_type.as_str(),
            "columns_per_packet": f.columns_per_packet,
            "timestamp_mode": info.timestamp_mode.as_str(),
            "udp_port_lidar": info.udp_port_lidar,
            "udp_port_imu": info.udp_port_imu,
            "udp_dest": info.udp_dest,
        },
    });
    pretty(&value)
}

fn pretty(value: &Value) -> String {
    // serde_json writes f64 in shortest round-trip form, so parsing this back is exact.
    serde_json::to_string_pretty(value).unwrap_or_else(|_| value.to_string())
}
