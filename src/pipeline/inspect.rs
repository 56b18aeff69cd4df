//! `twinfuse inspect`: replays captures through the production path with no sinks and
//! reports what they hold, per UDP stream and per sensor: packet counts, profile, frames,
//! CRC and size errors, missing and dropped packets, clock. The JSON form is a contract
//! documented in docs/INSPECT.md.

use std::collections::BTreeMap;
use std::net::IpAddr;
use std::path::PathBuf;

use serde::Serialize;
use twinfuse_ouster::SensorInfo;

use crate::config::{Config, DaemonConfig, SensorConfig};
use crate::ingest::Datagram;

use super::build::{SensorSetup, build_processor};
use super::processor::ScanSummary;
use super::replay::{ReplayOptions, replay};

/// Version of the JSON layout; bumped on any incompatible change.
pub const INSPECT_SCHEMA: u32 = 1;

#[derive(Debug, Serialize)]
pub struct InspectReport {
    pub schema: u32,
    pub captures: Vec<CaptureSection>,
    pub streams: Vec<StreamSection>,
    pub sensors: Vec<SensorSection>,
    /// Datagrams no sensor claimed (other ports or sources).
    pub unrouted_datagrams: u64,
    /// Livox devices (`--livox`): packets, types, sums, errors, control frames.
    pub livox: Vec<super::livox_source::LivoxReport>,
    /// Livox unorganized frames gathered by point time.
    pub livox_frames: Vec<super::processor::BatchSummary>,
}

#[derive(Debug, Serialize)]
pub struct CaptureSection {
    pub file: String,
    pub records: u64,
    pub datagrams: u64,
    pub malformed: u64,
    pub not_udp: u64,
    pub snapped: u64,
    pub unsupported_link: u64,
    pub fragments: u64,
    pub reassembled: u64,
    pub reassembly_timed_out: u64,
    pub reassembly_evicted: u64,
    /// Errors that ended the file early, each naming the byte offset.
    pub errors: Vec<CaptureErrorEntry>,
}

#[derive(Debug, Serialize)]
pub struct CaptureErrorEntry {
    pub file: String,
    pub offset: u64,
    pub message: String,
}

#[derive(Debug, Default, Serialize)]
pub struct StreamSection {
    pub dst_port: u16,
    pub src_ip: String,
    pub datagrams: u64,
    pub bytes: u64,
    /// Datagram size -> count.
    pub sizes: BTreeMap<usize, u64>,
}

#[derive(Debug, Serialize)]
pub struct SensorSection {
    pub name: String,
    pub prod_line: String,
    pub prod_sn: u64,
    pub fw_rev: String,
    pub lidar_profile: String,
    pub imu_profile: String,
    pub timestamp_mode: String,
    pub lidar_port: u16,
    pub imu_port: u16,
    pub columns_per_frame: usize,
    pub pixels_per_column: usize,
    pub fps: u32,
    pub lidar_packet_size: usize,
    pub lidar_packets: u64,
    pub imu_packets: u64,
    pub imu_errors: u64,
    pub crc_errors: u64,
    pub size_errors: u64,
    pub type_errors: u64,
    pub column_errors: u64,
    pub id_mismatch: u64,
    pub restarts: u64,
    pub frame_id_wraps: u64,
    pub missing_packets: u64,
    pub late_dropped: u64,
    pub duplicates_dropped: u64,
    pub frames: Vec<ScanSummary>,
    pub clock: ClockSection,
}

#[derive(Clone, Debug, Serialize)]
pub struct ClockSection {
    pub source: String,
    /// Host time minus sensor time at the newest pair, ns (free-running clocks only).
    pub offset_ns: Option<f64>,
    pub skew_ppm: Option<f64>,
    pub sigma_ns: Option<f64>,
    /// The same fit for every timebase (for PTP: how the host clock sits against PTP).
    pub host_offset_ns: Option<f64>,
    pub host_skew_ppm: Option<f64>,
    pub host_fit_sigma_ns: Option<f64>,
    /// What disciplines the host clock and its one sigma.
    pub host_sync: String,
    pub host_sigma_ns: i64,
    /// Clock faults: confirmed steps, episodes outside the envelope, PTP locks lost.
    pub steps: u64,
    pub suspects: u64,
    pub sync_losses: u64,
}

