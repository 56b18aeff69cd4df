//! Livox captures through the daemon's own path: the real Tele-15 pcap through
//! `twinfuse inspect --json` against the reference decode and through replay into frames,
//! the synthetic all-types capture with control frames, the LVX file of the same packets,
//! and damaged captures (bad CRC, truncated packets, unknown data types): counted, named,
//! no panic, earlier data kept.

use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};

use etherparse::{PacketBuilder, SlicedPacket, TransportSlice};
use pcap_file::pcap::{PcapPacket, PcapReader, PcapWriter};
use serde_json::Value;
use twinfuse::batch::PointBatch;
use twinfuse::config::{Config, DaemonConfig, LivoxConfig, LivoxModel, SensorConfig};
use twinfuse::pipeline::inspect::{InspectReport, inspect};
use twinfuse::pipeline::{ReplayOptions, build_processor, replay};

const TELE15: &str = "livox/tele15_ptp_type2_imu_first600.pcap";
const TELE15_EXPECTED: &str = "livox/tele15_ptp_type2_imu_first600.expected.jsonl";
const SYNTHETIC: &str = "livox/synthetic/sdk1_all_types_ctrl_SYNTHETIC.pcap";
const SYNTHETIC_EXPECTED: &str = "livox/synthetic/sdk1_all_types_ctrl_SYNTHETIC.expected.jsonl";
const LVX: &str = "livox/derived/tele15_first600_repacked_by_livox-lvx.lvx";

fn expected(rel: &str) -> Option<Vec<Value>> {
    let path = twinfuse_testdata::shared_data(rel)?;
    let text = std::fs::read_to_string(path).unwrap();
    Some(
        text.lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect(),
    )
}

fn config(sensors: Vec<SensorConfig>) -> Config {
    Config {
        daemon: DaemonConfig::default(),
        sensors,
        fusion: None,
        serial: Vec::new(),
        sinks: Vec::new(),
        roadside: None,
        base_dir: PathBuf::new(),
    }
}

fn livox_inspect(model: LivoxModel, files: &[PathBuf]) -> InspectReport {
    let cfg = config(vec![SensorConfig::livox("dev", LivoxConfig::new(model))]);
    inspect(&cfg, &[], files).unwrap()
}

/// Totals of the reference decode over its data packets.
#[derive(Debug, Default, PartialEq)]
struct Totals {
    packets: u64,
    imu: u64,
    returns: u64,
    zero: u64,
    sum: [f64; 3],
    refl: u64,
    first_ns: u64,
    last_ns: u64,
}

fn reference_totals(lines: &[Value]) -> Totals {
    let mut t = Totals::default();
    for o in lines.iter().filter(|o| o["kind"] == "sdk1_data") {
        t.packets += 1;
        let ns = o["timestamp_ns"].as_u64().unwrap();
        if t.packets == 1 {
            t.first_ns = ns;
        }
        t.last_ns = ns;
        if o["data_type"] == 6 {
            t.imu += 1;
            continue;
        }
        t.returns += o["n_points"].as_u64().unwrap();
        t.zero += o["zero_points"].as_u64().unwrap();
        for k in 0..3 {
            t.sum[k] += o["sum_xyz"][k].as_f64().unwrap();
        }
        t.refl += o["sum_refl"].as_u64().unwrap();
    }
    t
}

fn report_totals(l: &Value) -> Totals {
    let d = &l["decode"];
    let s = &l["sums"];
    Totals {
        packets: d["packets"].as_u64().unwrap(),
        imu: d["imu_samples"].as_u64().unwrap(),
        returns: d["returns"].as_u64().unwrap(),
        zero: d["empty_returns"].as_u64().unwrap(),
        sum: [
            s["sum_x_mm"].as_f64().unwrap(),
            s["sum_y_mm"].as_f64().unwrap(),
            s["sum_z_mm"].as_f64().unwrap(),
        ],
        refl: s["sum_reflectivity"].as_u64().unwrap(),
        first_ns: s["first_stamp_ns"].as_u64().unwrap(),
        last_ns: s["last_stamp_ns"].as_u64().unwrap(),
    }
}

