//! Live: one tokio UDP receiver per bound address feeds a bounded drop-oldest queue; the
//! processing thread wakes at the configured rate, drains the queues through the same
//! [`Processor`] as replay, and ticks on the wall clock (host time on TAI).

use std::net::{IpAddr, SocketAddr};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crossbeam_queue::ArrayQueue;

use crate::config::Config;
use crate::ingest::{
    Datagram, DatagramOrigin, QueueSink, UdpCounters, UdpError, UdpReceiver, UdpStats,
    UdpStreamConfig,
};
use crate::time::host::probe;
use crate::time::{HostClock, Timestamp};

/// How often the host clock's discipline state is read again.
const HOST_PROBE_INTERVAL: Duration = Duration::from_secs(10);

/// The newest host clock state, handed from the probe thread to the processing loop.
type HostSlot = Arc<Mutex<Option<HostClock>>>;

use super::build::{BuildError, SensorSetup, add_sinks, build_processor};
use super::processor::{Processor, ProcessorSummary};
use super::serial_live::{SerialPortHandle, SerialPorts};

#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("cannot start the async runtime: {0}")]
    Runtime(std::io::Error),
    #[error(transparent)]
    Udp(#[from] UdpError),
    #[error(transparent)]
    Build(#[from] BuildError),
    #[error("cannot start the processing thread: {0}")]
    Thread(std::io::Error),
    #[error(transparent)]
    Livox(#[from] super::livox_live::LivoxLiveError),
    #[error("cannot start a serial reader thread: {0}")]
    Serial(std::io::Error),
}

struct Wanted {
    bind: SocketAddr,
    sources: Vec<IpAddr>,
    all_named: bool,
    rcvbuf: usize,
    multicast: Option<std::net::Ipv4Addr>,
}

struct Stream {
    local: SocketAddr,
    queue: Arc<ArrayQueue<Datagram>>,
    sink: QueueSink,
    stats: Arc<UdpStats>,
}

/// A running daemon; [`LiveHandle::stop`] ends it and returns what it did.
pub struct LiveHandle {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<ProcessorSummary>>,
    host_probe: Option<JoinHandle<()>>,
    runtime: Option<tokio::runtime::Runtime>,
    streams: Vec<(SocketAddr, QueueSink, Arc<UdpStats>)>,
    /// Per configured Ouster sensor: (lidar, IMU) local addresses actually bound.
    pub sensor_addrs: Vec<(SocketAddr, SocketAddr)>,
    /// Per Livox sensor: its ports as bound and its session counters.
    pub livox_links: super::livox_live::LinkHandles,
    serial: Vec<SerialPortHandle>,
}

/// What a live run did: the processor's summary plus socket and queue counters.
#[derive(Debug)]
pub struct LiveSummary {
    pub processor: ProcessorSummary,
    pub sockets: Vec<(SocketAddr, UdpCounters, u64)>,
    /// Serial ports, in config order.
    pub serial: Vec<SerialPortHandle>,
}

fn now_tai() -> Timestamp {
    let ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0);
    Timestamp::from_unix_utc_ns(ns)
}

/// Binds every sensor's sockets, builds the processor and starts the loop.
/// `setups` come from [`super::load_sensors`] (metadata already read).
pub fn start_live(cfg: &Config, setups: Vec<SensorSetup>) -> Result<LiveHandle, LiveError> {
    start_live_with(cfg, setups, |_| {})
}

/// As [`start_live`], letting the caller hook into the processor before it starts.
pub fn start_live_with(
    full_cfg: &Config,
    mut setups: Vec<SensorSetup>,
    hook: impl FnOnce(&mut Processor),
) -> Result<LiveHandle, LiveError> {
    // The Ouster part indexes sensors by position among the Ouster sensors.
    let ouster_cfg = full_cfg.ouster_only();
    let cfg = &ouster_cfg;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("twinfuse-udp")
        .enable_io()
        .enable_time()
        .build()
        .map_err(LiveError::Runtime)?;
    let _guard = runtime.enter();

    // One socket per distinct bind address: sensors sharing a port share a socket and the
    // router tells them apart. Sources are filtered only when every sharer names one. Port 0
    // (pick a free port) always gets a socket of its own.
    let mut wanted: Vec<Wanted> = Vec::new();
    let mut slot_of: Vec<[Option<usize>; 2]> = Vec::new();
    for (s, setup) in cfg.sensors.iter().zip(&setups) {
        let imu_on = setup.info.udp_port_imu != 0 || s.imu_bind.is_some();
        let mut slots = [None, None];
        for (k, bind) in [Some(setup.lidar_bind), imu_on.then_some(setup.imu_bind)]
            .into_iter()
            .enumerate()
        {
            let Some(bind) = bind else { continue };
            let found = (bind.port() != 0)
                .then(|| wanted.iter().position(|w| w.bind == bind))
                .flatten();
            let i = found.unwrap_or_else(|| {
                wanted.push(Wanted {
                    bind,
                    sources: Vec::new(),
                    all_named: true,
                    rcvbuf: s.rcvbuf_bytes,
                    multicast: s.multicast,
                });
                wanted.len() - 1
            });
            let w = &mut wanted[i];
            match s.source {
                Some(ip) => w.sources.push(ip),
                None => w.all_named = false,
            }
            w.rcvbuf = w.rcvbuf.max(s.rcvbuf_bytes);
            slots[k] = Some(i);
        }
        slot_of.push(slots);
    }
    let mut streams = Vec::new();
    let mut bound: Vec<SocketAddr> = Vec::new();
    let mut receivers = Vec::new();
    for w in wanted {
        let rx = UdpReceiver::bind(&UdpStreamConfig {
            bind: w.bind,
            multicast: w.multicast,
            rcvbuf_bytes: w.rcvbuf,
            allowed_sources: if w.all_named { w.sources } else { Vec::new() },
        })?;
        let sink = QueueSink::with_capacity(cfg.daemon.queue_capacity);
        streams.push(Stream {
            local: rx.local_addr(),
            queue: sink.queue().clone(),
            sink: sink.clone(),
            stats: rx.stats(),
        });
        bound.push(rx.local_addr());
        receivers.push((rx, sink));
    }
    for (setup, slots) in setups.iter_mut().zip(&slot_of) {
        if let Some(i) = slots[0] {
            setup.lidar_bind = bound[i];
        }
        if let Some(i) = slots[1] {
            setup.imu_bind = bound[i];
        }
    }
    let livox = super::livox_live::bind_livox(full_cfg)?;
    let mut livox_links = Vec::new();
    let mut livox_ports = Vec::new();
    let mut controls = Vec::new();
    for dev in livox {
        for rx in dev.receivers {
            let sink = QueueSink::with_capacity(cfg.daemon.queue_capacity);
            streams.push(Stream {
                local: rx.local_addr(),
                queue: sink.queue().clone(),
                sink: sink.clone(),
                stats: rx.stats(),
            });
            receivers.push((rx, sink));
        }
        livox_links.push((dev.name, dev.ports, dev.control.stats()));
        livox_ports.push(dev.ports);
        controls.push(dev.control);
    }
    let mut processor = build_processor(cfg, &setups)?;
    super::livox_build::add_livox_sources_bound(full_cfg, &livox_ports, &mut processor);
    // After the Livox sources: the stage's scanners are Livox sensors of the full config.
    super::build::add_roadside(full_cfg, &mut processor)?;
    add_sinks(cfg, &mut processor)?;
    hook(&mut processor);
    let serial = SerialPorts::open(cfg, now_tai).map_err(LiveError::Serial)?;
    let serial_handles = serial.handles(cfg);
    for (rx, sink) in receivers {
        let local = rx.local_addr();
        runtime.spawn(async move {
            let Err(e) = rx.run(sink).await;
            tracing::error!(%local, "receiver stopped: {e}");
        });
    }
    for c in controls {
        runtime.spawn(c.run());
    }
    let stop = Arc::new(AtomicBool::new(false));
    let period = Duration::from_secs_f64(1.0 / cfg.daemon.rate_hz);
    let queues: Vec<(SocketAddr, Arc<ArrayQueue<Datagram>>)> =
        streams.iter().map(|s| (s.local, s.queue.clone())).collect();
    let host_slot: HostSlot = Arc::new(Mutex::new(None));
    let unsync_sigma_ns = (cfg.daemon.host_clock_sigma_ms * 1e6) as i64;
    let (probe_stop, probe_slot) = (stop.clone(), host_slot.clone());
    // Reading chronyc/pmc takes process spawns: never on the processing thread.
    let host_probe = std::thread::Builder::new()
        .name("twinfuse-hostclock".into())
        .spawn(move || host_probe_loop(unsync_sigma_ns, &probe_slot, &probe_stop))
        .map_err(LiveError::Thread)?;
    let thread_stop = stop.clone();
    let thread = std::thread::Builder::new()
        .name("twinfuse-loop".into())
        .spawn(move || {
            processing_loop(processor, &queues, &host_slot, serial, period, &thread_stop)
        })
        .map_err(LiveError::Thread)?;
    Ok(LiveHandle {
        stop,
        thread: Some(thread),
        host_probe: Some(host_probe),
        runtime: Some(runtime),
        sensor_addrs: setups.iter().map(|s| (s.lidar_bind, s.imu_bind)).collect(),
        livox_links,
        serial: serial_handles,
        streams: streams
            .into_iter()
            .map(|s| (s.local, s.sink, s.stats))
            .collect(),
    })
}

fn host_probe_loop(unsync_sigma_ns: i64, slot: &Mutex<Option<HostClock>>, stop: &AtomicBool) {
    let mut last: Option<HostClock> = None;
    while !stop.load(Ordering::Relaxed) {
        let h = probe::probe(unsync_sigma_ns);
        if last.as_ref().map(|l| (l.sync, l.sigma_ns)) != Some((h.sync, h.sigma_ns)) {
            tracing::info!(
                sync = h.sync.as_str(),
                sigma_ns = h.sigma_ns,
                basis = %h.basis,
                "host clock"
            );
        }
        if let Ok(mut s) = slot.lock() {
            *s = Some(h.clone());
        }
        last = Some(h);
        let t0 = Instant::now();
        while t0.elapsed() < HOST_PROBE_INTERVAL && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

fn processing_loop(
    mut p: Processor,
    queues: &[(SocketAddr, Arc<ArrayQueue<Datagram>>)],
    host: &Mutex<Option<HostClock>>,
    serial: SerialPorts,
    period: Duration,
    stop: &AtomicBool,
) -> ProcessorSummary {
    let origins: Vec<DatagramOrigin> = queues
        .iter()
        .map(|(local, _)| DatagramOrigin::Live { local: *local })
        .collect();
    let mut next = Instant::now() + period;
    serial.start(&mut p);
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        // A loop that fell behind catches up once instead of ticking in a burst.
        next = (next + period).max(Instant::now());
        if let Ok(mut slot) = host.try_lock()
            && let Some(h) = slot.take()
        {
            p.set_host_clock(&h);
        }
        for ((_, q), origin) in queues.iter().zip(&origins) {
            while let Some(d) = q.pop() {
                p.handle(&d, origin);
            }
        }
        serial.pump(&mut p);
        p.tick(now_tai());
    }
    serial.pump(&mut p);
    serial.stop();
    for ((_, q), origin) in queues.iter().zip(&origins) {
        while let Some(d) = q.pop() {
            p.handle(&d, origin);
        }
    }
    p.finish(now_tai())
}

impl LiveHandle {
    /// Stops the loop and the receivers; flushes partial frames and drains the sinks.
    pub fn stop(mut self) -> LiveSummary {
        self.stop.store(true, Ordering::Relaxed);
        let processor = self
            .thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        if let Some(t) = self.host_probe.take() {
            let _ = t.join();
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(Duration::from_millis(200));
        }
        LiveSummary {
            processor,
            sockets: self
                .streams
                .iter()
                .map(|(a, sink, stats)| (*a, stats.snapshot(), sink.dropped()))
                .collect(),
            serial: std::mem::take(&mut self.serial),
        }
    }
}
