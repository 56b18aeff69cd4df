//! Live UDP output: sends each simulated datagram at its host arrival time, paced against
//! the wall clock by a speed factor, one socket per sensor so each has its own source port.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::sync_channel;
use std::time::{Duration, Instant};

use crate::config::SimConfig;
use crate::sensor::host_unix_ns;
use crate::simulation::Simulation;
use crate::{SimError, SimPacket};

/// Packets generated ahead of the wall clock; bounds memory (~3 MB for OS1-32).
const LOOKAHEAD: usize = 512;
/// A packet sent this much after its due time counts as late.
const LATE: Duration = Duration::from_millis(2);

/// What a live run did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LiveReport {
    pub packets_sent: u64,
    pub bytes_sent: u64,
    /// Sends the kernel refused (nothing listening on loopback); not fatal.
    pub refused: u64,
    pub late_packets: u64,
    pub max_lateness_s: f64,
    pub wall_s: f64,
    pub stopped: bool,
}

/// Packets generated ahead when anchored to the host clock: a whole demo run, so ray
/// casting slower than real time delays nothing once it has had its head start.
const ANCHORED_LOOKAHEAD: usize = 1 << 17;

/// Streams a [`Simulation`] to one UDP target per sensor.
#[derive(Clone, Debug)]
pub struct LiveStreamer {
    targets: Vec<SocketAddr>,
    speed: f64,
    /// Send each packet when the host's UTC clock reads its `host_time_ns` (speed 1).
    anchored: bool,
}

impl LiveStreamer {
    /// `targets[i]` receives sensor i; `speed` 1.0 = real time, 2.0 = twice as fast,
    /// `f64::INFINITY` = no pacing.
    pub fn new(targets: Vec<SocketAddr>, speed: f64) -> Result<Self, SimError> {
        if speed.is_nan() || speed <= 0.0 {
            return Err(SimError::Config {
                key: "speed".into(),
                reason: format!("{speed} is not positive"),
            });
        }
        Ok(Self {
            targets,
            speed,
            anchored: false,
        })
    }

    /// Sends every packet when the host clock reads its host time, instead of relative to
    /// the first packet: PTP-stamped sensors then agree with the receiver's kernel clock.
    /// Give the simulation a `start_tai_ns` a little in the future (the casting head start).
    pub fn anchored_to_host_clock(mut self) -> Self {
        self.anchored = true;
        self.speed = 1.0;
        self
    }

    /// Sends every packet of `sim` (or until `stop` is set). Ray casting runs on a second
    /// thread a bounded number of packets ahead, so pacing is not disturbed by it.
    pub fn run(&self, sim: &Simulation, stop: &AtomicBool) -> Result<LiveReport, SimError> {
        let sockets = self.sockets(sim)?;
        let lookahead = if self.anchored {
            ANCHORED_LOOKAHEAD
        } else {
            LOOKAHEAD
        };
        let (tx, rx) = sync_channel::<Result<SimPacket, SimError>>(lookahead);
        std::thread::scope(|scope| {
            scope.spawn(move || {
                for p in sim.packets() {
                    if stop.load(Ordering::Relaxed) || tx.send(p).is_err() {
                        break;
                    }
                }
            });
            // Dropping the receiver (when send_all returns) ends the producer.
            self.send_all(sim, &sockets, rx.into_iter(), stop)
        })
    }

    fn sockets(&self, sim: &Simulation) -> Result<Vec<UdpSocket>, SimError> {
        let n = sim.sensors().len();
        if self.targets.len() < n {
            return Err(SimError::Config {
                key: "targets".into(),
                reason: format!("{} targets for {n} sensors", self.targets.len()),
            });
        }
        self.targets
            .iter()
            .take(n)
            .enumerate()
            .map(|(i, t)| {
                let bind: SocketAddr = if t.is_ipv4() {
                    ([0, 0, 0, 0], 0).into()
                } else {
                    ([0u16; 8], 0).into()
                };
                UdpSocket::bind(bind).map_err(|source| SimError::Udp {
                    sensor: sim.sensors()[i].name().to_string(),
                    target: *t,
                    source,
                })
            })
            .collect()
    }

    /// Sends `packets` paced against the wall clock from the first one's host time.
    fn send_all(
        &self,
        sim: &Simulation,
        sockets: &[UdpSocket],
        packets: impl Iterator<Item = Result<SimPacket, SimError>>,
        stop: &AtomicBool,
    ) -> Result<LiveReport, SimError> {
        let mut report = LiveReport::default();
        let start = Instant::now();
        let mut t0: Option<i64> = self.anchored.then(host_unix_ns);
        for p in packets {
            if stop.load(Ordering::Relaxed) {
                report.stopped = true;
                break;
            }
            let p = p?;
            let first = *t0.get_or_insert(p.host_time_ns);
            let offset_s = (p.host_time_ns - first) as f64 * 1e-9 / self.speed;
            let due = start + Duration::from_secs_f64(offset_s.max(0.0));
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            } else if now - due > LATE {
                report.late_packets += 1;
            }
            report.max_lateness_s = report
                .max_lateness_s
                .max(now.saturating_duration_since(due).as_secs_f64());
            let target = self.targets[p.sensor];
            match sockets[p.sensor].send_to(&p.payload, target) {
                Ok(len) => {
                    report.packets_sent += 1;
                    report.bytes_sent += len as u64;
                }
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => report.refused += 1,
                Err(source) => {
                    return Err(SimError::Udp {
                        sensor: sim.sensors()[p.sensor].name().to_string(),
                        target,
                        source,
                    });
                }
            }
        }
        // The producer also watches `stop`: when it saw it first, the packets simply ran
        // out, and the run was still stopped rather than finished.
        report.stopped |= stop.load(Ordering::Relaxed);
        report.wall_s = start.elapsed().as_secs_f64();
        Ok(report)
    }
}

/// 127.0.0.1 at each sensor's own metadata port: what a daemon on this host listens to.
pub fn loopback_targets(sim: &Simulation) -> Vec<SocketAddr> {
    sim.sensors()
        .iter()
        .map(|s| SocketAddr::from(([127, 0, 0, 1], s.udp_port())))
        .collect()
}

/// Simulates `duration_s` of `config` and streams it live to `targets` (one per sensor)
/// at `speed` x real time until done or `stop` is set.
pub fn stream_live(
    config: SimConfig,
    duration_s: f64,
    targets: &[SocketAddr],
    speed: f64,
    stop: &AtomicBool,
) -> Result<LiveReport, SimError> {
    let sim = Simulation::new(config, duration_s)?;
    LiveStreamer::new(targets.to_vec(), speed)?.run(&sim, stop)
}
