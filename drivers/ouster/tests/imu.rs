//! IMU packets against the ouster-sdk goldens (LEGACY on two captures, ACCEL32_GYRO32_NMEA on
//! the FW 3.2 capture), plus emit -> parse for both profiles and bad sizes.

mod common;

use serde_json::Value;
use twinfuse_ouster::{
    CrcStatus, HeaderRepr, ImuFormat, ImuPacket, ImuProfile, ImuSample, PacketError, SensorInfo,
};

fn check(stem: &str, fmt: ImuFormat) -> Option<()> {
    let pcap = common::shared(&format!("{stem}.pcap"))?;
    let golden = common::shared(&format!("golden/{stem}.imu.golden.json"))?;
    let golden: Value = serde_json::from_str(&common::read_text(&golden)).unwrap();
    let size = fmt.packet_size();
    let packets: Vec<Vec<u8>> = common::udp_datagrams(&pcap)
        .into_iter()
        .map(|d| d.payload)
        .filter(|p| p.len() == size)
        .collect();
    let want = golden["packets"].as_array().unwrap();
    assert_eq!(packets.len(), want.len(), "{stem}");
    assert_eq!(
        packets.len() as u64,
        golden["imu_packets"].as_u64().unwrap()
    );
    for (p, g) in packets.iter().zip(want) {
        let pkt = ImuPacket::new_checked(p, fmt).unwrap();
        let samples: Vec<ImuSample> = pkt.samples().collect();
        let ts = g["timestamp"].as_array().unwrap();
        assert_eq!(samples.len(), ts.len(), "{stem}");
        for (k, s) in samples.iter().enumerate() {
            assert_eq!(s.timestamp_ns, ts[k].as_u64().unwrap(), "{stem}");
            assert_eq!(
                u64::from(s.measurement_id),
                g["measurement_id"][k].as_u64().unwrap()
            );
            assert_eq!(s.valid, g["status"][k].as_u64().unwrap() & 1 == 1);
            for i in 0..3 {
                let a = g["accel_mps2"][k][i].as_f64().unwrap();
                let w = g["gyro_radps"][k][i].as_f64().unwrap();
                assert!(
                    (s.accel_mps2[i] - a).abs() < 1e-5,
                    "{stem} accel {} vs {a}",
                    s.accel_mps2[i]
                );
                assert!(
                    (s.gyro_radps[i] - w).abs() < 1e-6,
                    "{stem} gyro {} vs {w}",
                    s.gyro_radps[i]
                );
            }
        }
        if fmt.profile == ImuProfile::Legacy {
            assert_eq!(pkt.sys_timestamp(), g["sys_ts"].as_u64().unwrap());
            assert_eq!(
                samples[0].accel_timestamp_ns,
                g["accel_ts"].as_u64().unwrap()
            );
            assert_eq!(samples[0].gyro_timestamp_ns, g["gyro_ts"].as_u64().unwrap());
            assert_eq!(pkt.crc(), CrcStatus::Absent);
        } else {
            assert_eq!(
                pkt.crc(),
                CrcStatus::Valid,
                "{stem}: FW 3.2 IMU packets carry a CRC"
            );
            let h = pkt.header_repr().unwrap();
            assert_eq!(h.prod_sn, 122247000785);
            assert_eq!(h.init_id, 15079160);
        }
    }
    Some(())
}

#[test]
fn legacy_imu_matches_goldens() {
    for (stem, meta) in [
        ("OS-1-64_1024x10_fw20", "OS-1-64_sensor_config_reduced.json"),
        (
            "OS-0-128-U1_v2.3.0_1024x10",
            "OS-0-128-U1_v2.3.0_1024x10.json",
        ),
    ] {
        let Some(meta) = common::shared(meta) else {
            return;
        };
        let info = SensorInfo::from_json(&common::read_text(&meta)).unwrap();
        let fmt = ImuFormat::from(&info);
        assert_eq!(fmt.packet_size(), 48);
        if check(stem, fmt).is_none() {
            return;
        }
    }
}

