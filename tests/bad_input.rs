//! Bad input through the daemon's own replay and inspect paths: a cut capture, a datagram
//! of the wrong size, a bad CRC, metadata without a key, a capture with no Ouster traffic and
//! a wrong config. Each must give an error naming the place (file and byte offset, key,
//! sensor), count what it rejected, keep everything accepted before it, and never panic.
//! Captures are written by the simulator; the real ones from `$TWINFUSE_SHARED_DATA` add to them.

mod common;

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

use etherparse::{PacketBuilder, SlicedPacket, TransportSlice};
use pcap_file::pcap::{PcapPacket, PcapReader, PcapWriter};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::Value;

use twinfuse::config::{Config, ConfigError};
use twinfuse::pipeline::inspect::{config_for_metadata, inspect};
use twinfuse::pipeline::{ReplayOptions, ReplayReport, build_processor, load_sensors, replay};
use twinfuse::scan::Scan;
use twinfuse_ouster::{LidarPacket, PacketFormat, stagger};

/// The demo rig's left unit (PTP clock, so a rejected packet cannot move any stamp).
const LEFT: usize = 0;

use common::{sim, write_capture};

/// The inspect report of the untouched sim capture, as JSON.
fn clean_sim_report() -> &'static Value {
    static REPORT: OnceLock<Value> = OnceLock::new();
    REPORT.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let (pcap, metas) = write_capture(dir.path(), "demo.pcap", &sim().pcap);
        let r = inspect_json(&pcap, &metas);
        assert_eq!(r["captures"][0]["errors"], Value::Array(vec![]));
        r
    })
}

// ---- running the production path ----

fn inspect_json(pcap: &Path, metas: &[PathBuf]) -> Value {
    let cfg = config_for_metadata(metas);
    let setups = load_sensors(&cfg, false).unwrap();
    let report = inspect(&cfg, &setups, &[pcap.to_owned()]).unwrap();
    serde_json::to_value(&report).unwrap()
}

/// Replay with a frame log and every scan kept.
fn replay_scans(pcap: &Path, metas: &[PathBuf]) -> (ReplayReport, Vec<Scan>) {
    let cfg = config_for_metadata(metas);
    let setups = load_sensors(&cfg, false).unwrap();
    let mut p = build_processor(&cfg, &setups).unwrap();
    p.keep_scan_log();
    let scans = Arc::new(Mutex::new(Vec::new()));
    let keep = scans.clone();
    p.on_scan(move |s| keep.lock().unwrap().push(s.clone()));
    let opts = ReplayOptions {
        speed: None,
        progress: false,
        queue_capacity: 64,
    };
    let report = replay(p, &[pcap.to_owned()], cfg.daemon.rate_hz, &opts);
    let scans = std::mem::take(&mut *scans.lock().unwrap());
    (report, scans)
}

fn frames(report: &Value, sensor: usize) -> &Vec<Value> {
    report["sensors"][sensor]["frames"].as_array().unwrap()
}

fn i64_at(v: &Value, key: &str) -> i64 {
    v[key]
        .as_i64()
        .unwrap_or_else(|| panic!("`{key}` is not an i64 in {v}"))
}

fn u64_at(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("`{key}` is not a u64 in {v}"))
}

// ---- reading captures byte by byte (independently of the reader under test) ----

/// One pcap record: where its 16-byte header starts and where its frame bytes are.
struct Record {
    offset: usize,
    data: Range<usize>,
}

/// Walks classic-pcap record headers (either byte order, us or ns magic).
fn pcap_records(bytes: &[u8]) -> Vec<Record> {
    let magic = u32::from_le_bytes(bytes[0..4].try_into().unwrap());
    let le = match magic {
        0xa1b2_c3d4 | 0xa1b2_3c4d => true,
        0xd4c3_b2a1 | 0x4d3c_b2a1 => false,
        m => panic!("not a classic pcap: magic {m:#x}"),
    };
    let u32_at = |i: usize| {
        let b: [u8; 4] = bytes[i..i + 4].try_into().unwrap();
        if le {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        }
    };
    let mut out = Vec::new();
    let mut offset = 24;
    while offset < bytes.len() {
        let start = offset + 16;
        let end = start + u32_at(offset + 8) as usize;
        out.push(Record {
            offset,
            data: start..end,
        });
        offset = end;
    }
    assert_eq!(offset, bytes.len(), "records end at the end of the file");
    out
}

