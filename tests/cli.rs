//! The command line on a capture the simulator writes: `inspect --json` against its contract
//! in docs/INSPECT.md (every key, its JSON type, and values against the simulation's truth),
//! `replay` into PCD/NPY/PNG files, and `check-config` on the config that replay used.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;
use twinfuse_ouster::{PacketFormat, SensorInfo};
use twinfuse_sim::config::SensorConfig as SimSensor;
use twinfuse_sim::{SimConfig, Truth};

use common::{sim, write_capture};

fn twinfuse(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_twinfuse"))
        .args(args.iter().map(|a| a.as_ref()))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    out
}

fn inspect_json(pcap: &Path, metas: &[PathBuf]) -> (Output, Value) {
    let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"inspect", &pcap, &"--json"];
    for m in metas {
        args.push(&"--metadata");
        args.push(m);
    }
    let out = twinfuse(&args);
    let json = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "inspect --json printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out, json)
}

// ---- the documented layout ----

/// JSON types as docs/INSPECT.md writes them.
#[derive(Clone, Copy, Debug)]
enum Ty {
    Str,
    U8,
    U16,
    U32,
    /// `u64` and `usize`.
    U64,
    I64,
    /// `f64|null`.
    NumOrNull,
    /// `"ptp" | "gnss" | "pps" | "host" | "free_running"`.
    ClockSource,
    /// One of the clock fault flags' names.
    ClockFlag,
    /// `"ptp" | "pps" | "ntp" | "unsynchronised" | "configured"`.
    HostSync,
    /// `{"<bytes>": count}`.
    Sizes,
    /// `{"<name>": count}`.
    Counts,
    /// `str|null`.
    StrOrNull,
    Obj(&'static [(&'static str, Ty)]),
    Arr(&'static Ty),
}

const CLOCK_SOURCES: [&str; 5] = ["ptp", "gnss", "pps", "host", "free_running"];
const CLOCK_FLAGS: [&str; 5] = ["step", "suspect", "converging", "sync_lost", "host_unsync"];
const HOST_SYNCS: [&str; 5] = ["ptp", "pps", "ntp", "unsynchronised", "configured"];

const ERROR: &[(&str, Ty)] = &[("file", Ty::Str), ("offset", Ty::U64), ("message", Ty::Str)];

const CAPTURE: &[(&str, Ty)] = &[
    ("file", Ty::Str),
    ("records", Ty::U64),
    ("datagrams", Ty::U64),
    ("malformed", Ty::U64),
    ("not_udp", Ty::U64),
    ("snapped", Ty::U64),
    ("unsupported_link", Ty::U64),
    ("fragments", Ty::U64),
    ("reassembled", Ty::U64),
    ("reassembly_timed_out", Ty::U64),
    ("reassembly_evicted", Ty::U64),
    ("errors", Ty::Arr(&Ty::Obj(ERROR))),
];

const STREAM: &[(&str, Ty)] = &[
    ("dst_port", Ty::U16),
    ("src_ip", Ty::Str),
    ("datagrams", Ty::U64),
    ("bytes", Ty::U64),
    ("sizes", Ty::Sizes),
];

const FRAME: &[(&str, Ty)] = &[
    ("sensor", Ty::Str),
    ("frame_id", Ty::U32),
    ("valid_columns", Ty::U64),
    ("missing_packets", Ty::U32),
    ("range_sum_mm", Ty::U64),
    ("range_nonzero", Ty::U64),
    ("first_column_ts", Ty::U64),
    ("last_column_ts", Ty::U64),
    ("column_ts_sum", Ty::U64),
    ("alert_flags", Ty::U8),
    ("countdown_thermal_shutdown", Ty::U8),
    ("countdown_shot_limiting", Ty::U8),
    ("thermal_shutdown", Ty::U8),
    ("shot_limiting", Ty::U8),
    ("stamp_tai_ns", Ty::I64),
    ("stamp_sigma_ns", Ty::I64),
    ("clock_source", Ty::ClockSource),
    ("clock_flags", Ty::Arr(&Ty::ClockFlag)),
];

