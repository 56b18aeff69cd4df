//! One Livox device inside the processing loop: its data datagrams go through the sans-IO
//! decoder (points with per-point times, IMU), packet stamps through [`LivoxClock`], points
//! into period frames ([`FrameGatherer`]), IMU packets into stamped [`NavRecord`]s (see
//! [`LivoxSource::forward_imu`]); control frames seen in a capture are tallied.
//! Live control traffic (handshake, heartbeats) never reaches here: ingest owns it.

use std::collections::BTreeMap;
use std::net::{IpAddr, Ipv4Addr};
use std::sync::Arc;

use twinfuse_livox::connection::DEVICE_CMD_PORT;
use twinfuse_livox::{
    DecodeStats, Decoded, IntervalSource, Message, PointBuffer, PointDecoder, SensorTime,
};

use crate::batch::PointBatch;
use crate::config::{LivoxConfig, LivoxModel, SensorConfig};
use crate::ingest::{Datagram, DatagramOrigin};
use crate::nav::{ImuSample, NavData, NavRecord};
use crate::scan::SensorId;
use crate::time::Timestamp;

use super::livox_clock::LivoxClock;
use super::livox_frames::{FrameGatherer, FrameStats, PacketPoints};

/// Errors kept with their place per device; the rest are only counted.
const KEPT_ERRORS: usize = 20;
/// SOF of a control frame; a data packet starts with version 5.
const CONTROL_SOF: u8 = 0xAA;

/// Where one device's datagrams arrive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct LivoxPorts {
    pub data: u16,
    pub imu: u16,
    pub cmd: u16,
    pub broadcast: u16,
}

/// Which part of the device's traffic a datagram is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LivoxChannel {
    Data,
    Control,
}

/// A rejected datagram, with the place.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct LivoxErrorEntry {
    /// File and record, or the socket.
    pub origin: String,
    /// Byte offset inside the datagram.
    pub offset: usize,
    pub message: String,
}

/// Control frames seen (captures only).
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ControlTally {
    pub frames: u64,
    pub errors: u64,
    /// "cmd:Heartbeat", "ack:Handshake", "msg:Broadcast", "unknown:1/0x0b" -> count.
    pub messages: BTreeMap<String, u64>,
    /// Broadcast codes heard.
    pub broadcast_codes: Vec<String>,
}

/// Sums over every decoded return and IMU sample, so a decode can be checked in one look.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PointSums {
    /// Sums of the coordinates, mm (exact for cartesian types; spherical ones are converted).
    pub sum_x_mm: f64,
    pub sum_y_mm: f64,
    pub sum_z_mm: f64,
    pub sum_reflectivity: u64,
    /// Tag byte -> returns.
    pub tags: BTreeMap<u8, u64>,
    /// Status code -> packets.
    pub status_codes: BTreeMap<u32, u64>,
    pub first_stamp_ns: Option<u64>,
    pub last_stamp_ns: Option<u64>,
    pub imu_gyro_sum: [f64; 3],
    pub imu_acc_sum: [f64; 3],
}

/// What a Livox source reports at the end of a run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LivoxReport {
    pub name: String,
    pub model: &'static str,
    pub ports: LivoxPorts,
    pub ip: Option<Ipv4Addr>,
    pub datagrams: u64,
    #[serde(serialize_with = "ser_decode_stats")]
    pub decode: DecodeStats,
    pub sums: PointSums,
    /// Sample interval measured from packet stamps, ps.
    pub interval_estimate_ps: Option<u64>,
    /// Packets whose stamp could not be put on the common timebase (unknown timestamp type,
    /// free-running clock before its first pair).
    pub unplaced_packets: u64,
    /// IMU packets that became nav records (stamped on the common timebase).
    pub imu_records: u64,
    /// IMU packets whose stamp could not be placed (dropped; also in `unplaced_packets`).
    pub imu_unplaced: u64,
    pub frames: FrameStats,
    pub control: ControlTally,
    pub errors: Vec<LivoxErrorEntry>,
    pub clock: String,
    /// The clock model in the same form as an Ouster sensor's `clock` section.
    pub clock_model: super::inspect::ClockSection,
}

