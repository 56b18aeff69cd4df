//! Livox IMU packets (data type 6) as nav IMU records: the real Tele-15 capture's 44 IMU
//! packets through the daemon's `LivoxSource`, each stamped on TAI from its PTP stamp (UTC
//! grandmaster: +37 s) and carrying the reference decode's gyro and accelerometer values.

use serde_json::Value;
use twinfuse::config::{LivoxConfig, LivoxModel, PtpTimescale, SensorConfig};
use twinfuse::ingest::capture::CaptureReader;
use twinfuse::nav::NavData;
use twinfuse::pipeline::livox_source::LivoxSource;
use twinfuse::time::ClockSource;

const TELE15: &str = "livox/tele15_ptp_type2_imu_first600.pcap";
const TELE15_EXPECTED: &str = "livox/tele15_ptp_type2_imu_first600.expected.jsonl";

fn source(forward: bool) -> LivoxSource {
    let mut s = SensorConfig::livox("tele15", LivoxConfig::new(LivoxModel::Tele15));
    s.ptp_timescale = PtpTimescale::Utc;
    let SensorConfig { livox: Some(l), .. } = s.clone() else {
        panic!("not a Livox sensor config");
    };
    let mut src = LivoxSource::new(0, &s, &l, 1, 1_000_000);
    if forward {
        src.forward_imu();
    }
    src
}

fn run(src: &mut LivoxSource, pcap: &std::path::Path) -> Vec<twinfuse::nav::NavRecord> {
    let mut reader = CaptureReader::open(pcap).unwrap();
    let mut records = Vec::new();
    while let Some(d) = reader.next_datagram() {
        let d = d.unwrap();
        let origin = reader.origin().cloned().unwrap();
        if let Some(ch) = src.claims(&d) {
            src.handle(ch, &d, &origin);
        }
        records.extend(src.take_imu_records());
    }
    records
}

#[test]
fn tele15_imu_packets_become_stamped_nav_records() {
    let (Some(pcap), Some(exp)) = (
        twinfuse_testdata::shared_data(TELE15),
        twinfuse_testdata::shared_data(TELE15_EXPECTED),
    ) else {
        return;
    };
    let text = std::fs::read_to_string(exp).unwrap();
    let expected: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|o| o["kind"] == "sdk1_data" && o["data_type"] == 6)
        .collect();
    assert_eq!(expected.len(), 44);
    let mut src = source(true);
    let records = run(&mut src, &pcap);
    assert_eq!(records.len(), 44);
    for (r, e) in records.iter().zip(&expected) {
        assert_eq!(&*r.device, "tele15");
        let ns = e["timestamp_ns"].as_i64().unwrap();
        assert_eq!(r.stamp.t.ns(), ns + 37_000_000_000);
        assert_eq!(r.stamp.source, ClockSource::Ptp);
        let NavData::Imu(imu) = &r.data else {
            panic!("not an IMU record: {:?}", r.data);
        };
        let v: Vec<f64> = e["imu"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let gyro = imu.gyro_radps.unwrap();
        let acc = imu.acc_mps2.unwrap();
        for k in 0..3 {
            assert_eq!(gyro[k], v[k], "gyro {k}");
            assert!((acc[k] - v[3 + k] * 9.806_65).abs() < 1e-5, "acc {k}");
        }
        // A Tele-15 at rest: about 1 g.
        let g = acc.iter().map(|a| a * a).sum::<f64>().sqrt();
        assert!((9.6..10.0).contains(&g), "{g}");
    }
    assert!(records.windows(2).all(|w| w[0].stamp.t < w[1].stamp.t));
    let report = src.report();
    assert_eq!((report.imu_records, report.imu_unplaced), (44, 0));
}

#[test]
fn without_forwarding_imu_records_are_counted_not_kept() {
    let Some(pcap) = twinfuse_testdata::shared_data(TELE15) else {
        return;
    };
    let mut src = source(false);
    let mut reader = CaptureReader::open(&pcap).unwrap();
    while let Some(d) = reader.next_datagram() {
        let d = d.unwrap();
        let origin = reader.origin().cloned().unwrap();
        if let Some(ch) = src.claims(&d) {
            src.handle(ch, &d, &origin);
        }
    }
    assert_eq!(src.report().imu_records, 44);
    assert_eq!(src.take_imu_records().count(), 0);
}

/// Through the daemon's replay: the processor forwards every placed IMU record to its nav
/// observers (and nav sinks) as the packets arrive.
#[test]
fn replayed_tele15_imu_records_reach_the_nav_stream() {
    use std::sync::{Arc, Mutex};
    use twinfuse::config::Config;
    use twinfuse::pipeline::{ReplayOptions, build_processor, replay};

    let Some(pcap) = twinfuse_testdata::shared_data(TELE15) else {
        return;
    };
    let mut s = SensorConfig::livox("tele15", LivoxConfig::new(LivoxModel::Tele15));
    s.ptp_timescale = PtpTimescale::Utc;
    let mut cfg = Config::parse("", "imu.toml".as_ref(), "".as_ref()).unwrap();
    cfg.sensors = vec![s];
    let mut p = build_processor(&cfg, &[]).unwrap();
    let got = Arc::new(Mutex::new(Vec::new()));
    let g = got.clone();
    p.on_nav(move |r| g.lock().unwrap().push(r.clone()));
    let opts = ReplayOptions {
        speed: None,
        progress: false,
        queue_capacity: 64,
    };
    let report = replay(p, &[pcap], 100.0, &opts);
    assert!(report.errors.is_empty());
    let records = got.lock().unwrap();
    assert_eq!(records.len(), 44);
    assert!(records.iter().all(|r| matches!(r.data, NavData::Imu(_))
        && r.stamp.source == ClockSource::Ptp
        && &*r.device == "tele15"));
    assert!(records.windows(2).all(|w| w[0].stamp.t < w[1].stamp.t));
    assert_eq!(report.summary.livox[0].imu_records, 44);
}