const CLOCK: &[(&str, Ty)] = &[
    ("source", Ty::Str),
    ("offset_ns", Ty::NumOrNull),
    ("skew_ppm", Ty::NumOrNull),
    ("sigma_ns", Ty::NumOrNull),
    ("host_offset_ns", Ty::NumOrNull),
    ("host_skew_ppm", Ty::NumOrNull),
    ("host_fit_sigma_ns", Ty::NumOrNull),
    ("host_sync", Ty::HostSync),
    ("host_sigma_ns", Ty::I64),
    ("steps", Ty::U64),
    ("suspects", Ty::U64),
    ("sync_losses", Ty::U64),
];

const SENSOR: &[(&str, Ty)] = &[
    ("name", Ty::Str),
    ("prod_line", Ty::Str),
    ("prod_sn", Ty::U64),
    ("fw_rev", Ty::Str),
    ("lidar_profile", Ty::Str),
    ("imu_profile", Ty::Str),
    ("timestamp_mode", Ty::Str),
    ("lidar_port", Ty::U16),
    ("imu_port", Ty::U16),
    ("columns_per_frame", Ty::U64),
    ("pixels_per_column", Ty::U64),
    ("fps", Ty::U32),
    ("lidar_packet_size", Ty::U64),
    ("lidar_packets", Ty::U64),
    ("imu_packets", Ty::U64),
    ("imu_errors", Ty::U64),
    ("crc_errors", Ty::U64),
    ("size_errors", Ty::U64),
    ("type_errors", Ty::U64),
    ("column_errors", Ty::U64),
    ("id_mismatch", Ty::U64),
    ("restarts", Ty::U64),
    ("frame_id_wraps", Ty::U64),
    ("missing_packets", Ty::U64),
    ("late_dropped", Ty::U64),
    ("duplicates_dropped", Ty::U64),
    ("frames", Ty::Arr(&Ty::Obj(FRAME))),
    ("clock", Ty::Obj(CLOCK)),
];

const LIVOX_DECODE: &[(&str, Ty)] = &[
    ("packets", Ty::U64),
    ("returns", Ty::U64),
    ("empty_returns", Ty::U64),
    ("imu_samples", Ty::U64),
    ("by_data_type", Ty::Arr(&Ty::U64)),
    ("by_timestamp_type", Ty::Arr(&Ty::U64)),
    ("unknown_timestamp_type", Ty::U64),
    ("short_packets", Ty::U64),
    ("truncated", Ty::U64),
    ("version_errors", Ty::U64),
    ("unknown_data_type", Ty::U64),
    ("partial_sample", Ty::U64),
    ("sample_count_errors", Ty::U64),
    ("utc_timestamp_errors", Ty::U64),
    ("wrong_kind", Ty::U64),
    ("errors_total", Ty::U64),
];

const LIVOX_SUMS: &[(&str, Ty)] = &[
    ("sum_x_mm", Ty::NumOrNull),
    ("sum_y_mm", Ty::NumOrNull),
    ("sum_z_mm", Ty::NumOrNull),
    ("sum_reflectivity", Ty::U64),
    ("tags", Ty::Sizes),
    ("status_codes", Ty::Sizes),
    ("first_stamp_ns", Ty::NumOrNull),
    ("last_stamp_ns", Ty::NumOrNull),
    ("imu_gyro_sum", Ty::Arr(&Ty::NumOrNull)),
    ("imu_acc_sum", Ty::Arr(&Ty::NumOrNull)),
];

const LIVOX_PORTS: &[(&str, Ty)] = &[
    ("data", Ty::U16),
    ("imu", Ty::U16),
    ("cmd", Ty::U16),
    ("broadcast", Ty::U16),
];

const LIVOX_FRAME_STATS: &[(&str, Ty)] = &[
    ("frames", Ty::U64),
    ("points", Ty::U64),
    ("empty_returns", Ty::U64),
    ("late_points", Ty::U64),
];

