//! `twinfuse demo`: the simulator's two OS1-32 on a car stream real packets over loopback
//! UDP into the daemon's ordinary live path (metadata fetched over HTTP from fake sensors),
//! and fused 64 x 1024 frames land in a folder as PCD and PNG. Scored against the truth.

pub mod roadside;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use twinfuse_sim::http_sensor::FakeOusterHttp;
use twinfuse_sim::{LiveStreamer, SimConfig, Simulation, Truth};

use crate::config::{
    Config, DaemonConfig, Extrinsic, FillChoice, FusionConfig, SensorConfig, SinkConfig,
    SinkFormat, SinkInput,
};
use crate::fuse::frame::FusedFrame;
use crate::pipeline::live::{LiveError, LiveSummary, start_live_with};
use crate::pipeline::{BuildError, load_sensors};
use crate::time::Timestamp;

#[derive(Clone, Debug)]
pub struct DemoOptions {
    pub seconds: f64,
    pub out: PathBuf,
    pub npy: bool,
    pub fill: FillChoice,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self {
            seconds: 3.0,
            out: PathBuf::from("demo-out"),
            npy: false,
            fill: FillChoice::default(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    #[error("simulator: {0}")]
    Sim(#[from] twinfuse_sim::SimError),
    #[error("fake sensor HTTP: {0}")]
    Http(std::io::Error),
    #[error(transparent)]
    Build(#[from] BuildError),
    #[error(transparent)]
    Live(#[from] LiveError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Per input sensor: how far the daemon's frame stamps are from the true frame start.
#[derive(Clone, Debug, Default)]
pub struct StampError {
    pub name: String,
    pub frames: u64,
    pub mean_ns: f64,
    pub max_abs_ns: i64,
}

#[derive(Debug)]
pub struct DemoSummary {
    pub live: LiveSummary,
    pub truth: Truth,
    pub sim_packets_sent: u64,
    /// Fused frames whose pairing the truth confirms (same true revolution pair as the
    /// nearest-in-time partner).
    pub pairs_checked: u64,
    pub pairs_correct: u64,
    /// Mean |true start difference| of the paired frames, ns.
    pub true_pair_gap_mean_ns: f64,
    pub stamp_errors: Vec<StampError>,
    pub out: PathBuf,
}

fn now_tai_ns() -> i64 {
    let ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0);
    Timestamp::from_unix_utc_ns(ns).ns()
}

/// The daemon config the demo runs: sensors found over HTTP, receivers on ephemeral
/// loopback ports, fusion of the two, a directory sink.
fn demo_config(sim: &Simulation, hosts: &[String], opts: &DemoOptions) -> Config {
    let sensors = (0..sim.sensors().len())
        .filter_map(|i| sim.ouster(i).map(|o| (i, o)))
        .map(|(i, o)| {
            let m = o.config().mounting;
            SensorConfig {
                host: Some(hosts[i].clone()),
                bind: Some(([127, 0, 0, 1], 0).into()),
                imu_bind: Some(([127, 0, 0, 1], 0).into()),
                extrinsic: Extrinsic {
                    xyz: m.xyz_m,
                    rpy_deg: m.rpy_deg,
                },
                ..SensorConfig::ouster(o.config().name.clone())
            }
        })
        .collect::<Vec<_>>();
    let names = sensors.iter().map(|s| s.name.clone()).collect();
    let mut formats = vec![SinkFormat::Pcd, SinkFormat::Png];
    if opts.npy {
        formats.push(SinkFormat::Npy);
    }
    Config {
        daemon: DaemonConfig::default(),
        sensors,
        fusion: Some(FusionConfig {
            sensors: names,
            tolerance_ms: None,
            timeout_ms: None,
            fill: opts.fill,
            edge_max_range_diff_m: crate::fuse::fill::EdgeAwareFill::default().max_range_diff_m,
            edge_relative: crate::fuse::fill::EdgeAwareFill::default().relative,
        }),
        sinks: vec![SinkConfig {
            path: opts.out.clone(),
            input: SinkInput::Fused,
            formats,
            queue: 64,
            png_row_scale: 4,
        }],
        serial: Vec::new(),
        roadside: None,
        base_dir: PathBuf::new(),
    }
}

/// Runs the demo end to end and scores it against the simulator's truth.
pub fn run_demo(opts: &DemoOptions) -> Result<DemoSummary, DemoError> {
    std::fs::create_dir_all(&opts.out).map_err(|source| DemoError::Io {
        path: opts.out.clone(),
        source,
    })?;
    let mut sim_cfg = SimConfig::dual_os1_32_demo();
    // True time 0 is a head start from now, so PTP stamps and kernel receive times share
    // one epoch and ray casting can run ahead of the wire even on a slow machine.
    let head_start_ns = casting_head_start_ns(&sim_cfg, opts.seconds)?;
    sim_cfg.start_tai_ns = now_tai_ns() + head_start_ns;
    let sim = Simulation::new(sim_cfg, opts.seconds)?;
    let mut fakes = Vec::new();
    for i in 0..sim.sensors().len() {
        if let Some(o) = sim.ouster(i) {
            fakes.push(FakeOusterHttp::start(o.info().to_json()).map_err(DemoError::Http)?);
        }
    }
    let hosts: Vec<String> = fakes.iter().map(|f| f.addr().to_string()).collect();
    let cfg = demo_config(&sim, &hosts, opts);
    write_config_note(&cfg, &opts.out)?;
    let setups = load_sensors(&cfg, true)?;
    let fused: Arc<Mutex<Vec<FusedFrame>>> = Arc::new(Mutex::new(Vec::new()));
    let sink = fused.clone();
    let live = start_live_with(&cfg, setups, move |p| {
        p.on_fused(move |f| {
            if let Ok(mut v) = sink.lock() {
                // Keep only what scoring needs: the inputs and verdict.
                let mut light = f.clone();
                light.x.clear();
                light.y.clear();
                light.z.clear();
                light.range_m.clear();
                light.signal.clear();
                light.reflectivity.clear();
                light.near_ir.clear();
                light.t_rel_ns.clear();
                light.source.clear();
                light.mask.clear();
                v.push(light);
            }
        });
    })?;
    let targets: Vec<_> = live.sensor_addrs.iter().map(|(lidar, _)| *lidar).collect();
    let stop = AtomicBool::new(false);
    let report = LiveStreamer::new(targets, 1.0)?
        .anchored_to_host_clock()
        .run(&sim, &stop)?;
    // Let the last frames through sync's timeout before stopping.
    std::thread::sleep(std::time::Duration::from_millis(250));
    let summary = live.stop();
    let truth = sim.truth();
    let frames = fused.lock().map(|v| v.clone()).unwrap_or_default();
    std::fs::write(
        opts.out.join("truth.json"),
        truth.to_json().unwrap_or_default(),
    )
    .map_err(|source| DemoError::Io {
        path: opts.out.join("truth.json"),
        source,
    })?;
    Ok(score(
        summary,
        truth,
        report.packets_sent,
        &frames,
        &cfg,
        &opts.out,
    ))
}

/// How far ahead of the wire ray casting must start so it never falls behind: measured
/// on a short run of the same rig on this machine, with a margin.
fn casting_head_start_ns(cfg: &SimConfig, seconds: f64) -> Result<i64, DemoError> {
    const PROBE_S: f64 = 0.1;
    let probe = Simulation::new(cfg.clone(), PROBE_S)?;
    let t0 = std::time::Instant::now();
    for p in probe.packets() {
        p?;
    }
    let wall_per_sim_s = t0.elapsed().as_secs_f64() / PROBE_S;
    let behind_s = (seconds * (wall_per_sim_s - 1.0)).max(0.0);
    Ok(((0.3 + 1.25 * behind_s) * 1e9) as i64)
}

fn write_config_note(cfg: &Config, out: &Path) -> Result<(), DemoError> {
    let path = out.join("README.txt");
    let text = format!(
        "twinfuse demo output\n\nfused_NNNNNN.pcd       organized binary PCD, {} rows x W columns, vehicle frame\nfused_NNNNNN_range.png range image (turbo colour map, 0-120 m), rows repeated x4\nfused_NNNNNN_intensity.png signal image, rows repeated x4\ntruth.json             the simulator's ground truth (poses, clocks, frames)\n\nsensors: {}\n",
        64,
        cfg.sensors
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    std::fs::write(&path, text).map_err(|source| DemoError::Io { path, source })
}

fn score(
    live: LiveSummary,
    truth: Truth,
    sim_packets_sent: u64,
    frames: &[FusedFrame],
    cfg: &Config,
    out: &Path,
) -> DemoSummary {
    let true_start_ns = |sensor: usize, frame_id: u32| -> Option<i64> {
        truth.sensors.get(sensor)?.frames.iter().find_map(|f| {
            (f.frame_id == frame_id && f.packets_sent == f.packets_expected)
                .then(|| truth.start_tai_ns + (f.true_start_s * 1e9).round() as i64)
        })
    };
    let mut stamp_errors: Vec<StampError> = cfg
        .sensors
        .iter()
        .map(|s| StampError {
            name: s.name.clone(),
            ..StampError::default()
        })
        .collect();
    let mut sums = vec![0f64; stamp_errors.len()];
    let (mut checked, mut correct, mut gap_sum) = (0u64, 0u64, 0f64);
    for f in frames {
        let mut starts = Vec::new();
        for input in &f.inputs {
            let s = usize::from(input.sensor);
            if let (Some(id), Some(stamp)) = (input.frame_id, input.stamp)
                && let Some(t) = true_start_ns(s, id)
                && let Some(e) = stamp_errors.get_mut(s)
            {
                let err = stamp.t.ns() - t;
                e.frames += 1;
                sums[s] += err as f64;
                e.max_abs_ns = e.max_abs_ns.max(err.abs());
                starts.push(t);
            }
        }
        if starts.len() == 2 {
            checked += 1;
            let gap = (starts[0] - starts[1]).abs();
            gap_sum += gap as f64;
            // The right partner is the one whose true start is within half a period.
            let period_ns = 1e9 / truth.sensors[0].fps;
            if (gap as f64) < period_ns / 2.0 {
                correct += 1;
            }
        }
    }
    for (e, s) in stamp_errors.iter_mut().zip(sums) {
        if e.frames > 0 {
            e.mean_ns = s / e.frames as f64;
        }
    }
    DemoSummary {
        live,
        truth,
        sim_packets_sent,
        pairs_checked: checked,
        pairs_correct: correct,
        true_pair_gap_mean_ns: if checked > 0 {
            gap_sum / checked as f64
        } else {
            0.0
        },
        stamp_errors,
        out: out.to_owned(),
    }
}
