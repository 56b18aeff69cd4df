//! The processing core shared by live and replay: datagrams in (already routed to a
//! sensor and channel), ticks of the loop clock in, scans and fused frames out to sinks.
//! It owns no socket and no thread; the drivers in `live` and `replay` feed it.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::batch::PointBatch;
use crate::config::SinkInput;
use crate::fuse::frame::FusedFrame;
use crate::ingest::{Datagram, DatagramOrigin};
use crate::scan::Scan;
use crate::sink::{SinkItem, SinkStats, SinkWorker};
use crate::time::Timestamp;

use super::fusion_stage::{FusionStage, FusionStats, StageTimes};
use super::livox_source::{LivoxReport, LivoxSource};
use super::ouster_source::{OusterSource, SourceStats};
use super::route::{Channel, Router};
use super::serial_source::{SerialDeviceReport, SerialInput};
use crate::ingest::SerialChunk;
use crate::nav::{NavRecord, OrderStats};
use crate::roadside::record::GuaranteeRecord;
use crate::roadside::{RoadsideStage, RoadsideStats};

/// At most this many decode errors are logged per sensor; the rest are only counted.
const LOGGED_ERRORS_PER_SENSOR: u64 = 20;

/// One scan's summary, kept when a frame log is asked for (`inspect`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct ScanSummary {
    pub sensor: String,
    pub frame_id: u32,
    pub valid_columns: usize,
    pub missing_packets: u32,
    pub range_sum_mm: u64,
    pub range_nonzero: u64,
    /// Raw column time span and the sensor's alert/thermal/shot-limiting state.
    #[serde(flatten)]
    pub telemetry: super::ouster_source::FrameTelemetry,
    /// Frame stamp on the common timebase (TAI ns) and its one-sigma uncertainty.
    pub stamp_tai_ns: i64,
    pub stamp_sigma_ns: i64,
    pub clock_source: crate::time::ClockSource,
    /// Clock faults that touched the stamp (see `time::ClockFlags`), as names.
    pub clock_flags: crate::time::ClockFlags,
}

/// An observer the caller attaches to a point of the flow (tests, inspect, the demo).
type Hook<T> = Box<dyn FnMut(&T) + Send>;

struct SinkHandle {
    input: SinkInput,
    worker: SinkWorker,
}

/// One sensor at the end of a run.
#[derive(Clone, Debug)]
pub struct SensorReport {
    pub name: String,
    pub info: twinfuse_ouster::SensorInfo,
    pub lidar_port: u16,
    pub imu_port: u16,
    pub lidar_packet_size: usize,
    pub stats: SourceStats,
    pub assembler: twinfuse_ouster::AssemblerStats,
    pub clock_source: String,
    /// The fit the stamps were mapped with (`None` while PTP maps directly).
    pub clock_fit: Option<crate::time::ClockFit>,
    /// Host receive time against sensor time, also for PTP sensors (monitor).
    pub host_fit: Option<crate::time::ClockFit>,
    pub clock_faults: crate::time::ClockFaultCounts,
    pub host_clock: crate::time::HostClock,
}

/// Everything the loop counted, for the end-of-run summary.
#[derive(Clone, Debug, Default)]
pub struct ProcessorSummary {
    pub datagrams: u64,
    pub unrouted: u64,
    pub ticks: u64,
    pub sensor_reports: Vec<SensorReport>,
    pub scan_log: Vec<ScanSummary>,
    pub fusion: Option<FusionStats>,
    pub stage_times: Option<StageTimes>,
    pub decode_time: Duration,
    pub sinks: Vec<SinkStats>,
    /// Serial devices (u-blox, Xsens) and the nav stream's ordering.
    pub serial: Vec<SerialDeviceReport>,
    pub nav_order: OrderStats,
    pub livox: Vec<LivoxReport>,
    /// One entry per Livox frame, when a frame log was asked for.
    pub livox_frames: Vec<BatchSummary>,
    /// The roadside guarantee stage's counts, when it ran.
    pub roadside: Option<RoadsideStats>,
}