const LIVOX_CONTROL: &[(&str, Ty)] = &[
    ("frames", Ty::U64),
    ("errors", Ty::U64),
    ("messages", Ty::Counts),
    ("broadcast_codes", Ty::Arr(&Ty::Str)),
];

const LIVOX_ERROR: &[(&str, Ty)] = &[
    ("origin", Ty::Str),
    ("offset", Ty::U64),
    ("message", Ty::Str),
];

const LIVOX: &[(&str, Ty)] = &[
    ("name", Ty::Str),
    ("model", Ty::Str),
    ("ports", Ty::Obj(LIVOX_PORTS)),
    ("ip", Ty::StrOrNull),
    ("datagrams", Ty::U64),
    ("decode", Ty::Obj(LIVOX_DECODE)),
    ("sums", Ty::Obj(LIVOX_SUMS)),
    ("interval_estimate_ps", Ty::NumOrNull),
    ("unplaced_packets", Ty::U64),
    ("frames", Ty::Obj(LIVOX_FRAME_STATS)),
    ("control", Ty::Obj(LIVOX_CONTROL)),
    ("errors", Ty::Arr(&Ty::Obj(LIVOX_ERROR))),
    ("clock", Ty::Str),
    ("clock_model", Ty::Obj(CLOCK)),
];

const LIVOX_FRAME: &[(&str, Ty)] = &[
    ("sensor", Ty::Str),
    ("seq", Ty::U64),
    ("points", Ty::U64),
    ("stamp_tai_ns", Ty::I64),
    ("stamp_sigma_ns", Ty::I64),
    ("clock_source", Ty::ClockSource),
    ("first_sensor_ns", Ty::U64),
    ("last_sensor_ns", Ty::U64),
];

const REPORT: Ty = Ty::Obj(&[
    ("schema", Ty::U32),
    ("captures", Ty::Arr(&Ty::Obj(CAPTURE))),
    ("streams", Ty::Arr(&Ty::Obj(STREAM))),
    ("sensors", Ty::Arr(&Ty::Obj(SENSOR))),
    ("unrouted_datagrams", Ty::U64),
    ("livox", Ty::Arr(&Ty::Obj(LIVOX))),
    ("livox_frames", Ty::Arr(&Ty::Obj(LIVOX_FRAME))),
]);

fn fits(v: &Value, max: u64) -> bool {
    v.as_u64().is_some_and(|n| n <= max)
}

/// Checks `v` against `ty`: every documented key present with its type, and no other key.
fn check_type(v: &Value, ty: Ty, path: &str) {
    let ok = match ty {
        Ty::Str => v.is_string(),
        Ty::U8 => fits(v, u8::MAX.into()),
        Ty::U16 => fits(v, u16::MAX.into()),
        Ty::U32 => fits(v, u32::MAX.into()),
        Ty::U64 => v.is_u64(),
        Ty::I64 => v.is_i64(),
        Ty::NumOrNull => v.is_number() || v.is_null(),
        Ty::ClockSource => v.as_str().is_some_and(|s| CLOCK_SOURCES.contains(&s)),
        Ty::ClockFlag => v.as_str().is_some_and(|s| CLOCK_FLAGS.contains(&s)),
        Ty::HostSync => v.as_str().is_some_and(|s| HOST_SYNCS.contains(&s)),
        Ty::Counts => v.as_object().is_some_and(|m| m.values().all(Value::is_u64)),
        Ty::StrOrNull => v.is_string() || v.is_null(),
        Ty::Sizes => v.as_object().is_some_and(|m| {
            m.iter()
                .all(|(k, n)| k.parse::<usize>().is_ok() && n.is_u64())
        }),
        Ty::Obj(fields) => {
            let obj = v
                .as_object()
                .unwrap_or_else(|| panic!("{path}: not an object: {v}"));
            let documented: BTreeSet<&str> = fields.iter().map(|(k, _)| *k).collect();
            let present: BTreeSet<&str> = obj.keys().map(String::as_str).collect();
            let missing: Vec<_> = documented.difference(&present).collect();
            let extra: Vec<_> = present.difference(&documented).collect();
            assert!(
                missing.is_empty(),
                "{path}: documented keys missing: {missing:?}"
            );
            assert!(extra.is_empty(), "{path}: undocumented keys: {extra:?}");
            for (k, t) in fields {
                check_type(&obj[*k], *t, &format!("{path}.{k}"));
            }
            true
        }
        Ty::Arr(item) => {
            let items = v
                .as_array()
                .unwrap_or_else(|| panic!("{path}: not an array: {v}"));
            for (i, x) in items.iter().enumerate() {
                check_type(x, *item, &format!("{path}[{i}]"));
            }
            true
        }
    };
    assert!(ok, "{path}: expected {ty:?}, found {v}");
}