fn ser_decode_stats<S: serde::Serializer>(d: &DecodeStats, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeStruct;
    let e = &d.errors;
    let mut st = s.serialize_struct("DecodeStats", 16)?;
    st.serialize_field("packets", &d.packets)?;
    st.serialize_field("returns", &d.returns)?;
    st.serialize_field("empty_returns", &d.empty_returns)?;
    st.serialize_field("imu_samples", &d.imu_samples)?;
    st.serialize_field("by_data_type", &d.by_data_type)?;
    st.serialize_field("by_timestamp_type", &d.by_timestamp_type)?;
    st.serialize_field("unknown_timestamp_type", &d.unknown_timestamp_type)?;
    st.serialize_field("short_packets", &d.short_packets)?;
    st.serialize_field("truncated", &e.truncated)?;
    st.serialize_field("version_errors", &e.version)?;
    st.serialize_field("unknown_data_type", &e.unknown_data_type)?;
    st.serialize_field("partial_sample", &e.partial_sample)?;
    st.serialize_field("sample_count_errors", &e.sample_count)?;
    st.serialize_field("utc_timestamp_errors", &e.utc_timestamp)?;
    st.serialize_field("wrong_kind", &e.wrong_kind)?;
    st.serialize_field("errors_total", &e.total())?;
    st.end()
}

pub struct LivoxSource {
    pub id: SensorId,
    pub name: String,
    model: LivoxModel,
    ports: LivoxPorts,
    ip: Option<Ipv4Addr>,
    decoder: PointDecoder,
    points: PointBuffer,
    clock: LivoxClock,
    frames: FrameGatherer,
    /// Receive time of the newest data packet: a device quiet for a frame period has its
    /// frame in progress finished (host time, so a mis-set timescale cannot cut frames).
    last_rx: Option<Timestamp>,
    datagrams: u64,
    unplaced: u64,
    /// `Some` once [`Self::forward_imu`] was called: the stamped IMU records not yet taken.
    imu_out: Option<Vec<NavRecord>>,
    device: Arc<str>,
    imu_records: u64,
    imu_unplaced: u64,
    sums: PointSums,
    control: ControlTally,
    errors: Vec<LivoxErrorEntry>,
}

impl LivoxSource {
    /// `n` is the 1-based number of the device among the config's Livox sensors.
    pub fn new(
        id: SensorId,
        s: &SensorConfig,
        l: &LivoxConfig,
        n: u16,
        host_sigma_ns: i64,
    ) -> Self {
        let ports = LivoxPorts {
            data: l.data_port_or_default(n),
            imu: l.imu_port_or_default(n),
            cmd: l.cmd_port_or_default(n),
            broadcast: l.broadcast_port,
        };
        Self::with_ports(id, s, l, ports, host_sigma_ns)
    }

    /// As [`Self::new`] with the ports actually bound (live, port 0 in config).
    pub fn with_ports(
        id: SensorId,
        s: &SensorConfig,
        l: &LivoxConfig,
        ports: LivoxPorts,
        host_sigma_ns: i64,
    ) -> Self {
        let utc = s.ptp_timescale == crate::config::PtpTimescale::Utc;
        Self {
            id,
            name: s.name.clone(),
            model: l.model,
            ports,
            ip: l.ip,
            decoder: PointDecoder::new(l.model.device_type(), IntervalSource::Estimated),
            // One packet's returns at most (triple return: 30 x 3); reused for every packet.
            points: PointBuffer::with_capacity(128),
            clock: LivoxClock::new(utc, host_sigma_ns),
            frames: FrameGatherer::new(id, l.frame_period_ns(), &s.extrinsic.vehicle_t_sensor()),
            last_rx: None,
            datagrams: 0,
            unplaced: 0,
            imu_out: None,
            device: s.name.as_str().into(),
            imu_records: 0,
            imu_unplaced: 0,
            sums: PointSums::default(),
            control: ControlTally::default(),
            errors: Vec::new(),
        }
    }