/// One Livox frame's summary, kept when a frame log is asked for (`inspect`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct BatchSummary {
    pub sensor: String,
    pub seq: u64,
    pub points: usize,
    pub stamp_tai_ns: i64,
    pub stamp_sigma_ns: i64,
    pub clock_source: crate::time::ClockSource,
    pub first_sensor_ns: u64,
    pub last_sensor_ns: u64,
}

/// One nav record to the nav observer and every nav sink.
fn emit_nav(r: NavRecord, on_nav: &mut Option<Hook<NavRecord>>, sinks: &[SinkHandle]) {
    if let Some(cb) = on_nav {
        cb(&r);
    }
    let item = SinkItem::Nav(Arc::new(r));
    for s in sinks.iter().filter(|s| s.input == SinkInput::Nav) {
        s.worker.try_send(item.clone());
    }
}

pub struct Processor {
    router: Router,
    sources: Vec<OusterSource>,
    livox: Vec<LivoxSource>,
    batch_log: Vec<BatchSummary>,
    on_batch: Option<Hook<PointBatch>>,
    fusion: Option<FusionStage>,
    sinks: Vec<SinkHandle>,
    scan_log: Option<Vec<ScanSummary>>,
    datagrams: u64,
    unrouted: u64,
    ticks: u64,
    decode_time: Duration,
    on_fused: Option<Hook<FusedFrame>>,
    on_datagram: Option<Hook<Datagram>>,
    on_scan: Option<Hook<Scan>>,
    serial: SerialInput,
    on_nav: Option<Hook<NavRecord>>,
    roadside: Option<RoadsideStage>,
    on_guarantee: Option<Hook<GuaranteeRecord>>,
}

impl Processor {
    pub fn new(router: Router, sources: Vec<OusterSource>, fusion: Option<FusionStage>) -> Self {
        Self {
            router,
            sources,
            livox: Vec::new(),
            batch_log: Vec::new(),
            on_batch: None,
            fusion,
            sinks: Vec::new(),
            scan_log: None,
            datagrams: 0,
            unrouted: 0,
            ticks: 0,
            decode_time: Duration::ZERO,
            on_fused: None,
            on_datagram: None,
            on_scan: None,
            serial: SerialInput::default(),
            on_nav: None,
            roadside: None,
            on_guarantee: None,
        }
    }

    pub fn add_sink(&mut self, input: SinkInput, worker: SinkWorker) {
        self.sinks.push(SinkHandle { input, worker });
    }

    /// Adds a Livox device; its datagrams are claimed before the Ouster router sees them.
    pub fn add_livox(&mut self, mut source: LivoxSource) {
        source.forward_imu();
        self.livox.push(source);
    }

    pub fn livox_sources(&self) -> &[LivoxSource] {
        &self.livox
    }

    /// Called with every Livox frame as it is finished (tests, tools).
    pub fn on_batch(&mut self, f: impl FnMut(&PointBatch) + Send + 'static) {
        self.on_batch = Some(Box::new(f));
    }

    /// Keep a summary of every scan (for `inspect`).
    pub fn keep_scan_log(&mut self) {
        self.scan_log = Some(Vec::new());
    }

    /// Called with every fused frame before it goes to the sinks (tests, demo stats).
    pub fn on_fused(&mut self, f: impl FnMut(&FusedFrame) + Send + 'static) {
        self.on_fused = Some(Box::new(f));
    }

    /// Called with every datagram before routing (inspect's per-stream tally).
    pub fn on_datagram(&mut self, f: impl FnMut(&Datagram) + Send + 'static) {
        self.on_datagram = Some(Box::new(f));
    }

    /// Called with every scan as it leaves frame assembly (tests, tools).
    pub fn on_scan(&mut self, f: impl FnMut(&Scan) + Send + 'static) {
        self.on_scan = Some(Box::new(f));
    }

    /// The host clock's newest state, for every sensor's clock model.
    pub fn set_host_clock(&mut self, host: &crate::time::HostClock) {
        for s in &mut self.sources {
            s.set_host_clock(host.clone());
        }
    }