impl ClockSection {
    /// One stream's clock model in report form: `mapping` is the fit the stamps are mapped
    /// with (`None` while PTP maps directly), `host` the receive-vs-sensor monitor.
    pub fn new(
        source: String,
        mapping: Option<crate::time::ClockFit>,
        host: Option<crate::time::ClockFit>,
        host_clock: &crate::time::HostClock,
        faults: crate::time::ClockFaultCounts,
    ) -> Self {
        Self {
            source,
            offset_ns: mapping.map(|f| f.offset_ns()),
            skew_ppm: mapping.map(|f| f.skew * 1e6),
            sigma_ns: mapping.map(|f| f.sigma_at(f.anchor_sensor_ns)),
            host_offset_ns: host.map(|f| f.offset_ns()),
            host_skew_ppm: host.map(|f| f.skew * 1e6),
            host_fit_sigma_ns: host.map(|f| f.sigma_at(f.anchor_sensor_ns)),
            host_sync: host_clock.sync.as_str().to_owned(),
            host_sigma_ns: host_clock.sigma_ns,
            steps: faults.steps,
            suspects: faults.suspects,
            sync_losses: faults.sync_losses,
        }
    }
}

/// Builds a config for `inspect`: one Ouster sensor per metadata file.
pub fn config_for_metadata(files: &[PathBuf]) -> Config {
    let sensors = files
        .iter()
        .enumerate()
        .map(|(i, m)| SensorConfig {
            metadata: Some(m.clone()),
            ..SensorConfig::ouster(
                m.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| format!("sensor{i}")),
            )
        })
        .collect();
    Config {
        daemon: DaemonConfig::default(),
        sensors,
        fusion: None,
        sinks: Vec::new(),
        serial: Vec::new(),
        roadside: None,
        base_dir: PathBuf::new(),
    }
}

/// A Livox sensor for `inspect --livox MODEL`: named after the capture, any source, the
/// given data port (default the SDK's first, 56001).
pub fn livox_sensor(
    capture: &std::path::Path,
    model: &str,
    data_port: Option<u16>,
) -> Result<SensorConfig, crate::config::ConfigError> {
    let model: crate::config::LivoxModel = serde::Deserialize::deserialize(
        serde::de::value::StrDeserializer::<serde::de::value::Error>::new(model),
    )
    .map_err(|e| crate::config::ConfigError::Invalid {
        path: capture.to_owned(),
        key: "--livox".into(),
        message: e.to_string(),
    })?;
    let mut l = crate::config::LivoxConfig::new(model);
    l.data_port = data_port;
    let name = capture
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "livox".into());
    Ok(SensorConfig::livox(name, l))
}

