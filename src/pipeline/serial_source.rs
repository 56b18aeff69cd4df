//! The serial devices inside the processing loop: each `[[serial]]` device's chunks go
//! through its sans-IO driver (`serial_ublox`, `serial_xsens`), samples become nav records
//! on TAI, and [`SerialInput`] releases them in sample-time order with the GNSS lever arm
//! applied. Bytes for the devices (configuration) wait in an outbox that ingest writes.

use std::sync::Arc;
use std::time::Duration;

use nalgebra::Vector3;

use crate::config::{Config, SerialKind};
use crate::ingest::SerialChunk;
use crate::nav::order::DEFAULT_WINDOW_NS;
use crate::nav::{Attitude, LeverArm, NavData, NavOrder, NavRecord, NavStats, OrderStats};
use crate::time::{PulseLabel, Timestamp};

use super::serial_ublox::UbloxDevice;
use super::serial_xsens::XsensDevice;

/// Errors kept per device with their offsets (all are counted).
const KEPT_ERRORS: usize = 100;
/// Errors logged per device; the rest are only counted.
const LOGGED_ERRORS: u64 = 20;
/// Configuration failures kept per device (each reconnect may add one).
const KEPT_CONFIG_ERRORS: usize = 20;

#[derive(Debug, thiserror::Error)]
pub enum SerialSetupError {
    #[error("serial[{index}].configure: {message}")]
    Config { index: usize, message: String },
}

/// A decode error of one device, placed in its stream.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct SerialErrorEntry {
    /// Byte offset in the device's stream (file offset of a raw log).
    pub offset: u64,
    pub message: String,
}

/// Counters of one device.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SerialDeviceStats {
    pub chunks: u64,
    pub bytes: u64,
    /// Connections seen (1 for a raw log).
    pub sessions: u32,
    /// Partial messages dropped because the device reconnected.
    pub dropped_partial: u64,
    /// Bytes that formed no valid frame (checksum, length, noise, truncation).
    pub framing_errors: u64,
    /// Valid frames whose payload did not decode (Xsens: the packets before the fault are
    /// kept).
    pub data_errors: u64,
    /// Xsens replies whose payload did not fit their message id.
    pub message_errors: u64,
    /// Start-up configurations the device took completely.
    pub configured_ok: u64,
    /// Start-up configurations that timed out, were refused or (u-blox) had a key NAKed.
    pub configured_failed: u64,
    /// u-blox configuration keys the receiver refused (ACK-NAK).
    pub config_rejected_keys: u64,
    /// u-blox TIM-TP labels handed to PPS-stamped sensors (live only: a raw log has no
    /// receive times to order pulses by), and TIM-TPs not usable as one (pulse not locked,
    /// a time base other than GPS or UTC).
    pub pulse_labels: u64,
    pub pulse_labels_unusable: u64,
    /// Why configurations failed, naming the device and the step (the first few).
    pub config_errors: Vec<String>,
    pub nav: NavStats,
    /// The first errors with their stream offsets.
    pub errors: Vec<SerialErrorEntry>,
}

/// One device at the end of a run.
#[derive(Clone, Debug)]
pub struct SerialDeviceReport {
    pub name: String,
    pub kind: SerialKind,
    pub stats: SerialDeviceStats,
    /// Xsens: what the stream held (MIDs, XDIs, first/last device time).
    pub xsens_inventory: Option<twinfuse_xsens::Inventory>,
    /// Xsens: framing counters of the newest connection (the whole log in replay).
    pub xsens_framing: Option<twinfuse_xsens::FramingStats>,
    /// u-blox: counts per message type, errors and first/last epoch of the newest connection.
    pub ublox_stream: Option<twinfuse_ubx::StreamStats>,
    pub first_stamp: Option<Timestamp>,
    pub last_stamp: Option<Timestamp>,
}

/// Where a device's drivers report errors: its name and counters.
pub(super) struct DeviceLog<'a> {
    pub name: &'a str,
    pub stats: &'a mut SerialDeviceStats,
}

