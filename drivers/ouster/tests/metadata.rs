//! Metadata parsing on every shared JSON (all three shapes), SDK defaults, round trip
//! through `to_json`, and the errors for missing keys and unknown profiles.

mod common;

use twinfuse_ouster::{
    HeaderType, ImuProfile, LidarMode, LidarProfile, MetadataError, SensorInfo, TimestampMode,
};

const ALL_JSON: [&str; 18] = [
    "OS-0-128-U1_v2.3.0_1024x10.json",
    "OS-0-32-U1_v2.2.0_1024x10.json",
    "OS-1-128_767798045_1024x10_20230712_120049.json",
    "OS-1-32-G_v2.1.1_1024x10.json",
    "OS-1-64_sensor_config_reduced.json",
    "OS-2-128-U1_v2.3.0_1024x10.json",
    "OS-2-32-U0_v2.0.0_1024x10.json",
    "crc_test.json",
    "duplicate_id.json",
    "same_ports.1.json",
    "same_ports.2.json",
    "same_ports_legacy.1.json",
    "same_ports_legacy.2.json",
    "same_ports_nonlegacy.1.json",
    "same_ports_nonlegacy.2.json",
    "shot_limiting_test.json",
    "windowed_frame1_0.json",
    "windowed_frame2_0.json",
];

fn load(file: &str) -> Option<SensorInfo> {
    let path = common::shared(file)?;
    Some(SensorInfo::from_json(&common::read_text(&path)).unwrap_or_else(|e| panic!("{file}: {e}")))
}

#[test]
fn every_shared_metadata_parses_and_round_trips() {
    for file in ALL_JSON {
        let Some(info) = load(file) else { return };
        let back = SensorInfo::from_json(&info.to_json()).unwrap();
        assert_eq!(back, info, "{file}");
    }
}

#[test]
fn flat_form() {
    let Some(i) = load("OS-2-128-U1_v2.3.0_1024x10.json") else {
        return;
    };
    assert_eq!(i.prod_line, "OS-2-128");
    assert_eq!(i.prod_sn, 992210000957);
    assert_eq!(i.fw_rev, "v2.3.0");
    assert_eq!(i.init_id, 5431293);
    assert_eq!(
        i.lidar_mode,
        LidarMode {
            columns: 1024,
            fps: 10
        }
    );
    assert_eq!(i.format.pixels_per_column, 128);
    assert_eq!(
        i.format.udp_profile_lidar,
        LidarProfile::Rng19Rfl8Sig16Nir16
    );
    assert_eq!(i.format.header_type, HeaderType::Standard);
    assert_eq!(i.lidar_origin_to_beam_origin_mm, 13.762);
    assert_eq!(i.beam_to_lidar_transform[3], 13.762);
    assert_eq!(i.lidar_to_sensor_transform[11], 78.296);
    assert_eq!(i.timestamp_mode, TimestampMode::Unknown(String::new()));
    assert_eq!((i.udp_port_lidar, i.udp_port_imu), (7502, 7503));
}

#[test]
fn reduced_form_gets_sdk_defaults() {
    let Some(i) = load("OS-1-64_sensor_config_reduced.json") else {
        return;
    };
    let f = &i.format;
    assert_eq!(
        (
            f.pixels_per_column,
            f.columns_per_frame,
            f.columns_per_packet
        ),
        (64, 1024, 16)
    );
    assert_eq!(f.udp_profile_lidar, LidarProfile::Legacy);
    assert_eq!(f.column_window, (0, 1023));
    assert_eq!(&f.pixel_shift_by_row[..8], &[18, 12, 6, 0, 18, 12, 6, 0]);
    assert_eq!(i.lidar_origin_to_beam_origin_mm, 12.163);
    assert_eq!(i.lidar_to_sensor_transform[11], 36.18);
    assert_eq!(i.lidar_to_sensor_transform[0], -1.0);
    assert_eq!(i.imu_to_sensor_transform[3], 6.253);
    assert_eq!(i.prod_sn, 0);
}

#[test]
fn nested_form() {
    let Some(i) = load("shot_limiting_test.json") else {
        return;
    };
    assert_eq!(
        i.lidar_mode,
        LidarMode {
            columns: 1024,
            fps: 20
        }
    );
    assert_eq!(i.format.udp_profile_imu, ImuProfile::Accel32Gyro32Nmea);
    assert_eq!(i.format.imu_measurements_per_packet, 4);
    assert_eq!(i.format.imu_packets_per_frame, 8);
    assert_eq!(i.udp_port_lidar, 7702);
    assert_eq!(i.timestamp_mode, TimestampMode::TimeFromInternalOsc);
    assert_eq!(i.firmware_version(), Some((3, 2, 0)));
    let Some(f) = load("OS-1-128_767798045_1024x10_20230712_120049.json") else {
        return;
    };
    assert_eq!(
        f.format.header_type,
        HeaderType::Fusa,
        "FUSA profile implies FUSA header"
    );
    let Some(w) = load("windowed_frame2_0.json") else {
        return;
    };
    assert_eq!(w.format.column_window, (370, 85));
    assert_eq!(w.timestamp_mode, TimestampMode::TimeFromPtp1588);
    let Some(d) = load("duplicate_id.json") else {
        return;
    };
    assert_eq!(
        d.beam_to_lidar_transform[3], 13.762,
        "default from beam origin offset"
    );
}

