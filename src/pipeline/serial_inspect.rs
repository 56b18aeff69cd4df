//! `twinfuse inspect` of a raw serial log: the log goes through the replay path (the same
//! device code as live) and the report lists messages per type, errors with byte offsets
//! and the first/last device and TAI times. The JSON form is documented in docs/INSPECT.md.

use std::path::Path;

use serde::Serialize;
use twinfuse_xsens::{FramingStats, Inventory, UtcTime};

use crate::config::{Config, DaemonConfig, SerialDeviceConfig, SerialKind};
use crate::nav::NavStats;

use super::build::{BuildError, build_processor};
use super::serial_replay::{LOG_CHUNK, SerialLog, SerialLogError, feed_serial_logs};
use super::serial_source::SerialErrorEntry;

/// Version of the serial-log JSON layout.
pub const SERIAL_INSPECT_SCHEMA: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum SerialInspectError {
    #[error(transparent)]
    Build(#[from] BuildError),
    #[error(transparent)]
    Log(#[from] SerialLogError),
}

#[derive(Debug, Serialize)]
pub struct SerialInspectReport {
    pub schema: u32,
    pub file: String,
    pub kind: SerialKind,
    pub bytes: u64,
    pub messages: Vec<MessageCount>,
    pub data_ids: Vec<DataIdCount>,
    pub errors: ErrorCounts,
    /// The first errors (up to 100) with the byte offset in the file.
    pub error_list: Vec<SerialErrorEntry>,
    pub first: Option<TimePoint>,
    pub last: Option<TimePoint>,
    pub nav: NavStats,
}

#[derive(Debug, Serialize)]
pub struct MessageCount {
    /// `xbus`, `ubx`, `nmea` or `rtcm3`.
    pub protocol: &'static str,
    /// Xbus MID as `0x36`, UBX class/id as `0x01 0x07` (upper-case hex), NMEA address (`GNGGA`), RTCM3
    /// message number (`1005`; empty for a body too short to carry one).
    pub id: String,
    /// Message name (`MTData2`, `NAV-PVT`); empty where the protocol names none.
    pub name: String,
    pub count: u64,
    /// Xbus only: stream byte offsets of the first and last message.
    pub first_offset: Option<u64>,
    pub last_offset: Option<u64>,
}

#[derive(Debug, Serialize)]
pub struct DataIdCount {
    /// XDI as `0x4020`.
    pub id: String,
    pub name: &'static str,
    /// For real-valued outputs: `Float32`, `Fp1220`, `Fp1632`, `Float64`.
    pub precision: Option<String>,
    /// For real-valued outputs: `Enu`, `Ned`, `Nwu`.
    pub frame: Option<String>,
    pub count: u64,
}

#[derive(Debug, Default, Serialize)]
pub struct ErrorCounts {
    pub checksum: u64,
    pub skipped_runs: u64,
    pub skipped_bytes: u64,
    pub length: u64,
    pub truncated: u64,
    /// MTData2 payloads that broke off.
    pub data: u64,
    /// Replies whose payload did not fit their message id.
    pub message: u64,
    pub unknown_packets: u64,
}

/// A device time: Xsens SampleTimeFine ticks (10 kHz) and UtcTime as ISO text, u-blox
/// epoch on GPS time (ns since 1980-01-06), and the TAI stamp of the first/last nav record
/// (ns; `null` when no sample could be stamped).
#[derive(Debug, Serialize)]
pub struct TimePoint {
    pub sample_time_fine: Option<u32>,
    pub utc: Option<String>,
    pub utc_valid: Option<bool>,
    pub gps_ns: Option<i64>,
    pub tai_ns: Option<i64>,
}

fn utc_text(u: &UtcTime) -> String {
    format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:09}Z",
        u.year, u.month, u.day, u.hour, u.minute, u.second, u.ns
    )
}

/// Inspects one raw log of `kind`.
pub fn inspect_serial_log(
    path: &Path,
    kind: SerialKind,
) -> Result<SerialInspectReport, SerialInspectError> {
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "log".into());
    let cfg = Config {
        daemon: DaemonConfig::default(),
        sensors: Vec::new(),
        fusion: None,
        sinks: Vec::new(),
        serial: vec![SerialDeviceConfig::new(name, kind, path)],
        roadside: None,
        base_dir: Default::default(),
    };
    let mut p = build_processor(&cfg, &[])?;
    let log = SerialLog {
        device: 0,
        path: path.to_owned(),
    };
    feed_serial_logs(&mut p, &[log], LOG_CHUNK)?;
    let summary = p.finish(crate::time::Timestamp::default());
    let Some(dev) = summary.serial.into_iter().next() else {
        return Err(SerialLogError::UnknownDevice {
            name: path.display().to_string(),
        }
        .into());
    };
    if let Some(ubx) = &dev.ublox_stream {
        return Ok(ublox_report(
            path,
            &dev.stats,
            ubx,
            dev.first_stamp,
            dev.last_stamp,
        ));
    }
    let inv = dev.xsens_inventory.unwrap_or_default();
    let framing = dev.xsens_framing.unwrap_or_default();
    Ok(report(
        path,
        kind,
        &dev.stats,
        &inv,
        &framing,
        dev.first_stamp,
        dev.last_stamp,
    ))
}