impl DeviceLog<'_> {
    /// A configuration run ended without the device set up as asked: counted, logged and
    /// kept with the device's name and the step.
    pub fn config_failed(&mut self, e: impl std::fmt::Display) {
        self.stats.configured_failed += 1;
        let message = format!("{}: {e}", self.name);
        tracing::warn!("device configuration failed: {message}");
        if self.stats.config_errors.len() < KEPT_CONFIG_ERRORS {
            self.stats.config_errors.push(message);
        }
    }

    /// Logs (the first few) and keeps (the first hundred) one error at stream byte `offset`.
    pub fn error(&mut self, offset: u64, e: impl std::fmt::Display) {
        let s = &*self.stats;
        if s.framing_errors + s.data_errors + s.message_errors <= LOGGED_ERRORS {
            tracing::warn!(device = %self.name, offset, "serial decode error: {e}");
        }
        if self.stats.errors.len() < KEPT_ERRORS {
            self.stats.errors.push(SerialErrorEntry {
                offset,
                message: e.to_string(),
            });
        }
    }
}

enum Driver {
    Ublox(Box<UbloxDevice>),
    Xsens(Box<XsensDevice>),
}

struct Device {
    name: String,
    kind: SerialKind,
    /// Connection whose bytes the driver is decoding.
    session: u32,
    /// Connection the configuration was last started for: configuration begins when a port
    /// opens, before the device sent anything (a device waiting for commands sends
    /// nothing), and runs once per connection.
    config_session: u32,
    driver: Driver,
    stats: SerialDeviceStats,
    first_stamp: Option<Timestamp>,
    last_stamp: Option<Timestamp>,
}

/// All serial devices of a config; see the module docs.
pub struct SerialInput {
    devices: Vec<Device>,
    /// Lever arms of the GNSS devices, by device name.
    levers: Vec<(Arc<str>, LeverArm)>,
    order: NavOrder,
    /// Newest released attitude (sample-time order), for lever arms.
    attitude: Option<(Timestamp, Attitude)>,
    released: Vec<NavRecord>,
    outbox: Vec<(usize, Vec<u8>)>,
}

impl Default for SerialInput {
    fn default() -> Self {
        Self {
            devices: Vec::new(),
            levers: Vec::new(),
            order: NavOrder::new(DEFAULT_WINDOW_NS),
            attitude: None,
            released: Vec::new(),
            outbox: Vec::new(),
        }
    }
}

/// The sinks of records leaving a device: first/last stamp, then the order stage, whose
/// releases get their lever arm.
struct Flow<'a> {
    first: &'a mut Option<Timestamp>,
    last: &'a mut Option<Timestamp>,
    order: &'a mut NavOrder,
    levers: &'a [(Arc<str>, LeverArm)],
    attitude: &'a mut Option<(Timestamp, Attitude)>,
    released: &'a mut Vec<NavRecord>,
}

impl Flow<'_> {
    fn accept(&mut self, r: NavRecord) {
        let t = r.stamp.t;
        self.first.get_or_insert(t);
        *self.last = Some(self.last.map_or(t, |l| l.max(t)));
        let Self {
            order,
            levers,
            attitude,
            released,
            ..
        } = self;
        order.push(r, &mut |r| release_one(r, levers, attitude, released));
    }
}

impl SerialInput {
    pub fn from_config(cfg: &Config) -> Result<Self, SerialSetupError> {
        let host_sigma_ns = (cfg.daemon.host_clock_sigma_ms * 1e6) as i64;
        let mut input = Self::default();
        for (index, d) in cfg.serial.iter().enumerate() {
            if let Some(l) = d.lever_arm {
                input.levers.push((
                    d.name.as_str().into(),
                    LeverArm {
                        vehicle_arm_m: Vector3::from(l),
                        max_age_ns: (d.max_attitude_age_ms * 1e6) as i64,
                    },
                ));
            }
            let driver = match d.kind {
                SerialKind::Ublox => Driver::Ublox(Box::new(UbloxDevice::new(index, d)?)),
                SerialKind::Xsens => {
                    Driver::Xsens(Box::new(XsensDevice::new(index, d, host_sigma_ns)?))
                }
            };
            input.devices.push(Device {
                name: d.name.clone(),
                kind: d.kind,
                session: 0,
                config_session: 0,
                driver,
                stats: SerialDeviceStats::default(),
                first_stamp: None,
                last_stamp: None,
            });
        }
        Ok(input)
    }

    pub fn is_empty(&self) -> bool {
        self.devices.is_empty()
    }

    pub fn len(&self) -> usize {
        self.devices.len()
    }

