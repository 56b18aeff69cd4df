//! The daemon's live Livox path against emulated devices on loopback (a fixed AVIA and a
//! HORIZON at once): discovery by broadcast, handshake naming the bound ports, heartbeats,
//! sampling, point packets with kernel receive times into frames, and reconnection after
//! the AVIA stops answering and comes back. Short timers keep the run near four seconds.

use std::net::{Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use twinfuse::config::{
    Config, DaemonConfig, LivoxConfig, LivoxModel, RoadsideConfig, SensorConfig,
};
use twinfuse::pipeline::live::start_live_with;
use twinfuse::time::ClockSource;
use twinfuse_livox::DeviceType;
use twinfuse_sim::livox::{EmulatorStamps, LivoxEmulator, LivoxEmulatorConfig};
use twinfuse_sim::scene::Scene;

fn device(name: &str, model: LivoxModel, code: &str, z: f64) -> SensorConfig {
    let mut l = LivoxConfig::new(model);
    l.broadcast_code = Some(code.into());
    l.host_ip = Some(Ipv4Addr::LOCALHOST);
    l.broadcast_port = 0;
    l.data_port = Some(0);
    l.cmd_port = Some(0);
    l.heartbeat_period_ms = 100;
    l.heartbeat_timeout_ms = 400;
    l.reconnect_backoff_ms = 100;
    let mut s = SensorConfig::livox(name, l);
    s.extrinsic.xyz = [0.0, 0.0, z];
    s
}

/// An emulated device on the street scene, free-running, broadcasting to `port`.
fn emulate(port: u16, dev: DeviceType, code: &str, z: f64) -> LivoxEmulator {
    LivoxEmulator::start(LivoxEmulatorConfig {
        device_type: dev,
        broadcast_code: code.into(),
        broadcast_to: SocketAddr::new(Ipv4Addr::LOCALHOST.into(), port),
        position: [0.0, 0.0, z],
        scene: Scene::street(),
        stamps: EmulatorStamps::NoSync,
        imu: false,
        playback: None,
    })
    .unwrap()
}

/// The fixed AVIA 4 m up and the HORIZON 2 m up, with `roadside` as given.
fn avia_and_horizon(roadside: Option<RoadsideConfig>, base_dir: PathBuf) -> Config {
    Config {
        daemon: DaemonConfig::default(),
        sensors: vec![
            device("avia", LivoxModel::Avia, "3WEDH7600101621", 4.0),
            device("horizon", LivoxModel::Horizon, "1HDDH1200100801", 2.0),
        ],
        fusion: None,
        serial: Vec::new(),
        sinks: Vec::new(),
        roadside,
        base_dir,
    }
}

fn wait_until(deadline: Duration, mut f: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + deadline;
    while Instant::now() < end {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    f()
}

#[test]
fn avia_and_horizon_live_with_a_device_that_stops_and_comes_back() {
    let cfg = avia_and_horizon(None, PathBuf::new());
    let batches = Arc::new(Mutex::new(Vec::new()));
    let b = batches.clone();
    let live = start_live_with(&cfg, Vec::new(), move |p| {
        p.on_batch(move |batch| {
            b.lock().unwrap().push((
                batch.sensor,
                batch.len(),
                batch.stamp.source,
                Instant::now(),
            ))
        })
    })
    .unwrap();
    let links = live.livox_links.clone();
    assert_eq!(links.len(), 2);
    let emulator =
        |i: usize, dev: DeviceType, code: &str, z: f64| emulate(links[i].1.broadcast, dev, code, z);
    let avia = emulator(0, DeviceType::Avia, "3WEDH7600101621", 4.0);
    let horizon = emulator(1, DeviceType::Horizon, "1HDDH1200100801", 2.0);
    let stats = |i: usize| *links[i].2.lock().unwrap();
    let frames_of = |sensor: u16| {
        batches
            .lock()
            .unwrap()
            .iter()
            .filter(|b| b.0 == sensor && b.1 > 0)
            .count()
    };
    assert!(
        wait_until(Duration::from_secs(3), || frames_of(0) >= 2
            && frames_of(1) >= 2),
        "no frames: {:?} {:?}",
        stats(0),
        stats(1)
    );
    assert!(stats(0).connected && stats(1).connected);
    assert!(stats(0).sampling_started >= 1 && stats(0).heartbeat_acks >= 1);

    // The AVIA stops answering: the daemon notices the missing heartbeat ACKs...
    avia.set_silent(true);
    assert!(wait_until(Duration::from_secs(2), || stats(0).disconnects >= 1));
    std::thread::sleep(Duration::from_millis(200));
    let silent_since = Instant::now();
    // ... and, when it is back (as a restarted device), handshakes again and gets data.
    avia.set_silent(false);
    assert!(wait_until(Duration::from_secs(3), || stats(0).connects >= 2));
    assert!(wait_until(Duration::from_secs(2), || {
        batches
            .lock()
            .unwrap()
            .iter()
            .any(|b| b.0 == 0 && b.1 > 0 && b.3 > silent_since)
    }));
    let summary = live.stop();
    let (avia_truth, horizon_truth) = (avia.stop(), horizon.stop());
    // The HORIZON was never disturbed.
    assert_eq!(stats(1).disconnects, 0);
    assert_eq!(stats(1).connects, 1);
    assert!(avia_truth.handshakes >= 2 && horizon_truth.handshakes == 1);
    let reports = &summary.processor.livox;
    for (r, truth) in reports.iter().zip([&avia_truth, &horizon_truth]) {
        assert_eq!(r.decode.errors.total(), 0, "{}", r.name);
        // Loopback may drop datagrams when the two cores are busy (it did drop more than a
        // fifth once in a full test run), never invent any.
        assert!(r.decode.packets <= truth.packets);
        assert!(
            r.decode.packets * 2 >= truth.packets,
            "{}: {} of {}",
            r.name,
            r.decode.packets,
            truth.packets
        );
        assert_eq!(r.decode.by_data_type[2], r.decode.packets);
        assert!(truth.hits > 0);
    }
    // Free-running device clocks, mapped through kernel receive times.
    let all = batches.lock().unwrap();
    assert!(all.iter().all(|b| b.2 == ClockSource::FreeRunning));
}

/// Live, the roadside guarantee stage runs on the two Livox scanners as it does in replay:
/// it builds its base map from the fixed AVIA, takes every HORIZON frame (here without GNSS
/// and AHRS, so each is refused for want of nav, with that reason) and writes its files when
/// the daemon stops.
#[test]
fn the_roadside_stage_runs_live_and_writes_its_files_at_stop() {
    let dir = tempfile::tempdir().unwrap();
    let roadside: RoadsideConfig = toml::from_str(
        r#"
        fixed = "avia"
        probe = "horizon"
        gnss = "gnss"
        ahrs = "ahrs"
        fixed_pose = { lat_deg = 35.68, lon_deg = 139.76, h_m = 40.0, heading_deg = 90.0 }
        map_frame = { jprcs_zone = 9 }
        base_map = { seconds = 0.5 }
        vehicle_size_m = [4.4, 1.8, 1.5]
        output = "out"
        "#,
    )
    .unwrap();
    let cfg = avia_and_horizon(Some(roadside), dir.path().to_path_buf());
    let records = Arc::new(Mutex::new(Vec::new()));
    let r = records.clone();
    let live = start_live_with(&cfg, Vec::new(), move |p| {
        assert!(
            p.roadside().is_some(),
            "no roadside stage in the live processor"
        );
        p.on_guarantee(move |rec| r.lock().unwrap().push(rec.reason.clone()))
    })
    .unwrap();
    let links = live.livox_links.clone();
    let emulator =
        |i: usize, dev: DeviceType, code: &str, z: f64| emulate(links[i].1.broadcast, dev, code, z);
    let avia = emulator(0, DeviceType::Avia, "3WEDH7600101621", 4.0);
    let horizon = emulator(1, DeviceType::Horizon, "1HDDH1200100801", 2.0);
    let nav_refusals = || {
        records
            .lock()
            .unwrap()
            .iter()
            .filter(|r| r.as_deref().is_some_and(|r| r.starts_with("nav:")))
            .count()
    };
    assert!(
        wait_until(Duration::from_secs(5), || nav_refusals() >= 2),
        "{:?}",
        records.lock().unwrap()
    );
    let summary = live.stop();
    avia.stop();
    horizon.stop();
    let stats = summary.processor.roadside.expect("roadside stats");
    assert!(
        stats.fixed_frames >= 5 && stats.mobile_frames >= 2,
        "{stats:?}"
    );
    assert!(stats.no_nav >= 2, "{stats:?}");
    assert_eq!(stats.guaranteed, 0, "{stats:?}");
    let out = dir.path().join("out");
    for f in ["guarantee.jsonl", "map.pcd", "map.png", "map.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
}
