//! The `[sensor.livox]` table of a `kind = "livox"` sensor: which device (broadcast code or
//! IP), its model (for point timing), the host's IP and ports named in the handshake, the
//! session timers and the period of the unorganized frames the loop gathers.

use std::net::Ipv4Addr;

use serde::Deserialize;

use super::{Config, SensorConfig, SensorKind};

/// Livox SDK 1 models the daemon knows the point timing of.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LivoxModel {
    Avia,
    Horizon,
    #[serde(alias = "tele-15", alias = "tele_15")]
    Tele15,
    #[serde(alias = "mid-40", alias = "mid_40")]
    Mid40,
    #[serde(alias = "mid-70", alias = "mid_70")]
    Mid70,
}

impl LivoxModel {
    pub fn device_type(self) -> twinfuse_livox::DeviceType {
        use twinfuse_livox::DeviceType as D;
        match self {
            LivoxModel::Avia => D::Avia,
            LivoxModel::Horizon => D::Horizon,
            LivoxModel::Tele15 => D::Tele15,
            LivoxModel::Mid40 => D::Mid40,
            LivoxModel::Mid70 => D::Mid70,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            LivoxModel::Avia => "avia",
            LivoxModel::Horizon => "horizon",
            LivoxModel::Tele15 => "tele15",
            LivoxModel::Mid40 => "mid40",
            LivoxModel::Mid70 => "mid70",
        }
    }
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LivoxConfig {
    pub model: LivoxModel,
    /// The device's 15-character broadcast code; only that device is handshaken with.
    #[serde(default)]
    pub broadcast_code: Option<String>,
    /// The device's IP; data from other sources on the same port is not this sensor's.
    #[serde(default)]
    pub ip: Option<Ipv4Addr>,
    /// Host IP the device is told to send to (live; required there).
    #[serde(default)]
    pub host_ip: Option<Ipv4Addr>,
    /// Host port for point data; default 56000 + n for the n-th Livox sensor (SDK numbering).
    #[serde(default)]
    pub data_port: Option<u16>,
    /// Host command port; default 55500 + n.
    #[serde(default)]
    pub cmd_port: Option<u16>,
    /// Host IMU port; default the data port (as the SDK does).
    #[serde(default)]
    pub imu_port: Option<u16>,
    /// Port the host hears device broadcasts on.
    #[serde(default = "default_broadcast_port")]
    pub broadcast_port: u16,
    /// Length of one unorganized frame, by point time, ms.
    #[serde(default = "default_frame_ms")]
    pub frame_period_ms: f64,
    #[serde(default = "default_heartbeat_ms")]
    pub heartbeat_period_ms: u64,
    /// No heartbeat ACK for this long: the device is gone and is handshaken with again.
    #[serde(default = "default_heartbeat_timeout_ms")]
    pub heartbeat_timeout_ms: u64,
    /// First wait before a new handshake after a loss (doubles up to 16 s).
    #[serde(default = "default_backoff_ms")]
    pub reconnect_backoff_ms: u64,
}

fn default_broadcast_port() -> u16 {
    twinfuse_livox::connection::BROADCAST_PORT
}
fn default_frame_ms() -> f64 {
    100.0
}
fn default_heartbeat_ms() -> u64 {
    1000
}
fn default_heartbeat_timeout_ms() -> u64 {
    3000
}
fn default_backoff_ms() -> u64 {
    1000
}

impl LivoxConfig {
    /// A device of `model` with every optional key at its default.
    pub fn new(model: LivoxModel) -> Self {
        Self {
            model,
            broadcast_code: None,
            ip: None,
            host_ip: None,
            data_port: None,
            cmd_port: None,
            imu_port: None,
            broadcast_port: default_broadcast_port(),
            frame_period_ms: default_frame_ms(),
            heartbeat_period_ms: default_heartbeat_ms(),
            heartbeat_timeout_ms: default_heartbeat_timeout_ms(),
            reconnect_backoff_ms: default_backoff_ms(),
        }
    }

