//! Ground truth of a simulation run: mounting, clocks, frames, dropped packets, vehicle
//! and object poses. Serialised as JSON beside every output so tests can score results.

use serde::{Deserialize, Serialize};

use crate::clock::ClockModel;
use crate::scene::{ObjectClass, PlanarPose};
use crate::trajectory::{Trajectory, VehiclePose};

/// One revolution (frame) of a spinning lidar.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// frame_id as written into the packets (wrapped to 16 bits).
    pub frame_id: u32,
    /// Revolution count since the one in progress at true time 0.
    pub revolution: i64,
    /// True time of the encoder zero crossing that starts the frame (may be < 0 for the
    /// first, partial frame).
    pub true_start_s: f64,
    /// Sensor clock reading at that instant (what column 0 carries), ns.
    pub sensor_start_ns: u64,
    pub packets_expected: u32,
    /// Packets of this frame that were sent (not dropped, inside the run).
    pub packets_sent: u32,
    pub vehicle_pose: VehiclePose,
}

/// A packet the simulation deliberately did not send.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DroppedPacket {
    /// Position in the sensor's packet sequence (0 = first packet of the run).
    pub sequence: u64,
    pub frame_id: u32,
    pub first_measurement_id: u16,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorTruth {
    pub name: String,
    pub kind: String,
    /// `vehicle_T_sensor`, row-major 4x4, metres.
    pub vehicle_t_sensor: [[f64; 4]; 4],
    pub clock: ClockModel,
    pub motor_phase_deg: f64,
    pub fps: f64,
    pub columns_per_frame: u32,
    pub udp_port: u16,
    pub source_ip: [u8; 4],
    /// File name of the metadata JSON written beside the output (set by the writers).
    pub metadata_file: Option<String>,
    /// Packets in the run after loss.
    pub packets_sent: u64,
    pub frames: Vec<FrameTruth>,
    pub dropped_packets: Vec<DroppedPacket>,
}

/// A moving object's pose at one sampled instant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectPose {
    pub t_s: f64,
    pub pose: PlanarPose,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectTruth {
    pub id: u32,
    pub class: ObjectClass,
    /// Half extents (along travel, across) and z range of its box.
    pub half: [f64; 2],
    pub z: [f64; 2],
    pub poses: Vec<ObjectPose>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// TAI ns of true time 0; host clock reads UTC = TAI - 37 s + `host_clock_offset_ns`.
    pub start_tai_ns: i64,
    pub host_clock_offset_ns: i64,
    pub duration_s: f64,
    pub seed: u64,
    /// The exact trajectory definition (poses below are samples of it).
    pub trajectory: Trajectory,
    /// Sampling period of `vehicle` and object poses (the fastest sensor's frame period).
    pub sample_period_s: f64,
    pub vehicle: Vec<VehiclePose>,
    pub objects: Vec<ObjectTruth>,
    pub sensors: Vec<SensorTruth>,
}

impl Truth {
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }
}
