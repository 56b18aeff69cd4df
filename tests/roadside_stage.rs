//! The roadside guarantee stage on synthetic scenes with known answers: the probe LiDAR's
//! pose and the mobile clock's offset are recovered and guaranteed on a street; a plane and a
//! corridor are not guaranteed and integrate nothing; the map is deterministic; the config
//! section's errors name their key.

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use twinfuse::config::{Config, ConfigError, RoadsideConfig};
use twinfuse::roadside::RoadsideStage;
use twinfuse::roadside::record::GuaranteeRecord;
use twinfuse::roadside::synthetic::RoadsideScene;
use twinfuse::time::Timestamp;
use twinfuse_spatial::synthetic;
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
fixed_pose = { lat_deg = 35.68, lon_deg = 139.76, h_m = 43.0, heading_deg = 80.0, pitch_deg = 2.0, roll_deg = -1.0 }
map_frame = { jprcs_zone = 9 }
voxel_m = 0.05
base_map = { pcd = "unused.pcd" }
vehicle_size_m = [4.4, 1.8, 1.5]
body_centre_in_vehicle_m = [0.0, 0.0, 0.75]
time_k = 3
output = "out"
"#;

fn parse(text: &str) -> Result<Config, ConfigError> {
    Config::parse(text, Path::new("test.toml"), Path::new("/cfg"))
}

fn roadside() -> RoadsideConfig {
    parse(CONFIG).unwrap().roadside.unwrap()
}

struct Run {
    records: Vec<GuaranteeRecord>,
    stage: RoadsideStage,
    scene: RoadsideScene,
}

