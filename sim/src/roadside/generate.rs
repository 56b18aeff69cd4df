//! Writes a whole scenario directory: both Livox captures, the UBX and Xbus logs, the
//! facts, the per-frame truth and the daemon config. Everything is drawn from the options'
//! seed, so the same options give byte-identical files.

use std::io::Write;
use std::path::Path;

use nalgebra::Isometry3;

use super::daemon_config::{CONFIG_FILE, config_text};
use super::facts::{
    FACTS_FILE, FixedFacts, LivoxFacts, ProbeFacts, ProbeFrameTruth, ScenarioFacts, TRUTH_FILE,
};
use super::lidar::{LivoxRun, StreamSummary, write_livox};
use super::scene::{self, Layout, fixed_pose};
use super::site::{FRAME_PERIOD_NS, JPRCS_ZONE, START_TAI_NS, Site, WORLD_ORIGIN, pose_of};
use super::timeline::SerialTimeline;
use super::vehicle::{Probe, VEHICLE_SIZE_M};
use super::{ahrs, gnss};
use crate::SimError;
use crate::livox::{Fov, ScanPattern};
use crate::output::{Endpoints, mac_for};
use crate::sensor::mix_seed;

pub const FIXED_CAPTURE: &str = "roadside.pcap";
pub const PROBE_CAPTURE: &str = "probe.pcap";
pub const GNSS_LOG: &str = "probe.ubx";
pub const AHRS_LOG: &str = "probe.mtb";
/// The seed's NTP-level error bound of the mobile system's clock.
pub const MAX_CLOCK_OFFSET_NS: i64 = 100_000_000;
/// Longest scenario accepted (an hour of both LiDARs is about 4 GB of captures).
const MAX_SECONDS: f64 = 3600.0;

const FIXED_IP: [u8; 4] = [192, 168, 1, 154];
const PROBE_IP: [u8; 4] = [192, 168, 1, 155];
const FIXED_PORT: u16 = 56001;
const PROBE_PORT: u16 = 56002;
/// Livox devices send point data from this port.
const DEVICE_DATA_PORT: u16 = 56000;

#[derive(Clone, Debug, PartialEq)]
pub struct RoadsideOptions {
    pub seed: u64,
    pub seconds: f64,
    pub feature_poor: bool,
    /// Mobile clock error (stamps = true + this); `None`: drawn from the seed in +-100 ms.
    pub clock_offset_ns: Option<i64>,
    /// True time of the scenario's start (TAI ns): [`START_TAI_NS`] for files, a moment just
    /// ahead of the host clock for a live run, so the devices' clocks read the host's time.
    pub start_tai_ns: i64,
}

impl RoadsideOptions {
    pub fn new(seed: u64, seconds: f64) -> Self {
        Self {
            seed,
            seconds,
            feature_poor: false,
            clock_offset_ns: None,
            start_tai_ns: START_TAI_NS,
        }
    }

    /// The offset used: the given one, or one drawn uniformly from the seed.
    pub fn clock_offset_ns(&self) -> i64 {
        self.clock_offset_ns.unwrap_or_else(|| {
            let span = (2 * MAX_CLOCK_OFFSET_NS + 1) as u64;
            (mix_seed(self.seed, 0x004e_5450, 0) % span) as i64 - MAX_CLOCK_OFFSET_NS
        })
    }

    pub fn name(&self) -> &'static str {
        if self.feature_poor {
            "roadside-feature-poor"
        } else {
            "roadside"
        }
    }
}

fn config_err(key: &str, reason: impl Into<String>) -> SimError {
    SimError::Config {
        key: key.into(),
        reason: reason.into(),
    }
}

fn ip_text(ip: [u8; 4]) -> String {
    format!("{}.{}.{}.{}", ip[0], ip[1], ip[2], ip[3])
}

fn endpoints(src: [u8; 4], dst_port: u16) -> Endpoints {
    let host = [192, 168, 1, 50];
    Endpoints {
        src_mac: mac_for(src),
        dst_mac: mac_for(host),
        src_ip: src,
        dst_ip: host,
        src_port: DEVICE_DATA_PORT,
        dst_port,
    }
}

