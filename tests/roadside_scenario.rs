//! The simulated roadside scenario through the daemon's replay: the generated
//! `roadside.toml` with both Livox captures and both serial logs decodes with zero errors
//! into as many frames per Livox sensor as the scenario has, and nav records from both
//! serial devices; and on a short run the guarantees meet issue 7's accuracy goals with no
//! false guarantee. Generated on the spot, so this always runs.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use twinfuse::config::Config;
use twinfuse::pipeline::serial_replay::{LOG_CHUNK, feed_serial_logs, parse_serial_arg};
use twinfuse::pipeline::{ReplayOptions, add_sinks, build_processor, load_sensors, replay};
use twinfuse_sim::livox::POINT_INTERVAL_NS;
use twinfuse_sim::roadside::{
    CONFIG_FILE, FACTS_FILE, ProbeFrameTruth, RoadsideOptions, ScenarioFacts, TRUTH_FILE, generate,
};

/// Frame indices the fixed AVIA's stamps (true TAI) fall in; the simulator's own truth
/// only covers the mobile frames.
fn fixed_frames(f: &ScenarioFacts) -> usize {
    let samples = (f.duration_s * 1e9) as u64 / POINT_INTERVAL_NS / 96 * 96;
    let first = f.start_tai_ns.div_euclid(f.frame_period_ns);
    let last =
        (f.start_tai_ns + ((samples - 1) * POINT_INTERVAL_NS) as i64).div_euclid(f.frame_period_ns);
    (last - first + 1) as usize
}

fn run(dir: &Path, f: &ScenarioFacts) {
    let cfg = Config::load(&dir.join(CONFIG_FILE)).unwrap();
    let setups = load_sensors(&cfg, false).unwrap();
    let mut processor = build_processor(&cfg, &setups).unwrap();
    add_sinks(&cfg, &mut processor).unwrap();
    let names: Vec<&str> = cfg.serial.iter().map(|s| s.name.as_str()).collect();
    let logs = [
        format!("gnss={}", dir.join(&f.probe.gnss_log).display()),
        format!("ahrs={}", dir.join(&f.probe.ahrs_log).display()),
    ]
    .iter()
    .map(|a| parse_serial_arg(a, &names).unwrap())
    .collect::<Vec<_>>();
    feed_serial_logs(&mut processor, &logs, LOG_CHUNK).unwrap();
    let captures = [
        dir.join(&f.fixed.lidar.capture),
        dir.join(&f.probe.lidar.capture),
    ];
    let opts = ReplayOptions {
        speed: None,
        progress: false,
        queue_capacity: cfg.daemon.queue_capacity,
    };
    let report = replay(processor, &captures, cfg.daemon.rate_hz, &opts);
    assert!(report.errors.is_empty(), "{:?}", report.errors);
    let s = &report.summary;
    assert_eq!(s.unrouted, 0);

    let truth: Vec<ProbeFrameTruth> = std::fs::read_to_string(dir.join(TRUTH_FILE))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let packets = (f.duration_s * 1e9) as u64 / POINT_INTERVAL_NS / 96;
    for (name, frames) in [("fixed", fixed_frames(f)), ("probe", truth.len())] {
        let l = s.livox.iter().find(|l| l.name == name).unwrap();
        assert_eq!(l.decode.errors.total(), 0, "{name}: {:?}", l.errors);
        assert!(l.errors.is_empty(), "{name}: {:?}", l.errors);
        assert_eq!(l.unplaced_packets, 0, "{name}");
        assert_eq!(l.decode.packets, packets, "{name}");
        assert_eq!(l.frames.frames as usize, frames, "{name}");
        assert_eq!(l.frames.late_points, 0, "{name}");
    }
    // The probe's points are the truth's points, frame for frame in total.
    let probe = s.livox.iter().find(|l| l.name == "probe").unwrap();
    let truth_points: u64 = truth
        .iter()
        .map(|t| t.static_points + t.dynamic_points)
        .sum();
    assert_eq!(probe.frames.points, truth_points);

    let epochs = (f.duration_s * 10.0).round() as u64;
    for (name, samples) in [("gnss", epochs), ("ahrs", epochs * 10)] {
        let d = s.serial.iter().find(|d| d.name == name).unwrap();
        let st = &d.stats;
        assert_eq!(
            (st.framing_errors, st.data_errors, st.message_errors),
            (0, 0, 0),
            "{name}: {:?}",
            st.errors
        );
        assert_eq!(st.nav.samples, samples, "{name}");
        assert_eq!(st.nav.unstamped, 0, "{name}");
        assert_eq!(st.nav.stamped_gnss_time, samples, "{name}");
    }
    let gnss = &s
        .serial
        .iter()
        .find(|d| d.name == "gnss")
        .unwrap()
        .stats
        .nav;
    assert_eq!((gnss.fixes, gnss.high_precision), (epochs, epochs));
    let ahrs = &s
        .serial
        .iter()
        .find(|d| d.name == "ahrs")
        .unwrap()
        .stats
        .nav;
    assert_eq!(
        (ahrs.attitudes, ahrs.imu_samples),
        (epochs * 10, epochs * 10)
    );

    // Nav records reached the nav sink from both devices.
    let nav = std::fs::read_to_string(cfg.resolve(Path::new("out/nav/nav.jsonl"))).unwrap();
    let devices: BTreeSet<String> = nav
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["device"].as_str().unwrap().to_owned()
        })
        .collect();
    assert_eq!(devices, ["ahrs".to_owned(), "gnss".to_owned()].into());
}

