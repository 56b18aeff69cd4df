//! End to end on files: the roadside stage set up from a config (base map from a PCD, output
//! directory) runs the synthetic street and writes guarantee.jsonl and map.json; truth files
//! in the scenario's format are written beside; `twinfuse evaluate` reads both and reports
//! the known answers (centimetre residuals, correct time guarantees, no false guarantee).

use std::process::Command;

use twinfuse::config::Config;
use twinfuse::roadside::RoadsideStage;
use twinfuse::roadside::synthetic::RoadsideScene;
use twinfuse::time::Timestamp;
use twinfuse_sim::roadside::{
    FixedFacts, GeodeticDeg, LivoxFacts, Pose, ProbeFacts, ProbeFrameTruth, ScenarioFacts,
};
use twinfuse_spatial::{BaseMap, VoxelGrid};

const CONFIG: &str = r#"
[[sensor]]
name = "avia"
kind = "livox"
livox = { model = "avia" }

[[sensor]]
name = "horizon"
kind = "livox"
livox = { model = "horizon" }
extrinsic = { xyz = [0.8, 0.0, 1.9] }

[[serial]]
name = "gnss"
kind = "ublox"
path = "/dev/null"
baud = 115200

[[serial]]
name = "ahrs"
kind = "xsens"
path = "/dev/null"
baud = 115200

[roadside]
fixed = "avia"
probe = "horizon"
gnss = "gnss"
ahrs = "ahrs"
fixed_pose = { lat_deg = 35.68, lon_deg = 139.76, h_m = 43.0, heading_deg = 80.0 }
map_frame = { jprcs_zone = 9 }
voxel_m = 0.05
base_map = { pcd = "base.pcd" }
vehicle_size_m = [4.4, 1.8, 1.5]
body_centre_in_vehicle_m = [0.0, 0.0, 0.75]
time_k = 3
output = "out"
"#;

fn pose() -> Pose {
    Pose {
        position_m: [0.0; 3],
        rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
    }
}

fn geodetic(g: twinfuse::geo::Geodetic) -> GeodeticDeg {
    GeodeticDeg {
        lat_deg: g.lat_deg,
        lon_deg: g.lon_deg,
        h_m: g.h_m,
    }
}

fn livox(model: &str) -> LivoxFacts {
    LivoxFacts {
        model: model.into(),
        broadcast_code: String::new(),
        device_ip: "192.168.1.10".into(),
        host_data_port: 56001,
        capture: "none.pcap".into(),
    }
}

#[test]
fn evaluate_reads_the_stage_output_and_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    // A first config parse gives the fixed scanner's georeference for the synthetic scene;
    // the base map PCD it names is written from that scene before the stage is built.
    let cfg = Config::parse(CONFIG, "t.toml".as_ref(), dir.path()).unwrap();
    let r = cfg.roadside.clone().unwrap();
    let probe_t = cfg.sensors[1].extrinsic.vehicle_t_sensor();
    let probe = RoadsideStage::new(&r, 0, 1, probe_t, 100_000_000, None).unwrap();
    let scene = RoadsideScene::street(probe.settings().map_t_fixed);
    let mut grid = VoxelGrid::new(0.05).unwrap();
    let mut base = Vec::new();
    grid.downsample(&scene.base_map_points(1), &mut base);
    BaseMap::from_points(base)
        .save_pcd(&dir.path().join("base.pcd"))
        .unwrap();
    let mut stage = RoadsideStage::from_config(&cfg).unwrap().unwrap();
    let site = stage.settings().site.clone();
    let frames = 10..13u64;
    for rec in scene.nav_records(&site, scene.stamp(4), scene.stamp(18), 0.6) {
        stage.push_nav(&rec);
    }
    for i in 6..17 {
        stage.push_batch(scene.fixed_batch(i));
        if frames.contains(&i) {
            stage.push_batch(scene.mobile_batch(i));
        }
        stage.poll(Timestamp::from_ns(scene.stamp(i)), |_| {});
    }
    stage.finish(|_| {}).unwrap();
    assert_eq!(stage.stats.guaranteed, 3, "{:?}", stage.stats);

    let sc = dir.path().join("scenario");
    std::fs::create_dir_all(&sc).unwrap();
    let origin = geodetic(site.geodetic(&nalgebra::Vector3::zeros()).unwrap());
    let facts = ScenarioFacts {
        name: "roadside".into(),
        seed: 1,
        feature_poor: false,
        start_tai_ns: scene.start_ns,
        duration_s: 2.0,
        frame_period_ns: scene.period_ns,
        world_origin: origin,
        jprcs_zone: 9,
        fixed: FixedFacts {
            lidar: livox("avia"),
            position: origin,
            heading_deg: 80.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
            pose_world: pose(),
        },
        probe: ProbeFacts {
            lidar: livox("horizon"),
            lidar_to_vehicle: pose(),
            antenna_in_vehicle_m: [0.0, 0.0, 0.29],
            gnss_log: "gnss.ubx".into(),
            ahrs_log: "ahrs.mtb".into(),
            ahrs_to_vehicle: pose(),
            clock_offset_ns: scene.clock_offset_ns,
            vehicle_size_m: [4.4, 1.8, 1.5],
        },
    };
    std::fs::write(
        sc.join("scenario.json"),
        serde_json::to_string(&facts).unwrap(),
    )
    .unwrap();
    let mut truth = String::new();
    for i in frames.clone() {
        let lidar = scene.lidar_pose(i).translation.vector;
        let t = ProbeFrameTruth {
            seq: i,
            t_true_tai_ns: scene.true_time(i),
            t_stamped_tai_ns: scene.stamp(i),
            lidar_world: pose(),
            lidar_position: geodetic(site.geodetic(&lidar).unwrap()),
            vehicle_world: pose(),
            speed_mps: 2.0,
            static_points: 0,
            dynamic_points: 0,
        };
        truth += &(serde_json::to_string(&t).unwrap() + "\n");
    }
    std::fs::write(sc.join("truth.jsonl"), truth).unwrap();

    let json = dir.path().join("eval.json");
    let out = Command::new(env!("CARGO_BIN_EXE_twinfuse"))
        .arg("evaluate")
        .arg("--scenario")
        .arg(&sc)
        .arg("--output")
        .arg(dir.path().join("out"))
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{stdout}");
    let e: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(e["frames_evaluated"], 3);
    assert_eq!(e["unmatched_records"], 0);
    assert!(e["residual_registration_m"]["max"].as_f64().unwrap() < 0.03);
    assert_eq!(e["time_correct_rate"], 1.0);
    assert_eq!(e["false_guarantees"], 0);
    assert!(stdout.contains("goal mean residual after registration (m): <= 0.03"));

    // A missing truth file is an error naming it.
    std::fs::remove_file(sc.join("truth.jsonl")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_twinfuse"))
        .args(["evaluate", "--scenario"])
        .arg(&sc)
        .arg("--output")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("truth.jsonl"));
}