fn write_text(path: &Path, text: &str) -> Result<(), SimError> {
    std::fs::write(path, text).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// A generated scenario: its facts and when each serial message is due on the wire.
#[derive(Clone, Debug)]
pub struct Generated {
    pub facts: ScenarioFacts,
    pub gnss: SerialTimeline,
    pub ahrs: SerialTimeline,
}

/// Generates the scenario into `dir` (created if missing) and returns its facts.
pub fn generate(opts: &RoadsideOptions, dir: &Path) -> Result<ScenarioFacts, SimError> {
    generate_timed(opts, dir).map(|g| g.facts)
}

/// As [`generate`], with the serial logs' schedules a live run needs.
pub fn generate_timed(opts: &RoadsideOptions, dir: &Path) -> Result<Generated, SimError> {
    if !(opts.seconds.is_finite() && opts.seconds > 0.0 && opts.seconds <= MAX_SECONDS) {
        return Err(config_err(
            "seconds",
            format!("{} is not in (0, {MAX_SECONDS}]", opts.seconds),
        ));
    }
    let offset = opts.clock_offset_ns();
    if offset.abs() > 10 * MAX_CLOCK_OFFSET_NS {
        return Err(config_err(
            "clock_offset_ns",
            format!("{offset} ns is beyond +-1 s"),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let site = Site::new()?;
    let probe = Probe::new(opts.seconds);
    let layout = scene::build(opts.feature_poor, opts.seed, opts.seconds, &probe)
        .ok_or_else(|| config_err("scene", "a moving object's path has no waypoints"))?;
    let facts = facts(opts, offset, &site, &probe)?;

    let probe_stream = stream_lidars(opts, offset, &layout, &probe, dir)?;
    let gnss = gnss::write_gnss(
        &probe,
        &site,
        opts.start_tai_ns,
        opts.seconds,
        opts.seed,
        &dir.join(GNSS_LOG),
    )?;
    let ahrs = ahrs::write_ahrs(
        &probe,
        opts.start_tai_ns,
        opts.seconds,
        opts.seed,
        &dir.join(AHRS_LOG),
    )?;

    let facts_path = dir.join(FACTS_FILE);
    let json = serde_json::to_string_pretty(&facts).map_err(|source| SimError::Json {
        path: facts_path.clone(),
        source,
    })?;
    write_text(&facts_path, &(json + "\n"))?;
    write_truth(
        &probe_stream,
        offset,
        &facts,
        &site,
        &probe,
        &dir.join(TRUTH_FILE),
    )?;
    write_text(&dir.join(CONFIG_FILE), &config_text(&facts))?;
    Ok(Generated { facts, gnss, ahrs })
}

fn facts(
    opts: &RoadsideOptions,
    offset: i64,
    site: &Site,
    probe: &Probe,
) -> Result<ScenarioFacts, SimError> {
    let fixed = fixed_pose();
    let position = site.to_geodetic(&fixed.translation.vector)?;
    let [heading_deg, pitch_deg, roll_deg] = site.heading_pitch_roll(&position, &fixed.rotation)?;
    let lidar = |model: &str, code: &str, ip, port, capture: &str| LivoxFacts {
        model: model.into(),
        broadcast_code: code.into(),
        device_ip: ip_text(ip),
        host_data_port: port,
        capture: capture.into(),
    };
    Ok(ScenarioFacts {
        name: opts.name().into(),
        seed: opts.seed,
        feature_poor: opts.feature_poor,
        start_tai_ns: opts.start_tai_ns,
        duration_s: opts.seconds,
        frame_period_ns: FRAME_PERIOD_NS,
        world_origin: WORLD_ORIGIN,
        jprcs_zone: JPRCS_ZONE,
        fixed: FixedFacts {
            lidar: lidar(
                "avia",
                "3WEDH7600101621",
                FIXED_IP,
                FIXED_PORT,
                FIXED_CAPTURE,
            ),
            position,
            heading_deg,
            pitch_deg,
            roll_deg,
            pose_world: pose_of(&fixed),
        },
        probe: ProbeFacts {
            lidar: lidar(
                "horizon",
                "1HDDH1200100801",
                PROBE_IP,
                PROBE_PORT,
                PROBE_CAPTURE,
            ),
            lidar_to_vehicle: pose_of(&probe.lidar_to_vehicle),
            antenna_in_vehicle_m: probe.antenna_in_vehicle.into(),
            gnss_log: GNSS_LOG.into(),
            ahrs_log: AHRS_LOG.into(),
            ahrs_to_vehicle: pose_of(&probe.ahrs_to_vehicle),
            clock_offset_ns: offset,
            vehicle_size_m: VEHICLE_SIZE_M,
        },
    })
}

/// Both LiDARs at once (each has its own noise stream, so the order does not matter);
/// returns the probe's frame counts, which the truth is made of.
fn stream_lidars(
    opts: &RoadsideOptions,
    offset: i64,
    layout: &Layout,
    probe: &Probe,
    dir: &Path,
) -> Result<StreamSummary, SimError> {
    let fixed_at = fixed_pose();
    let fixed_fn = move |_t: f64| -> Isometry3<f64> { fixed_at };
    let probe_fn = |t: f64| probe.lidar_pose(t);
    let fixed = LivoxRun {
        pattern: ScanPattern { fov: Fov::AVIA },
        layout,
        pose: &fixed_fn,
        start_tai_ns: opts.start_tai_ns,
        clock_offset_ns: 0,
        seconds: opts.seconds,
        seed: opts.seed,
        stream: 0,
        endpoints: endpoints(FIXED_IP, FIXED_PORT),
    };
    let mobile = LivoxRun {
        pattern: ScanPattern { fov: Fov::HORIZON },
        layout,
        pose: &probe_fn,
        start_tai_ns: opts.start_tai_ns,
        clock_offset_ns: offset,
        seconds: opts.seconds,
        seed: opts.seed,
        stream: 1,
        endpoints: endpoints(PROBE_IP, PROBE_PORT),
    };
    let (a, b) = std::thread::scope(|s| {
        let f = s.spawn(|| write_livox(&fixed, FRAME_PERIOD_NS, &dir.join(FIXED_CAPTURE)));
        let m = write_livox(&mobile, FRAME_PERIOD_NS, &dir.join(PROBE_CAPTURE));
        (f.join(), m)
    });
    a.map_err(|_| config_err("fixed", "the fixed scanner's thread panicked"))??;
    b
}

fn write_truth(
    stream: &StreamSummary,
    offset: i64,
    facts: &ScenarioFacts,
    site: &Site,
    probe: &Probe,
    path: &Path,
) -> Result<(), SimError> {
    let mut out = Vec::new();
    // A frame exists once a return falls in it, as in the daemon's gatherer, so the lines
    // and the daemon's frames of the probe correspond one to one, first partial one included.
    for (seq, (&index, counts)) in stream.frames.iter().enumerate() {
        let t_stamped = index * FRAME_PERIOD_NS;
        let t_true = t_stamped - offset;
        let mid_s = (t_true + FRAME_PERIOD_NS / 2 - facts.start_tai_ns) as f64 * 1e-9;
        let lidar = probe.lidar_pose(mid_s);
        let line = ProbeFrameTruth {
            seq: seq as u64,
            t_true_tai_ns: t_true,
            t_stamped_tai_ns: t_stamped,
            lidar_world: pose_of(&lidar),
            lidar_position: site.to_geodetic(&lidar.translation.vector)?,
            vehicle_world: pose_of(&probe.vehicle_pose(mid_s)),
            speed_mps: probe.speed_mps(),
            static_points: counts.static_points,
            dynamic_points: counts.dynamic_points,
        };
        serde_json::to_writer(&mut out, &line).map_err(|source| SimError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        let _ = out.write_all(b"\n");
    }
    std::fs::write(path, &out).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })
}