    /// The serial devices (see `serial_source`); empty unless set.
    pub fn set_serial(&mut self, serial: SerialInput) {
        self.serial = serial;
    }

    pub fn serial(&self) -> &SerialInput {
        &self.serial
    }

    pub fn serial_mut(&mut self) -> &mut SerialInput {
        &mut self.serial
    }

    /// Runs the roadside guarantee stage on its two Livox scanners and the nav stream.
    pub fn set_roadside(&mut self, stage: RoadsideStage) {
        self.roadside = Some(stage);
    }

    pub fn roadside(&self) -> Option<&RoadsideStage> {
        self.roadside.as_ref()
    }

    /// Called with every roadside guarantee record (tests, tools).
    pub fn on_guarantee(&mut self, f: impl FnMut(&GuaranteeRecord) + Send + 'static) {
        self.on_guarantee = Some(Box::new(f));
    }

    /// Called with every nav record as it goes to the sinks, in sample-time order.
    pub fn on_nav(&mut self, f: impl FnMut(&NavRecord) + Send + 'static) {
        self.on_nav = Some(Box::new(f));
    }

    /// One chunk from serial device `device`; `now` is the loop's monotonic time (device
    /// configuration deadlines).
    pub fn handle_serial(&mut self, device: usize, chunk: &SerialChunk, now: Duration) {
        let t0 = Instant::now();
        self.serial.handle(device, chunk, now);
        // A pulse label serves the next edge, which comes within a second: it goes to the
        // PPS-stamped sensors now, not through the nav records' sample-time ordering.
        for label in self.serial.take_pulse_labels() {
            for l in &mut self.livox {
                l.pulse_label(label);
            }
        }
        self.decode_time += t0.elapsed();
        self.send_nav();
    }

    /// Replay: the raw log of serial device `device` ended (it holds the others back no
    /// longer).
    pub fn serial_log_done(&mut self, device: usize) {
        self.serial.log_done(device);
        self.send_nav();
    }

    /// Live: nav records older than `t` go out even if a silent device would hold them.
    pub fn serial_release_before(&mut self, t: Timestamp) {
        self.serial.release_before(t);
        self.send_nav();
    }

    fn send_nav(&mut self) {
        let Self {
            serial,
            sinks,
            on_nav,
            roadside,
            ..
        } = self;
        for r in serial.take_released() {
            if let Some(stage) = roadside {
                stage.push_nav(&r);
            }
            emit_nav(r, on_nav, sinks);
        }
    }

    pub fn sources(&self) -> &[OusterSource] {
        &self.sources
    }

    pub fn router(&self) -> &Router {
        &self.router
    }

    pub fn scan_log(&self) -> &[ScanSummary] {
        self.scan_log.as_deref().unwrap_or(&[])
    }

    /// One datagram from ingest. Bad packets are logged with their origin and counted;
    /// nothing already accepted is affected.
    pub fn handle(&mut self, d: &Datagram, origin: &DatagramOrigin) {
        self.datagrams += 1;
        if let Some(cb) = &mut self.on_datagram {
            cb(d);
        }
        if let Some((i, ch)) = self
            .livox
            .iter()
            .enumerate()
            .find_map(|(i, l)| l.claims(d).map(|ch| (i, ch)))
        {
            let t0 = Instant::now();
            if let Some(l) = self.livox.get_mut(i) {
                l.handle(ch, d, origin);
                // A Livox IMU sample is stamped by its packet, in packet order: it needs
                // none of the serial devices' cross-log ordering.
                for r in l.take_imu_records() {
                    emit_nav(r, &mut self.on_nav, &self.sinks);
                }
            }
            self.decode_time += t0.elapsed();
            return;
        }
        let Some((sensor, channel)) = self.router.route(d) else {
            self.unrouted += 1;
            return;
        };
        let t0 = Instant::now();
        let Some(src) = self.sources.get_mut(sensor) else {
            self.unrouted += 1;
            return;
        };
        match channel {
            Channel::Lidar => {
                if let Err(e) = src.on_lidar(&d.payload, d.host_rx)
                    && src.stats().lidar_errors <= LOGGED_ERRORS_PER_SENSOR
                {
                    tracing::warn!(sensor = %src.name, %origin, "lidar packet rejected: {e}");
                }
            }
            Channel::Imu => {
                let ok = twinfuse_ouster::ImuPacket::new_checked(&d.payload, src.info()).is_ok();
                src.count_imu(ok);
                if !ok && src.stats().imu_errors <= LOGGED_ERRORS_PER_SENSOR {
                    tracing::warn!(sensor = %src.name, %origin, "IMU packet rejected");
                }
            }
        }
        self.decode_time += t0.elapsed();
    }

