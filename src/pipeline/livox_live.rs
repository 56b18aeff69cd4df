//! Live Livox: per configured device, the data (and IMU, when separate) sockets feeding the
//! loop's queues like any other stream, and the control session ([`LivoxControl`]) run on
//! the runtime. Ports set to 0 are bound to free ones and named in the handshake as bound.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use twinfuse_livox::{BroadcastCode, ConnectionConfig};

use crate::config::Config;
use crate::ingest::livox_control::{LinkStats, LivoxControl};
use crate::ingest::{UdpError, UdpReceiver, UdpStreamConfig};

use super::livox_source::LivoxPorts;

/// One device's bound sockets, before the runtime runs them.
pub struct LivoxBound {
    pub name: String,
    pub ports: LivoxPorts,
    pub receivers: Vec<UdpReceiver>,
    pub control: LivoxControl,
}

#[derive(Debug, thiserror::Error)]
pub enum LivoxLiveError {
    #[error(
        "sensor `{sensor}`: key sensor[{index}].livox.host_ip: live needs the host IP the device sends to"
    )]
    NoHostIp { sensor: String, index: usize },
    #[error(transparent)]
    Udp(#[from] UdpError),
    #[error("sensor `{sensor}`: control socket {addr}: {source}")]
    Control {
        sensor: String,
        addr: SocketAddr,
        source: std::io::Error,
    },
}

/// Binds every Livox device's sockets (inside the runtime).
pub fn bind_livox(cfg: &Config) -> Result<Vec<LivoxBound>, LivoxLiveError> {
    let any = IpAddr::V4(Ipv4Addr::UNSPECIFIED);
    let mut out = Vec::new();
    for (n, s, l) in cfg.livox_sensors() {
        let index = cfg.sensor_index(&s.name).unwrap_or(0);
        let host_ip = l.host_ip.ok_or_else(|| LivoxLiveError::NoHostIp {
            sensor: s.name.clone(),
            index,
        })?;
        let stream = |port: u16| UdpStreamConfig {
            bind: SocketAddr::new(any, port),
            multicast: None,
            rcvbuf_bytes: s.rcvbuf_bytes,
            allowed_sources: l.ip.map(IpAddr::V4).into_iter().collect(),
        };
        let data = UdpReceiver::bind(&stream(l.data_port_or_default(n)))?;
        let data_port = data.local_addr().port();
        let mut receivers = vec![data];
        let imu_want = l.imu_port_or_default(n);
        let imu_port = if l.imu_port.is_none() || imu_want == data_port {
            data_port
        } else {
            let imu = UdpReceiver::bind(&stream(imu_want))?;
            let p = imu.local_addr().port();
            receivers.push(imu);
            p
        };
        let mut cc = ConnectionConfig::new(host_ip, n);
        cc.data_port = data_port;
        cc.imu_port = imu_port;
        cc.broadcast_code = l.broadcast_code.as_deref().and_then(BroadcastCode::new);
        cc.heartbeat_period = Duration::from_millis(l.heartbeat_period_ms);
        cc.heartbeat_timeout = Duration::from_millis(l.heartbeat_timeout_ms);
        cc.backoff_initial = Duration::from_millis(l.reconnect_backoff_ms);
        let baddr = SocketAddr::new(any, l.broadcast_port);
        let caddr = SocketAddr::new(any, l.cmd_port_or_default(n));
        let control = LivoxControl::bind(&s.name, baddr, caddr, cc).map_err(|source| {
            LivoxLiveError::Control {
                sensor: s.name.clone(),
                addr: baddr,
                source,
            }
        })?;
        let bport = control.broadcast_addr().map(|a| a.port()).unwrap_or(0);
        let cport = control.cmd_addr().map(|a| a.port()).unwrap_or(0);
        out.push(LivoxBound {
            name: s.name.clone(),
            ports: LivoxPorts {
                data: data_port,
                imu: imu_port,
                cmd: cport,
                broadcast: bport,
            },
            receivers,
            control,
        });
    }
    Ok(out)
}

/// A running device session's counters, by sensor name.
pub type LinkHandles = Vec<(String, LivoxPorts, Arc<Mutex<LinkStats>>)>;
