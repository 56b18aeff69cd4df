//! Adds the config's Livox sensors to the processing core: one [`LivoxSource`] each, with
//! the SDK's port numbering for ports left unset, or the ports live ingest actually bound.

use crate::config::Config;

use super::livox_source::{LivoxPorts, LivoxSource};
use super::processor::Processor;

/// Sensor id of a Livox source: its position in the config's sensor list.
fn sensor_id(cfg: &Config, name: &str) -> u16 {
    cfg.sensor_index(name).unwrap_or(0) as u16
}

fn host_sigma_ns(cfg: &Config) -> i64 {
    (cfg.daemon.host_clock_sigma_ms * 1e6) as i64
}

/// Replay and inspect: the configured (or default) ports.
pub fn add_livox_sources(cfg: &Config, p: &mut Processor) {
    for (n, s, l) in cfg.livox_sensors() {
        let id = sensor_id(cfg, &s.name);
        p.add_livox(LivoxSource::new(id, s, l, n, host_sigma_ns(cfg)));
    }
}

/// Live: `bound` holds each Livox sensor's ports as bound, in [`Config::livox_sensors`] order.
pub fn add_livox_sources_bound(cfg: &Config, bound: &[LivoxPorts], p: &mut Processor) {
    for ((_, s, l), ports) in cfg.livox_sensors().zip(bound) {
        let id = sensor_id(cfg, &s.name);
        p.add_livox(LivoxSource::with_ports(
            id,
            s,
            l,
            *ports,
            host_sigma_ns(cfg),
        ));
    }
}
