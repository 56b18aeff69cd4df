//! Live UDP: a socket configured with socket2 (SO_REUSEADDR, a large SO_RCVBUF, multicast),
//! kernel receive timestamps (SO_TIMESTAMPNS via recvmsg control messages) and tokio for
//! readiness. The receive loop is a short loop that hands datagrams to a sink.

use std::convert::Infallible;
use std::io;
use std::mem::size_of;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::os::fd::{AsRawFd, RawFd};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use socket2::{Domain, Protocol, SockAddr, Socket, Type};
use tokio::io::Interest;

use super::sink::DatagramSink;
use super::{Datagram, DatagramOrigin};
use crate::time::Timestamp;

/// Large enough for any UDP payload over IPv4 or IPv6 (without jumbograms).
const RECV_BUFFER: usize = 65_536;

/// How one live stream's socket is set up.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UdpStreamConfig {
    /// Local address; port 0 picks a free one (tests).
    pub bind: SocketAddr,
    /// IPv4 group to join on the default interface; bind 0.0.0.0:port to receive it.
    pub multicast: Option<Ipv4Addr>,
    /// Requested kernel receive buffer: a 1280 packet/s lidar stalls no datagram for ~1 s
    /// of a busy consumer at 8 MiB.
    pub rcvbuf_bytes: usize,
    /// Sources accepted; empty = any.
    pub allowed_sources: Vec<IpAddr>,
}

impl UdpStreamConfig {
    pub const DEFAULT_RCVBUF: usize = 8 << 20;

    pub fn new(bind: SocketAddr) -> Self {
        Self {
            bind,
            multicast: None,
            rcvbuf_bytes: Self::DEFAULT_RCVBUF,
            allowed_sources: Vec::new(),
        }
    }
}

/// Counters of one receiver, shared with whoever reports them.
#[derive(Debug, Default)]
pub struct UdpStats {
    /// Datagrams taken from the socket (including those then dropped).
    pub received: AtomicU64,
    pub bytes: AtomicU64,
    pub dropped_unknown_source: AtomicU64,
    /// Datagrams stamped with the host clock because no kernel timestamp came with them.
    pub no_kernel_timestamp: AtomicU64,
    /// Datagrams larger than the receive buffer (dropped).
    pub truncated: AtomicU64,
    /// Transient receive errors (ICMP errors reported on the socket), skipped.
    pub recv_errors: AtomicU64,
}

/// A copy of [`UdpStats`] at one moment.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UdpCounters {
    pub received: u64,
    pub bytes: u64,
    pub dropped_unknown_source: u64,
    pub no_kernel_timestamp: u64,
    pub truncated: u64,
    pub recv_errors: u64,
}

impl UdpStats {
    pub fn snapshot(&self) -> UdpCounters {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        UdpCounters {
            received: get(&self.received),
            bytes: get(&self.bytes),
            dropped_unknown_source: get(&self.dropped_unknown_source),
            no_kernel_timestamp: get(&self.no_kernel_timestamp),
            truncated: get(&self.truncated),
            recv_errors: get(&self.recv_errors),
        }
    }
}

fn bump(c: &AtomicU64, n: u64) {
    c.fetch_add(n, Ordering::Relaxed);
}

#[derive(Debug, thiserror::Error)]
pub enum UdpError {
    #[error("UDP {bind}: {what}: {source}")]
    Setup {
        bind: SocketAddr,
        what: &'static str,
        source: io::Error,
    },
    #[error("UDP {bind}: a receiver must be created inside a tokio runtime")]
    NoRuntime { bind: SocketAddr },
    #[error("UDP {local}: receive failed: {source}")]
    Recv {
        local: SocketAddr,
        source: io::Error,
    },
}

/// One bound socket and its counters.
pub struct UdpReceiver {
    socket: tokio::net::UdpSocket,
    local: SocketAddr,
    allowed: Vec<IpAddr>,
    rcvbuf: usize,
    stats: Arc<UdpStats>,
    buf: Box<[u8]>,
}