#[test]
fn tele15_inspect_json_matches_the_reference_decode() {
    let (Some(pcap), Some(lines)) = (
        twinfuse_testdata::shared_data(TELE15),
        expected(TELE15_EXPECTED),
    ) else {
        return;
    };
    let out = Command::new(env!("CARGO_BIN_EXE_twinfuse"))
        .args(["inspect", "--json", "--livox", "tele15"])
        .arg(&pcap)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["schema"], 1);
    assert_eq!(r["unrouted_datagrams"], 0);
    let l = &r["livox"][0];
    assert_eq!(report_totals(l), reference_totals(&lines));
    let d = &l["decode"];
    assert_eq!(
        d["by_data_type"],
        serde_json::json!([0, 0, 556, 0, 0, 0, 44, 0, 0])
    );
    assert_eq!(d["by_timestamp_type"], serde_json::json!([0, 600, 0, 0, 0]));
    assert_eq!(d["errors_total"], 0);
    // Every packet carries status 0x40006840; tags as the reference counts them.
    assert_eq!(l["sums"]["status_codes"]["1073768512"], 600);
    let mut tags = std::collections::BTreeMap::<String, u64>::new();
    for o in lines
        .iter()
        .filter(|o| o["kind"] == "sdk1_data" && o["data_type"] == 2)
    {
        for (k, v) in o["tags"].as_object().unwrap() {
            *tags.entry(k.clone()).or_default() += v.as_u64().unwrap();
        }
    }
    let got: std::collections::BTreeMap<String, u64> =
        serde_json::from_value(l["sums"]["tags"].clone()).unwrap();
    assert_eq!(got, tags);
    // The clock model: PTP direct; the monitor pairs each packet's LAST sample (96 x 4.16 us
    // after the packet stamp, which is 0.59 ms or more before capture) with TAI receive
    // times: 37 s (TAI - UTC) + about 0.19 ms.
    let c = &l["clock_model"];
    assert!(c["offset_ns"].is_null());
    assert_eq!(c["steps"], 0);
    let floor = c["host_offset_ns"].as_f64().unwrap() - 37e9;
    assert!((150_000.0..250_000.0).contains(&floor), "{floor}");
    // The real step (~4160 ns), not the nominal 4167.
    let interval = l["interval_estimate_ps"].as_u64().unwrap();
    assert!((4_150_000..4_165_000).contains(&interval), "{interval}");
    // 0.22 s of points cut at 100 ms multiples: 4 frames, every non-empty return in one.
    let frames = r["livox_frames"].as_array().unwrap();
    assert_eq!(frames.len(), 4);
    let points: u64 = frames.iter().map(|f| f["points"].as_u64().unwrap()).sum();
    assert_eq!(points, 53_376 - 32);
    for f in frames {
        assert_eq!(f["stamp_tai_ns"].as_i64().unwrap() % 100_000_000, 0);
        assert_eq!(f["clock_source"], "ptp");
    }
}

fn replay_batches(cfg: &Config, files: &[PathBuf], speed: Option<f64>) -> Vec<PointBatch> {
    let mut p = build_processor(cfg, &[]).unwrap();
    let out = Arc::new(Mutex::new(Vec::new()));
    let o = out.clone();
    p.on_batch(move |b| o.lock().unwrap().push(b.clone()));
    let opts = ReplayOptions {
        speed,
        progress: false,
        queue_capacity: 64,
    };
    let report = replay(p, files, cfg.daemon.rate_hz, &opts);
    assert!(report.errors.is_empty(), "{:?}", report.errors);
    Arc::try_unwrap(out).unwrap().into_inner().unwrap()
}