/// Destination port and byte range (within the frame) of an Ethernet/IP/UDP payload.
fn udp_payload(frame: &[u8]) -> Option<(u16, Range<usize>)> {
    let sliced = SlicedPacket::from_ethernet(frame).ok()?;
    let Some(TransportSlice::Udp(udp)) = sliced.transport else {
        return None;
    };
    let len = udp.payload().len();
    // Unfragmented lidar frames carry no Ethernet padding: the payload ends the frame.
    let start = frame.len() - len;
    assert_eq!(&frame[start..], udp.payload());
    Some((udp.destination_port(), start..frame.len()))
}

/// Index (into `records`) and file byte range of the payload of the `k`-th datagram of
/// `size` bytes to `port`.
fn nth_datagram(
    bytes: &[u8],
    records: &[Record],
    port: u16,
    size: usize,
    k: usize,
) -> (usize, Range<usize>) {
    records
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let (p, range) = udp_payload(&bytes[r.data.clone()])?;
            (p == port && range.len() == size)
                .then(|| (i, r.data.start + range.start..r.data.start + range.end))
        })
        .nth(k)
        .unwrap_or_else(|| panic!("no datagram #{k} of {size} B to port {port}"))
}

// ---- truncated capture ----

/// Cuts the last record of `bytes` in half and checks that replay keeps every frame the
/// untruncated run had (the cut sensor's last one minus the cut packet) and names the cut.
fn check_truncated(dir: &Path, bytes: &[u8], metas: &[PathBuf]) {
    let records = pcap_records(bytes);
    let last = records.last().unwrap();
    let (port, _) = udp_payload(&bytes[last.data.clone()]).expect("last record is UDP");
    let cut_at = last.offset + (16 + last.data.len()) / 2;
    let full_path = dir.join("full.pcap");
    let cut_path = dir.join("cut.pcap");
    std::fs::write(&full_path, bytes).unwrap();
    std::fs::write(&cut_path, &bytes[..cut_at]).unwrap();

    let full = inspect_json(&full_path, metas);
    let cut = inspect_json(&cut_path, metas);

    let errors = cut["captures"][0]["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 1, "{errors:?}");
    let e = &errors[0];
    assert_eq!(u64_at(e, "offset"), last.offset as u64);
    assert_eq!(e["file"], cut_path.display().to_string());
    let msg = e["message"].as_str().unwrap();
    assert!(
        msg.contains(&cut_path.display().to_string())
            && msg.contains(&format!("byte offset {}", last.offset)),
        "{msg}"
    );
    let n = records.len() as u64;
    assert_eq!(u64_at(&cut["captures"][0], "records"), n - 1);
    assert_eq!(u64_at(&cut["captures"][0], "datagrams"), n - 1);

    let sensors = full["sensors"].as_array().unwrap();
    for (s, section) in sensors.iter().enumerate() {
        let (a, b) = (frames(&full, s), frames(&cut, s));
        assert_eq!(a.len(), b.len(), "sensor {s}: frame count");
        let cut_here = u64_at(section, "lidar_port") == u64::from(port);
        let untouched = if cut_here { a.len() - 1 } else { a.len() };
        assert_eq!(
            a[..untouched],
            b[..untouched],
            "sensor {s}: frames before the cut"
        );
        if cut_here {
            let (fa, fb) = (a.last().unwrap(), b.last().unwrap());
            // The cut packet's own valid columns are what its frame loses.
            let setups = load_sensors(&config_for_metadata(metas), false).unwrap();
            let format = PacketFormat::new(&setups[s].info).unwrap();
            let (_, range) = udp_payload(&bytes[last.data.clone()]).unwrap();
            let payload = &bytes[last.data.start + range.start..last.data.start + range.end];
            let pkt = LidarPacket::new_checked(payload, &format).unwrap();
            let lost = pkt.columns().filter(|c| c.valid()).count() as u64;
            assert!(lost > 0);
            assert_eq!(fa["frame_id"], fb["frame_id"]);
            assert_eq!(fa["first_column_ts"], fb["first_column_ts"]);
            assert_eq!(
                u64_at(fb, "missing_packets"),
                u64_at(fa, "missing_packets") + 1
            );
            assert_eq!(
                u64_at(fb, "valid_columns"),
                u64_at(fa, "valid_columns") - lost
            );
            let lidar = |r: &Value| u64_at(&r["sensors"][s], "lidar_packets");
            assert_eq!(lidar(&cut), lidar(&full) - 1);
        }
    }
}

#[test]
fn truncated_capture_keeps_every_frame_before_the_cut_and_names_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let (_, metas) = write_capture(dir.path(), "demo.pcap", &sim().pcap);
    check_truncated(dir.path(), &sim().pcap, &metas);

    let Some(real) = common::shared_data("ouster/OS-1-32-G_v2.1.1_1024x10.pcap") else {
        return;
    };
    let meta = real.with_extension("json");
    let dir = tempfile::tempdir().unwrap();
    check_truncated(dir.path(), &std::fs::read(&real).unwrap(), &[meta]);
}

