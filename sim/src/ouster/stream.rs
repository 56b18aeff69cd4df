//! The OS1 firing schedule (revolutions, packets, loss) and the lazy packet stream that
//! ray-casts each column at its own firing time and encodes it with the driver.

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng, rngs::StdRng};
use twinfuse_ouster::{ColumnRepr, HeaderRepr, PixelRepr};

use super::{OusterSim, returns};
use crate::SimError;
use crate::scene::{Ray, Snapshot};
use crate::sensor::{SimPacket, World, mix_seed};
use crate::truth::{DroppedPacket, FrameTruth, SensorTruth};

/// Salts that keep the per-packet random streams independent.
const SALT_NOISE: u64 = 0x6e6f_6973_6500_0001;
const SALT_LINK: u64 = 0x6c69_6e6b_0000_0002;

/// One packet slot of the schedule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Slot {
    pub revolution: i64,
    pub packet: usize,
    /// Position among the run's packets, before loss.
    pub sequence: u64,
    pub first_column_s: f64,
    pub last_column_s: f64,
}

/// Packet slots whose columns all fire in `[0, duration_s)`, in firing order.
pub(crate) struct Schedule<'a> {
    sim: &'a OusterSim,
    duration_s: f64,
    revolution: i64,
    packet: usize,
    sequence: u64,
}

impl<'a> Schedule<'a> {
    pub fn new(sim: &'a OusterSim, duration_s: f64) -> Self {
        Self {
            sim,
            duration_s,
            revolution: 0,
            packet: 0,
            sequence: 0,
        }
    }
}

impl Iterator for Schedule<'_> {
    type Item = Slot;
    fn next(&mut self) -> Option<Slot> {
        let cpp = self.sim.format.columns_per_packet;
        loop {
            let first = (self.packet * cpp) as u16;
            let last = first + (cpp - 1) as u16;
            let t0 = self.sim.column_true_time(self.revolution, first);
            let t1 = self.sim.column_true_time(self.revolution, last);
            let slot = Slot {
                revolution: self.revolution,
                packet: self.packet,
                sequence: self.sequence,
                first_column_s: t0,
                last_column_s: t1,
            };
            if t1 >= self.duration_s {
                return None;
            }
            self.packet += 1;
            if self.packet == self.sim.packets_per_frame() {
                self.packet = 0;
                self.revolution += 1;
            }
            if t0 >= 0.0 {
                self.sequence += 1;
                return Some(slot);
            }
        }
    }
}

/// Link fate of a slot: dropped, or the network delay it travels with.
fn link(sim: &OusterSim, world: &World, seq: u64) -> Option<f64> {
    let mut rng = StdRng::seed_from_u64(mix_seed(world.seed ^ SALT_LINK, sim.config.prod_sn, seq));
    let lost: f64 = rng.random();
    let delay = world.network.delay_s(&mut rng);
    let dropped = lost < sim.config.loss.probability || sim.config.loss.drop.contains(&seq);
    (!dropped).then_some(delay)
}

pub(crate) fn truth(sim: &OusterSim, world: &World, duration_s: f64) -> SensorTruth {
    let mut frames: Vec<FrameTruth> = Vec::new();
    let mut dropped = Vec::new();
    let mut sent = 0u64;
    let cpp = sim.format.columns_per_packet;
    for slot in Schedule::new(sim, duration_s) {
        if frames
            .last()
            .is_none_or(|f| f.revolution != slot.revolution)
        {
            let t = sim.column_true_time(slot.revolution, 0);
            frames.push(FrameTruth {
                frame_id: sim.frame_id(slot.revolution),
                revolution: slot.revolution,
                true_start_s: t,
                sensor_start_ns: sim.sensor_timestamp_ns(t, world),
                packets_expected: sim.packets_per_frame() as u32,
                packets_sent: 0,
                vehicle_pose: world.trajectory.pose(t),
            });
        }
        if link(sim, world, slot.sequence).is_some() {
            sent += 1;
            if let Some(f) = frames.last_mut() {
                f.packets_sent += 1;
            }
        } else {
            dropped.push(DroppedPacket {
                sequence: slot.sequence,
                frame_id: sim.frame_id(slot.revolution),
                first_measurement_id: (slot.packet * cpp) as u16,
            });
        }
    }
    SensorTruth {
        name: sim.config.name.clone(),
        kind: "ouster".into(),
        vehicle_t_sensor: sim.config.mounting.matrix(),
        clock: sim.config.clock,
        motor_phase_deg: sim.config.motor_phase_deg,
        fps: sim.motor.fps,
        columns_per_frame: sim.columns() as u32,
        udp_port: sim.config.udp_port_lidar,
        source_ip: sim.config.source_ip,
        metadata_file: None,
        packets_sent: sent,
        frames,
        dropped_packets: dropped,
    }
}