fn all_keys(ty: Ty, out: &mut BTreeSet<&'static str>) {
    match ty {
        Ty::Obj(fields) => {
            for (k, t) in fields {
                out.insert(k);
                all_keys(*t, out);
            }
        }
        Ty::Arr(item) => all_keys(*item, out),
        _ => {}
    }
}

/// The `"key":` names in the layout block of docs/INSPECT.md.
fn documented_keys() -> BTreeSet<String> {
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/INSPECT.md")).unwrap();
    let block = doc
        .split("```text")
        .nth(1)
        .and_then(|rest| rest.split("```").next())
        .expect("docs/INSPECT.md has a ```text layout block");
    let mut keys = BTreeSet::new();
    let mut rest = block;
    while let Some(start) = rest.find('"') {
        let after = &rest[start + 1..];
        let Some(end) = after.find('"') else { break };
        let (name, tail) = (&after[..end], &after[end + 1..]);
        if tail.trim_start().starts_with(':') && !name.starts_with('<') {
            keys.insert(name.to_owned());
        }
        rest = tail;
    }
    keys
}

#[test]
fn the_test_layout_is_the_documented_one() {
    let mut ours = BTreeSet::new();
    all_keys(REPORT, &mut ours);
    let ours: BTreeSet<String> = ours.into_iter().map(str::to_owned).collect();
    assert_eq!(ours, documented_keys());
}

// ---- inspect --json on the simulated capture ----

fn u64_at(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("`{key}` is not a u64 in {v}"))
}

fn i64_at(v: &Value, key: &str) -> i64 {
    v[key]
        .as_i64()
        .unwrap_or_else(|| panic!("`{key}` is not an i64 in {v}"))
}

