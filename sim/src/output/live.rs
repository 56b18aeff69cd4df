//! Live UDP output: sends each simulated datagram at its host arrival time, paced against
//! the wall clock by a speed factor, one socket per sensor so each has its own source port.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::sync_channel;
use std::time::{Duration, Instant};

use crate::config::SimConfig;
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

/// Streams a [`Simulation`] to one UDP target per sensor.
#[derive(Clone, Debug)]
pub struct LiveStreamer {
    targets: Vec<SocketAddr>,
    speed: f64,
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
        Ok(Self { targets, speed })
    }

    /// Sends every packet of `sim` (or until `stop` is set). Ray casting runs on a second
    /// thread a bounded number of packets ahead, so pacing is not disturbed by it.
    pub fn run(&self, sim: &Simulation, stop: &AtomicBool) -> Result<LiveReport, SimError> {
        let n = sim.sensors().len();
        if self.targets.len() < n {
            return Err(SimError::Config {
                key: "targets".into(),
                reason: format!("{} targets for {n} sensors", self.targets.len()),
            });
        }
        let mut sockets = Vec::with_capacity(n);
        for (i, t) in self.targets.iter().take(n).enumerate() {
            let bind: SocketAddr = if t.is_ipv4() {
                ([0, 0, 0, 0], 0).into()
            } else {
                ([0u16; 8], 0).into()
            };
            let sock = UdpSocket::bind(bind).map_err(|source| SimError::Udp {
                sensor: sim.sensors()[i].name().to_string(),
                target: *t,
                source,
            })?;
            sockets.push(sock);
        }
        let (tx, rx) = sync_channel::<Result<SimPacket, SimError>>(LOOKAHEAD);
        std::thread::scope(|scope| {
            scope.spawn(move || {
                for p in sim.packets() {
                    if stop.load(Ordering::Relaxed) || tx.send(p).is_err() {
                        break;
                    }
                }
            });
            let mut report = LiveReport::default();
            let start = Instant::now();
            let mut t0: Option<i64> = None;
            for p in rx.iter() {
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
                    Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {
                        report.refused += 1
                    }
                    Err(source) => {
                        return Err(SimError::Udp {
                            sensor: sim.sensors()[p.sensor].name().to_string(),
                            target,
                            source,
                        });
                    }
                }
            }
            // The producer may have seen the flag first and closed the channel.
            report.stopped |= stop.load(Ordering::Relaxed);
            // Dropping the receiver ends the producer if we stopped early.
            drop(rx);
            report.wall_s = start.elapsed().as_secs_f64();
            Ok(report)
        })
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
