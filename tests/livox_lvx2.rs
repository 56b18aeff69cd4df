//! LVX2 replay through the daemon: no real LVX2 file exists, so the test writes one with the
//! driver's LVX2 writer from the real Tele-15 capture's point packets (one package per
//! packet, 50 ms frames, as Livox Viewer 2 records) and checks that replaying it gives the
//! same frames and points as replaying the pcap of the same packets.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use etherparse::{SlicedPacket, TransportSlice};
use pcap_file::pcap::PcapReader;
use twinfuse::batch::PointBatch;
use twinfuse::config::{Config, DaemonConfig, LivoxConfig, LivoxModel, SensorConfig};
use twinfuse::pipeline::inspect::inspect;
use twinfuse::pipeline::{ReplayOptions, build_processor, replay};
use twinfuse_livox::lvx::LvxExtrinsic;
use twinfuse_livox::lvx::v2::{DeviceInfo, Package, PointType};
use twinfuse_livox::lvx::v2_write::Lvx2Writer;
use twinfuse_livox::{DataPacket, DataType};

const TELE15: &str = "livox/tele15_ptp_type2_imu_first600.pcap";
const LIDAR_ID: u32 = 0x0A_DE_01_0C;

fn config() -> Config {
    let mut l = LivoxConfig::new(LivoxModel::Tele15);
    l.frame_period_ms = 50.0;
    let mut s = SensorConfig::livox("tele15", l);
    s.ptp_timescale = twinfuse::config::PtpTimescale::Utc;
    Config {
        daemon: DaemonConfig::default(),
        sensors: vec![s],
        fusion: None,
        roadside: None,
        serial: Vec::new(),
        sinks: Vec::new(),
        base_dir: PathBuf::new(),
    }
}

fn udp_payloads(pcap: &Path) -> Vec<Vec<u8>> {
    let mut r = PcapReader::new(std::fs::File::open(pcap).unwrap()).unwrap();
    let mut out = Vec::new();
    while let Some(p) = r.next_packet() {
        let p = p.unwrap();
        let s = SlicedPacket::from_ethernet(&p.data).unwrap();
        if let Some(TransportSlice::Udp(u)) = s.transport {
            out.push(u.payload().to_vec());
        }
    }
    out
}

/// The capture's point packets as an LVX2 file: PTP stamps, 14-byte points (the SDK 1
/// type-2 sample is the LVX2 type-1 point), a new frame every 50 ms of packet time.
/// `stray` adds one package from a lidar id the file does not list.
fn lvx2_of(payloads: &[Vec<u8>], stray: bool) -> (Vec<u8>, usize) {
    let device = DeviceInfo {
        lidar_sn: *b"0TFDG3U99101431\0",
        hub_sn: [0; 16],
        lidar_id: LIDAR_ID,
        lidar_type: 8,
        device_type: 2,
        extrinsic: LvxExtrinsic::default(),
    };
    let mut w = Lvx2Writer::new(50, &[device]).unwrap();
    let mut frame_end = 0u64;
    let mut packages = 0;
    for (i, p) in payloads.iter().enumerate() {
        let pkt = DataPacket::new_checked(&p[..]).unwrap();
        if pkt.data_type() != DataType::ExtendedCartesian {
            continue;
        }
        let ns = u64::from_le_bytes(pkt.timestamp_raw());
        if ns >= frame_end {
            w.begin_frame();
            frame_end = ns - ns % 50_000_000 + 50_000_000;
        }
        let mut package = Package {
            offset: 0,
            version: 0,
            lidar_id: LIDAR_ID,
            lidar_type: 8,
            timestamp_type: 1,
            timestamp_ns: ns,
            udp_counter: i as u16,
            point_type: PointType::CartesianHigh,
            frame_counter: 0,
            points: pkt.payload(),
        };
        w.push_package(&package).unwrap();
        packages += 1;
        if stray && packages == 10 {
            package.lidar_id = 7;
            w.push_package(&package).unwrap();
        }
    }
    (w.finish(), packages)
}

fn replay_batches(cfg: &Config, file: &Path) -> Vec<PointBatch> {
    let mut p = build_processor(cfg, &[]).unwrap();
    let out = Arc::new(Mutex::new(Vec::new()));
    let o = out.clone();
    p.on_batch(move |b| o.lock().unwrap().push(b.clone()));
    let opts = ReplayOptions {
        speed: None,
        progress: false,
        queue_capacity: 64,
    };
    let report = replay(p, &[file.to_path_buf()], cfg.daemon.rate_hz, &opts);
    assert!(report.errors.is_empty(), "{:?}", report.errors);
    Arc::try_unwrap(out).unwrap().into_inner().unwrap()
}

#[test]
fn lvx2_replay_gives_the_frames_of_the_pcap() {
    let Some(pcap) = twinfuse_testdata::shared_data(TELE15) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let lvx2 = dir.path().join("tele15.lvx2");
    let (bytes, packages) = lvx2_of(&udp_payloads(&pcap), false);
    assert_eq!(packages, 556);
    std::fs::write(&lvx2, bytes).unwrap();
    let cfg = config();
    let from_pcap = replay_batches(&cfg, &pcap);
    let from_lvx2 = replay_batches(&cfg, &lvx2);
    assert_eq!(from_pcap.len(), 6);
    assert_eq!(from_lvx2.len(), from_pcap.len());
    let counts = |b: &[PointBatch]| b.iter().map(PointBatch::len).collect::<Vec<_>>();
    assert_eq!(counts(&from_lvx2), counts(&from_pcap));
    assert_eq!(counts(&from_pcap).iter().sum::<usize>(), 53_376 - 32);
    for (a, b) in from_lvx2.iter().zip(&from_pcap) {
        assert_eq!(a.stamp.t, b.stamp.t);
        assert_eq!((&a.x, &a.y, &a.z), (&b.x, &b.y, &b.z));
        assert_eq!(
            (&a.reflectivity, &a.tag, &a.line),
            (&b.reflectivity, &b.tag, &b.line)
        );
        assert_eq!(a.t_rel_ns, b.t_rel_ns);
    }
}

#[test]
fn lvx2_inspect_counts_packets_and_unlisted_lidars() {
    let Some(pcap) = twinfuse_testdata::shared_data(TELE15) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let lvx2 = dir.path().join("tele15.LVX2");
    std::fs::write(&lvx2, lvx2_of(&udp_payloads(&pcap), true).0).unwrap();
    let r = inspect(&config(), &[], &[lvx2]).unwrap();
    assert_eq!(r.captures[0].datagrams, 557);
    assert!(r.captures[0].errors.is_empty());
    // The package of lidar id 7 goes to no device.
    assert_eq!(r.unrouted_datagrams, 1);
    let d = &r.livox[0].decode;
    assert_eq!(d.by_data_type, [0, 0, 556, 0, 0, 0, 0, 0, 0]);
    assert_eq!(d.by_timestamp_type, [0, 556, 0, 0, 0]);
    assert_eq!(d.returns, 53_376);
    assert_eq!(d.errors.total(), 0);
    let interval = r.livox[0].interval_estimate_ps.unwrap();
    assert!((4_150_000..4_165_000).contains(&interval), "{interval}");
}
