//! Simulated dual OS1-32 captures through replay with fusion: output is byte-identical
//! across runs and replay speeds, and the fused matrix is checked pixel by pixel against
//! the simulator's ground truth (row order by elevation, column alignment by azimuth).

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use twinfuse::config::{Config, FillChoice};
use twinfuse::fuse::frame::{FusedFrame, mask};
use twinfuse::pipeline::{ReplayOptions, add_sinks, build_processor, load_sensors, replay};
use twinfuse_sim::config::SensorConfig as SimSensor;
use twinfuse_sim::ouster::ReturnModel;
use twinfuse_sim::{SimConfig, Simulation, Truth};

const SECONDS: f64 = 0.5;

fn rig(noiseless: bool, right_yaw_deg: f64) -> SimConfig {
    let mut cfg = SimConfig::dual_os1_32_demo();
    for (i, s) in cfg.sensors.iter_mut().enumerate() {
        let SimSensor::Ouster(o) = s;
        if noiseless {
            o.returns = ReturnModel::noiseless();
        }
        if i == 1 {
            o.mounting.rpy_deg[2] = right_yaw_deg;
        }
    }
    cfg
}

/// Writes the capture and a daemon config for it; returns (config path, pcap path).
fn setup(dir: &Path, sim: &SimConfig, fill: FillChoice, sink: bool) -> (PathBuf, PathBuf) {
    let pcap = dir.join("rig.pcap");
    let truth = twinfuse_sim::write_pcap(sim.clone(), SECONDS, &pcap).unwrap();
    let mut toml = String::from("[daemon]\nrate_hz = 100\n");
    for (s, cfg) in truth.sensors.iter().zip(&sim.sensors) {
        let SimSensor::Ouster(o) = cfg;
        let m = o.mounting;
        toml += &format!(
            "[[sensor]]\nname = \"{}\"\nkind = \"ouster\"\nmetadata = \"{}\"\nextrinsic = {{ xyz = [{}, {}, {}], rpy_deg = [{}, {}, {}] }}\n",
            s.name,
            s.metadata_file.as_deref().unwrap(),
            m.xyz_m[0],
            m.xyz_m[1],
            m.xyz_m[2],
            m.rpy_deg[0],
            m.rpy_deg[1],
            m.rpy_deg[2]
        );
    }
    let fill = match fill {
        FillChoice::None => "none",
        FillChoice::Paper => "paper",
        FillChoice::EdgeAware => "edge_aware",
    };
    toml += &format!(
        "[fusion]\nsensors = [\"{}\", \"{}\"]\nfill = \"{fill}\"\n",
        truth.sensors[0].name, truth.sensors[1].name
    );
    if sink {
        toml += "[[sink]]\npath = \"out\"\ninput = \"fused\"\nformats = [\"pcd\", \"npy\", \"png\"]\nqueue = 1024\n";
        toml +=
            "[[sink]]\npath = \"scans\"\ninput = \"scans\"\nformats = [\"pcd\"]\nqueue = 1024\n";
    }
    let cfg_path = dir.join("rig.toml");
    std::fs::write(&cfg_path, toml).unwrap();
    (cfg_path, pcap)
}

fn run(cfg_path: &Path, pcap: &Path, speed: Option<f64>) -> Vec<FusedFrame> {
    let cfg = Config::load(cfg_path).unwrap();
    let setups = load_sensors(&cfg, false).unwrap();
    let mut p = build_processor(&cfg, &setups).unwrap();
    add_sinks(&cfg, &mut p).unwrap();
    let frames = Arc::new(Mutex::new(Vec::new()));
    let f = frames.clone();
    p.on_fused(move |fr| f.lock().unwrap().push(fr.clone()));
    let opts = ReplayOptions {
        speed,
        progress: false,
        queue_capacity: 256,
    };
    let report = replay(p, &[pcap.to_owned()], cfg.daemon.rate_hz, &opts);
    assert!(report.errors.is_empty());
    for s in &report.summary.sinks {
        assert_eq!(s.dropped + s.errors, 0, "{s:?}");
    }
    std::mem::take(&mut *frames.lock().unwrap())
}