    pub fn order_stats(&self) -> OrderStats {
        self.order.stats()
    }

    /// Newest sample time a device has produced (replay interleaves logs by it).
    pub fn newest_stamp(&self, device: usize) -> Option<Timestamp> {
        self.devices.get(device).and_then(|d| d.last_stamp)
    }

    /// Live: the port of `device` opened as connection `session` (1 for the first open):
    /// its configuration starts now, once per connection, whether or not the device has
    /// sent anything yet.
    pub fn port_opened(&mut self, device: usize, session: u32, now: Duration) {
        self.start_device(device, session, now);
    }

    fn start_device(&mut self, i: usize, session: u32, now: Duration) {
        let Some(d) = self.devices.get_mut(i) else {
            return;
        };
        if d.config_session == session {
            return;
        }
        d.config_session = session;
        let mut log = DeviceLog {
            name: &d.name,
            stats: &mut d.stats,
        };
        match &mut d.driver {
            Driver::Ublox(u) => u.start(&mut log),
            Driver::Xsens(x) => x.start(&mut log, now),
        }
        self.collect_transmit(i, now);
    }

    /// One chunk read from device `device`; `now` is the loop's monotonic time.
    pub fn handle(&mut self, device: usize, chunk: &SerialChunk, now: Duration) {
        let Some(d) = self.devices.get_mut(device) else {
            return;
        };
        if chunk.session != d.session {
            let reconnect = d.session != 0;
            d.session = chunk.session;
            d.stats.sessions += 1;
            let mut log = DeviceLog {
                name: &d.name,
                stats: &mut d.stats,
            };
            match (&mut d.driver, reconnect) {
                (Driver::Ublox(u), true) => u.reconnect(chunk.offset, &mut log),
                (Driver::Xsens(x), true) => x.reconnect(chunk.offset, &mut log),
                (Driver::Ublox(u), false) => u.set_base(chunk.offset),
                (Driver::Xsens(x), false) => x.set_base(chunk.offset),
            }
            if reconnect {
                tracing::info!(device = %d.name, session = chunk.session, "device reconnected");
                // A replugged device may have lost a RAM configuration; started here if
                // its bytes came before the open was noticed.
                self.start_device(device, chunk.session, now);
            }
        }
        let Self {
            devices,
            levers,
            order,
            attitude,
            released,
            ..
        } = self;
        let Some(d) = devices.get_mut(device) else {
            return;
        };
        d.stats.chunks += 1;
        d.stats.bytes += chunk.bytes.len() as u64;
        let mut flow = Flow {
            first: &mut d.first_stamp,
            last: &mut d.last_stamp,
            order,
            levers,
            attitude,
            released,
        };
        let mut log = DeviceLog {
            name: &d.name,
            stats: &mut d.stats,
        };
        let mut accept = |r| flow.accept(r);
        match &mut d.driver {
            Driver::Ublox(u) => u.push(&chunk.bytes, chunk.host_rx, &mut log, &mut accept),
            Driver::Xsens(x) => x.push(&chunk.bytes, chunk.host_rx, now, &mut log, &mut accept),
        }
        self.collect_transmit(device, now);
    }

    /// Replay: device `device` has a log to come; records wait for it (sample-time order
    /// across logs read one chunk at a time).
    pub fn expect_log(&mut self, device: usize) {
        if let Some(d) = self.devices.get(device) {
            self.order.expect(&d.name);
        }
    }

    /// Replay: the log of `device` ended.
    pub fn log_done(&mut self, device: usize) {
        let Some(d) = self.devices.get(device) else {
            return;
        };
        let Self {
            levers,
            order,
            attitude,
            released,
            ..
        } = self;
        order.source_done(&d.name, &mut |r| release_one(r, levers, attitude, released));
    }

    /// Live: releases records older than `t` even if a silent device holds them back.
    pub fn release_before(&mut self, t: Timestamp) {
        let Self {
            levers,
            order,
            attitude,
            released,
            ..
        } = self;
        order.release_before(t, &mut |r| release_one(r, levers, attitude, released));
    }