    /// From now on, IMU records are kept for [`Self::take_imu_records`] (whoever calls this
    /// must drain them); without it they are only counted.
    pub fn forward_imu(&mut self) {
        self.imu_out.get_or_insert_with(Vec::new);
    }

    /// The IMU records stamped since the last call, oldest first.
    pub fn take_imu_records(&mut self) -> std::vec::Drain<'_, NavRecord> {
        self.imu_out.get_or_insert_with(Vec::new).drain(..)
    }

    pub fn ports(&self) -> LivoxPorts {
        self.ports
    }

    pub fn decode_stats(&self) -> &DecodeStats {
        self.decoder.stats()
    }

    pub fn frame_stats(&self) -> FrameStats {
        self.frames.stats()
    }

    /// Whether `d` is this device's, and which part of its traffic.
    pub fn claims(&self, d: &Datagram) -> Option<LivoxChannel> {
        let port = d.dst.port();
        let from_device = self.ip.is_none_or(|ip| d.src.ip() == IpAddr::V4(ip));
        let to_device = self.ip.is_none_or(|ip| d.dst.ip() == IpAddr::V4(ip));
        let control = d.payload.first() == Some(&CONTROL_SOF);
        if control {
            let ours = (from_device && (port == self.ports.broadcast || port == self.ports.cmd))
                || (to_device && port == DEVICE_CMD_PORT);
            return ours.then_some(LivoxChannel::Control);
        }
        (from_device && port != 0 && (port == self.ports.data || port == self.ports.imu))
            .then_some(LivoxChannel::Data)
    }

    /// One datagram this source claimed. Errors are counted and the first ones kept with
    /// their origin; nothing decoded before is affected.
    pub fn handle(&mut self, channel: LivoxChannel, d: &Datagram, origin: &DatagramOrigin) {
        self.datagrams += 1;
        match channel {
            LivoxChannel::Control => self.on_control(&d.payload, origin),
            LivoxChannel::Data => self.on_data(&d.payload, d.host_rx, origin),
        }
    }

    fn keep_error(&mut self, origin: &DatagramOrigin, offset: usize, message: String) {
        if self.errors.len() < KEPT_ERRORS {
            tracing::warn!(sensor = %self.name, %origin, offset, "{message}");
            self.errors.push(LivoxErrorEntry {
                origin: origin.to_string(),
                offset,
                message,
            });
        }
    }

    fn on_control(&mut self, bytes: &[u8], origin: &DatagramOrigin) {
        self.control.frames += 1;
        match Message::parse_bytes(bytes) {
            Ok((_, msg)) => {
                if let Message::Push(twinfuse_livox::Push::Broadcast(info)) = &msg {
                    let code = info.code.as_str().unwrap_or("?").to_owned();
                    if !self.control.broadcast_codes.contains(&code) {
                        self.control.broadcast_codes.push(code);
                    }
                }
                *self.control.messages.entry(message_name(&msg)).or_default() += 1;
            }
            Err(e) => {
                self.control.errors += 1;
                self.keep_error(origin, e.offset(), e.to_string());
            }
        }
    }

    fn on_data(&mut self, bytes: &[u8], host_rx: Timestamp, origin: &DatagramOrigin) {
        self.last_rx = Some(host_rx);
        self.points.clear();
        let decoded = match self.decoder.decode(bytes, &mut self.points) {
            Ok(d) => d,
            Err(e) => {
                self.keep_error(origin, e.offset(), format!("data packet rejected: {e}"));
                return;
            }
        };
        let (header, time) = match &decoded {
            Decoded::Points(p) => (p.header, p.time),
            Decoded::Imu { header, time, .. } => (*header, *time),
        };
        *self.sums.status_codes.entry(header.status.0).or_default() += 1;
        self.sums.first_stamp_ns.get_or_insert(time.ns);
        self.sums.last_stamp_ns = Some(time.ns);
        match decoded {
            Decoded::Imu { sample, .. } => {
                for k in 0..3 {
                    self.sums.imu_gyro_sum[k] += f64::from(sample.gyro_rad_s[k]);
                    self.sums.imu_acc_sum[k] += f64::from(sample.accel_g[k]);
                }
                self.on_imu(time, &sample, host_rx);
            }
            Decoded::Points(p) => {
                let range = p.first..p.first + p.returns;
                self.sum_points(range.clone());
                let last_ns = p
                    .returns
                    .checked_sub(1)
                    .and_then(|k| self.points.time_ns(p.first + k))
                    .unwrap_or(time.ns);
                self.clock.observe(time.clock, last_ns, host_rx);
                let Some(stamp) = self.clock.map(time, host_rx) else {
                    self.unplaced += 1;
                    return;
                };
                self.frames.push(&PacketPoints {
                    buf: &self.points,
                    range,
                    packet_sensor_ns: time.ns,
                    packet_stamp: stamp,
                });
            }
        }
    }

    /// The sample on the common timebase as a nav IMU record (device frame, SI units). IMU
    /// stamps are mapped but do not feed the clock: point packets do, 48x as often.
    fn on_imu(&mut self, time: SensorTime, sample: &twinfuse_livox::ImuSample, host_rx: Timestamp) {
        let Some(stamp) = self.clock.map(time, host_rx) else {
            self.unplaced += 1;
            self.imu_unplaced += 1;
            return;
        };
        self.imu_records += 1;
        if let Some(out) = &mut self.imu_out {
            out.push(NavRecord {
                device: self.device.clone(),
                stamp,
                data: NavData::Imu(ImuSample {
                    acc_mps2: Some(sample.accel_m_s2().map(f64::from)),
                    gyro_radps: Some(sample.gyro_rad_s.map(f64::from)),
                    free_acc_mps2: None,
                    packet_counter: None,
                }),
            });
        }
    }

    fn sum_points(&mut self, range: core::ops::Range<usize>) {
        let b = &self.points;
        let s = &mut self.sums;
        for i in range {
            s.sum_x_mm += f64::from(b.x_mm[i]);
            s.sum_y_mm += f64::from(b.y_mm[i]);
            s.sum_z_mm += f64::from(b.z_mm[i]);
            s.sum_reflectivity += u64::from(b.reflectivity[i]);
            *s.tags.entry(b.tag[i]).or_default() += 1;
        }
    }

    /// At a tick of the loop clock (host time): a device quiet for longer than a frame
    /// period delivers its frame in progress.
    pub fn expire(&mut self, now: Timestamp) {
        if self
            .last_rx
            .is_some_and(|rx| now.diff_ns(rx) > self.frames.period_ns())
        {
            self.frames.flush();
        }
    }

    /// A GNSS label of a PPS edge (u-blox TIM-TP), for type-4 (PPS) stamps.
    pub fn pulse_label(&mut self, label: crate::time::PulseLabel) {
        self.clock.pulse_label(label);
    }

    pub fn pop_batch(&mut self) -> Option<PointBatch> {
        self.frames.pop()
    }

    pub fn flush(&mut self) {
        self.frames.flush();
    }

    pub fn report(&self) -> LivoxReport {
        LivoxReport {
            name: self.name.clone(),
            model: self.model.as_str(),
            ports: self.ports,
            ip: self.ip,
            datagrams: self.datagrams,
            decode: *self.decoder.stats(),
            sums: self.sums.clone(),
            interval_estimate_ps: self.decoder.estimated_interval_ps(),
            unplaced_packets: self.unplaced,
            imu_records: self.imu_records,
            imu_unplaced: self.imu_unplaced,
            frames: self.frames.stats(),
            control: self.control.clone(),
            errors: self.errors.clone(),
            clock: self.clock.describe().to_owned(),
            clock_model: self.clock.section(),
        }
    }
}

fn message_name(m: &Message) -> String {
    match m {
        Message::Request(r) => format!("cmd:{:?}", r.id()),
        Message::Reply(r) => format!("ack:{:?}", r.id()),
        Message::Push(p) => format!("msg:{:?}", p.id()),
        Message::Unknown {
            cmd_type,
            cmd_set,
            cmd_id,
        } => format!("unknown:{cmd_type:?}:{cmd_set}/{cmd_id:#04x}"),
    }
}
