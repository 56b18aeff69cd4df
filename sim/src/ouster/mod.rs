//! Simulated Ouster OS1: configuration, metadata (via `twinfuse_ouster::SensorInfo`),
//! firing schedule, per-pixel ray truth, and the packet stream (`stream`).

mod beams;
mod returns;
mod stream;

pub use beams::{BeamTable, PixelRays};
pub use returns::{PixelValues, ReturnModel};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use twinfuse_ouster::{LidarMode, LidarProfile, PacketFormat, SensorInfo, TimestampMode};

use crate::SimError;
use crate::clock::{ClockMode, ClockModel, Motor};
use crate::scene::Hit;
use crate::sensor::{SensorModel, SimPacket, World};
use crate::truth::SensorTruth;

/// Rigid mounting `vehicle_T_sensor`: translation in metres, then roll-pitch-yaw in
/// degrees applied as R = Rz(yaw) * Ry(pitch) * Rx(roll).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mounting {
    pub xyz_m: [f64; 3],
    pub rpy_deg: [f64; 3],
}

impl Mounting {
    pub fn isometry(&self) -> Isometry3<f64> {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        Isometry3::from_parts(
            Translation3::new(self.xyz_m[0], self.xyz_m[1], self.xyz_m[2]),
            UnitQuaternion::from_euler_angles(r, p, y),
        )
    }

    /// Row-major 4x4.
    pub fn matrix(&self) -> [[f64; 4]; 4] {
        let m = self.isometry().to_homogeneous();
        std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
    }
}

/// Packets the simulation withholds, for loss tests.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PacketLoss {
    /// Independent per-packet drop probability.
    #[serde(default)]
    pub probability: f64,
    /// Sequence numbers (0 = first packet of the run) that are always dropped.
    #[serde(default)]
    pub drop: Vec<u64>,
}

/// One simulated OS1 (any beam count; the demo uses 32).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OusterConfig {
    pub name: String,
    pub prod_line: String,
    pub prod_sn: u64,
    /// `initialization_id` (24 bits).
    pub init_id: u32,
    pub beams: usize,
    /// Added to every nominal altitude; half a beam spacing interleaves two units.
    pub altitude_offset_deg: f64,
    /// Calibration scatter amplitude [altitude, azimuth] in degrees, seeded by `prod_sn`.
    pub beam_scatter_deg: [f64; 2],
    /// `<columns>x<fps>`: 512x10, 512x20, 1024x10, 1024x20, 2048x10.
    pub lidar_mode: String,
    /// `udp_profile_lidar`, e.g. LEGACY or RNG19_RFL8_SIG16_NIR16.
    pub profile: String,
    /// Firmware `build_rev`; decides the footer (CRC-64 from v2.5).
    pub fw_rev: String,
    pub mounting: Mounting,
    pub clock: ClockModel,
    /// Encoder angle at true time 0.
    pub motor_phase_deg: f64,
    /// frame_id of the revolution in progress at true time 0 (wraps at 65536).
    pub frame_id_start: u32,
    pub udp_port_lidar: u16,
    pub udp_port_imu: u16,
    /// Source address when written to a capture (the sensor's own IP).
    pub source_ip: [u8; 4],
    /// Destination address in captures and metadata (`udp_dest`).
    pub dest_ip: [u8; 4],
    pub returns: ReturnModel,
    #[serde(default)]
    pub loss: PacketLoss,
}

const MODES: [(u32, u32); 5] = [(512, 10), (512, 20), (1024, 10), (1024, 20), (2048, 10)];

/// Rev7 OS1 `lidar_to_sensor_transform` (mm): lidar frame turned 180 deg about z.
const LIDAR_TO_SENSOR: [f64; 16] = [
    -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 38.195, 0.0, 0.0, 0.0, 1.0,
];

/// What one pixel's ray meets at a given true time, noise-free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayTruth {
    /// Beam origin in the vehicle frame (fixed: it rotates with the encoder only).
    pub origin_vehicle: Vector3<f64>,
    pub dir_vehicle: Vector3<f64>,
    /// Ouster range (n + distance from the beam origin), metres; `None` = no return
    /// (nothing hit, or outside the model's min/max range).
    pub range_m: Option<f64>,
    pub hit: Option<Hit>,
    /// Hit point in the vehicle frame at that instant.
    pub point_vehicle: Option<Vector3<f64>>,
}

/// A configured OS1, ready to stream.
#[derive(Clone, Debug)]
pub struct OusterSim {
    config: OusterConfig,
    info: SensorInfo,
    format: PacketFormat,
    rays: PixelRays,
    vehicle_t_sensor: Isometry3<f64>,
    motor: Motor,
}