#[test]
fn tele15_replay_into_frames_in_the_vehicle_frame_same_at_any_speed() {
    let (Some(pcap), Some(lines)) = (
        twinfuse_testdata::shared_data(TELE15),
        expected(TELE15_EXPECTED),
    ) else {
        return;
    };
    let mut l = LivoxConfig::new(LivoxModel::Tele15);
    l.frame_period_ms = 50.0;
    let mut s = SensorConfig::livox("tele15", l);
    s.extrinsic.xyz = [1.0, -2.0, 0.5];
    s.extrinsic.rpy_deg = [0.0, 0.0, 180.0];
    s.ptp_timescale = twinfuse::config::PtpTimescale::Utc;
    let cfg = config(vec![s]);
    let fast = replay_batches(&cfg, std::slice::from_ref(&pcap), None);
    let paced = replay_batches(&cfg, std::slice::from_ref(&pcap), Some(8.0));
    assert_eq!(fast, paced);
    // 75.2999 s .. 75.5216 s cut at 50 ms multiples: six frames, the first and last partial.
    assert_eq!(fast.len(), 6);
    let first = &fast[0];
    // The UTC grandmaster's stamps on TAI: +37 s, frames at 50 ms multiples.
    let p0 = &lines.iter().find(|o| o["data_type"] == 2).unwrap()["points"][0];
    let t0 = p0[7].as_i64().unwrap() + 37_000_000_000;
    assert_eq!(first.stamp.t.ns(), t0 - t0.rem_euclid(50_000_000));
    // First point, yawed 180 deg and shifted.
    let (x, y, z) = (
        p0[0].as_f64().unwrap(),
        p0[1].as_f64().unwrap(),
        p0[2].as_f64().unwrap(),
    );
    assert!((f64::from(first.x[0]) - (1.0 - x / 1000.0)).abs() < 1e-4);
    assert!((f64::from(first.y[0]) - (-2.0 - y / 1000.0)).abs() < 1e-4);
    assert!((f64::from(first.z[0]) - (0.5 + z / 1000.0)).abs() < 1e-4);
    assert_eq!(first.reflectivity[0], p0[3].as_u64().unwrap() as u8);
    let total: usize = fast.iter().map(|b| b.len()).sum();
    assert_eq!(total, 53_376 - 32);
    for b in &fast {
        assert!(b.t_rel_ns.iter().all(|&t| i64::from(t) < b.period_ns));
        assert!(b.t_rel_ns.windows(2).all(|w| w[0] <= w[1]));
    }
}

#[test]
fn lvx_file_decodes_as_its_pcap() {
    let (Some(lvx), Some(lines)) = (
        twinfuse_testdata::shared_data(LVX),
        expected(TELE15_EXPECTED),
    ) else {
        return;
    };
    let r = livox_inspect(LivoxModel::Tele15, &[lvx]);
    let l = serde_json::to_value(&r.livox[0]).unwrap();
    assert_eq!(report_totals(&l), reference_totals(&lines));
    assert_eq!(r.captures[0].datagrams, 600);
    assert!(r.captures[0].errors.is_empty());
    assert_eq!(r.livox_frames.len(), 4);
}

#[test]
fn synthetic_all_types_with_control_frames() {
    let (Some(pcap), Some(lines)) = (
        twinfuse_testdata::shared_data(SYNTHETIC),
        expected(SYNTHETIC_EXPECTED),
    ) else {
        return;
    };
    let r = livox_inspect(LivoxModel::Avia, &[pcap]);
    assert_eq!(r.unrouted_datagrams, 0);
    let l = serde_json::to_value(&r.livox[0]).unwrap();
    let (got, want) = (report_totals(&l), reference_totals(&lines));
    assert_eq!(
        (got.packets, got.imu, got.returns, got.zero, got.refl),
        (want.packets, want.imu, want.returns, want.zero, want.refl)
    );
    assert_eq!((got.first_ns, got.last_ns), (want.first_ns, want.last_ns));
    for k in 0..3 {
        // Spherical types are converted in f32 here, in f64 by the reference.
        assert!(
            (got.sum[k] - want.sum[k]).abs() < 1e-6 * want.sum[k].abs().max(1e6),
            "{k}: {} vs {}",
            got.sum[k],
            want.sum[k]
        );
    }
    assert_eq!(
        l["decode"]["by_data_type"],
        serde_json::json!([4, 4, 4, 4, 4, 4, 4, 4, 4])
    );
    assert_eq!(
        l["decode"]["by_timestamp_type"],
        serde_json::json!([9, 9, 0, 9, 9])
    );
    // Control frames: one of each the reference lists, by (cmd_type, name).
    let c = &r.livox[0].control;
    assert_eq!(c.errors, 0);
    let ctrl: Vec<&Value> = lines.iter().filter(|o| o["kind"] == "sdk1_ctrl").collect();
    assert_eq!(c.frames, ctrl.len() as u64);
    for o in ctrl {
        let kind = o["cmd_type_name"].as_str().unwrap();
        // The reference's command names against the driver's.
        let name = match o["cmd_name"].as_str().unwrap() {
            "broadcast" => "Broadcast",
            "handshake" => "Handshake",
            "heartbeat" => "Heartbeat",
            "sample_ctrl" => "SampleControl",
            "lidar_set_utc_sync" => "SetUtcTime",
            "abnormal_push" => "AbnormalStatus",
            other => panic!("reference command {other} not mapped"),
        };
        let key = format!("{kind}:{name}");
        assert!(
            c.messages.get(&key).is_some_and(|&n| n >= 1),
            "{key} not in {:?}",
            c.messages
        );
    }
    assert_eq!(c.broadcast_codes, ["3WEDH7600101621"]);
}

