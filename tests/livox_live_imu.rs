//! The live Livox path with an emulated AVIA stamping on PTP and pushing IMU packets at
//! 200 Hz: frames come out on the PTP clock (UTC grandmaster, host's own clock, so within
//! a second of the host's TAI), and the IMU packets are decoded and stamped as nav records.

use std::net::{Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

use twinfuse::config::{Config, DaemonConfig, LivoxConfig, LivoxModel, PtpTimescale, SensorConfig};
use twinfuse::pipeline::live::start_live_with;
use twinfuse::time::{ClockSource, Timestamp};
use twinfuse_livox::DeviceType;
use twinfuse_sim::livox::{EmulatorStamps, LivoxEmulator, LivoxEmulatorConfig};
use twinfuse_sim::scene::Scene;

#[test]
fn ptp_stamped_avia_with_imu_at_200_hz() {
    let mut l = LivoxConfig::new(LivoxModel::Avia);
    l.broadcast_code = Some("3WEDH7600101621".into());
    l.host_ip = Some(Ipv4Addr::LOCALHOST);
    l.broadcast_port = 0;
    l.data_port = Some(0);
    l.cmd_port = Some(0);
    l.heartbeat_period_ms = 100;
    let mut s = SensorConfig::livox("avia", l);
    s.ptp_timescale = PtpTimescale::Utc;
    let cfg = Config {
        daemon: DaemonConfig::default(),
        sensors: vec![s],
        fusion: None,
        roadside: None,
        serial: Vec::new(),
        sinks: Vec::new(),
        base_dir: PathBuf::new(),
    };
    let batches = Arc::new(Mutex::new(Vec::new()));
    let b = batches.clone();
    let live = start_live_with(&cfg, Vec::new(), move |p| {
        p.on_batch(move |batch| b.lock().unwrap().push((batch.len(), batch.stamp)))
    })
    .unwrap();
    let broadcast = live.livox_links[0].1.broadcast;
    let avia = LivoxEmulator::start(LivoxEmulatorConfig {
        device_type: DeviceType::Avia,
        broadcast_code: "3WEDH7600101621".into(),
        broadcast_to: SocketAddr::new(Ipv4Addr::LOCALHOST.into(), broadcast),
        position: [0.0, 0.0, 4.0],
        scene: Scene::street(),
        stamps: EmulatorStamps::Ptp,
        imu: true,
        playback: None,
    })
    .unwrap();
    let end = std::time::Instant::now() + Duration::from_secs(3);
    while std::time::Instant::now() < end && avia.truth().imu_packets < 200 {
        std::thread::sleep(Duration::from_millis(20));
    }
    let summary = live.stop();
    let truth = avia.stop();
    let now_tai = Timestamp::from_unix_utc_ns(
        SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .unwrap()
            .as_nanos() as i64,
    );
    assert!(truth.imu_packets >= 200, "{truth:?}");
    // 200 Hz against 2 500 point packets/s.
    let ratio = truth.packets as f64 / truth.imu_packets as f64;
    assert!((11.0..14.0).contains(&ratio), "{ratio}");
    let r = &summary.processor.livox[0];
    assert_eq!(r.decode.errors.total(), 0);
    assert!(r.decode.imu_samples <= truth.imu_packets);
    assert!(r.decode.imu_samples * 2 >= truth.imu_packets, "{r:?}");
    assert_eq!(r.decode.by_data_type[6], r.decode.imu_samples);
    assert_eq!(r.decode.by_timestamp_type[1], r.decode.packets);
    assert_eq!(r.imu_records + r.imu_unplaced, r.decode.imu_samples);
    assert!(r.imu_records > 0);
    let all = batches.lock().unwrap();
    assert!(all.iter().any(|(n, _)| *n > 0));
    for (_, stamp) in all.iter() {
        assert_eq!(stamp.source, ClockSource::Ptp);
        assert!(now_tai.diff_ns(stamp.t).abs() < 5_000_000_000, "{stamp:?}");
    }
}