impl OusterSim {
    pub fn new(config: OusterConfig) -> Result<Self, SimError> {
        let bad = |key: &str, reason: String| SimError::Config {
            key: format!("sensors.{}.{key}", config.name),
            reason,
        };
        let mode = LidarMode::parse(&config.lidar_mode)
            .filter(|m| MODES.contains(&(m.columns, m.fps)))
            .ok_or_else(|| {
                bad(
                    "lidar_mode",
                    format!("unsupported mode {:?}", config.lidar_mode),
                )
            })?;
        let profile = LidarProfile::from_name(&config.profile)
            .ok_or_else(|| bad("profile", format!("unknown profile {:?}", config.profile)))?;
        if config.beams == 0 || config.beams > 128 {
            return Err(bad("beams", format!("{} beams", config.beams)));
        }
        let table = BeamTable::os1(
            config.beams,
            config.altitude_offset_deg,
            config.beam_scatter_deg,
            config.prod_sn,
        );
        let shifts = twinfuse_ouster::metadata::shifts_for_azimuths(
            &table.nominal_azimuth_deg,
            mode.columns as usize,
        );
        let ts_mode = match config.clock.mode {
            ClockMode::InternalOsc => TimestampMode::TimeFromInternalOsc,
            ClockMode::Ptp1588 => TimestampMode::TimeFromPtp1588,
        };
        let mut info = SensorInfo::os1(config.beams, mode, profile)
            .beam_angles(table.altitude_deg.clone(), table.azimuth_deg.clone())
            .pixel_shift_by_row(shifts)
            .prod_line(config.prod_line.clone())
            .prod_sn(config.prod_sn)
            .init_id(config.init_id)
            .fw_rev(config.fw_rev.clone())
            .timestamp_mode(ts_mode)
            .ports(config.udp_port_lidar, config.udp_port_imu)
            .lidar_to_sensor_transform(LIDAR_TO_SENSOR)
            .build()
            .map_err(|e| bad("metadata", e.to_string()))?;
        let [a, b, c, d] = config.dest_ip;
        info.udp_dest = format!("{a}.{b}.{c}.{d}");
        let format = PacketFormat::new(&info).map_err(|e| bad("profile", e.to_string()))?;
        if !(0.0..1.0).contains(&config.loss.probability) {
            return Err(bad(
                "loss.probability",
                format!("{} not in [0, 1)", config.loss.probability),
            ));
        }
        let rays = PixelRays::new(&info);
        let motor = Motor {
            fps: f64::from(mode.fps),
            phase_deg: config.motor_phase_deg,
            rate: config.clock.rate(),
        };
        Ok(Self {
            vehicle_t_sensor: config.mounting.isometry(),
            config,
            info,
            format,
            rays,
            motor,
        })
    }

    pub fn config(&self) -> &OusterConfig {
        &self.config
    }
    pub fn info(&self) -> &SensorInfo {
        &self.info
    }
    pub fn format(&self) -> &PacketFormat {
        &self.format
    }
    pub fn rays(&self) -> &PixelRays {
        &self.rays
    }
    pub fn motor(&self) -> &Motor {
        &self.motor
    }
    pub fn vehicle_t_sensor(&self) -> &Isometry3<f64> {
        &self.vehicle_t_sensor
    }
    pub fn columns(&self) -> usize {
        self.format.columns_per_frame
    }
    pub fn packets_per_frame(&self) -> usize {
        self.format.columns_per_frame / self.format.columns_per_packet
    }

    /// True firing time of `measurement_id` in revolution `revolution`.
    pub fn column_true_time(&self, revolution: i64, measurement_id: u16) -> f64 {
        self.motor.time_of(
            revolution,
            f64::from(measurement_id) / self.columns() as f64,
        )
    }

    /// Timestamp the sensor writes for a column fired at true time `t_s`.
    pub fn sensor_timestamp_ns(&self, t_s: f64, world: &World) -> u64 {
        self.config.clock.reading_ns(t_s, world.start_tai_ns)
    }

    /// frame_id (16-bit wrap, as STANDARD and LEGACY packets carry it) of a revolution.
    pub fn frame_id(&self, revolution: i64) -> u32 {
        let mask = i64::from(self.format.frame_id_mask());
        (i64::from(self.config.frame_id_start) + revolution).rem_euclid(mask + 1) as u32
    }

    /// Exact ray of pixel (`row`, `measurement_id`) in the vehicle frame and what it
    /// hits at true time `t_s` (no noise, no dropouts, no quantisation).
    pub fn ray_truth(
        &self,
        world: &World,
        row: usize,
        measurement_id: u16,
        t_s: f64,
    ) -> Option<RayTruth> {
        if row >= self.rays.rows || usize::from(measurement_id) >= self.rays.columns {
            return None;
        }
        let i = self.rays.index(row, usize::from(measurement_id));
        let origin_vehicle = self.vehicle_t_sensor * Point3::from(self.rays.origin[i]);
        let dir_vehicle = self.vehicle_t_sensor.rotation * self.rays.dir[i];
        let world_t_vehicle = world.trajectory.pose(t_s).isometry();
        let o = world_t_vehicle * origin_vehicle;
        let d = world_t_vehicle.rotation * dir_vehicle;
        let max = self.config.returns.max_range_m - self.rays.range_offset_m;
        let snap = world.scene.snapshot(t_s);
        let hit = world
            .scene
            .cast_in(&snap, &crate::scene::Ray::new(o.coords, d), max.max(0.0));
        let range_m = hit
            .map(|h| h.range_m + self.rays.range_offset_m)
            .filter(|r| self.config.returns.in_range(*r));
        Some(RayTruth {
            origin_vehicle: origin_vehicle.coords,
            dir_vehicle,
            range_m,
            hit,
            point_vehicle: hit.map(|h| origin_vehicle.coords + dir_vehicle * h.range_m),
        })
    }
}

impl SensorModel for OusterSim {
    fn name(&self) -> &str {
        &self.config.name
    }
    fn metadata_json(&self) -> Option<String> {
        Some(self.info.to_json())
    }
    fn source_ip(&self) -> [u8; 4] {
        self.config.source_ip
    }
    fn udp_port(&self) -> u16 {
        self.config.udp_port_lidar
    }
    fn truth(&self, world: &World, duration_s: f64) -> SensorTruth {
        stream::truth(self, world, duration_s)
    }
    fn packets<'a>(
        &'a self,
        world: &'a World,
        index: usize,
        duration_s: f64,
    ) -> Box<dyn Iterator<Item = Result<SimPacket, SimError>> + Send + 'a> {
        Box::new(stream::OusterStream::new(self, world, index, duration_s))
    }
    fn as_ouster(&self) -> Option<&OusterSim> {
        Some(self)
    }
}