#[test]
fn inspect_json_keeps_its_contract_on_a_simulated_capture() {
    let dir = tempfile::tempdir().unwrap();
    let (pcap, metas) = write_capture(dir.path(), "demo.pcap", &sim().pcap);
    let (out, r) = inspect_json(&pcap, &metas);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    check_type(&r, REPORT, "$");

    let truth = &sim().truth;
    let rig = SimConfig::dual_os1_32_demo();
    let total: u64 = truth.sensors.iter().map(|s| s.packets_sent).sum();
    assert_eq!(u64_at(&r, "schema"), 1);
    assert_eq!(u64_at(&r, "unrouted_datagrams"), 0);

    let captures = r["captures"].as_array().unwrap();
    assert_eq!(captures.len(), 1);
    let c = &captures[0];
    assert_eq!(c["file"], pcap.display().to_string());
    assert_eq!(
        (u64_at(c, "records"), u64_at(c, "datagrams")),
        (total, total)
    );
    for k in [
        "malformed",
        "not_udp",
        "snapped",
        "unsupported_link",
        "fragments",
    ] {
        assert_eq!(u64_at(c, k), 0, "{k}");
    }
    assert!(c["errors"].as_array().unwrap().is_empty());

    let streams = r["streams"].as_array().unwrap();
    let sensors = r["sensors"].as_array().unwrap();
    assert_eq!(streams.len(), truth.sensors.len());
    assert_eq!(sensors.len(), truth.sensors.len());
    for (i, ((t, sec), meta)) in truth.sensors.iter().zip(sensors).zip(&metas).enumerate() {
        let SimSensor::Ouster(cfg) = &rig.sensors[i];
        let info = SensorInfo::from_json(&sim().metadata[i].1).unwrap();
        let size = PacketFormat::new(&info).unwrap().lidar_packet_size() as u64;
        let cpp = info.format.columns_per_packet as u64;
        let name = meta.file_stem().unwrap().to_str().unwrap();

        let st = streams
            .iter()
            .find(|s| u64_at(s, "dst_port") == u64::from(t.udp_port))
            .unwrap_or_else(|| panic!("no stream to port {}", t.udp_port));
        let ip = t.source_ip.map(|b| b.to_string()).join(".");
        assert_eq!(st["src_ip"], ip);
        assert_eq!(u64_at(st, "datagrams"), t.packets_sent);
        assert_eq!(u64_at(st, "bytes"), t.packets_sent * size);
        assert_eq!(
            st["sizes"],
            serde_json::json!({ size.to_string(): t.packets_sent })
        );

        assert_eq!(sec["name"], name);
        assert_eq!(sec["prod_line"], cfg.prod_line.as_str());
        assert_eq!(u64_at(sec, "prod_sn"), cfg.prod_sn);
        assert_eq!(sec["fw_rev"], cfg.fw_rev.as_str());
        assert_eq!(sec["lidar_profile"], cfg.profile.as_str());
        assert_eq!(sec["imu_profile"], "LEGACY");
        assert_eq!(
            sec["timestamp_mode"],
            serde_json::to_value(t.clock.mode).unwrap()
        );
        assert_eq!(u64_at(sec, "lidar_port"), u64::from(t.udp_port));
        assert_eq!(u64_at(sec, "imu_port"), u64::from(cfg.udp_port_imu));
        assert_eq!(
            u64_at(sec, "columns_per_frame"),
            u64::from(t.columns_per_frame)
        );
        assert_eq!(u64_at(sec, "pixels_per_column"), cfg.beams as u64);
        assert_eq!(u64_at(sec, "fps") as f64, t.fps);
        assert_eq!(u64_at(sec, "lidar_packet_size"), size);
        assert_eq!(u64_at(sec, "lidar_packets"), t.packets_sent);
        // The simulator sends no IMU packets.
        assert_eq!(u64_at(sec, "imu_packets"), 0);
        for k in [
            "imu_errors",
            "crc_errors",
            "size_errors",
            "type_errors",
            "column_errors",
            "id_mismatch",
            "restarts",
            "late_dropped",
            "duplicates_dropped",
        ] {
            assert_eq!(u64_at(sec, k), 0, "{name}: {k}");
        }
        let missing: u32 = t
            .frames
            .iter()
            .map(|f| f.packets_expected - f.packets_sent)
            .sum();
        assert_eq!(u64_at(sec, "missing_packets"), u64::from(missing));
        let wraps = t
            .frames
            .windows(2)
            .filter(|w| w[1].frame_id < w[0].frame_id);
        assert_eq!(u64_at(sec, "frame_id_wraps"), wraps.count() as u64);

        check_frames(sec, t, truth, cpp, name);
        check_clock(&sec["clock"], t, truth);
    }
}

