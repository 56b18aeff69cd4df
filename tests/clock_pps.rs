//! PPS-stamped LiDAR with its seconds from the GNSS receiver (issue 6, "PPS with UBX
//! TIM-TP"): a Livox counting nanoseconds since each PPS edge (timestamp type 4) and a
//! u-blox receiver announcing each edge in TIM-TP, both fed through the daemon's processor
//! as the live path feeds it, on a host whose clock is 3.4 s behind GNSS time. The labels
//! give the right second; without them the host clock gives the wrong one, flagged.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use twinfuse::batch::PointBatch;
use twinfuse::config::Config;
use twinfuse::ingest::{Datagram, DatagramOrigin, SerialChunk};
use twinfuse::pipeline::build_processor;
use twinfuse::time::gps::tai_from_week_tow;
use twinfuse::time::{ClockSource, Timestamp};
use twinfuse_livox::{DataHeader, DataType, RawReturn, StatusCode, TimestampType, emit_points};
use twinfuse_ubx::{TimTp, write_ubx_frame};

const S: i64 = 1_000_000_000;
const WEEK: u16 = 2400;
/// The host clock lags GNSS time by this much.
const HOST_BEHIND_NS: i64 = 3_400_000_000;

const CONFIG: &str = r#"
[[sensor]]
name = "avia"
kind = "livox"
[sensor.livox]
model = "avia"
ip = "192.168.1.154"
data_port = 56001
frame_period_ms = 100.0

[[serial]]
name = "gnss"
kind = "ublox"
path = "/dev/null"
baud = 460800
"#;

fn pulse_tai(k: i64) -> Timestamp {
    tai_from_week_tow(WEEK.into(), (100 + k) * S).unwrap()
}

fn host(tai: Timestamp) -> Timestamp {
    tai.saturating_add_ns(-HOST_BEHIND_NS)
}

fn tim_tp(k: i64) -> Vec<u8> {
    let tp = TimTp {
        tow_ms: u32::try_from((100 + k) * 1000).unwrap(),
        tow_sub_ms: 0,
        q_err_ps: 4_000,
        week: WEEK,
        // GNSS time base, UTC available; GPS reference.
        flags: 0x02,
        ref_info: 0x00,
    };
    let mut out = Vec::new();
    write_ubx_frame(0x0D, 0x01, &tp.emit(), &mut out).unwrap();
    out
}

fn pps_packet(sub_ns: u64) -> Vec<u8> {
    let header = DataHeader::single_lidar(
        StatusCode(0),
        TimestampType::Pps,
        DataType::ExtendedCartesian,
        sub_ns.to_le_bytes(),
    );
    let returns = vec![
        RawReturn::Cartesian {
            x_mm: 5_000,
            y_mm: 0,
            z_mm: 0,
            reflectivity: 40,
            tag: 0x10,
        };
        96
    ];
    let mut out = vec![0; 1500];
    let n = emit_points(&header, &returns, &mut out).unwrap();
    out.truncate(n);
    out
}

/// Runs edges 0..4 (a packet 0.3 s after each edge); with `labels`, a TIM-TP 0.2 s after
/// each edge announces the next one (and one before edge 0 announces it).
fn run(labels: bool) -> (Vec<PointBatch>, String) {
    let cfg = Config::parse(CONFIG, "pps.toml".as_ref(), "".as_ref()).unwrap();
    let mut p = build_processor(&cfg, &[]).unwrap();
    let got = Arc::new(Mutex::new(Vec::new()));
    let g = got.clone();
    p.on_batch(move |b| g.lock().unwrap().push(b.clone()));
    let src: SocketAddr = "192.168.1.154:60001".parse().unwrap();
    let dst: SocketAddr = "192.168.1.50:56001".parse().unwrap();
    let origin = DatagramOrigin::Live { local: dst };
    let mut offset = 0;
    for k in 0..4 {
        if labels {
            let bytes = tim_tp(k);
            let chunk = SerialChunk {
                host_rx: Some(host(pulse_tai(k).saturating_add_ns(-800_000_000))),
                offset,
                session: 1,
                bytes,
            };
            offset += chunk.bytes.len() as u64;
            p.handle_serial(0, &chunk, Duration::from_secs(k as u64));
        }
        let sub = 300_000_000;
        let d = Datagram {
            src,
            dst,
            // 0.4 ms on the wire after the packet's last sample.
            host_rx: host(pulse_tai(k).saturating_add_ns(sub + 400_000 + 400_000)),
            payload: pps_packet(sub as u64),
        };
        p.handle(&d, &origin);
    }
    let summary = p.finish(host(pulse_tai(5)));
    let clock = summary.livox[0].clock.clone();
    if labels {
        assert_eq!(summary.serial[0].stats.pulse_labels, 4);
    }
    let batches = std::mem::take(&mut *got.lock().unwrap());
    (batches, clock)
}

#[test]
fn tim_tp_labels_give_pps_stamps_their_gnss_second() {
    let (batches, clock) = run(true);
    assert_eq!(clock, "PPS, seconds from the GNSS receiver's TIM-TP labels");
    assert_eq!(batches.len(), 4);
    for (k, b) in batches.iter().enumerate() {
        // qErr +4 ns moves the edge; the first point is 0.3 s after it.
        let want = pulse_tai(k as i64).ns() + 4 + 300_000_000;
        let first = b.stamp.t.ns() + i64::from(b.t_rel_ns[0]);
        assert_eq!(first, want, "edge {k}");
        assert_eq!(b.stamp.source, ClockSource::Pps);
        assert!(b.stamp.flags.is_empty());
    }
}

#[test]
fn without_labels_the_host_clock_picks_the_second() {
    let (batches, clock) = run(false);
    assert_eq!(clock, "PPS only, whole seconds from the host clock");
    assert_eq!(batches.len(), 4);
    for (k, b) in batches.iter().enumerate() {
        let first = b.stamp.t.ns() + i64::from(b.t_rel_ns[0]);
        // 3.4 s behind: the nearest host second is 3 s early, and nothing can tell.
        assert_eq!(
            first,
            pulse_tai(k as i64).ns() + 300_000_000 - 3 * S,
            "edge {k}"
        );
    }
}