#[test]
fn accel32_gyro32_nmea_matches_golden() {
    // Its metadata names a lidar profile this crate does not decode (ZONE16, lidar off), so
    // the IMU format is stated directly: 8 measurements per packet as in imu_data_format.
    let fmt = ImuFormat::new(ImuProfile::Accel32Gyro32Nmea, 8);
    assert_eq!(fmt.packet_size(), 452);
    check("imu_zm_no_lidar", fmt);
}

fn sample(k: u16) -> ImuSample {
    let t = 1_000_000 + u64::from(k) * 1_562_500;
    ImuSample {
        timestamp_ns: t,
        accel_timestamp_ns: t - 200_000,
        gyro_timestamp_ns: t,
        measurement_id: 31 + 32 * k,
        valid: k != 2,
        accel_mps2: [0.1 * f64::from(k), -0.25, 9.80665],
        gyro_radps: [0.01, -0.02 * f64::from(k), 0.5],
    }
}

#[test]
fn emit_then_parse_both_profiles() {
    let header = HeaderRepr {
        frame_id: 77,
        init_id: 0x123456,
        prod_sn: 992101000280,
        ..Default::default()
    };
    let fmt = ImuFormat::new(ImuProfile::Accel32Gyro32Nmea, 4);
    let samples: Vec<ImuSample> = (0..4).map(sample).collect();
    let mut buf = vec![0u8; fmt.packet_size()];
    fmt.emit(&header, 42, &samples, &mut buf).unwrap();
    let p = ImuPacket::new_checked(&buf, fmt).unwrap();
    assert_eq!(p.crc(), CrcStatus::Valid);
    assert_eq!(p.header_repr().unwrap().frame_id, 77);
    assert_eq!(p.sys_timestamp(), 42);
    for (got, want) in p.samples().zip(&samples) {
        assert_eq!(got.timestamp_ns, want.timestamp_ns);
        assert_eq!(got.measurement_id, want.measurement_id);
        assert_eq!(got.valid, want.valid);
        for i in 0..3 {
            assert!((got.accel_mps2[i] - want.accel_mps2[i]).abs() < 1e-6);
            assert!((got.gyro_radps[i] - want.gyro_radps[i]).abs() < 1e-6);
        }
    }
    buf[200] ^= 1;
    assert!(matches!(
        ImuPacket::new_checked(&buf, fmt).unwrap().crc(),
        CrcStatus::Invalid { .. }
    ));

    let legacy = ImuFormat::new(ImuProfile::Legacy, 0);
    let mut buf = vec![0u8; 48];
    legacy.emit(&header, 7, &[sample(1)], &mut buf).unwrap();
    let p = ImuPacket::new_checked(&buf, legacy).unwrap();
    let got = p.sample(0).unwrap();
    assert_eq!(p.sys_timestamp(), 7);
    assert_eq!(got.accel_timestamp_ns, sample(1).accel_timestamp_ns);
    assert_eq!(got.timestamp_ns, sample(1).gyro_timestamp_ns);
    assert!((got.accel_mps2[2] - 9.80665).abs() < 1e-5);
    assert!((got.gyro_radps[1] + 0.02).abs() < 1e-6);
    assert!(p.header_repr().is_none());
}

#[test]
fn bad_imu_sizes_and_types() {
    let fmt = ImuFormat::new(ImuProfile::Accel32Gyro32Nmea, 8);
    assert_eq!(
        ImuPacket::new_checked(&[0u8; 48], fmt).unwrap_err(),
        PacketError::Size {
            expected: 452,
            actual: 48
        }
    );
    let mut buf = vec![0u8; 452];
    buf[0] = 1; // a lidar packet type
    assert_eq!(
        ImuPacket::new_checked(&buf, fmt).unwrap_err(),
        PacketError::PacketType {
            expected: 2,
            found: 1
        }
    );
    let legacy = ImuFormat::new(ImuProfile::Legacy, 0);
    assert!(ImuPacket::new_checked(&[0u8; 47], legacy).is_err());
    assert!(
        legacy
            .emit(&HeaderRepr::default(), 0, &[], &mut [0u8; 48])
            .is_err()
    );
}