/// Each frame against the truth: ids, columns, raw times, stamps on TAI.
fn check_frames(
    sec: &Value,
    t: &twinfuse_sim::truth::SensorTruth,
    truth: &Truth,
    cpp: u64,
    name: &str,
) {
    let frames = sec["frames"].as_array().unwrap();
    let ids: Vec<u64> = frames.iter().map(|f| u64_at(f, "frame_id")).collect();
    let true_ids: Vec<u64> = t.frames.iter().map(|f| u64::from(f.frame_id)).collect();
    assert_eq!(ids, true_ids, "{name}: frame ids");
    let ptp = serde_json::to_value(t.clock.mode).unwrap() == "TIME_FROM_PTP_1588";
    let period_ns = (1e9 / t.fps) as u64;
    let mut full = 0;
    for (f, tf) in frames.iter().zip(&t.frames) {
        let id = tf.frame_id;
        assert_eq!(f["sensor"], name);
        assert_eq!(
            u64_at(f, "valid_columns"),
            u64::from(tf.packets_sent) * cpp,
            "{id}"
        );
        assert_eq!(
            u64_at(f, "missing_packets"),
            u64::from(tf.packets_expected - tf.packets_sent),
            "{id}"
        );
        assert_eq!(f["clock_source"], if ptp { "ptp" } else { "free_running" });
        // 0.3 s of free-running clock: offset only, its stamps say so; PTP: no fault.
        let flags = if ptp {
            serde_json::json!([])
        } else {
            serde_json::json!(["converging"])
        };
        assert_eq!(f["clock_flags"], flags, "{id}");
        let (first, last) = (u64_at(f, "first_column_ts"), u64_at(f, "last_column_ts"));
        assert!(
            first < last && last - first < period_ns,
            "{id}: {first}..{last}"
        );
        assert!(u64_at(f, "range_nonzero") > 0 && u64_at(f, "range_sum_mm") > 0);
        assert!(i64_at(f, "stamp_sigma_ns") > 0);
        // The simulator raises no alert and no thermal or shot limiting.
        for k in ["alert_flags", "thermal_shutdown", "shot_limiting"] {
            assert_eq!(u64_at(f, k), 0, "{id}: {k}");
        }
        if tf.packets_sent != tf.packets_expected {
            continue;
        }
        full += 1;
        assert_eq!(u64_at(f, "valid_columns"), u64::from(t.columns_per_frame));
        assert_eq!(
            first, tf.sensor_start_ns,
            "{id}: column 0 carries the start"
        );
        let true_start = truth.start_tai_ns + (tf.true_start_s * 1e9).round() as i64;
        let err = i64_at(f, "stamp_tai_ns") - true_start;
        // PTP: the sensor's own offset (1.5 us); free-running: the mapping through host
        // receive times, which includes the network's delay.
        let tolerance = if ptp { 10_000 } else { 1_000_000 };
        assert!(err.abs() < tolerance, "{id}: stamp off by {err} ns");
    }
    assert!(full >= 5, "{name}: only {full} full frames");
}

fn check_clock(clock: &Value, t: &twinfuse_sim::truth::SensorTruth, truth: &Truth) {
    let ptp = serde_json::to_value(t.clock.mode).unwrap() == "TIME_FROM_PTP_1588";
    // Replay: the capture host's clock is not measured, the configured sigma (100 ms).
    assert_eq!(clock["host_sync"], "configured");
    assert_eq!(clock["host_sigma_ns"], 100_000_000);
    assert_eq!(clock["steps"], 0);
    assert!(clock["host_offset_ns"].is_number());
    if ptp {
        assert_eq!(clock["source"], "PTP (grandmaster on TAI)");
        assert!(clock["offset_ns"].is_null() && clock["skew_ppm"].is_null());
        return;
    }
    assert_eq!(clock["source"], "free-running, mapped to the host clock");
    // Host (TAI) minus sensor time, against the truth at the last full frame's start.
    let f = t
        .frames
        .iter()
        .rev()
        .find(|f| f.packets_sent == f.packets_expected)
        .unwrap();
    let true_host = truth.start_tai_ns as f64 + f.true_start_s * 1e9;
    let true_offset = true_host - f.sensor_start_ns as f64;
    let offset = clock["offset_ns"].as_f64().unwrap();
    assert!(
        (offset - true_offset).abs() < 1e6,
        "{offset} vs {true_offset}"
    );
    assert!(clock["sigma_ns"].as_f64().unwrap() >= 0.0);
    // Documented: no skew estimate below 2 s of sensor time (this capture has 0.3 s).
    assert_eq!(clock["skew_ppm"].as_f64(), Some(0.0));
}

