//! The live path against fake sensors on loopback: metadata and configuration over HTTP,
//! UDP packets with kernel receive timestamps, unknown sources dropped and counted, and the
//! demo end to end in a short run.

use std::net::UdpSocket;
use std::sync::atomic::AtomicBool;

use twinfuse::config::Config;
use twinfuse::demo::{DemoOptions, run_demo};
use twinfuse::pipeline::live::start_live;
use twinfuse::pipeline::load_sensors;
use twinfuse_sim::http_sensor::FakeOusterHttp;
use twinfuse_sim::{LiveStreamer, SimConfig, Simulation};

#[test]
fn run_reaches_a_fake_sensor_from_its_address_alone() {
    let mut sim_cfg = SimConfig::dual_os1_32_demo();
    sim_cfg.sensors.truncate(1);
    let sim = Simulation::new(sim_cfg, 0.3).unwrap();
    let info = sim.ouster(0).unwrap().info().clone();
    let fake = FakeOusterHttp::start(info.to_json()).unwrap();
    let text = format!(
        r#"
[daemon]
rate_hz = 200
[[sensor]]
name = "os1"
kind = "ouster"
host = "{}"
bind = "127.0.0.1:0"
imu_bind = "127.0.0.1:0"
source = "127.0.0.1"
configure = {{ udp_dest = "127.0.0.1", lidar_mode = "1024x20", timestamp_mode = "TIME_FROM_PTP_1588" }}
"#,
        fake.addr()
    );
    let cfg = Config::parse(&text, "live.toml".as_ref(), "".as_ref()).unwrap();
    let setups = load_sensors(&cfg, true).unwrap();
    // The configuration was pushed before the metadata was read.
    let posts = fake.config_posts();
    assert_eq!(posts.len(), 1);
    assert_eq!(posts[0]["udp_dest"], "127.0.0.1");
    assert_eq!(posts[0]["timestamp_mode"], "TIME_FROM_PTP_1588");
    assert_eq!(setups[0].info.prod_sn, info.prod_sn);

    let live = start_live(&cfg, setups).unwrap();
    let (lidar, _) = live.sensor_addrs[0];
    // A datagram from a source the config does not name is dropped and counted.
    let stranger = UdpSocket::bind("127.0.0.2:0").unwrap();
    stranger.send_to(&[0u8; 64], lidar).unwrap();
    let stop = AtomicBool::new(false);
    let sent = LiveStreamer::new(vec![lidar], 1.0)
        .unwrap()
        .run(&sim, &stop)
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(200));
    let summary = live.stop();
    let r = &summary.processor.sensor_reports[0];
    assert_eq!(r.stats.lidar_packets, sent.packets_sent);
    assert_eq!(r.stats.lidar_errors, 0);
    assert!(r.stats.scans >= 4, "{} scans", r.stats.scans);
    let (_, counters, dropped) = summary
        .sockets
        .iter()
        .find(|(a, _, _)| *a == lidar)
        .unwrap();
    assert_eq!(counters.dropped_unknown_source, 1);
    assert_eq!(counters.no_kernel_timestamp, 0);
    assert_eq!(*dropped, 0);
}

#[test]
fn demo_runs_end_to_end() {
    let out = tempfile::tempdir().unwrap();
    let opts = DemoOptions {
        seconds: 0.6,
        out: out.path().join("demo-out"),
        ..DemoOptions::default()
    };
    let s = run_demo(&opts).unwrap();
    let f = s.live.processor.fusion.as_ref().unwrap();
    assert!(f.complete >= 8, "{} complete fused frames", f.complete);
    assert_eq!(s.pairs_checked, s.pairs_correct);
    assert!(s.pairs_checked >= 8);
    // Both sensors' stamps within 5 ms of the true frame start (PTP and free-running).
    for e in &s.stamp_errors {
        assert!(e.frames >= 8, "{}: {} frames", e.name, e.frames);
        assert!(e.max_abs_ns < 5_000_000, "{}: {} ns", e.name, e.max_abs_ns);
    }
    let names: Vec<String> = std::fs::read_dir(&opts.out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    for suffix in [".pcd", "_range.png", "_intensity.png"] {
        let n = names.iter().filter(|n| n.ends_with(suffix)).count();
        assert_eq!(n as u64, f.frames, "{suffix}");
    }
    let pcd = std::fs::read(opts.out.join("fused_000001.pcd")).unwrap();
    let header = String::from_utf8_lossy(&pcd[..400]);
    assert!(
        header.contains("WIDTH 1024") && header.contains("HEIGHT 64"),
        "{header}"
    );
}
