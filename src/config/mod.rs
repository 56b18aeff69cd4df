//! The daemon's configuration: one TOML file naming sensors, the fusion stage and sinks.
//! Parsing is strict (unknown keys are errors) and every validation error names the key,
//! e.g. `sensor[1].extrinsic.rpy_deg`, so a wrong config is fixed in one look.

mod extrinsic;
mod livox;
mod roadside;
mod serial;
mod validate;

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};

use serde::Deserialize;

pub use extrinsic::Extrinsic;
pub use livox::{LivoxConfig, LivoxModel};
pub use roadside::{BaseMapSource, FixedPose, GicpConfig, MapFrameConfig, RoadsideConfig};
pub use serial::{SerialConfigure, SerialDeviceConfig, SerialKind, UBLOX_MESSAGES};

/// A config error that names the file and the key (or the TOML position).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: key `{key}`: {message}")]
    Invalid {
        path: PathBuf,
        key: String,
        message: String,
    },
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    #[serde(default)]
    pub daemon: DaemonConfig,
    #[serde(default, rename = "sensor")]
    pub sensors: Vec<SensorConfig>,
    #[serde(default)]
    pub fusion: Option<FusionConfig>,
    #[serde(default, rename = "sink")]
    pub sinks: Vec<SinkConfig>,
    /// Serial devices (u-blox GNSS, Xsens AHRS).
    #[serde(default)]
    pub serial: Vec<SerialDeviceConfig>,
    /// The spatiotemporal guarantee of a probe scanner by a fixed one (issue 7).
    #[serde(default)]
    pub roadside: Option<RoadsideConfig>,
    /// Where the file was read from; relative paths inside are taken from its folder.
    #[serde(skip)]
    pub base_dir: PathBuf,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// Rate of the processing loop, Hz.
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// Capacity of each stream's packet queue (drop-oldest when full, live only).
    #[serde(default = "default_queue")]
    pub queue_capacity: usize,
    /// Uncertainty of the host clock when nothing better is known, milliseconds.
    #[serde(default = "default_host_sigma_ms")]
    pub host_clock_sigma_ms: f64,
}

impl Default for DaemonConfig {
    fn default() -> Self {
        Self {
            rate_hz: default_rate_hz(),
            queue_capacity: default_queue(),
            host_clock_sigma_ms: default_host_sigma_ms(),
        }
    }
}

fn default_rate_hz() -> f64 {
    100.0
}
fn default_queue() -> usize {
    8192
}
fn default_host_sigma_ms() -> f64 {
    100.0
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    Ouster,
    /// Livox SDK 1 device (AVIA, HORIZON, Tele-15, Mid-40/70); see `[sensor.livox]`.
    Livox,
}

/// Which timescale a PTP grandmaster distributes; decides how PTP stamps map to TAI.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PtpTimescale {
    /// IEEE 1588 default: the grandmaster counts TAI.
    #[default]
    Tai,
    /// A grandmaster configured to distribute UTC.
    Utc,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    pub name: String,
    pub kind: SensorKind,
    /// Sensor address for its HTTP API (live); metadata is read from it when `metadata` is unset.
    #[serde(default)]
    pub host: Option<String>,
    /// Metadata JSON file (replay, or a live sensor without HTTP).
    #[serde(default)]
    pub metadata: Option<PathBuf>,
    /// Live: UDP bind address for lidar packets. Default 0.0.0.0 and the metadata's port.
    #[serde(default)]
    pub bind: Option<SocketAddr>,
    /// Live: UDP bind address for IMU packets. Default 0.0.0.0 and the metadata's port.
    #[serde(default)]
    pub imu_bind: Option<SocketAddr>,
    /// Accept packets only from this source address (needed when sensors share a port).
    #[serde(default)]
    pub source: Option<IpAddr>,
    /// Lidar destination port; overrides the metadata's `udp_port_lidar` (replay of
    /// captures recorded with other ports).
    #[serde(default)]
    pub port: Option<u16>,
    #[serde(default)]
    pub multicast: Option<Ipv4Addr>,
    #[serde(default = "default_rcvbuf")]
    pub rcvbuf_bytes: usize,
    /// Settings pushed to the sensor over HTTP at start (live only).
    #[serde(default)]
    pub configure: Option<OusterConfigure>,
    #[serde(default)]
    pub ptp_timescale: PtpTimescale,
    /// Mounting: vehicle_T_sensor.
    #[serde(default)]
    pub extrinsic: Extrinsic,
    /// Livox device settings (`kind = "livox"` only).
    #[serde(default)]
    pub livox: Option<LivoxConfig>,
}

