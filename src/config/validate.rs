//! Checks the parsed config for things serde cannot: names that must exist or be unique,
//! ranges of numbers, and what each sensor needs to be reachable. Returns the key at fault.

use std::collections::HashSet;

use super::{Config, SensorKind};

type Fault = (String, String);

pub(super) fn validate(cfg: &Config) -> Result<(), Fault> {
    let d = &cfg.daemon;
    if !(d.rate_hz.is_finite() && d.rate_hz > 0.0 && d.rate_hz <= 10_000.0) {
        return Err(fault("daemon.rate_hz", "must be in (0, 10000]"));
    }
    if d.queue_capacity == 0 {
        return Err(fault("daemon.queue_capacity", "must be at least 1"));
    }
    if !(d.host_clock_sigma_ms.is_finite() && d.host_clock_sigma_ms >= 0.0) {
        return Err(fault("daemon.host_clock_sigma_ms", "must be >= 0"));
    }
    let mut names = HashSet::new();
    for (i, s) in cfg.sensors.iter().enumerate() {
        let key = |k: &str| format!("sensor[{i}].{k}");
        if s.name.is_empty() {
            return Err((key("name"), "must not be empty".into()));
        }
        if !names.insert(s.name.as_str()) {
            return Err((key("name"), format!("`{}` is used twice", s.name)));
        }
        match s.kind {
            SensorKind::Ouster => {
                if s.host.is_none() && s.metadata.is_none() {
                    return Err((
                        key("metadata"),
                        "an Ouster sensor needs `metadata` (a JSON file) or `host`".into(),
                    ));
                }
                if s.livox.is_some() {
                    return Err((key("livox"), "only for `kind = \"livox\"`".into()));
                }
            }
            SensorKind::Livox => super::livox::validate(s, &key)?,
        }
        if !s.extrinsic.is_finite() {
            return Err((key("extrinsic"), "values must be finite".into()));
        }
        if s.rcvbuf_bytes < 65_536 {
            return Err((key("rcvbuf_bytes"), "must be at least 65536".into()));
        }
        if s.configure.is_some() && s.host.is_none() {
            return Err((key("configure"), "needs `host` to reach the sensor".into()));
        }
    }
    super::livox::validate_shared_ports(cfg)?;
    if let Some(f) = &cfg.fusion {
        if f.sensors.len() < 2 {
            return Err(fault("fusion.sensors", "needs at least two sensors"));
        }
        if f.sensors.len() > 254 {
            return Err(fault("fusion.sensors", "at most 254 sensors"));
        }
        let mut seen = HashSet::new();
        for (i, n) in f.sensors.iter().enumerate() {
            if cfg.sensor_index(n).is_none() {
                return Err((
                    format!("fusion.sensors[{i}]"),
                    format!("no sensor named `{n}`"),
                ));
            }
            if cfg
                .sensors
                .iter()
                .any(|s| &s.name == n && s.kind != SensorKind::Ouster)
            {
                return Err((
                    format!("fusion.sensors[{i}]"),
                    format!(
                        "`{n}` is not a spinning LiDAR; the organized merge takes Ouster sensors"
                    ),
                ));
            }
            if !seen.insert(n) {
                return Err((format!("fusion.sensors[{i}]"), format!("`{n}` twice")));
            }
        }
        if let Some(t) = f.tolerance_ms
            && !(t.is_finite() && t > 0.0)
        {
            return Err(fault("fusion.tolerance_ms", "must be > 0"));
        }
        if let Some(t) = f.timeout_ms
            && !(t.is_finite() && t > 0.0)
        {
            return Err(fault("fusion.timeout_ms", "must be > 0"));
        }
        if !(f.edge_max_range_diff_m.is_finite() && f.edge_max_range_diff_m >= 0.0) {
            return Err(fault("fusion.edge_max_range_diff_m", "must be >= 0"));
        }
        if !(f.edge_relative.is_finite() && f.edge_relative >= 0.0) {
            return Err(fault("fusion.edge_relative", "must be >= 0"));
        }
    }
    super::serial::validate_serial(&cfg.serial)?;
    super::roadside::validate(cfg)?;
    for (i, s) in cfg.sinks.iter().enumerate() {
        let nav = s.input == super::SinkInput::Nav;
        if nav != s.formats.contains(&super::SinkFormat::Jsonl) || (nav && s.formats.len() > 1) {
            return Err((
                format!("sink[{i}].formats"),
                "`jsonl` is the one format of the `nav` input, and only of it".into(),
            ));
        }
        if s.formats.is_empty() {
            return Err((
                format!("sink[{i}].formats"),
                "name at least one format".into(),
            ));
        }
        if s.queue == 0 {
            return Err((format!("sink[{i}].queue"), "must be at least 1".into()));
        }
        if s.png_row_scale == 0 || s.png_row_scale > 16 {
            return Err((format!("sink[{i}].png_row_scale"), "must be 1..=16".into()));
        }
        if s.input == super::SinkInput::Points
            && s.formats.iter().any(|f| *f != super::SinkFormat::Pcd)
        {
            return Err((
                format!("sink[{i}].formats"),
                "unorganized points are written as PCD only".into(),
            ));
        }
        if s.input == super::SinkInput::Fused && cfg.fusion.is_none() {
            return Err((
                format!("sink[{i}].input"),
                "`fused` needs a [fusion] section".into(),
            ));
        }
    }
    Ok(())
}

fn fault(key: &str, msg: &str) -> Fault {
    (key.to_owned(), msg.to_owned())
}
