//! What the roadside scenario tells its users: the site and device facts a daemon config is
//! made from (`scenario.json`), and the ground truth per mobile frame (`truth.jsonl`) that
//! `twinfuse evaluate` compares the daemon's guarantees with. Shared by the simulator, the
//! daemon's scenario glue and the evaluator, so the files have one definition.

use serde::{Deserialize, Serialize};

/// File names inside a scenario directory.
pub const FACTS_FILE: &str = "scenario.json";
pub const TRUTH_FILE: &str = "truth.jsonl";

/// A JGD2011 (GRS80) position; `h_m` is ellipsoidal height.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeodeticDeg {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub h_m: f64,
}

/// A rigid pose: `rotation_wxyz` (unit quaternion) takes body axes to the parent frame and
/// `position_m` is the body origin in the parent frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position_m: [f64; 3],
    pub rotation_wxyz: [f64; 4],
}

/// One Livox device of the scenario and the capture its packets are in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LivoxFacts {
    /// "avia" or "horizon".
    pub model: String,
    pub broadcast_code: String,
    /// Source address of its packets in the capture, and the host port they go to.
    pub device_ip: String,
    pub host_data_port: u16,
    /// Capture file name inside the scenario directory.
    pub capture: String,
}

/// The fixed, georeferenced roadside scanner. Its pose is given as a surveyor would: the
/// LiDAR origin's JGD2011 position and heading (clockwise from true north) / pitch / roll.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FixedFacts {
    pub lidar: LivoxFacts,
    pub position: GeodeticDeg,
    pub heading_deg: f64,
    pub pitch_deg: f64,
    pub roll_deg: f64,
    /// The same pose in the simulator's world frame (local ENU at `world_origin`).
    pub pose_world: Pose,
}

/// The probe vehicle: a HORIZON, a ZED-F9P and an MTi-G-710 on one rigid body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProbeFacts {
    pub lidar: LivoxFacts,
    /// LiDAR axes and origin in the vehicle frame (x forward, y left, z up).
    pub lidar_to_vehicle: Pose,
    /// GNSS antenna phase centre in the vehicle frame (the lever arm), metres.
    pub antenna_in_vehicle_m: [f64; 3],
    /// Raw UBX log of the ZED-F9P (NAV-PVT, NAV-HPPOSLLH, ...), file name.
    pub gnss_log: String,
    /// Raw Xbus log of the MTi-G-710 (MTData2), file name.
    pub ahrs_log: String,
    /// AHRS sensor axes in the vehicle frame.
    pub ahrs_to_vehicle: Pose,
    /// The mobile system's clock error: the HORIZON's stamps are true TAI + this (NTP-level,
    /// up to +-100 ms in the seed). GNSS and AHRS (UtcTime) times are true.
    pub clock_offset_ns: i64,
    /// Rough outer size of the vehicle body (length, width, height), metres.
    pub vehicle_size_m: [f64; 3],
}

/// Everything about a generated scenario except the per-frame truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioFacts {
    /// "roadside" or "roadside-feature-poor".
    pub name: String,
    pub seed: u64,
    pub feature_poor: bool,
    pub start_tai_ns: i64,
    pub duration_s: f64,
    /// Frame period the Livox streams are cut into (ns).
    pub frame_period_ns: i64,
    /// The simulator's world frame is the local ENU tangent plane at this point.
    pub world_origin: GeodeticDeg,
    /// JPRCS zone of the site (IX for the seed's Tokyo site).
    pub jprcs_zone: u8,
    pub fixed: FixedFacts,
    pub probe: ProbeFacts,
}

/// Ground truth of one mobile frame (one line of `truth.jsonl`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProbeFrameTruth {
    /// Frame number of the mobile LiDAR, counting from 0.
    pub seq: u64,
    /// True start of the frame (TAI ns) and the start its packets' stamps claim.
    pub t_true_tai_ns: i64,
    pub t_stamped_tai_ns: i64,
    /// The LiDAR's pose in the world frame at the frame's middle, and its JGD2011 position.
    pub lidar_world: Pose,
    pub lidar_position: GeodeticDeg,
    /// Vehicle reference point (origin of the vehicle frame) in the world frame.
    pub vehicle_world: Pose,
    pub speed_mps: f64,
    /// Points of the frame that hit the static scene / moving objects (passers-by).
    pub static_points: u64,
    pub dynamic_points: u64,
}