/// Replays `captures` with the sensors of `cfg` and reports.
pub fn inspect(
    cfg: &Config,
    setups: &[SensorSetup],
    captures: &[PathBuf],
) -> Result<InspectReport, super::BuildError> {
    let mut processor = build_processor(cfg, setups)?;
    processor.keep_scan_log();
    let tally = std::sync::Arc::new(std::sync::Mutex::new(BTreeMap::new()));
    let t = tally.clone();
    processor.on_datagram(move |d: &Datagram| {
        if let Ok(mut map) = t.lock() {
            tally_datagram(&mut map, d);
        }
    });
    let opts = ReplayOptions {
        speed: None,
        progress: false,
        queue_capacity: cfg.daemon.queue_capacity,
    };
    let report = replay(processor, captures, cfg.daemon.rate_hz, &opts);
    let mut captures_out: Vec<CaptureSection> = report
        .files
        .iter()
        .map(|(path, s)| CaptureSection {
            file: path.display().to_string(),
            records: s.records,
            datagrams: s.datagrams,
            malformed: s.malformed,
            not_udp: s.not_udp,
            snapped: s.snapped,
            unsupported_link: s.unsupported_link,
            fragments: s.reassembly.fragments,
            reassembled: s.reassembly.reassembled,
            reassembly_timed_out: s.reassembly.timed_out,
            reassembly_evicted: s.reassembly.pool_evicted,
            errors: Vec::new(),
        })
        .collect();
    for e in &report.errors {
        let file = e.file.display().to_string();
        let entry = CaptureErrorEntry {
            file: file.clone(),
            offset: e.offset(),
            message: e.to_string(),
        };
        match captures_out.iter_mut().find(|c| c.file == file) {
            Some(c) => c.errors.push(entry),
            None => captures_out.push(CaptureSection {
                file,
                records: 0,
                datagrams: 0,
                malformed: 0,
                not_udp: 0,
                snapped: 0,
                unsupported_link: 0,
                fragments: 0,
                reassembled: 0,
                reassembly_timed_out: 0,
                reassembly_evicted: 0,
                errors: vec![entry],
            }),
        }
    }
    let summary = report.summary;
    let streams = tally
        .lock()
        .map(|m| {
            m.iter()
                .map(
                    |(&(port, ip), s): (&(u16, IpAddr), &StreamSection)| StreamSection {
                        dst_port: port,
                        src_ip: ip.to_string(),
                        datagrams: s.datagrams,
                        bytes: s.bytes,
                        sizes: s.sizes.clone(),
                    },
                )
                .collect()
        })
        .unwrap_or_default();
    let scan_log = summary.scan_log;
    let sensors = summary
        .sensor_reports
        .into_iter()
        .map(|r| {
            let info: &SensorInfo = &r.info;
            let a = r.assembler;
            SensorSection {
                name: r.name.clone(),
                prod_line: info.prod_line.clone(),
                prod_sn: info.prod_sn,
                fw_rev: info.fw_rev.clone(),
                lidar_profile: info.format.udp_profile_lidar.as_str().to_owned(),
                imu_profile: info.format.udp_profile_imu.as_str().to_owned(),
                timestamp_mode: info.timestamp_mode.as_str().to_owned(),
                lidar_port: r.lidar_port,
                imu_port: r.imu_port,
                columns_per_frame: info.format.columns_per_frame,
                pixels_per_column: info.format.pixels_per_column,
                fps: info.lidar_mode.fps,
                lidar_packet_size: r.lidar_packet_size,
                lidar_packets: r.stats.lidar_packets,
                imu_packets: r.stats.imu_packets,
                imu_errors: r.stats.imu_errors,
                crc_errors: a.crc_errors,
                size_errors: a.size_errors,
                type_errors: a.type_errors,
                column_errors: a.column_errors,
                id_mismatch: a.id_mismatch,
                restarts: a.restarts,
                frame_id_wraps: a.frame_id_wraps,
                missing_packets: a.missing_packets,
                late_dropped: a.late_dropped,
                duplicates_dropped: a.duplicates_dropped,
                frames: scan_log
                    .iter()
                    .filter(|s| s.sensor == r.name)
                    .cloned()
                    .collect(),
                clock: ClockSection::new(
                    r.clock_source,
                    r.clock_fit,
                    r.host_fit,
                    &r.host_clock,
                    r.clock_faults,
                ),
            }
        })
        .collect();
    Ok(InspectReport {
        schema: INSPECT_SCHEMA,
        captures: captures_out,
        streams,
        sensors,
        unrouted_datagrams: summary.unrouted,
        livox: summary.livox,
        livox_frames: summary.livox_frames,
    })
}

fn tally_datagram(map: &mut BTreeMap<(u16, IpAddr), StreamSection>, d: &Datagram) {
    let s = map.entry((d.dst.port(), d.src.ip())).or_default();
    s.datagrams += 1;
    s.bytes += d.payload.len() as u64;
    *s.sizes.entry(d.payload.len()).or_default() += 1;
}