#[test]
fn inspect_json_of_a_cut_capture_exits_1_with_the_error_in_the_report() {
    let bytes = &sim().pcap;
    // Walk the pcap record headers (nanosecond magic, in the byte order the file uses) to
    // the last one.
    let magic: [u8; 4] = bytes[0..4].try_into().unwrap();
    let big = u32::from_be_bytes(magic) == 0xa1b2_3c4d;
    assert!(
        big || u32::from_le_bytes(magic) == 0xa1b2_3c4d,
        "{magic:x?}"
    );
    let u32_at = |i: usize| {
        let b: [u8; 4] = bytes[i..i + 4].try_into().unwrap();
        if big {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        }
    };
    let (mut last, mut next) = (24, 24);
    while next < bytes.len() {
        last = next;
        next += 16 + u32_at(next + 8) as usize;
    }
    assert_eq!(next, bytes.len());
    let dir = tempfile::tempdir().unwrap();
    let (pcap, metas) = write_capture(dir.path(), "cut.pcap", &bytes[..last + 100]);
    let (out, r) = inspect_json(&pcap, &metas);
    assert_eq!(out.status.code(), Some(1));
    check_type(&r, REPORT, "$");
    let errors = r["captures"][0]["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 1);
    assert_eq!(u64_at(&errors[0], "offset"), last as u64);
    assert_eq!(errors[0]["file"], pcap.display().to_string());
    assert!(r["sensors"][0]["frames"].as_array().unwrap().len() >= 5);
}

#[test]
fn inspect_without_metadata_takes_the_json_beside_the_capture() {
    let dir = tempfile::tempdir().unwrap();
    let (pcap, _) = write_capture(dir.path(), "demo.pcap", &sim().pcap);
    let out = twinfuse(&[&"inspect", &pcap, &"--json"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("demo.json"), "{stderr}");

    std::fs::write(dir.path().join("demo.json"), &sim().metadata[0].1).unwrap();
    let (out, r) = inspect_json(&pcap, &[]);
    assert!(out.status.success());
    let sensors = r["sensors"].as_array().unwrap();
    assert_eq!(sensors.len(), 1);
    assert_eq!(sensors[0]["name"], "demo");
    let [left, right] = [&sim().truth.sensors[0], &sim().truth.sensors[1]];
    assert_eq!(u64_at(&sensors[0], "lidar_packets"), left.packets_sent);
    // The right unit has no metadata here: its datagrams are nobody's.
    assert_eq!(u64_at(&r, "unrouted_datagrams"), right.packets_sent);
}

// ---- replay into files, and the config it used ----

fn replay_config(metas: &[PathBuf]) -> String {
    let file = |p: &PathBuf| p.file_name().unwrap().to_str().unwrap().to_owned();
    format!(
        r#"
[daemon]
rate_hz = 100

[[sensor]]
name = "left"
kind = "ouster"
metadata = "{}"
extrinsic = {{ xyz = [1.3, 0.3, 1.9], rpy_deg = [0.0, 0.0, 0.0] }}

[[sensor]]
name = "right"
kind = "ouster"
metadata = "{}"
extrinsic = {{ xyz = [1.3, -0.3, 1.9], rpy_deg = [0.0, 0.0, 0.0] }}

[fusion]
sensors = ["left", "right"]
fill = "edge_aware"

[[sink]]
path = "out"
input = "fused"
formats = ["pcd", "npy", "png"]
"#,
        file(&metas[0]),
        file(&metas[1])
    )
}

/// PCD header fields up to `DATA`, and the header's length in bytes.
fn pcd_header(bytes: &[u8]) -> (Vec<(String, String)>, usize) {
    let mut fields = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let end = at + bytes[at..].iter().position(|&b| b == b'\n').unwrap() + 1;
        let line = std::str::from_utf8(&bytes[at..end]).unwrap().trim_end();
        at = end;
        if line.starts_with('#') {
            continue;
        }
        let (k, v) = line.split_once(' ').unwrap();
        fields.push((k.to_owned(), v.to_owned()));
        if k == "DATA" {
            break;
        }
    }
    (fields, at)
}

fn check_pcd(path: &Path, h: usize, w: usize) {
    let bytes = std::fs::read(path).unwrap();
    let (fields, header_len) = pcd_header(&bytes);
    let get = |k: &str| {
        fields
            .iter()
            .find(|(f, _)| f == k)
            .map(|(_, v)| v.as_str())
            .unwrap_or_else(|| panic!("{}: no {k}", path.display()))
    };
    assert_eq!(get("WIDTH"), w.to_string());
    assert_eq!(get("HEIGHT"), h.to_string());
    assert_eq!(get("POINTS"), (h * w).to_string());
    assert_eq!(get("DATA"), "binary");
    let point: usize = get("SIZE")
        .split(' ')
        .zip(get("COUNT").split(' '))
        .map(|(s, c)| s.parse::<usize>().unwrap() * c.parse::<usize>().unwrap())
        .sum();
    assert_eq!(
        bytes.len(),
        header_len + h * w * point,
        "{}",
        path.display()
    );
}

fn check_npy(path: &Path, h: usize, w: usize) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY", "{}", path.display());
    let header_len = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains(&format!("'shape': ({h}, {w})")), "{header}");
    let item = ["<f4", "<u4", "|u1"]
        .iter()
        .zip([4, 4, 1])
        .find(|(d, _)| header.contains(*d))
        .map(|(_, n)| n)
        .unwrap_or_else(|| panic!("unexpected dtype: {header}"));
    assert_eq!(bytes.len(), 10 + header_len + h * w * item);
}

