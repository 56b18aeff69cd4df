//! `[[serial]]` devices: a u-blox receiver or an Xsens AHRS on a serial port, what to set
//! up on it at start, and where it sits on the vehicle (GNSS lever arm, AHRS mounting).
//! Validation here names the key (`serial[1].baud`) like the rest of the config.

use std::collections::HashSet;
use std::path::PathBuf;

use serde::Deserialize;

use super::Extrinsic;

#[derive(Clone, Copy, Debug, Deserialize, serde::Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SerialKind {
    /// u-blox receiver speaking UBX (ZED-F9P).
    Ublox,
    /// Xsens MTi speaking the MT binary protocol (MTi-G-710).
    Xsens,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SerialDeviceConfig {
    pub name: String,
    pub kind: SerialKind,
    /// Device path, e.g. `/dev/serial/by-id/...` (stable across replugging).
    pub path: PathBuf,
    pub baud: u32,
    /// What to set up at start; absent: the device is used as it is.
    #[serde(default)]
    pub configure: Option<SerialConfigure>,
    /// u-blox: antenna phase centre in the vehicle frame, metres (x forward, y left, z up).
    #[serde(default)]
    pub lever_arm: Option<[f64; 3]>,
    /// Xsens: the AHRS mounting, vehicle_T_ahrs.
    #[serde(default)]
    pub extrinsic: Option<Extrinsic>,
    /// u-blox: how much older or newer than a fix the attitude used for its lever arm may be.
    #[serde(default = "default_attitude_age_ms")]
    pub max_attitude_age_ms: f64,
}

fn default_attitude_age_ms() -> f64 {
    50.0
}

/// Start-up configuration. Xsens takes `outputs`; u-blox takes the rover keys.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SerialConfigure {
    /// Xsens: output configuration as `[data id, rate Hz]` pairs, e.g. `[0x2010, 100]`;
    /// rate 0xFFFF (65535) means every sample.
    #[serde(default)]
    pub outputs: Option<Vec<[u32; 2]>>,
    /// u-blox: the receiver port the daemon is wired to: `uart1` (default), `uart2`, `usb`.
    #[serde(default)]
    pub port: Option<String>,
    /// u-blox: measurement period in ms (CFG-RATE-MEAS).
    #[serde(default)]
    pub rate_ms: Option<u16>,
    /// u-blox: UBX messages to output on UART1 each epoch, by name (`nav_pvt`, `nav_hpposllh`,
    /// `nav_timeutc`, `nav_timels`, `nav_cov`, `nav_relposned`, `nav_eoe`, `tim_tp`).
    #[serde(default)]
    pub messages: Option<Vec<String>>,
    /// u-blox: keep NMEA output on UART1 (default off).
    #[serde(default)]
    pub nmea_out: Option<bool>,
    /// u-blox: accept RTCM3 corrections in on UART1 (default on).
    #[serde(default)]
    pub rtcm_in: Option<bool>,
    /// Both: sends of each command (Xsens step, u-blox key) before the configuration
    /// fails; default 5 (Xsens), 3 (u-blox).
    #[serde(default)]
    pub attempts: Option<u8>,
    /// Both: how long each send waits for its ack, ms; default 500 (Xsens), 1000 (u-blox).
    #[serde(default)]
    pub timeout_ms: Option<u32>,
}

/// Names accepted in `configure.messages`.
pub const UBLOX_MESSAGES: [&str; 8] = [
    "nav_pvt",
    "nav_hpposllh",
    "nav_timeutc",
    "nav_timels",
    "nav_cov",
    "nav_relposned",
    "nav_eoe",
    "tim_tp",
];

type Fault = (String, String);

