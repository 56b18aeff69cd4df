//! Live control of one Livox device: a short tokio loop around the sans-IO
//! [`Connection`]. It listens for the device's broadcast, sends what the state machine
//! queues (handshake naming the host's IP and ports, heartbeats, start sampling) to the
//! address the broadcast came from, feeds back ACKs, and sleeps until `poll_timeout`.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::net::UdpSocket;
use twinfuse_livox::{Connection, ConnectionConfig, Event, State};

/// What the session did, shared with whoever reports it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkStats {
    pub broadcasts: u64,
    pub connects: u64,
    pub disconnects: u64,
    pub heartbeat_acks: u64,
    pub sampling_started: u64,
    pub frame_errors: u64,
    pub send_errors: u64,
    pub connected: bool,
}

/// A device's control sockets, bound: the broadcast listener and the host command port.
pub struct LivoxControl {
    broadcast: UdpSocket,
    cmd: UdpSocket,
    conn: Connection,
    name: String,
    stats: Arc<Mutex<LinkStats>>,
}

fn bind(addr: SocketAddr) -> std::io::Result<UdpSocket> {
    let s = socket2::Socket::new(
        socket2::Domain::for_address(addr),
        socket2::Type::DGRAM,
        Some(socket2::Protocol::UDP),
    )?;
    // Several devices (and the SDK's tools) may listen on the broadcast port at once.
    s.set_reuse_address(true)?;
    s.set_broadcast(true)?;
    s.bind(&addr.into())?;
    s.set_nonblocking(true)?;
    UdpSocket::from_std(s.into())
}

impl LivoxControl {
    /// Binds both sockets (inside a tokio runtime). `cfg`'s cmd port is replaced by the one
    /// bound, so port 0 works.
    pub fn bind(
        name: &str,
        broadcast: SocketAddr,
        cmd: SocketAddr,
        mut cfg: ConnectionConfig,
    ) -> std::io::Result<Self> {
        let broadcast = bind(broadcast)?;
        let cmd = bind(cmd)?;
        cfg.cmd_port = cmd.local_addr()?.port();
        Ok(Self {
            broadcast,
            cmd,
            conn: Connection::new(cfg),
            name: name.to_owned(),
            stats: Arc::new(Mutex::new(LinkStats::default())),
        })
    }

    pub fn broadcast_addr(&self) -> std::io::Result<SocketAddr> {
        self.broadcast.local_addr()
    }

    pub fn cmd_addr(&self) -> std::io::Result<SocketAddr> {
        self.cmd.local_addr()
    }

    pub fn stats(&self) -> Arc<Mutex<LinkStats>> {
        self.stats.clone()
    }

    /// Runs the session until the task is dropped.
    pub async fn run(mut self) {
        let start = tokio::time::Instant::now();
        let mut device: Option<SocketAddr> = None;
        let (mut bbuf, mut cbuf) = (vec![0u8; 2048], vec![0u8; 2048]);
        loop {
            let now = start.elapsed();
            let sleep = match self.conn.poll_timeout() {
                Some(t) => t.saturating_sub(now),
                None => Duration::from_secs(3600),
            };
            tokio::select! {
                r = self.broadcast.recv_from(&mut bbuf) => {
                    if let Ok((n, from)) = r {
                        // Commands go where the broadcast came from (the device's port 65000).
                        device = Some(from);
                        self.bump(|s| s.broadcasts += 1);
                        let now = start.elapsed();
                        if self.conn.handle_datagram(now, &bbuf[..n]).is_err() {
                            self.bump(|s| s.frame_errors += 1);
                        }
                    }
                }
                r = self.cmd.recv_from(&mut cbuf) => {
                    if let Ok((n, _)) = r
                        && self.conn.handle_datagram(start.elapsed(), &cbuf[..n]).is_err()
                    {
                        self.bump(|s| s.frame_errors += 1);
                    }
                }
                _ = tokio::time::sleep(sleep) => {
                    self.conn.handle_timeout(start.elapsed());
                }
            }
            while let Some(t) = self.conn.poll_transmit() {
                if let Some(to) = device
                    && self.cmd.send_to(t.as_bytes(), to).await.is_err()
                {
                    self.bump(|s| s.send_errors += 1);
                }
            }
            while let Some(ev) = self.conn.poll_event() {
                self.on_event(ev);
            }
        }
    }

    fn bump(&self, f: impl FnOnce(&mut LinkStats)) {
        if let Ok(mut s) = self.stats.lock() {
            f(&mut s);
        }
    }

    fn on_event(&self, ev: Event) {
        let name = &self.name;
        match ev {
            Event::Discovered(info) => {
                tracing::info!(sensor = %name, code = info.code.as_str().unwrap_or("?"), "Livox device discovered")
            }
            Event::Connected => {
                tracing::info!(sensor = %name, "Livox handshake acknowledged");
                self.bump(|s| {
                    s.connects += 1;
                    s.connected = true;
                });
            }
            Event::SamplingStarted => self.bump(|s| s.sampling_started += 1),
            Event::Heartbeat(_) => self.bump(|s| s.heartbeat_acks += 1),
            Event::Disconnected(reason) => {
                tracing::warn!(sensor = %name, ?reason, "Livox device lost; reconnecting");
                self.bump(|s| {
                    s.disconnects += 1;
                    s.connected = matches!(self.conn.state(), State::Connected { .. });
                });
            }
            Event::AbnormalStatus(st) => {
                tracing::warn!(sensor = %name, status = st.0, "Livox abnormal status")
            }
            Event::CommandFailed { id, ret } => {
                tracing::warn!(sensor = %name, ?id, ?ret, "Livox command failed")
            }
            Event::CommandTimedOut { id } => {
                tracing::warn!(sensor = %name, ?id, "Livox command unanswered")
            }
            Event::Reply { .. } => {}
        }
    }
}
