//! Routes a datagram to the sensor and channel (lidar or IMU) it belongs to: by
//! destination port and source address, and where several sensors share both (a switch
//! that hides sources, a capture of two sensors on one port), by the serial in the header.

use std::net::IpAddr;

use twinfuse_ouster::{PacketFormat, identify};

use crate::ingest::Datagram;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    Lidar,
    Imu,
}

/// One sensor's addresses as the router sees them.
#[derive(Clone, Debug)]
pub struct RouteEntry {
    pub lidar_port: u16,
    pub imu_port: u16,
    pub source: Option<IpAddr>,
    pub prod_sn: u64,
    pub lidar_size: usize,
    pub format: PacketFormat,
}

#[derive(Clone, Debug, Default)]
pub struct Router {
    entries: Vec<RouteEntry>,
    /// Source addresses whose lidar packets carried a sensor's serial: legacy IMU packets
    /// carry none, so on a shared port they follow their sensor's address.
    learned: Vec<(IpAddr, usize)>,
}

impl Router {
    pub fn new(entries: Vec<RouteEntry>) -> Self {
        Self {
            entries,
            learned: Vec::new(),
        }
    }

    pub fn entries(&self) -> &[RouteEntry] {
        &self.entries
    }

    /// The sensor index and channel, or `None` for a datagram no sensor claims.
    pub fn route(&mut self, d: &Datagram) -> Option<(usize, Channel)> {
        let port = d.dst.port();
        let ip = d.src.ip();
        let mut lidar = None;
        let mut imu = None;
        let mut lidar_candidates = 0;
        for (i, e) in self.entries.iter().enumerate() {
            if e.source.is_some_and(|s| s != ip) {
                continue;
            }
            // A port of 0 means the stream is off (metadata `udp_port_*` = 0).
            if e.lidar_port == port && port != 0 && d.payload.len() == e.lidar_size {
                lidar_candidates += 1;
                lidar.get_or_insert(i);
                if lidar_candidates > 1 {
                    return self.by_serial(d, port);
                }
            } else if e.imu_port == port && port != 0 && imu.is_none() {
                imu = Some(self.learned_owner(ip, port).unwrap_or(i));
            }
        }
        // A wrong-sized datagram on a lidar port still belongs to that sensor: its decoder
        // reports the size error with the sensor's name.
        if lidar.is_none() && imu.is_none() {
            lidar = self.entries.iter().position(|e| {
                e.lidar_port == port && port != 0 && e.source.is_none_or(|s| s == ip)
            });
        }
        lidar
            .map(|i| (i, Channel::Lidar))
            .or(imu.map(|i| (i, Channel::Imu)))
    }

    fn by_serial(&mut self, d: &Datagram, port: u16) -> Option<(usize, Channel)> {
        let ip = d.src.ip();
        let i = self.entries.iter().position(|e| {
            e.lidar_port == port
                && e.source.is_none_or(|s| s == ip)
                && d.payload.len() == e.lidar_size
                && identify(&d.payload, &e.format).is_some_and(|id| id.prod_sn == e.prod_sn)
        });
        // Legacy packets have no serial: the first candidate by size, unless learned.
        let i = i.or_else(|| self.learned_owner(ip, port)).or_else(|| {
            self.entries.iter().position(|e| {
                e.lidar_port == port
                    && e.source.is_none_or(|s| s == ip)
                    && d.payload.len() == e.lidar_size
            })
        })?;
        if !self.learned.iter().any(|&(a, _)| a == ip) {
            self.learned.push((ip, i));
        }
        Some((i, Channel::Lidar))
    }

    fn learned_owner(&self, ip: IpAddr, port: u16) -> Option<usize> {
        self.learned
            .iter()
            .find(|&&(a, i)| a == ip && self.entries[i].imu_port == port)
            .map(|&(_, i)| i)
    }
}
