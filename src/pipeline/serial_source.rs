//! The serial devices inside the processing loop: each `[[serial]]` device's chunks go
//! through its sans-IO driver (Xsens `Decoder`, start-up `Startup`), samples become nav
//! records on TAI, and [`SerialInput`] releases them in sample-time order with the GNSS
//! lever arm applied. Bytes for the devices wait in an outbox that ingest writes.

use std::sync::Arc;
use std::time::Duration;

use nalgebra::Vector3;
use twinfuse_xsens::{
    Decoder, Frame, FramingError, OutputConfiguration, OutputSetting, Reply, Startup,
    StartupPolicy, xdi::DataId,
};

use crate::config::{Config, SerialDeviceConfig, SerialKind};
use crate::ingest::SerialChunk;
use crate::nav::xsens::{XsensNav, XsensNavStats};
use crate::nav::{
    Attitude, LeverArm, NavData, NavOrder, NavRecord, OrderStats, order::DEFAULT_WINDOW_NS,
};
use crate::time::Timestamp;

/// Errors kept per device with their offsets (all are counted).
const KEPT_ERRORS: usize = 100;
/// Errors logged per device; the rest are only counted.
const LOGGED_ERRORS: u64 = 20;

#[derive(Debug, thiserror::Error)]
pub enum SerialSetupError {
    #[error("serial[{index}] `{name}`: kind `ublox` needs the u-blox driver, not in this build")]
    UbloxUnavailable { index: usize, name: String },
    #[error("serial[{index}].configure.outputs: {message}")]
    Outputs { index: usize, message: String },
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
    pub framing_errors: u64,
    /// MTData2 payloads that broke off (the packets before the fault were kept).
    pub data_errors: u64,
    /// Replies whose payload did not fit their message id.
    pub message_errors: u64,
    pub startups_ok: u64,
    pub startups_failed: u64,
    pub nav: XsensNavStats,
    /// The first errors with their stream offsets.
    pub errors: Vec<SerialErrorEntry>,
}

/// One device at the end of a run.
#[derive(Clone, Debug)]
pub struct SerialDeviceReport {
    pub name: String,
    pub kind: SerialKind,
    pub stats: SerialDeviceStats,
    /// What the Xsens stream held (MIDs, XDIs, first/last device time).
    pub xsens_inventory: Option<twinfuse_xsens::Inventory>,
    /// Framing counters of the newest connection's decoder (the whole log in replay).
    pub xsens_framing: Option<twinfuse_xsens::FramingStats>,
    pub first_stamp: Option<Timestamp>,
    pub last_stamp: Option<Timestamp>,
}

struct XsensDevice {
    decoder: Decoder,
    /// Stream offset of the first byte this decoder saw (a reconnect starts a new one).
    base_offset: u64,
    nav: XsensNav,
    outputs: Option<OutputConfiguration>,
    startup: Option<Startup>,
    /// A reply re-framed for the start-up machine, reused.
    reply_frame: Vec<u8>,
}

