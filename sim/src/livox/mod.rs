//! An emulated Livox SDK 1 device (AVIA or HORIZON) on loopback: it broadcasts its code,
//! answers handshake, heartbeats and start sampling, and streams real-format point packets
//! (data type 2; timestamp type 0, or 1 as if following a PTP grandmaster) of its
//! non-repetitive pattern at 240 000 points/s, ray-cast against the simulator's scene, and,
//! when asked, IMU packets (data type 6) at 200 Hz, keeping the ground truth of what it
//! sent; or it plays recorded packets at their times ([`Playback`]). It can be told to go
//! silent (stop answering and sending) and to come back as if restarted.

pub mod pattern;
mod playback;

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use twinfuse_livox::{
    BroadcastCode, BroadcastInfo, DataHeader, DataType, DeviceType, HeartbeatAck, ImuSample,
    Message, Push, RawReturn, Reply, Request, RetCode, StatusCode, TimestampType, WorkState,
    emit_imu, emit_points,
};

use crate::scene::{Ray, Scene};
use crate::sensor::host_unix_ns;
pub use pattern::{Fov, POINT_INTERVAL_NS, ScanPattern};
pub use playback::Playback;

const SAMPLES_PER_PACKET: u64 = 96;
/// Packets sent per wake-up: 25 x 96 samples = 10 ms of points.
const PACKETS_PER_TICK: u64 = 25;
/// Recorded packets sent per wake-up at most: a late thread catches up in a few wake-ups
/// instead of bursting a second of packets into the host's socket buffer.
const PLAYBACK_PER_TICK: usize = 100;
const MAX_RANGE_M: f64 = 200.0;
/// IMU push period of the SDK 1 models (200 Hz).
const IMU_PERIOD_NS: u64 = 5_000_000;
/// Status bits of a device following a PTP master: bit 13 (PTP ok), bits 16:14 = 1 (PTP).
const STATUS_PTP: u32 = (1 << 13) | (1 << 14);

/// Which clock the packets are stamped on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EmulatorStamps {
    /// Timestamp type 0: ns since sampling started.
    #[default]
    NoSync,
    /// Timestamp type 1: a PTP grandmaster on the host's UTC clock (Unix epoch), read when
    /// sampling starts, plus the sample offset.
    Ptp,
}

#[derive(Clone, Debug)]
pub struct LivoxEmulatorConfig {
    pub device_type: DeviceType,
    pub broadcast_code: String,
    /// Where the host listens for broadcasts (UDP 55000 on a real network).
    pub broadcast_to: SocketAddr,
    /// Sensor origin in the scene, metres; the sensor looks along +x.
    pub position: [f64; 3],
    pub scene: Scene,
    pub stamps: EmulatorStamps,
    /// Send IMU packets (a level device at rest: 1 g up, no rotation) at 200 Hz.
    pub imu: bool,
    /// Send these recorded packets at their times instead of ray-casting `scene` (`position`,
    /// `stamps` and `imu` are then unused): the packets carry their own stamps.
    pub playback: Option<Arc<Playback>>,
}

/// What the device did, for tests.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EmulatorTruth {
    pub broadcasts: u64,
    pub handshakes: u64,
    pub heartbeats: u64,
    pub packets: u64,
    pub samples: u64,
    pub imu_packets: u64,
    /// Samples whose ray hit the scene (the rest are sent as "no return").
    pub hits: u64,
    /// Sum of the true ranges of the hits, metres.
    pub range_sum_m: f64,
}

/// A running emulated device; dropped or [`stop`](Self::stop)ped, its thread ends.
pub struct LivoxEmulator {
    stop: Arc<AtomicBool>,
    silent: Arc<AtomicBool>,
    truth: Arc<Mutex<EmulatorTruth>>,
    local: SocketAddr,
    thread: Option<JoinHandle<()>>,
}

impl LivoxEmulator {
    pub fn start(cfg: LivoxEmulatorConfig) -> std::io::Result<Self> {
        let sock = UdpSocket::bind("127.0.0.1:0")?;
        sock.set_read_timeout(Some(Duration::from_millis(2)))?;
        let local = sock.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let silent = Arc::new(AtomicBool::new(false));
        let truth = Arc::new(Mutex::new(EmulatorTruth::default()));
        let mut dev = Device {
            cfg,
            sock,
            session: None,
            sampling: false,
            next_sample: 0,
            next_imu: 0,
            next_recorded: 0,
            started: Instant::now(),
            ptp_epoch_ns: 0,
            last_broadcast: None,
            silent: silent.clone(),
            truth: truth.clone(),
        };
        let s = stop.clone();
        let thread = std::thread::Builder::new()
            .name("livox-emulator".into())
            .spawn(move || dev.run(&s))?;
        Ok(Self {
            stop,
            silent,
            truth,
            local,
            thread: Some(thread),
        })
    }