    /// A tick of the loop clock: finished scans move on, sync and fusion run.
    pub fn tick(&mut self, now: Timestamp) {
        self.ticks += 1;
        // Every scan finished since the last tick moves on: a backlog never lags behind.
        for i in 0..self.sources.len() {
            loop {
                let t0 = Instant::now();
                let scan = self.sources[i].pop_scan();
                self.decode_time += t0.elapsed();
                let Some(scan) = scan else { break };
                self.accept_scan(i, scan);
            }
        }
        for i in 0..self.livox.len() {
            self.livox[i].expire(now);
            self.drain_batches(i);
        }
        self.run_fusion(now);
        self.run_roadside(now);
    }

    fn run_roadside(&mut self, now: Timestamp) {
        let Self {
            roadside,
            on_guarantee,
            ..
        } = self;
        if let Some(stage) = roadside {
            stage.poll(now, |r| {
                if let Some(cb) = on_guarantee {
                    cb(r);
                }
            });
        }
    }

    fn drain_batches(&mut self, i: usize) {
        while let Some(b) = self.livox[i].pop_batch() {
            if self.scan_log.is_some() {
                self.batch_log.push(BatchSummary {
                    sensor: self.livox[i].name.clone(),
                    seq: b.seq,
                    points: b.len(),
                    stamp_tai_ns: b.stamp.t.ns(),
                    stamp_sigma_ns: b.stamp.sigma_ns,
                    clock_source: b.stamp.source,
                    first_sensor_ns: b.first_sensor_ns,
                    last_sensor_ns: b.last_sensor_ns,
                });
            }
            if let Some(cb) = &mut self.on_batch {
                cb(&b);
            }
            let to_sinks = self.sinks.iter().any(|s| s.input == SinkInput::Points);
            match &mut self.roadside {
                Some(stage) if stage.wants(b.sensor) => {
                    if to_sinks {
                        self.send(SinkInput::Points, SinkItem::Points(Arc::new(b.clone())));
                    }
                    if let Some(stage) = &mut self.roadside {
                        stage.push_batch(b);
                    }
                }
                _ if to_sinks => self.send(SinkInput::Points, SinkItem::Points(Arc::new(b))),
                _ => {}
            }
        }
    }