/// Lazily generated packets of one OS1; memory is one packet's scratch buffers.
pub(crate) struct OusterStream<'a> {
    sim: &'a OusterSim,
    world: &'a World,
    index: usize,
    schedule: Schedule<'a>,
    snap: Snapshot,
    columns: Vec<ColumnRepr>,
    pixels: Vec<PixelRepr>,
    last_host_ns: i64,
    failed: bool,
}

impl<'a> OusterStream<'a> {
    pub fn new(sim: &'a OusterSim, world: &'a World, index: usize, duration_s: f64) -> Self {
        let cpp = sim.format.columns_per_packet;
        Self {
            sim,
            world,
            index,
            schedule: Schedule::new(sim, duration_s),
            snap: Snapshot::default(),
            columns: vec![ColumnRepr::default(); cpp],
            pixels: vec![PixelRepr::default(); cpp * sim.format.pixels_per_column],
            last_host_ns: i64::MIN,
            failed: false,
        }
    }

    /// Casts and fills the columns and pixels of one packet slot.
    fn measure(&mut self, slot: &Slot) {
        let sim = self.sim;
        let world = self.world;
        let h = sim.format.pixels_per_column;
        let cpp = sim.format.columns_per_packet;
        let model = &sim.config.returns;
        let n = sim.rays.range_offset_m;
        let t_max = (model.max_range_m - n).max(0.0);
        let mut rng = StdRng::seed_from_u64(mix_seed(
            world.seed ^ SALT_NOISE,
            sim.config.prod_sn,
            slot.sequence,
        ));
        for c in 0..cpp {
            let mid = (slot.packet * cpp + c) as u16;
            let t = sim.column_true_time(slot.revolution, mid);
            // The vehicle pose is evaluated at this column's own firing time: motion during
            // the sweep is real.
            let world_t_sensor = world.trajectory.pose(t).isometry() * sim.vehicle_t_sensor;
            let rot: Matrix3<f64> = world_t_sensor.rotation.to_rotation_matrix().into_inner();
            let tr: Vector3<f64> = world_t_sensor.translation.vector;
            world.scene.snapshot_into(t, &mut self.snap);
            self.columns[c] = ColumnRepr {
                timestamp_ns: sim.sensor_timestamp_ns(t, world),
                measurement_id: mid,
                valid: true,
            };
            for row in 0..h {
                let i = sim.rays.index(row, usize::from(mid));
                let ray = Ray::new(rot * sim.rays.origin[i] + tr, rot * sim.rays.dir[i]);
                let hit = world.scene.cast_in(&self.snap, &ray, t_max);
                let range = hit.map(|hit| hit.range_m + n);
                let refl = hit.map_or(0, |hit| hit.reflectivity);
                let v = returns::pixel(model, range, refl, &mut rng);
                self.pixels[c * h + row] = PixelRepr {
                    range_mm: v.range_mm,
                    reflectivity: v.reflectivity,
                    signal: v.signal,
                    near_ir: v.near_ir,
                    ..PixelRepr::default()
                };
            }
        }
    }
}

impl Iterator for OusterStream<'_> {
    type Item = Result<SimPacket, SimError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let (slot, delay) = loop {
            let slot = self.schedule.next()?;
            if let Some(delay) = link(self.sim, self.world, slot.sequence) {
                break (slot, delay);
            }
        };
        self.measure(&slot);
        let sim = self.sim;
        let header = HeaderRepr {
            frame_id: sim.frame_id(slot.revolution),
            init_id: sim.config.init_id,
            prod_sn: sim.config.prod_sn,
            ..HeaderRepr::default()
        };
        let mut payload = vec![0u8; sim.format.lidar_packet_size()];
        if let Err(e) = sim
            .format
            .emit_lidar(&header, &self.columns, &self.pixels, &mut payload)
        {
            self.failed = true;
            return Some(Err(SimError::Emit {
                sensor: sim.config.name.clone(),
                reason: e.to_string(),
            }));
        }
        // One sensor's datagrams are never reordered on a point-to-point link.
        let host = self
            .world
            .host_time_ns(slot.last_column_s + delay)
            .max(self.last_host_ns.saturating_add(1));
        self.last_host_ns = host;
        Some(Ok(SimPacket {
            true_time_s: slot.last_column_s,
            host_time_ns: host,
            sensor: self.index,
            port: sim.config.udp_port_lidar,
            frame_id: header.frame_id,
            first_measurement_id: (slot.packet * sim.format.columns_per_packet) as u16,
            payload,
        }))
    }
}