/// Rebuilds a capture from `(dst_port, payload)` datagrams with the real capture's addresses.
fn pcap_of(datagrams: &[(u16, u16, Vec<u8>)], t0_us: u64) -> Vec<u8> {
    let header = pcap_file::pcap::PcapHeader {
        datalink: pcap_file::DataLink::ETHERNET,
        ..Default::default()
    };
    let mut w = PcapWriter::with_header(Vec::new(), header).unwrap();
    for (i, (sport, dport, payload)) in datagrams.iter().enumerate() {
        let b = PacketBuilder::ethernet2([2, 0, 0, 0, 0, 1], [2, 0, 0, 0, 0, 2])
            .ipv4(Ipv4Addr::new(10, 222, 1, 12).octets(), [10, 222, 1, 1], 64)
            .udp(*sport, *dport);
        let mut frame = Vec::new();
        b.write(&mut frame, payload).unwrap();
        let ts = std::time::Duration::from_micros(t0_us + i as u64 * 400);
        w.write_packet(&PcapPacket::new(ts, frame.len() as u32, &frame))
            .unwrap();
    }
    w.into_writer()
}

fn udp_datagrams(pcap: &Path) -> Vec<(u16, u16, Vec<u8>)> {
    let mut r = PcapReader::new(std::fs::File::open(pcap).unwrap()).unwrap();
    let mut out = Vec::new();
    while let Some(p) = r.next_packet() {
        let p = p.unwrap();
        let s = SlicedPacket::from_ethernet(&p.data).unwrap();
        if let Some(TransportSlice::Udp(u)) = s.transport {
            out.push((u.source_port(), u.destination_port(), u.payload().to_vec()));
        }
    }
    out
}

#[test]
fn damaged_livox_capture_is_counted_named_and_keeps_the_rest() {
    let Some(real) = twinfuse_testdata::shared_data(TELE15) else {
        return;
    };
    let mut dgrams = udp_datagrams(&real);
    dgrams.truncate(100);
    let points = |d: &[(u16, u16, Vec<u8>)]| -> Vec<usize> {
        (0..d.len()).filter(|&i| d[i].2.len() == 1362).collect()
    };
    let pts = points(&dgrams);
    let (cut, partial, unknown) = (pts[10], pts[20], pts[30]);
    dgrams[cut].2.truncate(12); // shorter than the header
    dgrams[partial].2.truncate(1362 - 5); // ends inside a sample
    dgrams[unknown].2[9] = 42; // data type 42
    // A heartbeat ACK whose frame CRC is wrong, to the host command port.
    let mut ack = vec![0u8; 64];
    let n = twinfuse_livox::Message::Reply(twinfuse_livox::Reply::SampleControl(
        twinfuse_livox::RetCode::from(0),
    ))
    .emit(7, &mut ack)
    .unwrap();
    ack.truncate(n);
    let last = ack.len() - 1;
    ack[last] ^= 0xff;
    dgrams.insert(50, (65000, 55501, ack));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("damaged.pcap");
    std::fs::write(&path, pcap_of(&dgrams, 1_726_588_075_000_000)).unwrap();

    let r = livox_inspect(LivoxModel::Tele15, std::slice::from_ref(&path));
    let l = &r.livox[0];
    let e = &l.decode.errors;
    assert_eq!(
        (e.truncated, e.unknown_data_type, e.partial_sample),
        (1, 1, 1),
        "{e:?}"
    );
    assert_eq!(l.control.errors, 1);
    // Every other packet decoded: 100 datagrams, 3 bad data packets.
    assert_eq!(l.decode.packets, 97);
    let good_points = pts.len() as u64 - 3;
    assert_eq!(l.decode.returns, good_points * 96);
    // Each error names the record and the byte offset.
    assert_eq!(l.errors.len(), 4);
    for err in &l.errors {
        assert!(err.origin.contains("damaged.pcap: record #"), "{err:?}");
    }
    assert!(l.errors.iter().any(|e| e.message.contains("CRC-32")));
    assert!(l.errors.iter().any(|e| e.message.contains("42")));
    let frames_points: usize = r.livox_frames.iter().map(|f| f.points).sum();
    assert_eq!(frames_points as u64, l.frames.points);
    assert!(l.frames.points > 0);
}