    /// Configuration deadlines: resends and timeouts.
    pub fn handle_timeout(&mut self, now: Duration) {
        for i in 0..self.devices.len() {
            let d = &mut self.devices[i];
            let mut log = DeviceLog {
                name: &d.name,
                stats: &mut d.stats,
            };
            match &mut d.driver {
                Driver::Ublox(u) => u.handle_timeout(now, &mut log),
                Driver::Xsens(x) => x.handle_timeout(now, &mut log),
            }
            self.collect_transmit(i, now);
        }
    }

    /// The earliest configuration deadline of any device.
    pub fn poll_timeout(&self) -> Option<Duration> {
        self.devices
            .iter()
            .filter_map(|d| match &d.driver {
                Driver::Ublox(u) => u.poll_timeout(),
                Driver::Xsens(x) => x.poll_timeout(),
            })
            .min()
    }

    /// Bytes to write to a device, with its index, oldest first.
    pub fn poll_transmit(&mut self) -> Option<(usize, Vec<u8>)> {
        if self.outbox.is_empty() {
            None
        } else {
            Some(self.outbox.remove(0))
        }
    }

    /// Records released since the last call, in sample-time order.
    /// PPS labels (TIM-TP) decoded since the last call, in arrival order.
    pub fn take_pulse_labels(&mut self) -> impl Iterator<Item = PulseLabel> + '_ {
        self.devices.iter_mut().flat_map(|d| match &mut d.driver {
            Driver::Ublox(u) => u.take_pulse_labels(),
            Driver::Xsens(_) => Vec::new(),
        })
    }

    pub fn take_released(&mut self) -> std::vec::Drain<'_, NavRecord> {
        self.released.drain(..)
    }

    /// End of input: trailing bytes are reported, every held record is released.
    pub fn finish(&mut self) -> Vec<SerialDeviceReport> {
        let Self {
            devices,
            levers,
            order,
            attitude,
            released,
            ..
        } = self;
        for d in devices.iter_mut() {
            let mut flow = Flow {
                first: &mut d.first_stamp,
                last: &mut d.last_stamp,
                order,
                levers,
                attitude,
                released,
            };
            let mut log = DeviceLog {
                name: &d.name,
                stats: &mut d.stats,
            };
            match &mut d.driver {
                Driver::Ublox(u) => u.finish(&mut log, &mut |r| flow.accept(r)),
                Driver::Xsens(x) => x.finish(&mut log),
            }
        }
        order.flush(&mut |r| release_one(r, levers, attitude, released));
        devices
            .iter()
            .map(|d| {
                let (nav, inv, framing, ubx) = match &d.driver {
                    Driver::Ublox(u) => (u.nav.stats(), None, None, Some(u.stream_stats())),
                    Driver::Xsens(x) => (
                        x.nav.stats(),
                        Some(x.inventory().clone()),
                        Some(x.framing()),
                        None,
                    ),
                };
                SerialDeviceReport {
                    name: d.name.clone(),
                    kind: d.kind,
                    stats: SerialDeviceStats {
                        nav,
                        ..d.stats.clone()
                    },
                    xsens_inventory: inv,
                    xsens_framing: framing,
                    ublox_stream: ubx,
                    first_stamp: d.first_stamp,
                    last_stamp: d.last_stamp,
                }
            })
            .collect()
    }

    fn collect_transmit(&mut self, i: usize, now: Duration) {
        let Some(d) = self.devices.get_mut(i) else {
            return;
        };
        let bytes = match &mut d.driver {
            Driver::Ublox(u) => u.poll_transmit(now),
            Driver::Xsens(x) => x.poll_transmit(),
        };
        if let Some(b) = bytes {
            self.outbox.push((i, b));
        }
    }
}

/// A record leaves the order stage: attitudes are remembered, fixes get their lever arm.
fn release_one(
    mut r: NavRecord,
    levers: &[(Arc<str>, LeverArm)],
    attitude: &mut Option<(Timestamp, Attitude)>,
    released: &mut Vec<NavRecord>,
) {
    match &mut r.data {
        NavData::Attitude(a) => *attitude = Some((r.stamp.t, a.clone())),
        NavData::GnssFix(fix) => {
            if let Some((_, arm)) = levers.iter().find(|(n, _)| **n == *r.device) {
                arm.apply(fix, r.stamp.t, attitude.as_ref().map(|(t, a)| (*t, a)));
            }
        }
        NavData::Imu(_) => {}
    }
    released.push(r);
}

#[cfg(test)]
#[path = "serial_source_tests.rs"]
mod tests;