fn default_rcvbuf() -> usize {
    8 << 20
}

impl SensorConfig {
    /// An Ouster sensor named `name` with every optional key at its default; callers that
    /// build configs in code (inspect, the demo) set what they need.
    pub fn ouster(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            kind: SensorKind::Ouster,
            host: None,
            metadata: None,
            bind: None,
            imu_bind: None,
            source: None,
            port: None,
            multicast: None,
            rcvbuf_bytes: default_rcvbuf(),
            configure: None,
            ptp_timescale: PtpTimescale::default(),
            extrinsic: Extrinsic::default(),
            livox: None,
        }
    }
}

#[derive(Clone, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct OusterConfigure {
    pub udp_dest: Option<String>,
    pub udp_port_lidar: Option<u16>,
    pub udp_port_imu: Option<u16>,
    pub lidar_mode: Option<String>,
    pub timestamp_mode: Option<String>,
    pub udp_profile_lidar: Option<String>,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FillChoice {
    None,
    Paper,
    #[default]
    EdgeAware,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FusionConfig {
    /// Names of the spinning LiDARs to merge, in input order.
    pub sensors: Vec<String>,
    /// Pairing tolerance; default half a frame period.
    #[serde(default)]
    pub tolerance_ms: Option<f64>,
    /// How long (loop time past a frame's stamp) to wait for a late sensor before the
    /// frame goes out without it; default two frame periods.
    #[serde(default)]
    pub timeout_ms: Option<f64>,
    #[serde(default)]
    pub fill: FillChoice,
    /// Edge-aware fill: neighbours must agree within this range difference, metres.
    #[serde(default = "default_edge_m")]
    pub edge_max_range_diff_m: f32,
    /// Edge-aware fill: ... or within this fraction of their range.
    #[serde(default = "default_edge_rel")]
    pub edge_relative: f32,
}

// The fill stage's own defaults, so a config that names nothing gets what docs/FUSION.md
// argues for.
fn default_edge_m() -> f32 {
    crate::fuse::fill::EdgeAwareFill::default().max_range_diff_m
}
fn default_edge_rel() -> f32 {
    crate::fuse::fill::EdgeAwareFill::default().relative
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SinkInput {
    /// Fused frames from the merge stage.
    Fused,
    /// Every sensor's own scans.
    Scans,
    /// Livox unorganized frames (PCD only).
    Points,
    /// GNSS fixes, attitudes and IMU samples from the serial devices.
    Nav,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SinkFormat {
    Pcd,
    Npy,
    Png,
    /// JSON lines (the `nav` input).
    Jsonl,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinkConfig {
    pub path: PathBuf,
    pub input: SinkInput,
    pub formats: Vec<SinkFormat>,
    #[serde(default = "default_sink_queue")]
    pub queue: usize,
    /// PNG: repeat each row this many times so thin images are visible.
    #[serde(default = "default_row_scale")]
    pub png_row_scale: u32,
}

fn default_sink_queue() -> usize {
    16
}
fn default_row_scale() -> u32 {
    4
}

impl Config {
    /// Read, parse and validate a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        let base = path.parent().map(Path::to_owned).unwrap_or_default();
        Self::parse(&text, path, &base)
    }

    /// Parse and validate config text; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path, base_dir: &Path) -> Result<Self, ConfigError> {
        let mut cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        cfg.base_dir = base_dir.to_owned();
        validate::validate(&cfg).map_err(|(key, message)| ConfigError::Invalid {
            path: path.to_owned(),
            key,
            message,
        })?;
        Ok(cfg)
    }

    /// A path from the config, relative to the config file's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_owned()
        } else {
            self.base_dir.join(p)
        }
    }

    pub fn serial_index(&self, name: &str) -> Option<usize> {
        self.serial.iter().position(|s| s.name == name)
    }

    pub fn sensor_index(&self, name: &str) -> Option<usize> {
        self.sensors.iter().position(|s| s.name == name)
    }
}

#[cfg(test)]
mod tests;