    /// The device's command address (its broadcasts come from here).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Silent: no answers, no data, no broadcasts. Back: a restarted device (session gone).
    pub fn set_silent(&self, silent: bool) {
        self.silent.store(silent, Ordering::Relaxed);
    }

    pub fn truth(&self) -> EmulatorTruth {
        self.truth.lock().map(|t| t.clone()).unwrap_or_default()
    }

    pub fn stop(mut self) -> EmulatorTruth {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.truth()
    }
}

impl Drop for LivoxEmulator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Session {
    data: SocketAddr,
    imu: SocketAddr,
}

struct Device {
    cfg: LivoxEmulatorConfig,
    sock: UdpSocket,
    /// Where data and IMU packets go.
    session: Option<Session>,
    sampling: bool,
    next_sample: u64,
    next_imu: u64,
    /// Index of the next recorded packet to send.
    next_recorded: usize,
    started: Instant,
    /// PTP time at `started`, ns.
    ptp_epoch_ns: u64,
    last_broadcast: Option<Instant>,
    silent: Arc<AtomicBool>,
    truth: Arc<Mutex<EmulatorTruth>>,
}

impl Device {
    fn run(&mut self, stop: &AtomicBool) {
        let mut buf = [0u8; 2048];
        let mut was_silent = false;
        while !stop.load(Ordering::Relaxed) {
            let silent = self.silent.load(Ordering::Relaxed);
            if silent {
                was_silent = true;
                // Drain and ignore whatever the host sends.
                let _ = self.sock.recv_from(&mut buf);
                continue;
            }
            if was_silent {
                // Back from a power cycle: the session is forgotten.
                was_silent = false;
                self.session = None;
                self.sampling = false;
                self.last_broadcast = None;
            }
            if self.session.is_none()
                && self
                    .last_broadcast
                    .is_none_or(|t| t.elapsed() >= Duration::from_millis(200))
            {
                self.broadcast();
            }
            if let Ok((n, from)) = self.sock.recv_from(&mut buf) {
                self.on_command(&buf[..n.min(buf.len())], from);
            }
            if self.sampling {
                self.stream();
            }
        }
    }

    fn bump(&self, f: impl FnOnce(&mut EmulatorTruth)) {
        if let Ok(mut t) = self.truth.lock() {
            f(&mut t);
        }
    }

    fn send_msg(&self, seq: u16, msg: Message, to: SocketAddr) {
        let mut out = [0u8; 64];
        if let Ok(n) = msg.emit(seq, &mut out) {
            let _ = self.sock.send_to(&out[..n], to);
        }
    }

    fn broadcast(&mut self) {
        self.last_broadcast = Some(Instant::now());
        let Some(code) = BroadcastCode::new(&self.cfg.broadcast_code) else {
            return;
        };
        let info = BroadcastInfo {
            code,
            device_type: self.cfg.device_type,
        };
        self.send_msg(
            0,
            Message::Push(Push::Broadcast(info)),
            self.cfg.broadcast_to,
        );
        self.bump(|t| t.broadcasts += 1);
    }

    fn on_command(&mut self, bytes: &[u8], from: SocketAddr) {
        let Ok((seq, Message::Request(req))) = Message::parse_bytes(bytes) else {
            return;
        };
        let ok = RetCode::Success;
        let reply = match req {
            Request::Handshake(h) => {
                self.session = Some(Session {
                    data: SocketAddr::new(h.host_ip.into(), h.data_port),
                    imu: SocketAddr::new(h.host_ip.into(), h.imu_port),
                });
                self.sampling = false;
                self.bump(|t| t.handshakes += 1);
                Reply::Handshake(ok)
            }
            Request::Heartbeat => {
                self.bump(|t| t.heartbeats += 1);
                Reply::Heartbeat(HeartbeatAck {
                    ret: ok,
                    work_state: WorkState::Normal,
                    feature: 0,
                    status: 0,
                })
            }
            Request::SampleControl(on) => {
                if on && !self.sampling {
                    self.started = Instant::now();
                    self.ptp_epoch_ns = u64::try_from(host_unix_ns()).unwrap_or(0);
                    self.next_sample = 0;
                    self.next_imu = 0;
                    // A device sends only what it samples after the start.
                    self.next_recorded = self
                        .cfg
                        .playback
                        .as_ref()
                        .map_or(0, |p| p.first_due_from(host_unix_ns()));
                }
                self.sampling = on && self.session.is_some();
                Reply::SampleControl(ok)
            }
            Request::Disconnect => {
                self.session = None;
                self.sampling = false;
                Reply::Disconnect(ok)
            }
            _ => return,
        };
        self.send_msg(seq, Message::Reply(reply), from);
    }

