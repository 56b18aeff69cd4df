//! Sans-IO connection to one SDK 1 device: broadcast heard -> handshake naming the host's IP
//! and ports -> ACK -> 1 Hz heartbeats -> start sampling; heartbeat ACKs missing for a timeout
//! -> disconnected -> re-handshake with exponential back-off. Time is passed in (any monotonic
//! origin); the caller sends [`Transmit`]s to the device's command port and sleeps until
//! [`Connection::poll_timeout`].

use core::net::Ipv4Addr;
use core::time::Duration;
use std::collections::VecDeque;

use crate::control::message::{Handshake, HeartbeatAck, Message, Push, Reply, Request};
use crate::control::values::{BroadcastCode, BroadcastInfo, CommandId, RetCode};
use crate::error::FrameError;
use crate::status::StatusCode;

/// UDP port the device takes commands on.
pub const DEVICE_CMD_PORT: u16 = 65000;
/// UDP port the host hears broadcasts on.
pub const BROADCAST_PORT: u16 = 55000;

/// Host side of the session and its timers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConnectionConfig {
    pub host_ip: Ipv4Addr,
    pub data_port: u16,
    pub cmd_port: u16,
    pub imu_port: u16,
    /// Only this device is handshaken with; `None`: the first one heard.
    pub broadcast_code: Option<BroadcastCode>,
    pub heartbeat_period: Duration,
    /// No heartbeat ACK for this long: the device is gone.
    pub heartbeat_timeout: Duration,
    /// Wait for the ACK of any other command.
    pub ack_timeout: Duration,
    /// Sends of a command before it is given up (heartbeats are never resent).
    pub attempts: u8,
    pub backoff_initial: Duration,
    pub backoff_max: Duration,
    /// Send "start sampling" after each handshake.
    pub start_sampling: bool,
}

impl ConnectionConfig {
    /// Livox SDK timers (3 s heartbeat timeout, 500 ms ACK timeout) with the 1 Hz heartbeat
    /// and the SDK's port numbering for device `n` (1-based: cmd 55500+n, data/IMU 56000+n).
    pub fn new(host_ip: Ipv4Addr, n: u16) -> ConnectionConfig {
        ConnectionConfig {
            host_ip,
            data_port: 56000 + n,
            cmd_port: 55500 + n,
            imu_port: 56000 + n,
            broadcast_code: None,
            heartbeat_period: Duration::from_secs(1),
            heartbeat_timeout: Duration::from_secs(3),
            ack_timeout: Duration::from_millis(500),
            attempts: 3,
            backoff_initial: Duration::from_secs(1),
            backoff_max: Duration::from_secs(16),
            start_sampling: true,
        }
    }
}

/// Where the session is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// Waiting for the device's broadcast.
    Listening,
    /// Handshake sent, ACK awaited.
    Handshaking,
    Connected {
        sampling: bool,
    },
    /// Waiting before the next handshake attempt.
    BackingOff,
    /// `close` was called.
    Closed,
}

/// Why a session ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DisconnectReason {
    HeartbeatTimeout,
    /// A broadcast while connected: the device restarted and forgot the session.
    DeviceRestarted,
    Closed,
}

/// What happened, for the daemon's log, counters and state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// First broadcast of the device (or a changed one).
    Discovered(BroadcastInfo),
    Connected,
    SamplingStarted,
    Heartbeat(HeartbeatAck),
    AbnormalStatus(StatusCode),
    /// Answer to a command given to [`Connection::send`].
    Reply {
        seq: u16,
        reply: Reply,
    },
    /// A command answered with a failure code.
    CommandFailed {
        id: CommandId,
        ret: RetCode,
    },
    /// A command unanswered after every attempt.
    CommandTimedOut {
        id: CommandId,
    },
    Disconnected(DisconnectReason),
}

/// One frame to send to the device's command port.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Transmit {
    buf: [u8; Transmit::CAPACITY],
    len: usize,
}

impl Transmit {
    const CAPACITY: usize = 48;

    fn new(seq: u16, req: &Request) -> Transmit {
        let mut buf = [0u8; Self::CAPACITY];
        // Every request payload is at most 24 bytes, so the 39-byte frame always fits.
        let len = Message::Request(*req).emit(seq, &mut buf).unwrap_or(0);
        Transmit { buf, len }
    }

    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

/// A command waiting for its ACK.
#[derive(Clone, Copy, Debug)]
struct Pending {
    seq: u16,
    request: Request,
    deadline: Duration,
    attempts_left: u8,
    /// Sent by the state machine itself (handshake, heartbeat, start sampling).
    internal: bool,
}

/// Why `send` refused a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("device not connected (state {0:?})")]
pub struct NotConnected(pub State);

/// Counters of the session.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ConnectionStats {
    pub frames_in: u64,
    pub frame_errors: u64,
    /// Frames whose command this crate does not decode.
    pub unknown_messages: u64,
    /// Broadcasts of devices other than the configured one.
    pub other_devices: u64,
    /// ACKs matching no command in flight.
    pub unexpected_acks: u64,
    pub handshakes_sent: u64,
    pub heartbeats_sent: u64,
    pub heartbeat_acks: u64,
    pub disconnects: u64,
}

