//! A generated roadside scenario played live over the devices' real transports: both Livox
//! devices emulated on loopback (discovery, handshake, heartbeats, then the captures'
//! packets at their arrival times) and the GNSS and AHRS logs written to pseudo-terminals on
//! their schedules, so the daemon's ordinary `run` path receives what `replay` reads.

use std::io::Write;
use std::net::{Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};
use twinfuse_livox::DeviceType;

use super::generate::Generated;
use super::timeline::SerialTimeline;
use crate::SimError;
use crate::livox::{EmulatorStamps, EmulatorTruth, LivoxEmulator, LivoxEmulatorConfig, Playback};
use crate::scene::Scene;
use crate::sensor::{TAI_MINUS_UTC_NS, host_unix_ns};

/// A chunk written this long after it was due counts as late.
const LATE_NS: i64 = 20_000_000;

/// The host clock on TAI, ns.
pub fn host_tai_ns() -> i64 {
    host_unix_ns() + TAI_MINUS_UTC_NS
}

/// One serial device: a pty whose slave is reachable at a stable path (the daemon's
/// configured port), and the thread that writes the log to its master on schedule.
pub struct SerialPlayer {
    link: PathBuf,
    /// Kept open so the master's writes are buffered before the daemon opens the slave.
    _slave: TTYPort,
    master: Option<TTYPort>,
    stop: Arc<AtomicBool>,
    written: Arc<AtomicU64>,
    late: Arc<AtomicU64>,
    thread: Option<JoinHandle<()>>,
}

/// What a serial player wrote.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SerialPlayed {
    /// Scheduled chunks (epochs or samples) written.
    pub chunks: u64,
    /// Of them, written more than 20 ms after they were due.
    pub late: u64,
}

impl SerialPlayer {
    /// Opens a pty and links `link` to its slave (replacing a stale link).
    pub fn open(link: &Path) -> Result<Self, SimError> {
        let io = |source| SimError::Io {
            path: link.to_path_buf(),
            source,
        };
        let (master, slave) = TTYPort::pair().map_err(|e| SimError::Io {
            path: link.to_path_buf(),
            source: std::io::Error::other(e.to_string()),
        })?;
        let name = slave.name().ok_or_else(|| {
            io(std::io::Error::other(
                "the pseudo-terminal has no device name",
            ))
        })?;
        match std::fs::remove_file(link) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(e)),
            _ => {}
        }
        std::os::unix::fs::symlink(name, link).map_err(io)?;
        Ok(Self {
            link: link.to_path_buf(),
            _slave: slave,
            master: Some(master),
            stop: Arc::new(AtomicBool::new(false)),
            written: Arc::new(AtomicU64::new(0)),
            late: Arc::new(AtomicU64::new(0)),
            thread: None,
        })
    }

    /// Writes `log`'s chunks when the host clock reaches their times (TAI); chunks already
    /// due are written at once.
    pub fn play(&mut self, log: Vec<u8>, timeline: SerialTimeline) -> Result<(), SimError> {
        let Some(mut master) = self.master.take() else {
            return Ok(());
        };
        let (stop, written, late) = (self.stop.clone(), self.written.clone(), self.late.clone());
        let link = self.link.clone();
        let thread = std::thread::Builder::new()
            .name("sim-serial".into())
            .spawn(move || {
                for (due, range) in timeline.chunks() {
                    while !stop.load(Ordering::Relaxed) {
                        let wait = due - host_tai_ns();
                        if wait <= 0 {
                            break;
                        }
                        std::thread::sleep(Duration::from_nanos(wait.min(50_000_000) as u64));
                    }
                    if stop.load(Ordering::Relaxed) {
                        return;
                    }
                    if host_tai_ns() - due > LATE_NS {
                        late.fetch_add(1, Ordering::Relaxed);
                    }
                    let Some(bytes) = log.get(range) else { return };
                    if master.write_all(bytes).is_err() {
                        return;
                    }
                    written.fetch_add(1, Ordering::Relaxed);
                }
                // The master stays open until stopped: closing it would hang the line up
                // under the reader, as an unplugged device does.
                while !stop.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(20));
                }
                drop(master);
            })
            .map_err(|source| SimError::Io { path: link, source })?;
        self.thread = Some(thread);
        Ok(())
    }

    /// Stops writing; returns what was written. The link is removed.
    pub fn stop(mut self) -> SerialPlayed {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.link);
        SerialPlayed {
            chunks: self.written.load(Ordering::Relaxed),
            late: self.late.load(Ordering::Relaxed),
        }
    }
}

/// Where the emulated Livox devices announce themselves.
pub struct LiveTargets {
    /// The host's Livox broadcast ports: fixed AVIA, probe HORIZON.
    pub fixed_broadcast_to: SocketAddr,
    pub probe_broadcast_to: SocketAddr,
}

/// What a live run of the scenario sent.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LivePlayed {
    pub fixed: EmulatorTruth,
    pub probe: EmulatorTruth,
    pub gnss: SerialPlayed,
    pub ahrs: SerialPlayed,
}

/// The scenario's devices, running.
pub struct LivePlayer {
    fixed: LivoxEmulator,
    probe: LivoxEmulator,
    gnss: SerialPlayer,
    ahrs: SerialPlayer,
}

impl LivePlayer {
    /// Starts both Livox emulators with the scenario's captures and the serial logs on the
    /// already opened ptys; everything is sent at its scheduled time.
    pub fn start(
        dir: &Path,
        generated: &Generated,
        targets: &LiveTargets,
        mut gnss: SerialPlayer,
        mut ahrs: SerialPlayer,
    ) -> Result<Self, SimError> {
        let facts = &generated.facts;
        let emulate = |device_type, code: &str, capture: &str, to| -> Result<_, SimError> {
            let path = dir.join(capture);
            let playback = Playback::from_pcap(&path)?;
            LivoxEmulator::start(LivoxEmulatorConfig {
                device_type,
                broadcast_code: code.into(),
                broadcast_to: to,
                position: [0.0; 3],
                scene: Scene::new(0),
                stamps: EmulatorStamps::NoSync,
                imu: false,
                playback: Some(Arc::new(playback)),
            })
            .map_err(|source| SimError::Io { path, source })
        };
        let fixed = emulate(
            DeviceType::Avia,
            &facts.fixed.lidar.broadcast_code,
            &facts.fixed.lidar.capture,
            targets.fixed_broadcast_to,
        )?;
        let probe = emulate(
            DeviceType::Horizon,
            &facts.probe.lidar.broadcast_code,
            &facts.probe.lidar.capture,
            targets.probe_broadcast_to,
        )?;
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read(&path).map_err(|source| SimError::Io { path, source })
        };
        gnss.play(read(&facts.probe.gnss_log)?, generated.gnss.clone())?;
        ahrs.play(read(&facts.probe.ahrs_log)?, generated.ahrs.clone())?;
        Ok(Self {
            fixed,
            probe,
            gnss,
            ahrs,
        })
    }

    /// Stops every device; returns what each sent.
    pub fn stop(self) -> LivePlayed {
        LivePlayed {
            gnss: self.gnss.stop(),
            ahrs: self.ahrs.stop(),
            fixed: self.fixed.stop(),
            probe: self.probe.stop(),
        }
    }
}

/// A loopback address on `port` (the host's broadcast listener).
pub fn loopback(port: u16) -> SocketAddr {
    SocketAddr::new(Ipv4Addr::LOCALHOST.into(), port)
}