fn report(
    path: &Path,
    kind: SerialKind,
    st: &super::serial_source::SerialDeviceStats,
    inv: &Inventory,
    framing: &FramingStats,
    first_stamp: Option<crate::time::Timestamp>,
    last_stamp: Option<crate::time::Timestamp>,
) -> SerialInspectReport {
    let errors = ErrorCounts {
        checksum: framing.checksum_errors,
        skipped_runs: framing.skipped_runs,
        skipped_bytes: framing.skipped_bytes,
        length: framing.length_errors,
        truncated: framing.truncated,
        data: st.data_errors,
        message: st.message_errors,
        unknown_packets: inv.unknown_packets,
    };
    let point = |fine: Option<u32>, utc: Option<UtcTime>, tai: Option<crate::time::Timestamp>| {
        (fine.is_some() || utc.is_some() || tai.is_some()).then(|| TimePoint {
            sample_time_fine: fine,
            utc: utc.as_ref().map(utc_text),
            utc_valid: utc.map(|u| u.is_valid_utc()),
            gps_ns: None,
            tai_ns: tai.map(|t| t.ns()),
        })
    };
    SerialInspectReport {
        schema: SERIAL_INSPECT_SCHEMA,
        file: path.display().to_string(),
        kind,
        bytes: st.bytes,
        messages: inv
            .mids()
            .map(|(mid, c)| MessageCount {
                protocol: "xbus",
                id: format!("{:#04x}", mid.raw()),
                name: mid.name().to_owned(),
                count: c.count,
                first_offset: Some(c.first_offset),
                last_offset: Some(c.last_offset),
            })
            .collect(),
        data_ids: inv
            .data_ids()
            .iter()
            .map(|(id, n)| {
                let real = id.data_type().real_count().is_some();
                DataIdCount {
                    id: format!("{:#06x}", id.raw()),
                    name: id.data_type().name(),
                    precision: real.then(|| format!("{:?}", id.precision())),
                    frame: real.then(|| format!("{:?}", id.frame())),
                    count: *n,
                }
            })
            .collect(),
        errors,
        error_list: st.errors.clone(),
        first: point(
            inv.sample_time_fine.map(|s| s.first),
            inv.utc_time.map(|s| s.first),
            first_stamp,
        ),
        last: point(
            inv.sample_time_fine.map(|s| s.last),
            inv.utc_time.map(|s| s.last),
            last_stamp,
        ),
        nav: st.nav,
    }
}

fn ublox_report(
    path: &Path,
    st: &super::serial_source::SerialDeviceStats,
    ubx: &twinfuse_ubx::StreamStats,
    first_stamp: Option<crate::time::Timestamp>,
    last_stamp: Option<crate::time::Timestamp>,
) -> SerialInspectReport {
    let d = &ubx.demux;
    let count = |protocol, id: String, name: &str, count| MessageCount {
        protocol,
        id,
        name: name.to_owned(),
        count,
        first_offset: None,
        last_offset: None,
    };
    let mut messages: Vec<MessageCount> = ubx
        .ubx
        .iter()
        .map(|(&(class, id), &n)| {
            let name = twinfuse_ubx::ubx_name(class, id).unwrap_or("");
            count("ubx", format!("0x{class:02X} 0x{id:02X}"), name, n)
        })
        .collect();
    messages.extend(
        ubx.nmea
            .iter()
            .map(|(a, &n)| count("nmea", a.clone(), "", n)),
    );
    messages.extend(ubx.rtcm3.iter().map(|(number, &n)| {
        let id = number.map(|m| m.to_string()).unwrap_or_default();
        count("rtcm3", id, "", n)
    }));
    let point = |gps: Option<twinfuse_ubx::GpsTime>, tai: Option<crate::time::Timestamp>| {
        (gps.is_some() || tai.is_some()).then(|| TimePoint {
            sample_time_fine: None,
            utc: None,
            utc_valid: None,
            gps_ns: gps.map(|g| g.0),
            tai_ns: tai.map(|t| t.ns()),
        })
    };
    SerialInspectReport {
        schema: SERIAL_INSPECT_SCHEMA,
        file: path.display().to_string(),
        kind: SerialKind::Ublox,
        bytes: st.bytes,
        messages,
        data_ids: Vec::new(),
        errors: ErrorCounts {
            checksum: d.checksum_errors(),
            skipped_runs: d.garbage_runs,
            skipped_bytes: d.garbage_bytes,
            length: d.length_errors(),
            truncated: u64::from(d.truncated_bytes > 0),
            data: ubx.decode_errors,
            message: 0,
            unknown_packets: ubx.unknown_codes,
        },
        error_list: st.errors.clone(),
        first: point(ubx.first_epoch, first_stamp),
        last: point(ubx.last_epoch, last_stamp),
        nav: st.nav,
    }
}
