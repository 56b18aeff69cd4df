//! Every real Ouster capture with a golden decode, through the daemon's replay path
//! (capture reader, IP reassembly, routing, driver, clock, destagger): frame ids, valid
//! columns, column timestamps and range sums exactly, every sampled pixel's XYZ within 0.5 mm.

mod common;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use serde_json::Value;
use twinfuse::pipeline::inspect::config_for_metadata;
use twinfuse::pipeline::{ReplayOptions, build_processor, load_sensors, replay};
use twinfuse::scan::Scan;

/// (pcap, metadata) of every capture that has a lidar golden.
const CASES: &[(&str, &str)] = &[
    ("OS-1-32-G_v2.1.1_1024x10", "OS-1-32-G_v2.1.1_1024x10.json"),
    (
        "OS-2-32-U0_v2.0.0_1024x10",
        "OS-2-32-U0_v2.0.0_1024x10.json",
    ),
    ("OS-1-64_1024x10_fw20", "OS-1-64_sensor_config_reduced.json"),
    (
        "OS-2-128-U1_v2.3.0_1024x10",
        "OS-2-128-U1_v2.3.0_1024x10.json",
    ),
    (
        "OS-0-32-U1_v2.2.0_1024x10",
        "OS-0-32-U1_v2.2.0_1024x10.json",
    ),
    (
        "OS-0-128-U1_v2.3.0_1024x10",
        "OS-0-128-U1_v2.3.0_1024x10.json",
    ),
    ("crc_test", "crc_test.json"),
    (
        "OS-1-128_767798045_1024x10_20230712_120049",
        "OS-1-128_767798045_1024x10_20230712_120049.json",
    ),
    ("shot_limiting_test", "shot_limiting_test.json"),
    ("windowed_frame1", "windowed_frame1_0.json"),
    ("windowed_frame2", "windowed_frame2_0.json"),
    ("duplicate_id", "duplicate_id.json"),
    (
        "derived_OS-1-32-G_v2.1.1_1024x10_mtu1500_fragmented",
        "OS-1-32-G_v2.1.1_1024x10.json",
    ),
];

struct Decoded {
    scans: Vec<Scan>,
    log: Vec<twinfuse::pipeline::ScanSummary>,
}

fn decode(pcap: &Path, meta: &Path) -> Decoded {
    let cfg = config_for_metadata(&[meta.to_owned()]);
    let setups = load_sensors(&cfg, false).expect("metadata loads");
    let mut p = build_processor(&cfg, &setups).expect("processor builds");
    p.keep_scan_log();
    let scans = Arc::new(Mutex::new(Vec::new()));
    let sink = scans.clone();
    p.on_scan(move |s| sink.lock().unwrap().push(s.clone()));
    let opts = ReplayOptions {
        speed: None,
        progress: false,
        queue_capacity: 64,
    };
    let report = replay(p, &[pcap.to_owned()], 100.0, &opts);
    assert!(report.errors.is_empty(), "{:?}", report.errors);
    let log = report.summary.scan_log;
    let scans = std::mem::take(&mut *scans.lock().unwrap());
    Decoded { scans, log }
}

fn u64_of(v: &Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or_else(|| panic!("golden key {k}"))
}