/// The session with one device.
#[derive(Clone, Debug)]
pub struct Connection {
    cfg: ConnectionConfig,
    state: State,
    device: Option<BroadcastInfo>,
    seq: u16,
    pending: VecDeque<Pending>,
    outbox: VecDeque<Transmit>,
    events: VecDeque<Event>,
    next_heartbeat: Duration,
    last_ack: Duration,
    backoff: Duration,
    backoff_until: Duration,
    stats: ConnectionStats,
}

impl Connection {
    pub fn new(cfg: ConnectionConfig) -> Connection {
        Connection {
            cfg,
            state: State::Listening,
            device: None,
            seq: 1,
            pending: VecDeque::with_capacity(8),
            outbox: VecDeque::with_capacity(8),
            events: VecDeque::with_capacity(8),
            next_heartbeat: Duration::ZERO,
            last_ack: Duration::ZERO,
            backoff: cfg.backoff_initial,
            backoff_until: Duration::ZERO,
            stats: ConnectionStats::default(),
        }
    }

    pub fn state(&self) -> State {
        self.state
    }

    pub fn device(&self) -> Option<BroadcastInfo> {
        self.device
    }

    pub fn stats(&self) -> &ConnectionStats {
        &self.stats
    }

    pub fn config(&self) -> &ConnectionConfig {
        &self.cfg
    }