    /// Timestamp type, raw stamp and status bits of a packet taken `offset_ns` after
    /// sampling started.
    fn stamp(&self, offset_ns: u64) -> (TimestampType, [u8; 8], StatusCode) {
        match self.cfg.stamps {
            EmulatorStamps::NoSync => (
                TimestampType::NoSync,
                offset_ns.to_le_bytes(),
                StatusCode(0),
            ),
            EmulatorStamps::Ptp => (
                TimestampType::Ptp,
                (self.ptp_epoch_ns + offset_ns).to_le_bytes(),
                StatusCode(STATUS_PTP),
            ),
        }
    }

    /// Sends every IMU sample whose time has passed.
    fn stream_imu(&mut self, imu_to: SocketAddr, elapsed_ns: u64) {
        let sample = ImuSample {
            gyro_rad_s: [0.0; 3],
            accel_g: [0.0, 0.0, 1.0],
        };
        let mut out = [0u8; 64];
        while self.next_imu * IMU_PERIOD_NS <= elapsed_ns {
            let (timestamp_type, timestamp_raw, status) = self.stamp(self.next_imu * IMU_PERIOD_NS);
            let header =
                DataHeader::single_lidar(status, timestamp_type, DataType::Imu, timestamp_raw);
            if let Ok(n) = emit_imu(&header, &sample, &mut out) {
                let _ = self.sock.send_to(&out[..n], imu_to);
            }
            self.next_imu += 1;
            self.bump(|t| t.imu_packets += 1);
        }
    }

    /// Sends every packet whose last sample time has passed, at most a tick's worth.
    fn stream(&mut self) {
        let Some(session) = self.session else {
            return;
        };
        let data_to = session.data;
        if self.cfg.playback.is_some() {
            self.stream_recorded(data_to);
            return;
        }
        let elapsed_ns = self.started.elapsed().as_nanos() as u64;
        if self.cfg.imu {
            self.stream_imu(session.imu, elapsed_ns);
        }
        let due = elapsed_ns / POINT_INTERVAL_NS;
        let pattern = ScanPattern {
            fov: match self.cfg.device_type {
                DeviceType::Horizon => Fov::HORIZON,
                _ => Fov::AVIA,
            },
        };
        let origin = Vector3::from(self.cfg.position);
        let snap = self.cfg.scene.snapshot(elapsed_ns as f64 * 1e-9);
        let none = RawReturn::Cartesian {
            x_mm: 0,
            y_mm: 0,
            z_mm: 0,
            reflectivity: 0,
            tag: 0,
        };
        let mut returns = [none; SAMPLES_PER_PACKET as usize];
        let mut out = [0u8; 1400];
        let mut sent = 0;
        while self.next_sample + SAMPLES_PER_PACKET <= due && sent < PACKETS_PER_TICK {
            let first = self.next_sample;
            let (mut hits, mut range_sum) = (0, 0.0);
            for (k, r) in returns.iter_mut().enumerate() {
                let dir = pattern.direction(first + k as u64);
                *r = match self
                    .cfg
                    .scene
                    .cast_in(&snap, &Ray::new(origin, dir), MAX_RANGE_M)
                {
                    Some(hit) => {
                        hits += 1;
                        range_sum += hit.range_m;
                        let p = dir * hit.range_m * 1000.0;
                        RawReturn::Cartesian {
                            x_mm: p.x.round() as i32,
                            y_mm: p.y.round() as i32,
                            z_mm: p.z.round() as i32,
                            reflectivity: hit.reflectivity,
                            tag: 0x10,
                        }
                    }
                    None => none,
                };
            }
            let (timestamp_type, timestamp_raw, status) = self.stamp(first * POINT_INTERVAL_NS);
            let header = DataHeader::single_lidar(
                status,
                timestamp_type,
                DataType::ExtendedCartesian,
                timestamp_raw,
            );
            if let Ok(n) = emit_points(&header, &returns, &mut out) {
                let _ = self.sock.send_to(&out[..n], data_to);
            }
            self.next_sample += SAMPLES_PER_PACKET;
            sent += 1;
            self.bump(|t| {
                t.packets += 1;
                t.samples += SAMPLES_PER_PACKET;
                t.hits += hits;
                t.range_sum_m += range_sum;
            });
        }
    }
}

impl Device {
    /// Sends every recorded packet whose time has come, at most a wake-up's worth.
    fn stream_recorded(&mut self, data_to: SocketAddr) {
        let Some(playback) = self.cfg.playback.clone() else {
            return;
        };
        let now = host_unix_ns();
        let mut sent = 0;
        while sent < PLAYBACK_PER_TICK
            && let Some((due, payload)) = playback.get(self.next_recorded)
            && due <= now
        {
            let _ = self.sock.send_to(payload, data_to);
            self.next_recorded += 1;
            sent += 1;
            self.bump(|t| {
                t.packets += 1;
                t.samples += SAMPLES_PER_PACKET;
            });
        }
    }
}