#[test]
fn unknown_profile_in_real_metadata_names_the_key() {
    let Some(path) = common::shared("imu_zm_no_lidar_0.json") else {
        return;
    };
    let err = SensorInfo::from_json(&common::read_text(&path)).unwrap_err();
    assert_eq!(
        err,
        MetadataError::UnknownProfile {
            key: "lidar_data_format.udp_profile_lidar".into(),
            value: "RNG19_RFL8_SIG16_NIR16_ZONE16".into()
        }
    );
}

fn synthetic_json() -> serde_json::Value {
    let mode = LidarMode {
        columns: 512,
        fps: 10,
    };
    let info = SensorInfo::os1(16, mode, LidarProfile::Rng19Rfl8Sig16Nir16)
        .prod_sn(123)
        .build()
        .unwrap();
    serde_json::from_str(&info.to_json()).unwrap()
}

#[test]
fn missing_key_is_named() {
    let mut v = synthetic_json();
    v["lidar_data_format"]
        .as_object_mut()
        .unwrap()
        .remove("pixels_per_column");
    let err = SensorInfo::from_json(&v.to_string()).unwrap_err();
    assert_eq!(
        err,
        MetadataError::Missing {
            key: "lidar_data_format.pixels_per_column".into()
        }
    );
    assert_eq!(err.key(), "lidar_data_format.pixels_per_column");

    let mut v = synthetic_json();
    v["beam_intrinsics"]
        .as_object_mut()
        .unwrap()
        .remove("beam_altitude_angles");
    let err = SensorInfo::from_json(&v.to_string()).unwrap_err();
    assert_eq!(err.key(), "beam_intrinsics.beam_altitude_angles");

    let flat = r#"{"beam_altitude_angles": [0.0], "beam_azimuth_angles": [0.0]}"#;
    assert_eq!(SensorInfo::from_json(flat).unwrap_err().key(), "lidar_mode");
}

#[test]
fn invalid_values_are_named() {
    let mut v = synthetic_json();
    v["lidar_data_format"]["udp_profile_lidar"] = "RNG99".into();
    let err = SensorInfo::from_json(&v.to_string()).unwrap_err();
    assert!(
        matches!(err, MetadataError::UnknownProfile { ref key, .. } if key == "lidar_data_format.udp_profile_lidar")
    );

    let mut v = synthetic_json();
    v["lidar_data_format"]["pixels_per_column"] = "many".into();
    let err = SensorInfo::from_json(&v.to_string()).unwrap_err();
    assert!(
        matches!(err, MetadataError::Invalid { ref key, .. } if key == "lidar_data_format.pixels_per_column")
    );

    let mut v = synthetic_json();
    v["lidar_data_format"]["pixels_per_column"] = 17.into();
    let err = SensorInfo::from_json(&v.to_string()).unwrap_err();
    assert!(matches!(err, MetadataError::Invalid { .. }), "{err}");

    let mut v = synthetic_json();
    v["config_params"]["lidar_mode"] = "fast".into();
    assert_eq!(
        SensorInfo::from_json(&v.to_string()).unwrap_err().key(),
        "config_params.lidar_mode"
    );

    assert!(matches!(
        SensorInfo::from_json("{"),
        Err(MetadataError::Json(_))
    ));
    assert!(SensorInfo::from_json("[]").is_err());
}

#[test]
fn builder_round_trips_and_zero_pads_short_shifts() {
    let mode = LidarMode {
        columns: 1024,
        fps: 10,
    };
    for p in LidarProfile::ALL {
        let info = SensorInfo::os1(32, mode, p)
            .prod_sn(992101000280)
            .init_id(77)
            .build()
            .unwrap();
        assert_eq!(SensorInfo::from_json(&info.to_json()).unwrap(), info);
    }
    let mut v: serde_json::Value = serde_json::from_str(
        &SensorInfo::os1(8, mode, LidarProfile::Legacy)
            .build()
            .unwrap()
            .to_json(),
    )
    .unwrap();
    v["lidar_data_format"]["pixel_shift_by_row"] = serde_json::json!([1, 2]);
    let info = SensorInfo::from_json(&v.to_string()).unwrap();
    assert_eq!(info.format.pixel_shift_by_row, [1, 2, 0, 0, 0, 0, 0, 0]);
}