    /// Next frame to send to the device (port [`DEVICE_CMD_PORT`]).
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.outbox.pop_front()
    }

    pub fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    /// When `handle_timeout` must next run; `None` while only input can move the session.
    pub fn poll_timeout(&self) -> Option<Duration> {
        let pending = self.pending.iter().map(|p| p.deadline).min();
        let timer = match self.state {
            State::Connected { .. } => Some(
                self.next_heartbeat
                    .min(self.last_ack + self.cfg.heartbeat_timeout),
            ),
            State::BackingOff => Some(self.backoff_until),
            State::Listening | State::Handshaking | State::Closed => None,
        };
        match (pending, timer) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// A datagram from the device (broadcast port or command port). Frame errors are counted
    /// and returned; the session is unchanged by them.
    pub fn handle_datagram(&mut self, now: Duration, bytes: &[u8]) -> Result<(), FrameError> {
        self.stats.frames_in += 1;
        match Message::parse_bytes(bytes) {
            Ok((seq, msg)) => {
                self.handle_message(now, seq, msg);
                Ok(())
            }
            Err(e) => {
                self.stats.frame_errors += 1;
                Err(e)
            }
        }
    }

    /// An already-decoded message from the device.
    pub fn handle_message(&mut self, now: Duration, seq: u16, msg: Message) {
        match msg {
            Message::Push(Push::Broadcast(info)) => self.on_broadcast(now, info),
            Message::Push(Push::AbnormalStatus(s)) => {
                self.events.push_back(Event::AbnormalStatus(s))
            }
            Message::Reply(reply) => self.on_reply(now, seq, reply),
            Message::Request(_) | Message::Unknown { .. } => self.stats.unknown_messages += 1,
        }
    }

    /// Runs the timers due at `now`.
    pub fn handle_timeout(&mut self, now: Duration) {
        let mut i = 0;
        while i < self.pending.len() {
            if self.pending[i].deadline > now {
                i += 1;
                continue;
            }
            let Some(mut p) = self.pending.remove(i) else {
                break;
            };
            match p.request {
                Request::Heartbeat => {}
                Request::Handshake(_) => self.back_off(now),
                _ if p.attempts_left > 0 => {
                    p.attempts_left -= 1;
                    p.deadline = now + self.cfg.ack_timeout;
                    self.outbox.push_back(Transmit::new(p.seq, &p.request));
                    self.pending.insert(i, p);
                    i += 1;
                }
                _ => self
                    .events
                    .push_back(Event::CommandTimedOut { id: p.request.id() }),
            }
        }
        match self.state {
            State::Connected { .. } => {
                if now >= self.last_ack + self.cfg.heartbeat_timeout {
                    self.drop_session(DisconnectReason::HeartbeatTimeout);
                    self.backoff = self.cfg.backoff_initial;
                    self.back_off(now);
                } else if now >= self.next_heartbeat {
                    self.send_heartbeat(now);
                }
            }
            State::BackingOff if now >= self.backoff_until => self.handshake(now),
            _ => {}
        }
    }

    /// Sends a command (extrinsic, return mode, UTC sync, ...) while connected; its answer
    /// comes back as `Event::Reply` with the returned seq.
    pub fn send(&mut self, now: Duration, request: Request) -> Result<u16, NotConnected> {
        if !matches!(self.state, State::Connected { .. }) {
            return Err(NotConnected(self.state));
        }
        Ok(self.issue(now, request, false))
    }

    /// Ends the session: stop sampling and disconnect are sent, no reconnection follows.
    pub fn close(&mut self, now: Duration) {
        if matches!(self.state, State::Connected { .. }) {
            self.issue(now, Request::SampleControl(false), true);
            self.issue(now, Request::Disconnect, true);
            self.drop_session(DisconnectReason::Closed);
            // The disconnect frames stay queued; their ACKs are not awaited.
            self.pending.clear();
        }
        self.state = State::Closed;
    }

    fn next_seq(&mut self) -> u16 {
        // Livox SDK numbering: starts at 2, wraps 0xFFFF -> 1, never 0.
        self.seq = if self.seq == u16::MAX {
            1
        } else {
            self.seq + 1
        };
        self.seq
    }

    fn issue(&mut self, now: Duration, request: Request, internal: bool) -> u16 {
        let seq = self.next_seq();
        self.outbox.push_back(Transmit::new(seq, &request));
        let attempts = if matches!(request, Request::Heartbeat | Request::Handshake(_)) {
            1
        } else {
            self.cfg.attempts.max(1)
        };
        self.pending.push_back(Pending {
            seq,
            request,
            deadline: now + self.cfg.ack_timeout,
            attempts_left: attempts - 1,
            internal,
        });
        seq
    }

    fn on_broadcast(&mut self, now: Duration, info: BroadcastInfo) {
        if self.cfg.broadcast_code.is_some_and(|c| c != info.code) {
            self.stats.other_devices += 1;
            return;
        }
        if self.device != Some(info) {
            self.device = Some(info);
            self.events.push_back(Event::Discovered(info));
        }
        match self.state {
            State::Listening => self.handshake(now),
            State::Connected { .. } => {
                self.drop_session(DisconnectReason::DeviceRestarted);
                self.handshake(now);
            }
            State::Handshaking | State::BackingOff | State::Closed => {}
        }
    }

    fn on_reply(&mut self, now: Duration, seq: u16, reply: Reply) {
        let id = reply.id();
        let Some(i) = self
            .pending
            .iter()
            .position(|p| p.seq == seq && p.request.id() == id)
        else {
            // Heartbeat ACKs still prove the device is alive.
            if let (Reply::Heartbeat(_), State::Connected { .. }) = (reply, self.state) {
                self.last_ack = now;
            }
            self.stats.unexpected_acks += 1;
            return;
        };
        let Some(p) = self.pending.remove(i) else {
            return;
        };
        let ret = reply.ret();
        match reply {
            Reply::Handshake(_) if ret.is_ok() => self.connected(now),
            Reply::Handshake(_) => {
                self.events.push_back(Event::CommandFailed { id, ret });
                self.back_off(now);
            }
            Reply::Heartbeat(ack) => {
                self.stats.heartbeat_acks += 1;
                self.last_ack = now;
                self.events.push_back(Event::Heartbeat(ack));
            }
            Reply::SampleControl(_) if p.internal && ret.is_ok() => {
                if let State::Connected { .. } = self.state {
                    self.state = State::Connected { sampling: true };
                    self.events.push_back(Event::SamplingStarted);
                }
            }
            _ if p.internal => self.events.push_back(Event::CommandFailed { id, ret }),
            _ => self.events.push_back(Event::Reply { seq, reply }),
        }
    }

    fn handshake(&mut self, now: Duration) {
        self.stats.handshakes_sent += 1;
        self.state = State::Handshaking;
        let h = Handshake {
            host_ip: self.cfg.host_ip,
            data_port: self.cfg.data_port,
            cmd_port: self.cfg.cmd_port,
            imu_port: self.cfg.imu_port,
        };
        self.issue(now, Request::Handshake(h), true);
    }

    fn connected(&mut self, now: Duration) {
        self.state = State::Connected { sampling: false };
        self.backoff = self.cfg.backoff_initial;
        self.last_ack = now;
        self.events.push_back(Event::Connected);
        self.send_heartbeat(now);
        if self.cfg.start_sampling {
            self.issue(now, Request::SampleControl(true), true);
        }
    }

    fn send_heartbeat(&mut self, now: Duration) {
        self.stats.heartbeats_sent += 1;
        self.issue(now, Request::Heartbeat, true);
        self.next_heartbeat = now + self.cfg.heartbeat_period;
    }

    fn back_off(&mut self, now: Duration) {
        self.state = State::BackingOff;
        self.backoff_until = now + self.backoff;
        self.backoff = (self.backoff * 2).min(self.cfg.backoff_max);
    }

    fn drop_session(&mut self, reason: DisconnectReason) {
        self.stats.disconnects += 1;
        self.pending.clear();
        self.events.push_back(Event::Disconnected(reason));
    }
}