fn check_png(path: &Path, h: u32, w: u32) {
    let bytes = std::fs::read(path).unwrap();
    let reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let info = reader.info();
    assert_eq!((info.width, info.height), (w, h), "{}", path.display());
}

#[test]
fn replay_writes_fused_files_and_check_config_accepts_its_config() {
    let dir = tempfile::tempdir().unwrap();
    let (pcap, metas) = write_capture(dir.path(), "demo.pcap", &sim().pcap);
    let config = dir.path().join("replay.toml");
    std::fs::write(&config, replay_config(&metas)).unwrap();

    let out = twinfuse(&[&"check-config", &config]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("ok (2 sensor(s), fusion on, 1 sink(s))"),
        "{stdout}"
    );

    let out = twinfuse(&[&"replay", &"--config", &config, &pcap]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let out_dir = dir.path().join("out");
    let mut names: Vec<String> = std::fs::read_dir(&out_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    let frames = names.iter().filter(|n| n.ends_with(".pcd")).count();
    // Every full frame of the left unit has a partner from the right one.
    let left_full = sim().truth.sensors[0]
        .frames
        .iter()
        .filter(|f| f.packets_sent == f.packets_expected)
        .count();
    let all_frames: usize = sim().truth.sensors.iter().map(|s| s.frames.len()).sum();
    assert!(
        (left_full..=all_frames).contains(&frames),
        "{frames} fused frames: {names:?}"
    );
    let channels = [
        "x",
        "y",
        "z",
        "range",
        "signal",
        "reflectivity",
        "near_ir",
        "t",
        "source",
        "mask",
    ];
    let (h, w) = (64, 1024);
    let png_rows = 4 * h as u32; // png_row_scale defaults to 4
    let mut expected = Vec::new();
    for seq in 0..frames {
        let stem = format!("fused_{seq:06}");
        check_pcd(&out_dir.join(format!("{stem}.pcd")), h, w);
        expected.push(format!("{stem}.pcd"));
        for c in channels {
            check_npy(&out_dir.join(format!("{stem}_{c}.npy")), h, w);
            expected.push(format!("{stem}_{c}.npy"));
        }
        for p in ["range", "intensity"] {
            check_png(&out_dir.join(format!("{stem}_{p}.png")), png_rows, w as u32);
            expected.push(format!("{stem}_{p}.png"));
        }
    }
    expected.sort();
    assert_eq!(
        names, expected,
        "one set of files per fused frame, nothing else"
    );
}