#[test]
fn the_roadside_scenario_replays_with_zero_errors() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = RoadsideOptions::new(21, 2.0);
    opts.clock_offset_ns = Some(87_654_321);
    let f = generate(&opts, dir.path()).unwrap();
    run(dir.path(), &f);
}

/// The brief's command lines: `twinfuse sim --scenario ...` writes the directory and
/// `twinfuse replay` with its config, both captures and both logs exits cleanly.
#[test]
fn the_feature_poor_variant_from_the_cli_replays_with_zero_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let exe = env!("CARGO_BIN_EXE_twinfuse");
    let sim = Command::new(exe)
        .args([
            "sim",
            "--scenario",
            "roadside-feature-poor",
            "--seconds",
            "5",
        ])
        .args(["--seed", "22", "--clock-offset-ms", "-41.5", "--out"])
        .arg(d)
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let f: ScenarioFacts =
        serde_json::from_str(&std::fs::read_to_string(d.join(FACTS_FILE)).unwrap()).unwrap();
    assert!(f.feature_poor);
    assert_eq!((f.seed, f.probe.clock_offset_ns), (22, -41_500_000));
    // The guarantee stage ran on every probe frame, and in a scene with nothing to register
    // against and nothing moving but the probe it vouches for nothing falsely.
    let e = replay_and_evaluate(d);
    assert!(e["frames_in_truth"].as_u64().unwrap() >= 40, "{e}");
    assert_eq!(e["frames_evaluated"], e["frames_in_truth"], "{e}");
    assert_eq!(e["false_guarantees"], 0, "{e}");
    run(d, &f);
}

/// Runs `twinfuse replay` and `twinfuse evaluate` on a scenario directory; the evaluation.
fn replay_and_evaluate(d: &Path) -> serde_json::Value {
    replay_and_evaluate_as(d, CONFIG_FILE, "out/roadside")
}

/// As [`replay_and_evaluate`] with the config `config` (in `d`), whose roadside output is
/// `output` (relative to `d`).
fn replay_and_evaluate_as(d: &Path, config: &str, output: &str) -> serde_json::Value {
    let exe = env!("CARGO_BIN_EXE_twinfuse");
    let replay = Command::new(exe)
        .arg("replay")
        .arg("--config")
        .arg(d.join(config))
        .arg(d.join("roadside.pcap"))
        .arg(d.join("probe.pcap"))
        .arg("--serial")
        .arg(format!("gnss={}", d.join("probe.ubx").display()))
        .arg("--serial")
        .arg(format!("ahrs={}", d.join("probe.mtb").display()))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&replay.stderr);
    assert!(replay.status.success(), "{stderr}");
    assert!(!stderr.contains("error:"), "{stderr}");
    // The run's summary accounts for the stage.
    assert!(
        stderr.contains("roadside: ") && stderr.contains(" probe frames; "),
        "{stderr}"
    );
    let json = d.join(output).join("evaluation.json");
    let eval = Command::new(exe)
        .args(["evaluate", "--scenario"])
        .arg(d)
        .arg("--output")
        .arg(d.join(output))
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap()
}