pub(super) fn validate_serial(devices: &[SerialDeviceConfig]) -> Result<(), Fault> {
    let mut names = HashSet::new();
    for (i, d) in devices.iter().enumerate() {
        let key = |k: &str| format!("serial[{i}].{k}");
        let bad = |k: &str, m: &str| Err((key(k), m.to_owned()));
        if d.name.is_empty() {
            return bad("name", "must not be empty");
        }
        if !names.insert(d.name.as_str()) {
            return Err((key("name"), format!("`{}` is used twice", d.name)));
        }
        if d.path.as_os_str().is_empty() {
            return bad("path", "must name the device");
        }
        if !(300..=4_000_000).contains(&d.baud) {
            return bad("baud", "must be in 300..=4000000");
        }
        if !(d.max_attitude_age_ms.is_finite() && d.max_attitude_age_ms >= 0.0) {
            return bad("max_attitude_age_ms", "must be >= 0");
        }
        match d.kind {
            SerialKind::Ublox => {
                if d.extrinsic.is_some() {
                    return bad(
                        "extrinsic",
                        "is for an Xsens AHRS; a u-blox takes `lever_arm`",
                    );
                }
                if let Some(l) = d.lever_arm
                    && !l.iter().all(|v| v.is_finite())
                {
                    return bad("lever_arm", "values must be finite");
                }
            }
            SerialKind::Xsens => {
                if d.lever_arm.is_some() {
                    return bad(
                        "lever_arm",
                        "is for a u-blox receiver; an Xsens takes `extrinsic`",
                    );
                }
                if let Some(e) = &d.extrinsic
                    && !e.is_finite()
                {
                    return bad("extrinsic", "values must be finite");
                }
            }
        }
        if let Some(c) = &d.configure {
            validate_configure(d.kind, c, &key)?;
        }
    }
    Ok(())
}

fn validate_configure(
    kind: SerialKind,
    c: &SerialConfigure,
    key: &dyn Fn(&str) -> String,
) -> Result<(), Fault> {
    let wrong = |k: &str, m: &str| Err((key(&format!("configure.{k}")), m.to_owned()));
    if let Some(a) = c.attempts
        && !(1..=20).contains(&a)
    {
        return wrong("attempts", "must be in 1..=20");
    }
    if let Some(t) = c.timeout_ms
        && !(10..=60_000).contains(&t)
    {
        return wrong("timeout_ms", "must be in 10..=60000");
    }
    match kind {
        SerialKind::Xsens => {
            if c.rate_ms.is_some() || c.messages.is_some() || c.nmea_out.is_some() {
                return wrong("outputs", "an Xsens is configured with `outputs` only");
            }
            if c.rtcm_in.is_some() {
                return wrong("rtcm_in", "is a u-blox key");
            }
            if c.port.is_some() {
                return wrong("port", "is a u-blox key");
            }
            let Some(outputs) = &c.outputs else {
                return wrong("outputs", "list at least one [data id, rate]");
            };
            if outputs.is_empty() || outputs.len() > 32 {
                return wrong("outputs", "list 1 to 32 [data id, rate] pairs");
            }
            for (j, [id, rate]) in outputs.iter().enumerate() {
                if *id > 0xFFFF {
                    return wrong(&format!("outputs[{j}]"), "data id must fit 16 bits");
                }
                if *rate > 0xFFFF {
                    return wrong(&format!("outputs[{j}]"), "rate must be 0..=65535");
                }
            }
        }
        SerialKind::Ublox => {
            if c.outputs.is_some() {
                return wrong("outputs", "is an Xsens key");
            }
            if let Some(p) = &c.port
                && !["uart1", "uart2", "usb"].contains(&p.as_str())
            {
                return wrong("port", "must be `uart1`, `uart2` or `usb`");
            }
            if let Some(r) = c.rate_ms
                && r < 25
            {
                return wrong("rate_ms", "must be at least 25 (40 Hz)");
            }
            for (j, m) in c.messages.iter().flatten().enumerate() {
                if !UBLOX_MESSAGES.contains(&m.as_str()) {
                    return wrong(
                        &format!("messages[{j}]"),
                        &format!("`{m}` is not one of {}", UBLOX_MESSAGES.join(", ")),
                    );
                }
            }
        }
    }
    Ok(())
}

impl SerialDeviceConfig {
    /// A device of `kind` named `name` at `path`, every optional key at its default
    /// (for configs built in code: inspect, replay of raw logs).
    pub fn new(name: impl Into<String>, kind: SerialKind, path: impl Into<PathBuf>) -> Self {
        Self {
            name: name.into(),
            kind,
            path: path.into(),
            baud: 115_200,
            configure: None,
            lever_arm: None,
            extrinsic: None,
            max_attitude_age_ms: default_attitude_age_ms(),
        }
    }
}