#[test]
fn binary_inspect_of_a_cut_capture_fails_but_prints_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = &sim().pcap;
    let last = pcap_records(bytes).pop().unwrap();
    let (_, metas) = write_capture(dir.path(), "demo.pcap", bytes);
    let cut = dir.path().join("cut.pcap");
    std::fs::write(&cut, &bytes[..last.offset + 16 + last.data.len() / 2]).unwrap();

    let out = Command::new(env!("CARGO_BIN_EXE_twinfuse"))
        .arg("inspect")
        .arg(&cut)
        .arg("--metadata")
        .arg(&metas[0])
        .arg("--metadata")
        .arg(&metas[1])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let offset = format!("byte offset {}", last.offset);
    assert!(
        stderr.contains(&offset) && stderr.contains("cut.pcap"),
        "{stderr}"
    );
    // The report is still printed, with the frames read before the cut.
    assert!(stdout.contains(&format!("error at {offset}")), "{stdout}");
    for (file, _) in &sim().metadata {
        let name = file.trim_end_matches(".json");
        assert!(stdout.contains(&format!("sensor {name} ")), "{stdout}");
    }
    let left = &sim().truth.sensors[LEFT];
    assert!(
        stdout.contains(&format!("{:>10} {:>6}", left.frames[1].frame_id, 1024)),
        "{stdout}"
    );
}

// ---- a datagram whose size does not fit the metadata ----