/// Runs `frames` mobile frames (from frame 10 on) of `scene` through a stage with the scene's
/// static part as its base map, the GNSS hint 0.6 m off.
fn run(r: &RoadsideConfig, make: impl Fn(Isometry3<f64>) -> RoadsideScene, frames: u64) -> Run {
    // The stage's own georeference of the fixed scanner, so the synthetic fixed frames are
    // in the scanner's frame as the stage expects them.
    let vehicle_t_lidar =
        Isometry3::from_parts(Translation3::new(0.8, 0.0, 1.9), UnitQuaternion::identity());
    let probe = RoadsideStage::new(r, 0, 1, vehicle_t_lidar, 100_000_000, None).unwrap();
    let scene = make(probe.settings().map_t_fixed);
    let mut grid = VoxelGrid::new(r.voxel_m as f32).unwrap();
    let mut base = Vec::new();
    grid.downsample(&scene.base_map_points(1), &mut base);
    let mut stage = RoadsideStage::new(
        r,
        0,
        1,
        vehicle_t_lidar,
        scene.period_ns,
        Some(BaseMap::from_points(base)),
    )
    .unwrap();
    let first = 10;
    let site = stage.settings().site.clone();
    for rec in scene.nav_records(
        &site,
        scene.stamp(first - 5),
        scene.stamp(first + frames + 5),
        0.6,
    ) {
        stage.push_nav(&rec);
    }
    let mut records = Vec::new();
    let k = u64::from(stage.settings().time_k);
    for i in first - k - 1..first + frames + k + 1 {
        stage.push_batch(scene.fixed_batch(i));
        if (first..first + frames).contains(&i) {
            stage.push_batch(scene.mobile_batch(i));
        }
        stage.poll(Timestamp::from_ns(scene.stamp(i)), |r| {
            records.push(r.clone())
        });
    }
    stage.finish(|r| records.push(r.clone())).unwrap();
    Run {
        records,
        stage,
        scene,
    }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn street_pose_and_clock_offset_are_recovered_and_guaranteed() {
    let r = roadside();
    let Run {
        records,
        stage,
        scene,
    } = run(&r, RoadsideScene::street, 3);
    assert_eq!(records.len(), 3);
    let origin = stage.settings().site.origin;
    for rec in &records {
        assert!(rec.guaranteed, "{rec:#?}");
        let truth = scene.lidar_pose(rec.seq).translation.vector + origin;
        let after = distance(rec.lidar_position_m.unwrap(), truth.into());
        let before = distance(rec.initial_lidar_position_m.unwrap(), truth.into());
        assert!(after < 0.03, "frame {}: {after} m after G-ICP", rec.seq);
        assert!(after < before, "registration improves on identification");
        // The GNSS hint was 0.6 m off; the identification is the cluster, not the hint.
        let hint = rec.hint_position_m.unwrap();
        let id = rec.identified_position_m.unwrap();
        assert!(distance(hint, id) > 0.3, "{hint:?} {id:?}");
        let true_offset = -scene.clock_offset_ns;
        let err = (rec.time_offset_ns.unwrap() - true_offset).abs();
        let sigma = rec.time_sigma_ns.unwrap();
        eprintln!(
            "frame {}: {:.1} cm before, {:.2} cm after G-ICP; time error {:.2} ms, sigma {:.2} ms; cpu {:?}",
            rec.seq,
            before * 100.0,
            after * 100.0,
            err as f64 * 1e-6,
            sigma as f64 * 1e-6,
            rec.cpu
        );
        assert!(err < 20_000_000, "frame {}: time error {err} ns", rec.seq);
        assert!(err <= 3 * sigma, "error {err} ns beyond 3 sigma {sigma} ns");
        assert!(rec.points.integrated_static > 0);
        let g = rec.lidar_geodetic.unwrap();
        assert!((g.lat_deg - 35.68).abs() < 0.001 && (g.lon_deg - 139.76).abs() < 0.001);
    }
    assert_eq!(stage.stats.guaranteed, 3);
    assert!(stage.map().static_voxels() > 1000);
    assert_eq!(stage.track().len(), 3);

    // The end-of-run files: the PCD holds every voxel, map.json names the frame.
    let dir = tempfile::tempdir().unwrap();
    stage.write_map(dir.path()).unwrap();
    let pcd = std::fs::read(dir.path().join("map.pcd")).unwrap();
    let voxels = stage.map().static_voxels() + stage.map().dynamic_voxels();
    let header = String::from_utf8_lossy(&pcd[..400.min(pcd.len())]).to_string();
    assert!(header.contains(&format!("POINTS {voxels}\n")), "{header}");
    let png = std::fs::read(dir.path().join("map.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("map.json")).unwrap()).unwrap();
    let info: twinfuse::roadside::record::MapInfo =
        serde_json::from_value(json["map"].clone()).unwrap();
    assert_eq!(
        (info.frame.as_str(), info.jprcs_zone, info.epsg),
        ("jprcs", Some(9), Some(6677))
    );
    assert!(info.map_frame().is_ok());
    assert_eq!(json["stats"]["guaranteed"], 3);
}

#[test]
fn a_position_whose_stated_sigma_is_too_large_is_not_guaranteed() {
    // The street frames are guaranteed with sigmas of about a centimetre (the test above); a
    // bound below them refuses the same registrations, names the sigma, integrates nothing.
    let mut r = roadside();
    r.gicp.max_position_sigma_m = 1e-5;
    let Run { records, stage, .. } = run(&r, RoadsideScene::street, 2);
    assert_eq!(records.len(), 2);
    for rec in &records {
        assert!(!rec.position_guaranteed && !rec.guaranteed, "{rec:#?}");
        let why = rec.position_reason.as_deref().unwrap();
        assert!(why.starts_with("the stated position sigma "), "{why}");
        // Each axis states at least the 1 cm floor added to the Hessian's covariance.
        let sigma = rec.position_sigma_m.unwrap();
        assert!(sigma.iter().all(|&s| s >= 0.01), "{sigma:?}");
        // And each rotation axis at least its 0.1 deg floor.
        let rotation = rec.rotation_sigma_deg.unwrap();
        assert!(rotation.iter().all(|&s| s >= 0.1), "{rotation:?}");
    }
    assert_eq!(stage.stats.guaranteed, 0);
    assert_eq!(stage.map().static_voxels(), 0);
}

#[test]
fn a_registration_on_too_few_points_is_not_guaranteed() {
    // The street frames register thousands of points; a bound above them refuses each
    // before G-ICP runs, naming the count and the key.
    let mut r = roadside();
    r.gicp.min_source_points = 1_000_000;
    let Run { records, stage, .. } = run(&r, RoadsideScene::street, 2);
    assert_eq!(records.len(), 2);
    for rec in &records {
        assert!(!rec.position_guaranteed && !rec.guaranteed, "{rec:#?}");
        let why = rec.reason.as_deref().unwrap_or("");
        assert!(why.starts_with("position: only "), "{why}");
        assert!(why.contains("gicp.min_source_points = 1000000"), "{why}");
        assert_eq!(rec.gicp_iterations, None);
    }
    assert_eq!(stage.stats.guaranteed, 0);
    assert_eq!(stage.map().static_voxels(), 0);
}

#[test]
fn the_probe_motion_for_deskewing_comes_from_the_gnss_track_and_the_ahrs_yaw() {
    let r = roadside();
    let stage = RoadsideStage::new(&r, 0, 1, Isometry3::identity(), 100_000_000, None).unwrap();
    let scene = RoadsideScene::street(stage.settings().map_t_fixed);
    let site = stage.settings().site.clone();
    let mut nav = twinfuse::roadside::buffers::NavHistory::default();
    for rec in scene.nav_records(&site, scene.stamp(0), scene.stamp(30), 0.0) {
        nav.push(&rec, "gnss", "ahrs");
    }
    let v = scene.probe.velocity;
    let m = nav
        .motion_at(
            Timestamp::from_ns(scene.stamp(15)),
            250_000_000,
            500_000_000,
        )
        .unwrap();
    assert!((m.speed_mps - v[0].hypot(v[1])).abs() < 1e-3, "{m:?}");
    assert!(m.yaw_rate.abs() < 1e-6, "{m:?}");
    // At the first records (a run that starts with a loaded base map guarantees these
    // frames) the difference covers what there is, not half the window divided by all of it.
    for ms in [0, 50, 200] {
        let t = Timestamp::from_ns(scene.stamp(0) + ms * 1_000_000);
        let m = nav.motion_at(t, 250_000_000, 500_000_000).unwrap();
        assert!(
            (m.speed_mps - v[0].hypot(v[1])).abs() < 1e-3,
            "{ms} ms: {m:?}"
        );
    }
    // Beyond the records there is nothing to difference.
    assert!(
        nav.motion_at(
            Timestamp::from_ns(scene.stamp(60)),
            250_000_000,
            500_000_000
        )
        .is_none()
    );
}

#[test]
fn the_map_is_deterministic() {
    let r = roadside();
    let a = run(&r, RoadsideScene::street, 2);
    let b = run(&r, RoadsideScene::street, 2);
    let all = |s: &RoadsideStage| {
        s.map().query(
            &twinfuse::map4d::Region::everywhere(),
            Timestamp::from_ns(i64::MIN)..=Timestamp::from_ns(i64::MAX),
        )
    };
    let (ma, mb) = (all(&a.stage), all(&b.stage));
    assert!(!ma.is_empty());
    assert_eq!(ma, mb);
    let strip = |v: &[GuaranteeRecord]| {
        v.iter()
            .map(|r| GuaranteeRecord {
                cpu: Default::default(),
                ..r.clone()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&a.records), strip(&b.records));
}

/// The street without passers-by: only the probe moves, so its body is what shows the time.
fn body_only(clock_offset_ns: i64, speed: f64) -> impl Fn(Isometry3<f64>) -> RoadsideScene {
    move |t| {
        let mut s = RoadsideScene::street(t);
        s.movers.clear();
        s.clock_offset_ns = clock_offset_ns;
        s.probe.velocity = [speed, 0.0];
        s
    }
}

#[test]
fn the_probe_body_alone_gives_the_clock_offset() {
    let r = roadside();
    // 2 m/s, mobile clock 65 ms fast: the true time is 0.65 frames before the stamp.
    let Run { records, scene, .. } = run(&r, body_only(65_000_000, 2.0), 3);
    assert_eq!(records.len(), 3);
    for rec in &records {
        assert!(rec.position_guaranteed, "{rec:#?}");
        assert!(rec.time_guaranteed, "{rec:#?}");
        let err = (rec.time_offset_ns.unwrap() + scene.clock_offset_ns).abs();
        let sigma = rec.time_sigma_ns.unwrap();
        eprintln!(
            "frame {}: offset {:.2} ms (true {:.2}), error {:.2} ms, sigma {:.2} ms, {} body and \
             {} mobile points, heading normal {:?}",
            rec.seq,
            rec.time_offset_ns.unwrap() as f64 * 1e-6,
            -scene.clock_offset_ns as f64 * 1e-6,
            err as f64 * 1e-6,
            sigma as f64 * 1e-6,
            rec.points.time_body_points,
            rec.points.time_points,
            rec.time_heading_normal
        );
        assert!(rec.points.time_body_points > 0);
        assert!(rec.time_heading_normal.is_some());
        assert!(err < 20_000_000, "frame {}: time error {err} ns", rec.seq);
        assert!(err <= 3 * sigma, "error {err} ns beyond 3 sigma {sigma} ns");
        assert!(rec.guaranteed);
    }
}

#[test]
fn a_stationary_probe_alone_gives_no_time() {
    let r = roadside();
    let Run { records, .. } = run(&r, body_only(30_000_000, 0.0), 2);
    assert_eq!(records.len(), 2);
    for rec in &records {
        assert!(rec.position_guaranteed, "{rec:#?}");
        assert!(!rec.time_guaranteed, "{rec:#?}");
        assert!(rec.points.time_body_points > 0);
        let why = rec.reason.as_deref().unwrap_or("");
        assert!(
            why.starts_with("time: minimum not distinct")
                || why.starts_with("time: RMSE minimum at"),
            "{why}"
        );
        assert_eq!(
            rec.points.integrated_static + rec.points.integrated_dynamic,
            0
        );
    }
}

fn degenerate(patches: Vec<synthetic::Patch>) -> impl Fn(Isometry3<f64>) -> RoadsideScene {
    move |t| {
        let mut s = RoadsideScene::street(t);
        s.static_scene = patches.clone();
        s.probe.start = [-8.0, 0.0];
        s.movers.clear();
        s
    }
}

#[test]
fn plane_and_corridor_are_not_guaranteed_and_integrate_nothing() {
    let r = roadside();
    for (name, patches) in [
        ("plane", synthetic::plane()),
        ("corridor", synthetic::corridor()),
    ] {
        let Run { records, stage, .. } = run(&r, degenerate(patches), 2);
        assert_eq!(records.len(), 2, "{name}");
        for rec in &records {
            assert!(!rec.guaranteed, "{name}: {rec:#?}");
            assert!(!rec.position_guaranteed, "{name}: {rec:#?}");
            let why = rec.reason.as_deref().unwrap_or("");
            assert!(why.starts_with("position: "), "{name}: {why}");
            assert_eq!(
                rec.points.integrated_static + rec.points.integrated_dynamic,
                0
            );
        }
        assert_eq!(stage.stats.guaranteed, 0, "{name}");
        assert_eq!(
            stage.map().static_voxels() + stage.map().dynamic_voxels(),
            0
        );
    }
}

#[test]
fn a_wrong_hint_is_not_identified_and_integrates_nothing() {
    let mut r = roadside();
    r.identify_gate_m = 1.0;
    let vehicle_t_lidar = Isometry3::identity();
    let mut stage = RoadsideStage::new(&r, 0, 1, vehicle_t_lidar, 100_000_000, None).unwrap();
    let scene = RoadsideScene::street(stage.settings().map_t_fixed);
    let mut grid = VoxelGrid::new(0.05).unwrap();
    let mut base = Vec::new();
    grid.downsample(&scene.base_map_points(1), &mut base);
    stage = RoadsideStage::new(
        &r,
        0,
        1,
        vehicle_t_lidar,
        100_000_000,
        Some(BaseMap::from_points(base)),
    )
    .unwrap();
    let site = stage.settings().site.clone();
    // 5 m off: no cluster of the probe's size within the gate.
    for rec in scene.nav_records(&site, scene.stamp(5), scene.stamp(15), 5.0) {
        stage.push_nav(&rec);
    }
    let mut records = Vec::new();
    for i in 5..15 {
        stage.push_batch(scene.fixed_batch(i));
    }
    stage.push_batch(scene.mobile_batch(10));
    stage.finish(|r| records.push(r.clone())).unwrap();
    assert_eq!(records.len(), 1);
    let why = records[0].reason.as_deref().unwrap();
    assert!(why.starts_with("identify: "), "{why}");
    assert_eq!(stage.stats.not_identified, 1);
    assert_eq!(stage.map().static_voxels(), 0);
}

#[test]
fn without_a_base_map_yet_frames_are_not_guaranteed() {
    let mut r = roadside();
    r.base_map = twinfuse::config::BaseMapSource::Seconds { seconds: 100.0 };
    let mut stage = RoadsideStage::new(&r, 0, 1, Isometry3::identity(), 100_000_000, None).unwrap();
    let scene = RoadsideScene::street(stage.settings().map_t_fixed);
    for i in 0..3 {
        stage.push_batch(scene.fixed_batch(i));
    }
    stage.push_batch(scene.mobile_batch(1));
    let mut records = Vec::new();
    stage.finish(|r| records.push(r.clone())).unwrap();
    assert_eq!(records.len(), 1);
    assert!(
        records[0]
            .reason
            .as_deref()
            .unwrap()
            .starts_with("base map: ")
    );
    assert_eq!(stage.stats.no_base_map, 1);
}

fn invalid_key(text: &str) -> String {
    match parse(text) {
        Err(ConfigError::Invalid { key, .. }) => key,
        other => panic!("expected an invalid-key error, got {other:?}"),
    }
}

#[test]
fn roadside_config_errors_name_the_key() {
    let r = roadside();
    assert_eq!(r.time_k_for(100_000_000), 3);
    assert_eq!(r.mobile_clock_sigma_ms, 100.0);
    let mut no_k = r.clone();
    no_k.time_k = None;
    // 100 ms window / 100 ms frames + 1.
    assert_eq!(no_k.time_k_for(100_000_000), 2);
    for (from, to, key) in [
        ("probe = \"horizon\"", "probe = \"nope\"", "roadside.probe"),
        ("gnss = \"gnss\"", "gnss = \"x\"", "roadside.gnss"),
        ("voxel_m = 0.05", "voxel_m = 0.0", "roadside.voxel_m"),
        (
            "jprcs_zone = 9",
            "jprcs_zone = 20",
            "roadside.map_frame.jprcs_zone",
        ),
        ("time_k = 3", "time_k = 0", "roadside.time_k"),
        (
            "model = \"horizon\" }",
            "model = \"horizon\", frame_period_ms = 50.0 }",
            "roadside.probe",
        ),
        (
            "lat_deg = 35.68",
            "lat_deg = 95.0",
            "roadside.fixed_pose.lat_deg",
        ),
        (
            "output = \"out\"",
            "output = \"out\"\ndynamic_radius_m = -1.0",
            "roadside.dynamic_radius_m",
        ),
        (
            "output = \"out\"",
            "output = \"out\"\nground_contact_sigma_m = -0.1",
            "roadside.ground_contact_sigma_m",
        ),
        (
            "output = \"out\"",
            "output = \"out\"\ntime_min_body_weight = -1.0",
            "roadside.time_min_body_weight",
        ),
        (
            "output = \"out\"",
            "output = \"out\"\ngicp = { max_position_sigma_m = 0.0 }",
            "roadside.gicp.max_position_sigma_m",
        ),
        (
            "output = \"out\"",
            "output = \"out\"\ngicp = { weak_tilt_min_relative_eigenvalue = -0.1 }",
            "roadside.gicp.weak_tilt_min_relative_eigenvalue",
        ),
        (
            "output = \"out\"",
            "output = \"out\"\ngicp = { rotation_sigma_floor_deg = -1.0 }",
            "roadside.gicp.rotation_sigma_floor_deg",
        ),
    ] {
        assert_eq!(invalid_key(&CONFIG.replace(from, to)), key, "{to}");
    }
    let enu = CONFIG.replace(
        "map_frame = { jprcs_zone = 9 }",
        "map_frame = { enu_origin = [35.68, 139.76, 40.0] }",
    );
    assert!(parse(&enu).is_ok());
    assert!(parse(&CONFIG.replace("output = \"out\"", "output = \"out\"\nbogus = 1")).is_err());
}

#[test]
fn the_processor_is_built_with_the_stage_and_writes_its_files_at_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = Config::parse(CONFIG, Path::new("t.toml"), dir.path()).unwrap();
    // The base map PCD the config names is missing: the error names the key and the file.
    let err = twinfuse::pipeline::build_processor(&cfg, &[])
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("roadside.base_map.pcd") && err.contains("unused.pcd"),
        "{err}"
    );
    BaseMap::from_points(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        .save_pcd(&dir.path().join("unused.pcd"))
        .unwrap();
    // Three points are too few for a G-ICP target: the stage runs and guarantees nothing.
    let p = twinfuse::pipeline::build_processor(&cfg, &[]).unwrap();
    assert!(p.roadside().is_some());
    let summary = p.finish(Timestamp::from_ns(0));
    assert_eq!(summary.roadside.unwrap().mobile_frames, 0);
    for f in ["guarantee.jsonl", "map.json", "map.pcd", "map.png"] {
        assert!(dir.path().join("out").join(f).exists(), "{f}");
    }
}