fn dir_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn output_is_identical_across_runs_and_speeds() {
    let a = tempfile::tempdir().unwrap();
    let (cfg, pcap) = setup(a.path(), &rig(false, 0.0), FillChoice::EdgeAware, true);
    let fast = run(&cfg, &pcap, None);
    let first = dir_bytes(&a.path().join("out"));
    let scans = dir_bytes(&a.path().join("scans"));
    assert!(fast.len() >= 8, "{} fused frames", fast.len());
    assert!(first.iter().any(|(n, _)| n.ends_with(".pcd")));
    assert!(first.iter().any(|(n, _)| n.ends_with("_range.png")));
    assert!(first.iter().any(|(n, _)| n.ends_with("_mask.npy")));
    std::fs::remove_dir_all(a.path().join("out")).unwrap();
    std::fs::remove_dir_all(a.path().join("scans")).unwrap();
    // Paced at 4x real time: the loop runs on capture time, so nothing may change.
    let paced = run(&cfg, &pcap, Some(4.0));
    assert_eq!(first, dir_bytes(&a.path().join("out")));
    assert_eq!(scans, dir_bytes(&a.path().join("scans")));
    assert_eq!(fast.len(), paced.len());
    for (x, y) in fast.iter().zip(&paced) {
        assert_eq!(x.inputs, y.inputs);
        assert_eq!(x.verdict, y.verdict);
    }
}

fn truth_revolution(truth: &Truth, sensor: usize, frame_id: u32) -> Option<(i64, bool)> {
    truth.sensors[sensor]
        .frames
        .iter()
        .find(|f| f.frame_id == frame_id)
        .map(|f| (f.revolution, f.packets_sent == f.packets_expected))
}

/// Fused pixel (r, c) must be sensor s's beam u at staggered column v, where (s, u) comes
/// from sorting all beams by vehicle-frame elevation and v from the destagger shift and
/// the sensor's yaw; its XYZ must be the simulator's exact hit point.
#[test]
fn fused_pixels_match_ground_truth() {
    for yaw in [0.0, 30.0] {
        let d = tempfile::tempdir().unwrap();
        let sim_cfg = rig(true, yaw);
        let (cfg, pcap) = setup(d.path(), &sim_cfg, FillChoice::None, false);
        let frames = run(&cfg, &pcap, None);
        let sim = Simulation::new(sim_cfg, SECONDS).unwrap();
        let truth = sim.truth();
        let infos: Vec<_> = (0..2)
            .map(|i| sim.ouster(i).unwrap().info().clone())
            .collect();
        let w = infos[0].format.columns_per_frame;
        // Expected row order: all (sensor, beam) by elevation, highest first. The mounts are
        // level, so the vehicle-frame elevation is the beam altitude.
        let mut rows: Vec<(usize, usize, f64)> = (0..2)
            .flat_map(|s| {
                infos[s]
                    .beam_altitude_angles
                    .iter()
                    .enumerate()
                    .map(move |(u, &a)| (s, u, a))
            })
            .collect();
        rows.sort_by(|a, b| b.2.total_cmp(&a.2).then(a.0.cmp(&b.0)));
        let mut checked = 0usize;
        let mut worst = 0f64;
        for f in frames.iter().filter(|f| f.verdict.is_complete()) {
            assert_eq!(f.height, 64);
            let mut revs = Vec::new();
            for input in &f.inputs {
                let s = usize::from(input.sensor);
                revs.push(truth_revolution(&truth, s, input.frame_id.unwrap()).unwrap());
            }
            if revs.iter().any(|r| !r.1) {
                continue;
            }
            for (r, &(s, u, _)) in rows.iter().enumerate() {
                let yaw_cols = if s == 1 { yaw * w as f64 / 360.0 } else { 0.0 };
                let shift = infos[s].format.pixel_shift_by_row[u] as i64;
                for c in (0..w).step_by(7) {
                    let i = r * w + c;
                    if f.mask[i] != mask::MEASURED {
                        continue;
                    }
                    assert_eq!(usize::from(f.source[i]), s, "row {r} col {c} yaw {yaw}");
                    // Vehicle column c = sensor destaggered column c' - yaw columns.
                    let c_sensor = (c as i64 + yaw_cols.round() as i64).rem_euclid(w as i64);
                    let v = (c_sensor - shift).rem_euclid(w as i64) as u16;
                    let o = sim.ouster(s).unwrap();
                    let t = o.column_true_time(revs[s].0, v);
                    let ray = sim.ray_truth(s, u, v, t).unwrap();
                    let p = ray.point_vehicle.expect("a measured pixel has a true hit");
                    let err = ((f64::from(f.x[i]) - p.x).powi(2)
                        + (f64::from(f.y[i]) - p.y).powi(2)
                        + (f64::from(f.z[i]) - p.z).powi(2))
                    .sqrt();
                    worst = worst.max(err);
                    assert!(
                        err < 0.005,
                        "yaw {yaw} row {r} col {c}: {err} m off the truth"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 50_000, "yaw {yaw}: only {checked} pixels checked");
        eprintln!("yaw {yaw}: {checked} pixels, worst {worst:.4} m");
    }
}