/// Seven seconds down the south straight (three of them build the base map): the position
/// guarantees are within issue 7's 3 cm mean and 6 cm max, every time guarantee is correct,
/// and there are enough of both that a regression shows.
#[test]
fn on_the_south_straight_the_guarantees_meet_the_accuracy_goals() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = RoadsideOptions::new(2, 7.0);
    opts.clock_offset_ns = Some(-63_000_000);
    generate(&opts, dir.path()).unwrap();
    let e = replay_and_evaluate(dir.path());
    let n = |k: &str| e[k].as_u64().unwrap();
    assert!(n("position_guaranteed") >= 15, "{e}");
    assert!(n("time_guaranteed") >= 15, "{e}");
    assert_eq!(n("false_guarantees"), 0, "{e}");
    assert_eq!(n("false_time_guarantees"), 0, "{e}");
    let r = &e["residual_registration_m"];
    assert!(r["mean"].as_f64().unwrap() <= 0.03, "{e}");
    assert!(r["max"].as_f64().unwrap() <= 0.06, "{e}");
    // Where the probe saw too little floor and the fixed scanner not its roof, the height
    // came from the floor the base map surveyed (6 frames on this run), and those
    // guarantees are among the ones checked above.
    let records = std::fs::read_to_string(dir.path().join("out/roadside/guarantee.jsonl")).unwrap();
    let from_floor = records
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|r| r["height_from"] == "floor" && r["position_guaranteed"] == true)
        .count();
    assert!(
        from_floor >= 3,
        "{from_floor} guarantees with the height from the floor"
    );
}

/// The base map one run built is saved beside its records; a second run that loads it
/// (`base_map = { pcd = ... }`) has no warm-up and guarantees frames the first run spent
/// building the map, with no false guarantee.
#[test]
fn a_base_map_saved_by_one_run_is_loaded_by_the_next_without_warm_up() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut opts = RoadsideOptions::new(2, 5.0);
    opts.clock_offset_ns = Some(-63_000_000);
    generate(&opts, d).unwrap();
    let first = replay_and_evaluate(d);
    let warm_up = first["warm_up_frames"].as_u64().unwrap();
    assert!(warm_up >= 20, "{first}");
    let saved = d.join("out/roadside/base_map.pcd");
    let points = twinfuse_spatial::pcd::read(&saved).unwrap();
    assert!(points.len() > 10_000, "{} base map points", points.len());

    let text = std::fs::read_to_string(d.join(CONFIG_FILE)).unwrap();
    let from = "base_map = { seconds = 3.0 }";
    assert!(text.contains(from), "{text}");
    let reuse = text
        .replace(from, "base_map = { pcd = \"out/roadside/base_map.pcd\" }")
        .replace("output = \"out/roadside\"", "output = \"reuse/roadside\"");
    std::fs::write(d.join("reuse.toml"), reuse).unwrap();
    let second = replay_and_evaluate_as(d, "reuse.toml", "reuse/roadside");
    let n = |k: &str| second[k].as_u64().unwrap();
    assert_eq!(n("warm_up_frames"), 0, "{second}");
    assert_eq!(n("false_guarantees"), 0, "{second}");
    assert!(
        n("position_guaranteed") > first["position_guaranteed"].as_u64().unwrap(),
        "{second}"
    );
    // Some of the frames the first run spent building the map are guaranteed now.
    let records = std::fs::read_to_string(d.join("reuse/roadside/guarantee.jsonl")).unwrap();
    let early = records
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|r| r["seq"].as_u64().unwrap() < warm_up && r["position_guaranteed"] == true)
        .count();
    assert!(
        early >= 5,
        "{early} of the first {warm_up} frames guaranteed"
    );
    // A loaded map is not written again.
    assert!(!d.join("reuse/roadside/base_map.pcd").exists());
}