#[test]
fn wrong_sized_datagrams_are_counted_and_frames_stay_intact() {
    let s = sim();
    let mut reader = PcapReader::new(&s.pcap[..]).unwrap();
    let mut writer = PcapWriter::with_header(Vec::new(), reader.header()).unwrap();
    let mut packets = Vec::new();
    while let Some(p) = reader.next_packet() {
        packets.push(p.unwrap().into_owned());
    }
    let [left, right] = [&s.truth.sensors[0], &s.truth.sensors[1]];
    // One short datagram to the left unit's port, one long one to the right's, each from
    // its sensor's address, in the middle of the capture.
    let odd = [
        (left, 1000usize, packets.len() / 3),
        (right, 6408, 2 * packets.len() / 3),
    ];
    for (i, p) in packets.iter().enumerate() {
        writer.write_packet(p).unwrap();
        for &(sensor, size, at) in &odd {
            if i == at {
                let b = PacketBuilder::ethernet2([2; 6], [4; 6])
                    .ipv4(sensor.source_ip, [10, 5, 0, 1], 64)
                    .udp(50_000, sensor.udp_port);
                let mut frame = Vec::new();
                b.write(&mut frame, &vec![0x11; size]).unwrap();
                writer
                    .write_packet(&PcapPacket::new(p.timestamp, frame.len() as u32, &frame))
                    .unwrap();
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let (pcap, metas) = write_capture(dir.path(), "odd.pcap", &writer.into_writer());
    let r = inspect_json(&pcap, &metas);
    let clean = clean_sim_report();

    assert_eq!(r["captures"][0]["errors"], Value::Array(vec![]));
    assert_eq!(u64_at(&r, "unrouted_datagrams"), 0);
    for (i, &(sensor, size, _)) in odd.iter().enumerate() {
        let sec = &r["sensors"][i];
        assert_eq!(u64_at(sec, "size_errors"), 1, "sensor {i}");
        assert_eq!(u64_at(sec, "lidar_packets"), sensor.packets_sent + 1);
        for k in [
            "crc_errors",
            "type_errors",
            "column_errors",
            "missing_packets",
        ] {
            assert_eq!(sec[k], clean["sensors"][i][k], "sensor {i}: {k}");
        }
        assert_eq!(frames(&r, i), frames(clean, i), "sensor {i}: frames");
        let stream = r["streams"]
            .as_array()
            .unwrap()
            .iter()
            .find(|st| u64_at(st, "dst_port") == u64::from(sensor.udp_port))
            .unwrap();
        assert_eq!(u64_at(&stream["sizes"], &size.to_string()), 1, "{stream}");
        assert_eq!(u64_at(&stream["sizes"], "6400"), sensor.packets_sent);
    }
}

// ---- a bad CRC ----

/// Flips one byte in the `k`-th lidar packet of `sensor` and checks: one CRC error, that
/// packet's columns missing from its frame, every other pixel and frame as before.
fn check_one_bad_crc(dir: &Path, clean_pcap: &Path, metas: &[PathBuf], sensor: usize, k: usize) {
    let cfg = config_for_metadata(metas);
    let setups = load_sensors(&cfg, false).unwrap();
    let info = &setups[sensor].info;
    let format = PacketFormat::new(info).unwrap();
    assert!(
        format.crc_required(),
        "this capture's packets carry a CRC-64"
    );

    let mut bytes = std::fs::read(clean_pcap).unwrap();
    let records = pcap_records(&bytes);
    let port = setups[sensor].lidar_bind.port();
    let (_, payload) = nth_datagram(&bytes, &records, port, format.lidar_packet_size(), k);
    let (frame_id, columns) = {
        let pkt = LidarPacket::new_checked(&bytes[payload.clone()], &format).unwrap();
        let mids: Vec<usize> = pkt.columns().map(|c| c.measurement_id().into()).collect();
        (pkt.frame_id(), mids)
    };
    bytes[payload.start + payload.len() / 2] ^= 0x5a;
    let bad_pcap = dir.join("bad_crc.pcap");
    std::fs::write(&bad_pcap, &bytes).unwrap();

    let (clean, clean_scans) = replay_scans(clean_pcap, metas);
    let (bad, bad_scans) = replay_scans(&bad_pcap, metas);
    assert!(bad.errors.is_empty(), "{:?}", bad.errors);
    let (ca, ba) = (
        &clean.summary.sensor_reports[sensor],
        &bad.summary.sensor_reports[sensor],
    );
    assert_eq!(ca.assembler.crc_errors, 0);
    assert_eq!(ba.assembler.crc_errors, 1);
    assert_eq!(ba.stats.lidar_errors, ca.stats.lidar_errors + 1);
    assert_eq!(ba.stats.lidar_packets, ca.stats.lidar_packets);
    assert_eq!(
        (ba.assembler.size_errors, ba.assembler.type_errors),
        (ca.assembler.size_errors, ca.assembler.type_errors)
    );
    assert_eq!(
        ba.assembler.missing_packets,
        ca.assembler.missing_packets + 1
    );

    let summaries = |r: &ReplayReport| -> Vec<Value> {
        r.summary
            .scan_log
            .iter()
            .map(|s| serde_json::to_value(s).unwrap())
            .collect()
    };
    let (cs, bs) = (summaries(&clean), summaries(&bad));
    assert_eq!(cs.len(), bs.len());
    assert_eq!(clean_scans.len(), bad_scans.len());
    let mut hit = 0;
    for ((c, b), (c_scan, b_scan)) in cs.iter().zip(&bs).zip(clean_scans.iter().zip(&bad_scans)) {
        assert_eq!(
            (c_scan.sensor, c_scan.frame_id),
            (b_scan.sensor, b_scan.frame_id)
        );
        if usize::from(b_scan.sensor) != sensor || b_scan.frame_id != frame_id {
            // The clock model saw one pair fewer: its sigma may move by a hair (it counts
            // the pairs behind each minimum), nothing else.
            let (mut c, mut b) = (c.clone(), b.clone());
            let (cs, bs) = (i64_at(&c, "stamp_sigma_ns"), i64_at(&b, "stamp_sigma_ns"));
            assert!((cs - bs).abs() * 1000 <= cs, "sigma {cs} vs {bs}");
            c["stamp_sigma_ns"] = Value::Null;
            b["stamp_sigma_ns"] = Value::Null;
            assert_eq!(c, b, "frames without the bad packet are unchanged");
            assert_eq!(c_scan.range_mm, b_scan.range_mm);
            continue;
        }
        hit += 1;
        assert_eq!(
            u64_at(b, "valid_columns"),
            u64_at(c, "valid_columns") - columns.len() as u64
        );
        assert_eq!(
            u64_at(b, "missing_packets"),
            u64_at(c, "missing_packets") + 1
        );
        // Back to the packet layout (column = measurement_id) to find the packet's columns.
        let (h, w) = (b_scan.height, b_scan.width);
        let shifts = &info.format.pixel_shift_by_row;
        let mut c_img = vec![0u32; h * w];
        let mut b_img = vec![0u32; h * w];
        stagger(shifts, w, &c_scan.range_mm, &mut c_img);
        stagger(shifts, w, &b_scan.range_mm, &mut b_img);
        let mut lost = 0;
        for row in 0..h {
            for col in 0..w {
                let (cv, bv) = (c_img[row * w + col], b_img[row * w + col]);
                if columns.contains(&col) {
                    assert_eq!(bv, 0, "row {row} col {col} of the bad packet is empty");
                    lost += usize::from(cv != 0);
                } else {
                    assert_eq!(bv, cv, "row {row} col {col} is intact");
                }
            }
        }
        assert!(lost > 0, "the bad packet had returns to lose");
    }
    assert_eq!(hit, 1, "the bad packet's frame is in both runs");
}

#[test]
fn bad_crc_drops_only_that_packets_columns() {
    let dir = tempfile::tempdir().unwrap();
    let (pcap, metas) = write_capture(dir.path(), "demo.pcap", &sim().pcap);
    // Packet 100 of the left unit: in the middle of its second frame.
    check_one_bad_crc(dir.path(), &pcap, &metas, LEFT, 100);

    // The same, with the capture ending two packets into the left unit's third frame: the
    // incomplete second frame and the held-back start of the third are both released at
    // the end, and both must come out.
    let bytes = &sim().pcap;
    let records = pcap_records(bytes);
    let left = &sim().truth.sensors[LEFT];
    let per_frame = left.frames[0].packets_expected as usize;
    let (last, _) = nth_datagram(bytes, &records, left.udp_port, 6400, 2 * per_frame + 1);
    let dir = tempfile::tempdir().unwrap();
    let (short, metas) = write_capture(dir.path(), "short.pcap", &bytes[..records[last].data.end]);
    check_one_bad_crc(dir.path(), &short, &metas, LEFT, 100);

    let Some(real) = common::shared_data("ouster/crc_test.pcap") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    check_one_bad_crc(dir.path(), &real, &[real.with_extension("json")], 0, 5);
}

// ---- metadata missing a key ----

fn load_error(metas: &[PathBuf]) -> String {
    let cfg = config_for_metadata(metas);
    match load_sensors(&cfg, false) {
        Ok(_) => panic!("metadata without a required key loaded"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn metadata_without_a_key_is_an_error_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let (_, metas) = write_capture(dir.path(), "demo.pcap", &sim().pcap);
    // Nested metadata (the sim writes the FW >= 2.4 form), second sensor.
    let mut nested: Value = serde_json::from_str(&sim().metadata[1].1).unwrap();
    let removed = nested["lidar_data_format"]
        .as_object_mut()
        .unwrap()
        .remove("pixels_per_column");
    assert!(removed.is_some());
    std::fs::write(&metas[1], nested.to_string()).unwrap();
    let msg = load_error(&metas);
    for part in [
        "`lidar_data_format.pixels_per_column` is missing",
        "sensor[1].metadata",
        &metas[1].display().to_string(),
        "demo.os1_right",
    ] {
        assert!(msg.contains(part), "`{part}` not in: {msg}");
    }

    // A value of the wrong type names the key too.
    nested["lidar_data_format"]["pixels_per_column"] = Value::from("thirty-two");
    std::fs::write(&metas[1], nested.to_string()).unwrap();
    let msg = load_error(&metas);
    assert!(
        msg.contains("`lidar_data_format.pixels_per_column` is invalid"),
        "{msg}"
    );

    let Some(real) = common::shared_data("ouster/OS-1-32-G_v2.1.1_1024x10.json") else {
        return;
    };
    let mut flat: Value = serde_json::from_str(&std::fs::read_to_string(real).unwrap()).unwrap();
    assert!(
        flat.as_object_mut()
            .unwrap()
            .remove("beam_altitude_angles")
            .is_some()
    );
    let path = dir.path().join("flat.json");
    std::fs::write(&path, flat.to_string()).unwrap();
    let msg = load_error(&[path]);
    assert!(
        msg.contains("`beam_altitude_angles` is missing") && msg.contains("sensor[0].metadata"),
        "{msg}"
    );
}

// ---- a capture with no Ouster traffic ----

#[test]
fn capture_without_ouster_traffic_gives_no_frames_and_counts_everything() {
    let sensor_ports: Vec<u16> = sim()
        .truth
        .sensors
        .iter()
        .flat_map(|s| [s.udp_port, s.udp_port + 1])
        .collect();
    let mut rng = StdRng::seed_from_u64(0x6261_645f);
    let header = pcap_file::pcap::PcapHeader {
        datalink: pcap_file::DataLink::ETHERNET,
        ..Default::default()
    };
    let mut w = PcapWriter::with_header(Vec::new(), header).unwrap();
    let t0 = Duration::from_secs(1_767_225_600);
    let udp_count = 200;
    for i in 0..udp_count {
        let port = loop {
            let p: u16 = rng.random_range(1..=u16::MAX);
            if !sensor_ports.contains(&p) {
                break p;
            }
        };
        // Some of the sizes a lidar packet has, to show routing is by port first.
        let len = if i % 10 == 0 {
            6400
        } else {
            rng.random_range(0..3000)
        };
        let payload: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        let b = PacketBuilder::ethernet2([2; 6], [4; 6])
            .ipv4([10, 5, 0, 11], [10, 5, 0, 1], 64)
            .udp(rng.random(), port);
        let mut frame = Vec::new();
        b.write(&mut frame, &payload).unwrap();
        let t = t0 + Duration::from_micros(50 * i);
        w.write_packet(&PcapPacket::new(t, frame.len() as u32, &frame))
            .unwrap();
    }
    let tcp = {
        let b = PacketBuilder::ethernet2([2; 6], [4; 6])
            .ipv4([10, 5, 0, 11], [10, 5, 0, 1], 64)
            .tcp(7502, 7502, 1, 1024);
        let mut frame = Vec::new();
        b.write(&mut frame, &[0u8; 6400]).unwrap();
        frame
    };
    w.write_packet(&PcapPacket::new(t0, tcp.len() as u32, &tcp))
        .unwrap();

    let dir = tempfile::tempdir().unwrap();
    let (pcap, metas) = write_capture(dir.path(), "foreign.pcap", &w.into_writer());
    let r = inspect_json(&pcap, &metas);
    let c = &r["captures"][0];
    assert_eq!(c["errors"], Value::Array(vec![]));
    assert_eq!(u64_at(c, "records"), udp_count + 1);
    assert_eq!(u64_at(c, "datagrams"), udp_count);
    assert_eq!(u64_at(c, "not_udp"), 1);
    assert_eq!(u64_at(&r, "unrouted_datagrams"), udp_count);
    for (i, s) in r["sensors"].as_array().unwrap().iter().enumerate() {
        assert!(frames(&r, i).is_empty(), "sensor {i}");
        for k in [
            "lidar_packets",
            "imu_packets",
            "size_errors",
            "missing_packets",
        ] {
            assert_eq!(u64_at(s, k), 0, "sensor {i}: {k}");
        }
    }
    let streamed: u64 = r["streams"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| u64_at(s, "datagrams"))
        .sum();
    assert_eq!(streamed, udp_count);
}

// ---- a wrong config ----

const GOOD_CONFIG: &str = r#"
[daemon]
rate_hz = 100

[[sensor]]
name = "left"
kind = "ouster"
metadata = "left.json"

[[sensor]]
name = "right"
kind = "ouster"
metadata = "right.json"

[fusion]
sensors = ["left", "right"]

[[sink]]
path = "out"
input = "fused"
formats = ["pcd"]
"#;

fn config_error(text: &str) -> ConfigError {
    match Config::parse(text, Path::new("twinfuse.toml"), Path::new("/etc/twinfuse")) {
        Ok(_) => panic!("bad config accepted:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn wrong_config_errors_name_the_key() {
    Config::parse(GOOD_CONFIG, Path::new("twinfuse.toml"), Path::new("/")).unwrap();
    // Unknown keys, in three sections.
    for (from, to, key) in [
        ("rate_hz = 100", "rate_hz = 100\nrate = 5", "rate"),
        (
            "name = \"right\"",
            "name = \"right\"\ncolour = \"red\"",
            "colour",
        ),
        (
            "sensors = [\"left\", \"right\"]",
            "sensors = [\"left\", \"right\"]\ntolerence_ms = 5",
            "tolerence_ms",
        ),
    ] {
        let e = config_error(&GOOD_CONFIG.replace(from, to)).to_string();
        assert!(
            e.contains("twinfuse.toml") && e.contains(&format!("`{key}`")),
            "{e}"
        );
    }
    // Values of the wrong type or out of range.
    for (from, to, key) in [
        ("rate_hz = 100", "rate_hz = \"fast\"", "rate_hz"),
        ("formats = [\"pcd\"]", "formats = [\"jpeg\"]", "formats"),
        ("kind = \"ouster\"", "kind = \"velodyne\"", "kind"),
    ] {
        let e = config_error(&GOOD_CONFIG.replace(from, to)).to_string();
        assert!(e.contains("twinfuse.toml") && e.contains(key), "{e}");
    }
    for (from, to, key) in [
        ("rate_hz = 100", "rate_hz = 0", "daemon.rate_hz"),
        (
            "formats = [\"pcd\"]",
            "formats = [\"pcd\"]\npng_row_scale = 40",
            "sink[0].png_row_scale",
        ),
        (
            "[\"left\", \"right\"]",
            "[\"left\", \"rear\"]",
            "fusion.sensors[1]",
        ),
        ("metadata = \"right.json\"", "", "sensor[1].metadata"),
    ] {
        match config_error(&GOOD_CONFIG.replace(from, to)) {
            ConfigError::Invalid { key: k, .. } => assert_eq!(k, key),
            other => panic!("expected an invalid `{key}`, got {other}"),
        }
    }
}

#[test]
fn binary_check_config_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let (_, metas) = write_capture(dir.path(), "demo.pcap", &sim().pcap);
    let good = GOOD_CONFIG
        .replace("left.json", &metas[0].display().to_string())
        .replace("right.json", &metas[1].display().to_string());
    let check = |text: &str| {
        let path = dir.path().join("twinfuse.toml");
        std::fs::write(&path, text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_twinfuse"))
            .arg("check-config")
            .arg(&path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!stderr.contains("panicked"), "{stderr}");
        (out.status.success(), stderr)
    };
    let (ok, stderr) = check(&good);
    assert!(ok, "{stderr}");
    for (from, to, key) in [
        (
            "name = \"right\"",
            "name = \"right\"\ncolour = \"red\"",
            "colour",
        ),
        ("rate_hz = 100", "rate_hz = -3", "daemon.rate_hz"),
    ] {
        let (ok, stderr) = check(&good.replace(from, to));
        assert!(
            !ok && stderr.contains(key) && stderr.contains("twinfuse.toml"),
            "{stderr}"
        );
    }
    // Metadata the config points at, without a key.
    let mut nested: Value = serde_json::from_str(&sim().metadata[0].1).unwrap();
    nested["lidar_data_format"]
        .as_object_mut()
        .unwrap()
        .remove("pixels_per_column");
    std::fs::write(&metas[0], nested.to_string()).unwrap();
    let (ok, stderr) = check(&good);
    assert!(
        !ok && stderr.contains("sensor[0].metadata")
            && stderr.contains("lidar_data_format.pixels_per_column"),
        "{stderr}"
    );
}