    /// End of input: flush partial frames and drain fusion as if time ran on.
    pub fn finish(mut self, now: Timestamp) -> ProcessorSummary {
        self.tick(now);
        for i in 0..self.sources.len() {
            if let Some(scan) = self.sources[i].flush() {
                self.accept_scan(i, scan);
            }
            // The assembler's flush can release several frames (the one in progress and the
            // one of packets held back behind it); all but the first wait in its queue.
            while let Some(scan) = self.sources[i].pop_scan() {
                self.accept_scan(i, scan);
            }
        }
        for i in 0..self.livox.len() {
            self.livox[i].flush();
            self.drain_batches(i);
        }
        let far = now.saturating_add_ns(3_600_000_000_000);
        self.run_fusion(far);
        let serial = self.serial.finish();
        self.send_nav();
        let roadside = self.finish_roadside();
        let sinks = self.sinks.drain(..).map(|s| s.worker.close()).collect();
        ProcessorSummary {
            datagrams: self.datagrams,
            unrouted: self.unrouted,
            ticks: self.ticks,
            sensor_reports: self
                .sources
                .iter()
                .zip(self.router.entries())
                .map(|(s, r)| SensorReport {
                    name: s.name.clone(),
                    info: s.info().clone(),
                    lidar_port: r.lidar_port,
                    imu_port: r.imu_port,
                    lidar_packet_size: r.lidar_size,
                    stats: s.stats().clone(),
                    assembler: s.assembler().stats(),
                    clock_source: s.clock().describe().to_owned(),
                    clock_fit: s.clock().mapping_fit(),
                    host_fit: s.clock().host_fit(),
                    clock_faults: s.clock().faults(),
                    host_clock: s.clock().host().clone(),
                })
                .collect(),
            scan_log: self.scan_log.take().unwrap_or_default(),
            fusion: self.fusion.as_ref().map(|f| f.stats.clone()),
            stage_times: self.fusion.as_ref().map(|f| f.times.clone()),
            decode_time: self.decode_time,
            sinks,
            livox: self.livox.iter().map(LivoxSource::report).collect(),
            livox_frames: std::mem::take(&mut self.batch_log),
            serial,
            nav_order: self.serial.order_stats(),
            roadside,
        }
    }

    fn finish_roadside(&mut self) -> Option<RoadsideStats> {
        let Self {
            roadside,
            on_guarantee,
            ..
        } = self;
        let stage = roadside.as_mut()?;
        if let Err(e) = stage.finish(|r| {
            if let Some(cb) = on_guarantee {
                cb(r);
            }
        }) {
            stage.stats.output_errors += 1;
            tracing::error!("roadside: {e}");
        }
        Some(stage.stats.clone())
    }

    fn accept_scan(&mut self, sensor: usize, scan: Scan) {
        if let Some(log) = &mut self.scan_log {
            log.push(summarise(&self.sources[sensor], &scan));
        }
        if let Some(cb) = &mut self.on_scan {
            cb(&scan);
        }
        let wants_scan = self.sinks.iter().any(|s| s.input == SinkInput::Scans);
        let input = self.fusion.as_ref().and_then(|f| f.input_of(sensor));
        match (input, wants_scan) {
            (Some(i), true) => {
                let shared = Arc::new(scan.clone());
                self.send(SinkInput::Scans, SinkItem::Scan(shared));
                if let Some(f) = &mut self.fusion {
                    f.push(i, scan);
                }
            }
            (Some(i), false) => {
                if let Some(f) = &mut self.fusion {
                    f.push(i, scan);
                }
            }
            (None, true) => self.send(SinkInput::Scans, SinkItem::Scan(Arc::new(scan))),
            (None, false) => {}
        }
    }

    fn run_fusion(&mut self, now: Timestamp) {
        let Some(mut fusion) = self.fusion.take() else {
            return;
        };
        fusion.poll(now, |frame| {
            if let Some(cb) = &mut self.on_fused {
                cb(frame);
            }
            self.send(SinkInput::Fused, SinkItem::Fused(frame.clone()));
        });
        self.fusion = Some(fusion);
    }

    fn send(&self, input: SinkInput, item: SinkItem) {
        for s in self.sinks.iter().filter(|s| s.input == input) {
            s.worker.try_send(item.clone());
        }
    }
}

fn summarise(src: &OusterSource, scan: &Scan) -> ScanSummary {
    let (mut sum, mut nz) = (0u64, 0u64);
    for &r in &scan.range_mm {
        sum += u64::from(r);
        nz += u64::from(r != 0);
    }

    ScanSummary {
        sensor: src.name.clone(),
        frame_id: scan.frame_id,
        valid_columns: scan.valid_columns,
        missing_packets: scan.missing_packets,
        range_sum_mm: sum,
        range_nonzero: nz,
        telemetry: src.last_frame(),
        stamp_tai_ns: scan.stamp.t.ns(),
        stamp_sigma_ns: scan.stamp.sigma_ns,
        clock_source: scan.stamp.source,
        clock_flags: scan.stamp.flags,
    }
}