struct Device {
    name: String,
    kind: SerialKind,
    session: u32,
    xsens: XsensDevice,
    stats: SerialDeviceStats,
    first_stamp: Option<Timestamp>,
    last_stamp: Option<Timestamp>,
    host_sigma_ns: i64,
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

fn outputs_of(
    index: usize,
    d: &SerialDeviceConfig,
) -> Result<Option<OutputConfiguration>, SerialSetupError> {
    let Some(list) = d.configure.as_ref().and_then(|c| c.outputs.as_ref()) else {
        return Ok(None);
    };
    // Validation bounded both to 16 bits.
    let settings: Vec<OutputSetting> = list
        .iter()
        .map(|[id, rate]| OutputSetting {
            id: DataId(*id as u16),
            rate_hz: *rate as u16,
        })
        .collect();
    OutputConfiguration::new(&settings)
        .map(Some)
        .map_err(|e| SerialSetupError::Outputs {
            index,
            message: e.to_string(),
        })
}

impl SerialInput {
    pub fn from_config(cfg: &Config) -> Result<Self, SerialSetupError> {
        let host_sigma_ns = (cfg.daemon.host_clock_sigma_ms * 1e6) as i64;
        let mut input = Self::default();
        for (index, d) in cfg.serial.iter().enumerate() {
            if d.kind == SerialKind::Ublox {
                return Err(SerialSetupError::UbloxUnavailable {
                    index,
                    name: d.name.clone(),
                });
            }
            if let Some(l) = d.lever_arm {
                input.levers.push((
                    d.name.as_str().into(),
                    LeverArm {
                        vehicle_arm_m: Vector3::from(l),
                        max_age_ns: (d.max_attitude_age_ms * 1e6) as i64,
                    },
                ));
            }
            let mounting = d.extrinsic.unwrap_or_default().vehicle_t_sensor().rotation;
            input.devices.push(Device {
                name: d.name.clone(),
                kind: d.kind,
                session: 0,
                xsens: XsensDevice {
                    decoder: Decoder::new(),
                    base_offset: 0,
                    nav: XsensNav::new(&d.name, mounting, host_sigma_ns),
                    outputs: outputs_of(index, d)?,
                    startup: None,
                    reply_frame: Vec::with_capacity(256),
                },
                stats: SerialDeviceStats::default(),
                first_stamp: None,
                last_stamp: None,
                host_sigma_ns,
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

    pub fn device_names(&self) -> impl Iterator<Item = &str> {
        self.devices.iter().map(|d| d.name.as_str())
    }

    pub fn order_stats(&self) -> OrderStats {
        self.order.stats()
    }

    /// Newest sample time a device has produced (replay interleaves logs by it).
    pub fn newest_stamp(&self, device: usize) -> Option<Timestamp> {
        self.devices.get(device).and_then(|d| d.last_stamp)
    }

    /// Starts the configuration of every device that asks for it (live, ports just opened).
    pub fn start(&mut self, now: Duration) {
        for i in 0..self.devices.len() {
            self.start_device(i, now);
        }
    }

    fn start_device(&mut self, i: usize, now: Duration) {
        let Some(d) = self.devices.get_mut(i) else {
            return;
        };
        if let Some(outputs) = d.xsens.outputs {
            tracing::info!(device = %d.name, "configuring the output: GoToConfig, ReqDID, SetOutputConfiguration, GoToMeasurement");
            d.xsens.startup = Some(Startup::new(outputs, StartupPolicy::default(), now));
        }
        self.collect_transmit(i);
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
            d.xsens.base_offset = chunk.offset;
            if reconnect {
                // What the old connection left half-received can never complete.
                let mut partial = 0;
                d.xsens.decoder.finish(0, |o| {
                    if matches!(
                        o,
                        twinfuse_xsens::Output::Framing(FramingError::Truncated { .. })
                    ) {
                        partial += 1;
                    }
                });
                d.stats.dropped_partial += partial;
                d.xsens.decoder = Decoder::new();
                d.xsens.nav.reset_clock(d.host_sigma_ns);
                tracing::info!(device = %d.name, session = chunk.session, "device reconnected");
                self.start_device(device, now);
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
        let mut release = |r: NavRecord| release_one(r, levers, attitude, released);
        push_xsens(d, &chunk.bytes, chunk.host_rx, now, order, &mut release);
        self.collect_transmit(device);
    }

    /// Start-up deadlines: retries and timeouts of device configuration.
    pub fn handle_timeout(&mut self, now: Duration) {
        for i in 0..self.devices.len() {
            if let Some(s) = &mut self.devices[i].xsens.startup {
                s.handle_timeout(now);
            }
            check_startup(&mut self.devices[i]);
            self.collect_transmit(i);
        }
    }

    /// Bytes to write to a device, with its index.
    pub fn poll_transmit(&mut self) -> Option<(usize, Vec<u8>)> {
        if self.outbox.is_empty() {
            None
        } else {
            Some(self.outbox.remove(0))
        }
    }

    /// Records released since the last call, in sample-time order.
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
            let Device {
                name, xsens, stats, ..
            } = d;
            let base = xsens.base_offset;
            xsens.decoder.finish(0, |o| {
                if let twinfuse_xsens::Output::Framing(e) = o {
                    stats.framing_errors += 1;
                    note_error(stats, name, base + e.offset(), e);
                }
            });
        }
        order.flush(&mut |r| release_one(r, levers, attitude, released));
        devices
            .iter()
            .map(|d| SerialDeviceReport {
                name: d.name.clone(),
                kind: d.kind,
                stats: SerialDeviceStats {
                    nav: d.xsens.nav.stats(),
                    ..d.stats.clone()
                },
                xsens_inventory: Some(d.xsens.decoder.inventory().clone()),
                xsens_framing: Some(d.xsens.decoder.framing().clone()),
                first_stamp: d.first_stamp,
                last_stamp: d.last_stamp,
            })
            .collect()
    }

    fn collect_transmit(&mut self, i: usize) {
        let Some(d) = self.devices.get_mut(i) else {
            return;
        };
        if let Some(s) = &mut d.xsens.startup
            && let Some(bytes) = s.poll_transmit()
        {
            self.outbox.push((i, bytes.to_vec()));
        }
    }

    /// The earliest start-up deadline of any device.
    pub fn poll_timeout(&self) -> Option<Duration> {
        self.devices
            .iter()
            .filter_map(|d| d.xsens.startup.as_ref().and_then(Startup::poll_timeout))
            .min()
    }
}

fn note_error(stats: &mut SerialDeviceStats, device: &str, offset: u64, e: impl std::fmt::Display) {
    let n = stats.framing_errors + stats.data_errors + stats.message_errors;
    if n <= LOGGED_ERRORS {
        tracing::warn!(%device, offset, "serial decode error: {e}");
    }
    if stats.errors.len() < KEPT_ERRORS {
        stats.errors.push(SerialErrorEntry {
            offset,
            message: e.to_string(),
        });
    }
}

/// A record leaves the order buffer: attitudes are remembered, fixes get their lever arm.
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

fn push_xsens(
    d: &mut Device,
    bytes: &[u8],
    host_rx: Option<Timestamp>,
    now: Duration,
    order: &mut NavOrder,
    release: &mut impl FnMut(NavRecord),
) {
    let Device {
        name,
        xsens,
        stats,
        first_stamp,
        last_stamp,
        ..
    } = d;
    let XsensDevice {
        decoder,
        base_offset,
        nav,
        startup,
        reply_frame,
        ..
    } = xsens;
    let base = *base_offset;
    let mut accept = |r: NavRecord| {
        let t = r.stamp.t;
        first_stamp.get_or_insert(t);
        *last_stamp = Some(last_stamp.map_or(t, |l| l.max(t)));
        order.push(r, release);
    };
    let rx_ns = host_rx.map_or(0, Timestamp::ns);
    decoder.push(bytes, rx_ns, |out| match out {
        twinfuse_xsens::Output::Data { sample, .. } => nav.records(sample, host_rx, &mut accept),
        twinfuse_xsens::Output::PartialData {
            offset,
            payload_offset,
            sample,
            error,
        } => {
            stats.data_errors += 1;
            let at = base + offset + payload_offset as u64;
            note_error(
                stats,
                name,
                base + offset,
                format_args!(
                    "MTData2 at stream byte {}: {error} (payload starts at byte {at})",
                    base + offset
                ),
            );
            nav.records(sample, host_rx, &mut accept);
        }
        twinfuse_xsens::Output::Reply { reply, .. } => {
            if let Some(s) = startup.as_mut() {
                feed_reply(s, reply, reply_frame, now);
            }
        }
        twinfuse_xsens::Output::Other {
            offset,
            frame,
            error,
        } => {
            if let Some(e) = error {
                stats.message_errors += 1;
                note_error(
                    stats,
                    name,
                    base + offset,
                    format_args!("{:?} at stream byte {}: {e}", frame.mid(), base + offset),
                );
            }
        }
        twinfuse_xsens::Output::Framing(e) => {
            stats.framing_errors += 1;
            // The driver counts from this connection's first byte, the stream from the first
            // byte ever read: after a reconnect the two differ.
            if base == 0 {
                note_error(stats, name, e.offset(), e);
            } else {
                let at = base + e.offset();
                note_error(
                    stats,
                    name,
                    at,
                    format_args!("{e} (connection offset; stream byte {at})"),
                );
            }
        }
    });
    check_startup(d);
}

/// The decoder parsed the reply already; the start-up machine takes frames, so the reply
/// is framed again (rare: a handful per start-up).
fn feed_reply(s: &mut Startup, reply: Reply, scratch: &mut Vec<u8>, now: Duration) {
    scratch.clear();
    if reply.emit(scratch).is_ok()
        && let Ok(frame) = Frame::new_checked(&scratch[..])
    {
        s.handle_frame(&frame, now);
    }
}

fn check_startup(d: &mut Device) {
    let Some(s) = &d.xsens.startup else {
        return;
    };
    match s.outcome() {
        None => return,
        Some(Ok(r)) => {
            d.stats.startups_ok += 1;
            tracing::info!(device = %d.name, device_id = ?r.device_id, outputs = r.applied.settings().len(), sends = r.sends, "device configured");
        }
        Some(Err(e)) => {
            d.stats.startups_failed += 1;
            tracing::warn!(device = %d.name, "device configuration failed: {e}");
        }
    }
    d.xsens.startup = None;
}