    /// Data port for the `n`-th (1-based) Livox sensor of the config.
    pub fn data_port_or_default(&self, n: u16) -> u16 {
        self.data_port.unwrap_or(56000 + n)
    }
    pub fn cmd_port_or_default(&self, n: u16) -> u16 {
        self.cmd_port.unwrap_or(55500 + n)
    }
    pub fn imu_port_or_default(&self, n: u16) -> u16 {
        self.imu_port.unwrap_or(self.data_port_or_default(n))
    }
    pub fn frame_period_ns(&self) -> i64 {
        (self.frame_period_ms * 1e6).round() as i64
    }
}

impl SensorConfig {
    /// A Livox sensor named `name` with every optional key at its default.
    pub fn livox(name: impl Into<String>, livox: LivoxConfig) -> Self {
        Self {
            kind: SensorKind::Livox,
            livox: Some(livox),
            ..SensorConfig::ouster(name)
        }
    }
}

impl Config {
    /// The config with only its Ouster sensors: what the Ouster build and live paths index
    /// by position.
    pub fn ouster_only(&self) -> Config {
        let mut c = self.clone();
        c.sensors.retain(|s| s.kind == SensorKind::Ouster);
        c
    }

    /// Livox sensors with their 1-based number among them (the SDK's port numbering).
    pub fn livox_sensors(&self) -> impl Iterator<Item = (u16, &SensorConfig, &LivoxConfig)> {
        self.sensors
            .iter()
            .filter_map(|s| s.livox.as_ref().map(|l| (s, l)))
            .filter(|(s, _)| s.kind == SensorKind::Livox)
            .enumerate()
            .map(|(i, (s, l))| (i as u16 + 1, s, l))
    }
}

/// Checks of one Livox sensor; `key` builds the full key name.
pub(super) fn validate(
    s: &SensorConfig,
    key: &dyn Fn(&str) -> String,
) -> Result<(), (String, String)> {
    let Some(l) = &s.livox else {
        return Err((
            key("livox"),
            "a Livox sensor needs a [sensor.livox] table with at least `model`".into(),
        ));
    };
    if let Some(code) = &l.broadcast_code
        && twinfuse_livox::BroadcastCode::new(code).is_none()
    {
        return Err((
            key("livox.broadcast_code"),
            "must be at most 15 ASCII characters".into(),
        ));
    }
    if !(l.frame_period_ms.is_finite() && l.frame_period_ms >= 1.0 && l.frame_period_ms <= 10_000.0)
    {
        return Err((key("livox.frame_period_ms"), "must be in [1, 10000]".into()));
    }
    if l.heartbeat_period_ms == 0 {
        return Err((key("livox.heartbeat_period_ms"), "must be > 0".into()));
    }
    if l.heartbeat_timeout_ms <= l.heartbeat_period_ms {
        return Err((
            key("livox.heartbeat_timeout_ms"),
            "must be longer than heartbeat_period_ms".into(),
        ));
    }
    if l.reconnect_backoff_ms == 0 {
        return Err((key("livox.reconnect_backoff_ms"), "must be > 0".into()));
    }
    for (k, set) in [
        ("host", s.host.is_some()),
        ("metadata", s.metadata.is_some()),
        ("configure", s.configure.is_some()),
        ("port", s.port.is_some()),
        ("multicast", s.multicast.is_some()),
    ] {
        if set {
            return Err((
                key(k),
                "is an Ouster key; a Livox sensor does not use it".into(),
            ));
        }
    }
    Ok(())
}

/// Livox sensors sharing a data port must each name their `ip`, or their data is ambiguous.
pub(super) fn validate_shared_ports(cfg: &Config) -> Result<(), (String, String)> {
    let all: Vec<(usize, u16, Option<Ipv4Addr>)> = cfg
        .sensors
        .iter()
        .enumerate()
        .filter(|(_, s)| s.kind == SensorKind::Livox)
        .zip(cfg.livox_sensors())
        .map(|((i, _), (n, _, l))| (i, l.data_port_or_default(n), l.ip))
        .collect();
    for (k, &(i, port, ip)) in all.iter().enumerate() {
        let shared = all
            .iter()
            .enumerate()
            .any(|(j, &(_, p, _))| j != k && p == port && port != 0);
        if shared && ip.is_none() {
            return Err((
                format!("sensor[{i}].livox.ip"),
                format!(
                    "data port {port} is shared with another Livox sensor: name the device's `ip`"
                ),
            ));
        }
    }
    Ok(())
}