impl UdpReceiver {
    /// Binds and configures the socket; call from within a tokio runtime.
    pub fn bind(cfg: &UdpStreamConfig) -> Result<Self, UdpError> {
        let bind = cfg.bind;
        let setup = |what| move |source| UdpError::Setup { bind, what, source };
        if tokio::runtime::Handle::try_current().is_err() {
            return Err(UdpError::NoRuntime { bind });
        }
        let socket = Socket::new(Domain::for_address(bind), Type::DGRAM, Some(Protocol::UDP))
            .map_err(setup("socket"))?;
        socket
            .set_reuse_address(true)
            .map_err(setup("SO_REUSEADDR"))?;
        let rcvbuf = set_receive_buffer(&socket, cfg.rcvbuf_bytes).map_err(setup("SO_RCVBUF"))?;
        if let Err(e) = set_int_option(socket.as_raw_fd(), libc::SO_TIMESTAMPNS, 1) {
            tracing::warn!(%bind, error = %e, "no kernel receive timestamps; using the host clock");
        }
        socket.bind(&bind.into()).map_err(setup("bind"))?;
        if let Some(group) = cfg.multicast {
            socket
                .join_multicast_v4(&group, &Ipv4Addr::UNSPECIFIED)
                .map_err(setup("IP_ADD_MEMBERSHIP"))?;
        }
        socket.set_nonblocking(true).map_err(setup("O_NONBLOCK"))?;
        let std_socket: std::net::UdpSocket = socket.into();
        let local = std_socket.local_addr().map_err(setup("getsockname"))?;
        let socket = tokio::net::UdpSocket::from_std(std_socket).map_err(setup("register"))?;
        Ok(Self {
            socket,
            local,
            allowed: cfg
                .allowed_sources
                .iter()
                .map(|ip| ip.to_canonical())
                .collect(),
            rcvbuf,
            stats: Arc::new(UdpStats::default()),
            buf: vec![0; RECV_BUFFER].into_boxed_slice(),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// What this receiver's datagrams name as their origin.
    pub fn origin(&self) -> DatagramOrigin {
        DatagramOrigin::Live { local: self.local }
    }

    /// Receive buffer the kernel granted, as it reports it (Linux doubles the request to
    /// cover its bookkeeping).
    pub fn rcvbuf_bytes(&self) -> usize {
        self.rcvbuf
    }

    pub fn stats(&self) -> Arc<UdpStats> {
        self.stats.clone()
    }

    /// The next datagram from an allowed source. `dst` is the socket's local address.
    pub async fn recv(&mut self) -> Result<Datagram, UdpError> {
        loop {
            let (socket, buf) = (&self.socket, &mut self.buf);
            let fd = socket.as_raw_fd();
            let meta = match socket
                .async_io(Interest::READABLE, || recv_timestamped(fd, buf))
                .await
            {
                Ok(meta) => meta,
                Err(e) if is_transient(&e) => {
                    bump(&self.stats.recv_errors, 1);
                    continue;
                }
                Err(source) => {
                    let local = self.local;
                    return Err(UdpError::Recv { local, source });
                }
            };
            bump(&self.stats.received, 1);
            bump(&self.stats.bytes, meta.len as u64);
            if meta.truncated {
                bump(&self.stats.truncated, 1);
                continue;
            }
            let src_ip = meta.src.ip().to_canonical();
            if !self.allowed.is_empty() && !self.allowed.contains(&src_ip) {
                bump(&self.stats.dropped_unknown_source, 1);
                continue;
            }
            let rx_ns = match meta.kernel_ns {
                Some(ns) => ns,
                None => {
                    bump(&self.stats.no_kernel_timestamp, 1);
                    host_now_ns()
                }
            };
            return Ok(Datagram {
                src: SocketAddr::new(src_ip, meta.src.port()),
                dst: self.local,
                host_rx: Timestamp::from_unix_utc_ns(rx_ns),
                payload: self.buf[..meta.len].to_vec(),
            });
        }
    }

    /// Receives until a receive error, handing every datagram to `sink`.
    pub async fn run(mut self, mut sink: impl DatagramSink) -> Result<Infallible, UdpError> {
        loop {
            let datagram = self.recv().await?;
            sink.deliver(datagram);
        }
    }
}

/// Errors the kernel reports on a UDP socket for earlier traffic (ICMP), not for this one.
fn is_transient(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::Interrupted
            | io::ErrorKind::ConnectionRefused
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::HostUnreachable
            | io::ErrorKind::NetworkUnreachable
    )
}

fn host_now_ns() -> i64 {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)
}

/// Tries SO_RCVBUFFORCE (needs CAP_NET_ADMIN, e.g. root; may exceed net.core.rmem_max),
/// else SO_RCVBUF (capped at rmem_max); returns what the kernel reports and warns if short.
fn set_receive_buffer(socket: &Socket, want: usize) -> io::Result<usize> {
    let want_int = i32::try_from(want).unwrap_or(i32::MAX);
    if set_int_option(socket.as_raw_fd(), libc::SO_RCVBUFFORCE, want_int).is_err() {
        socket.set_recv_buffer_size(want)?;
    }
    let actual = socket.recv_buffer_size()?;
    if actual < want {
        tracing::warn!(
            requested = want,
            actual,
            "UDP receive buffer smaller than requested; raise net.core.rmem_max \
             or grant CAP_NET_ADMIN, or datagrams will be lost under load"
        );
    }
    Ok(actual)
}

fn set_int_option(fd: RawFd, name: libc::c_int, value: libc::c_int) -> io::Result<()> {
    // SAFETY: `fd` is an open socket owned by the caller; the option value is a c_int that
    // lives for the duration of the call and its size is passed exactly.
    let rc = unsafe {
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            name,
            (&value as *const libc::c_int).cast(),
            size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// What one recvmsg returned besides the bytes.
struct RecvMeta {
    len: usize,
    src: SocketAddr,
    truncated: bool,
    kernel_ns: Option<i64>,
}

/// Control-message space: one SCM_TIMESTAMPNS (a timespec) needs CMSG_SPACE(16) = 32 bytes
/// on 64-bit Linux; 128 leaves room for others. u64 elements give cmsghdr its alignment.
type ControlBuf = [u64; 16];

/// One non-blocking recvmsg into `buf` with the kernel receive time (SO_TIMESTAMPNS).
fn recv_timestamped(fd: RawFd, buf: &mut [u8]) -> io::Result<RecvMeta> {
    let mut control: ControlBuf = [0; 16];
    let mut iov = libc::iovec {
        iov_base: buf.as_mut_ptr().cast(),
        iov_len: buf.len(),
    };
    // SAFETY: `try_init` hands us zeroed sockaddr storage and its length; recvmsg writes at
    // most `msg_namelen` bytes there and we return the length it reports. The iovec points
    // at `buf` (valid for `buf.len()` bytes, exclusively borrowed) and the control pointer
    // at `control` (valid for its size); both outlive the call. A zeroed msghdr is valid
    // (null pointers, zero lengths) and also covers libc-specific padding fields.
    let ((len, flags, control_len), addr) = unsafe {
        SockAddr::try_init(|storage, addr_len| {
            let mut msg: libc::msghdr = std::mem::zeroed();
            msg.msg_name = storage.cast();
            msg.msg_namelen = *addr_len;
            msg.msg_iov = &mut iov;
            msg.msg_iovlen = 1;
            msg.msg_control = control.as_mut_ptr().cast();
            msg.msg_controllen = size_of::<ControlBuf>() as _;
            let n = libc::recvmsg(fd, &mut msg, 0);
            if n < 0 {
                return Err(io::Error::last_os_error());
            }
            *addr_len = msg.msg_namelen;
            Ok((n as usize, msg.msg_flags, msg.msg_controllen as usize))
        })?
    };
    let src = addr
        .as_socket()
        .ok_or_else(|| io::Error::other("recvmsg returned a non-IP source address"))?;
    Ok(RecvMeta {
        len,
        src,
        truncated: flags & libc::MSG_TRUNC != 0,
        kernel_ns: kernel_timestamp(&mut control, control_len.min(size_of::<ControlBuf>())),
    })
}

/// The SCM_TIMESTAMPNS time (UTC ns) among the first `len` bytes of control messages.
// timespec fields are i64 on 64-bit targets but i32 on some 32-bit ones.
#[allow(clippy::useless_conversion)]
fn kernel_timestamp(control: &mut ControlBuf, len: usize) -> Option<i64> {
    // SAFETY: the msghdr only describes `control` (pointer and the length the kernel
    // filled, clamped to its size) so that the CMSG_* helpers can walk it; they never step
    // past msg_control + msg_controllen. A header is used only when its cmsg_len covers a
    // whole timespec, and the timespec is read unaligned because CMSG_DATA need not be
    // aligned for it.
    unsafe {
        let mut msg: libc::msghdr = std::mem::zeroed();
        msg.msg_control = control.as_mut_ptr().cast();
        msg.msg_controllen = len as _;
        let mut cmsg = libc::CMSG_FIRSTHDR(&msg);
        while !cmsg.is_null() {
            let hdr = &*cmsg;
            let need = libc::CMSG_LEN(size_of::<libc::timespec>() as u32) as usize;
            if hdr.cmsg_level == libc::SOL_SOCKET
                && hdr.cmsg_type == libc::SCM_TIMESTAMPNS
                && hdr.cmsg_len as usize >= need
            {
                let ts: libc::timespec =
                    std::ptr::read_unaligned(libc::CMSG_DATA(cmsg).cast::<libc::timespec>());
                return i64::from(ts.tv_sec)
                    .checked_mul(1_000_000_000)?
                    .checked_add(i64::from(ts.tv_nsec));
            }
            cmsg = libc::CMSG_NXTHDR(&msg, cmsg);
        }
    }
    None
}