#[test]
fn every_golden_capture_decodes_exactly_through_replay() {
    let Some(dir) = common::shared_data("ouster") else {
        return;
    };
    for (stem, meta) in CASES {
        let pcap: PathBuf = dir.join(format!("{stem}.pcap"));
        let golden: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("golden/{stem}.golden.json"))).unwrap(),
        )
        .unwrap();
        let d = decode(&pcap, &dir.join(meta));
        let frames = golden["frames"].as_array().unwrap();
        assert_eq!(d.log.len(), frames.len(), "{stem}: frame count");
        for ((g, s), scan) in frames.iter().zip(&d.log).zip(&d.scans) {
            let id = u64_of(g, "frame_id");
            assert_eq!(u64::from(s.frame_id), id, "{stem}");
            assert_eq!(
                s.valid_columns as u64,
                u64_of(g, "valid_columns"),
                "{stem} {id}"
            );
            assert_eq!(
                s.telemetry.first_column_ts,
                u64_of(g, "ts_first"),
                "{stem} {id}"
            );
            assert_eq!(
                s.telemetry.last_column_ts,
                u64_of(g, "ts_last"),
                "{stem} {id}"
            );
            assert_eq!(
                s.telemetry.column_ts_sum,
                u64_of(g, "ts_sum_valid"),
                "{stem} {id}"
            );
            assert_eq!(s.range_sum_mm, u64_of(g, "range_sum"), "{stem} {id}");
            assert_eq!(s.range_nonzero, u64_of(g, "range_nonzero"), "{stem} {id}");
            for px in g["samples"].as_array().unwrap() {
                let row = u64_of(px, "row") as usize;
                let col = u64_of(px, "col_destaggered") as usize;
                let i = row * scan.width + col;
                assert_eq!(
                    u64::from(scan.range_mm[i]),
                    u64_of(px, "range_mm"),
                    "{stem}"
                );
                for (axis, v) in [("x", scan.x[i]), ("y", scan.y[i]), ("z", scan.z[i])] {
                    let want = px[axis].as_f64().unwrap();
                    let err = (f64::from(v) - want).abs();
                    assert!(
                        err < 5e-4,
                        "{stem} frame {id} ({row},{col}) {axis}: {v} vs {want}"
                    );
                }
            }
        }
    }
}

#[test]
fn fragmented_capture_gives_the_same_scans_as_the_original() {
    let Some(dir) = common::shared_data("ouster") else {
        return;
    };
    let meta = dir.join("OS-1-32-G_v2.1.1_1024x10.json");
    let a = decode(&dir.join("OS-1-32-G_v2.1.1_1024x10.pcap"), &meta);
    let b = decode(
        &dir.join("derived_OS-1-32-G_v2.1.1_1024x10_mtu1500_fragmented.pcap"),
        &meta,
    );
    assert_eq!(a.scans.len(), b.scans.len());
    for (x, y) in a.scans.iter().zip(&b.scans) {
        assert_eq!(x.range_mm, y.range_mm);
        assert_eq!(x.reflectivity, y.reflectivity);
        assert_eq!(x.t_rel_ns, y.t_rel_ns);
        assert_eq!(x.x.len(), y.x.len());
        assert!(
            x.x.iter()
                .zip(&y.x)
                .all(|(p, q)| p.to_bits() == q.to_bits())
        );
    }
}

#[test]
fn two_sensors_on_one_port_are_told_apart() {
    let Some(dir) = common::shared_data("ouster") else {
        return;
    };
    for stem in ["same_ports", "same_ports_nonlegacy", "same_ports_legacy"] {
        let cfg = config_for_metadata(&[
            dir.join(format!("{stem}.1.json")),
            dir.join(format!("{stem}.2.json")),
        ]);
        let setups = load_sensors(&cfg, false).unwrap();
        let report = twinfuse::pipeline::inspect::inspect(
            &cfg,
            &setups,
            &[dir.join(format!("{stem}.pcap"))],
        )
        .unwrap();
        for s in &report.sensors {
            assert_eq!(s.lidar_packets, 1, "{stem} {}", s.name);
            assert_eq!(s.size_errors + s.id_mismatch, 0, "{stem} {}", s.name);
            assert_eq!(s.frames.len(), 1, "{stem} {}", s.name);
        }
        assert_ne!(report.sensors[0].frames[0].frame_id, u32::MAX);
    }
}

#[test]
fn thermal_and_shot_limiting_state_reaches_the_report() {
    let Some(dir) = common::shared_data("ouster") else {
        return;
    };
    let d = decode(
        &dir.join("shot_limiting_test.pcap"),
        &dir.join("shot_limiting_test.json"),
    );
    let t = d.log[0].telemetry;
    assert_eq!(
        (
            t.countdown_thermal_shutdown,
            t.thermal_shutdown,
            t.shot_limiting,
            t.alert_flags
        ),
        (5, 1, 1, 0x98)
    );
}
