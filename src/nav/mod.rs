//! Typed navigation output of the serial devices: [`GnssFix`] (u-blox, Xsens GNSS PVT),
//! [`Attitude`] and [`ImuSample`] (Xsens), each a [`NavRecord`] with a [`Stamp`] on TAI.
//! `lever_arm` moves fixes from the antenna to the vehicle reference, `order` releases
//! records in sample-time order, `xsens` turns MTData2 samples into records.

pub mod lever_arm;
pub mod order;
pub mod ublox;
pub mod xsens;

use std::sync::Arc;

use serde::Serialize;

use crate::time::{ClockSource, Stamp};

pub use lever_arm::{LeverArm, LeverArmStatus};
pub use order::{NavOrder, OrderStats};

/// What a device's samples became, counted per device.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct NavStats {
    /// Xsens: MTData2 messages; u-blox: navigation epochs (NAV-PVT).
    pub samples: u64,
    /// Stamped by the device's GNSS/UTC time (u-blox epoch time, Xsens valid UtcTime).
    pub stamped_gnss_time: u64,
    /// Stamped by the free-running sample counter mapped to host receive times.
    pub stamped_sample_time: u64,
    /// Samples that could not be stamped (dropped): no valid device time and, in a raw
    /// log, no receive times to map a counter with.
    pub unstamped: u64,
    /// Orientation outputs in a reserved coordinate frame or not a rotation (dropped).
    pub invalid_orientation: u64,
    /// NAV-HPPOSLLH that refined the position of their epoch's fix.
    pub high_precision: u64,
    pub attitudes: u64,
    pub imu_samples: u64,
    pub fixes: u64,
    /// u-blox NAV-TIMELS reports seen, those that changed the daemon's leap-second table
    /// (an announced or missing step), and those refused as contradicting its history.
    pub leap_reports: u64,
    pub leap_updates: u64,
    pub leap_refused: u64,
}

/// RTK state of a fix (u-blox carrSoln).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RtkSolution {
    None,
    Float,
    Fixed,
    Unknown,
}

impl RtkSolution {
    /// From the two carrSoln bits of NAV-PVT flags (bits 6-7), shifted down.
    pub fn from_carr_soln(bits: u8) -> Self {
        match bits {
            0 => RtkSolution::None,
            1 => RtkSolution::Float,
            2 => RtkSolution::Fixed,
            _ => RtkSolution::Unknown,
        }
    }
}

/// One position solution. The fused height is `height_m` (above the WGS-84 ellipsoid);
/// `h_msl_m` (above mean sea level, geoid model of the receiver) is kept for display only.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GnssFix {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Ellipsoidal height, metres: the height used for fusion.
    pub height_m: f64,
    /// Height above mean sea level, metres (receiver's geoid), not used for fusion.
    pub h_msl_m: Option<f64>,
    /// u-blox fixType: 0 none, 1 DR, 2 2D, 3 3D, 4 GNSS+DR, 5 time only.
    pub fix_type: u8,
    /// gnssFixOK with a 3D or GNSS+DR fix and no invalidLlh: the position may be used.
    pub usable: bool,
    pub rtk: RtkSolution,
    pub h_acc_m: f64,
    pub v_acc_m: f64,
    pub num_sv: u8,
    /// GPS time of week of the epoch, ms (groups the messages of one epoch).
    pub itow_ms: u32,
    /// Whether the position is the vehicle reference (lever arm applied) or the antenna.
    pub lever_arm: LeverArmStatus,
    /// The antenna position before the lever arm was applied (lat, lon, height).
    pub antenna: Option<[f64; 3]>,
}

/// Vehicle attitude in the local ENU frame (AHRS attitude with its mounting applied).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Attitude {
    /// Rotation vehicle -> ENU as a unit quaternion (w, x, y, z).
    pub q_enu_vehicle: [f64; 4],
    /// The same as roll, pitch, yaw in degrees (Z-Y'-X'', yaw 0 = east, 90 = north).
    pub rpy_deg: [f64; 3],
}

/// Inertial measurements in the AHRS sensor frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImuSample {
    pub acc_mps2: Option<[f64; 3]>,
    pub gyro_radps: Option<[f64; 3]>,
    pub free_acc_mps2: Option<[f64; 3]>,
    pub packet_counter: Option<u16>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum NavData {
    GnssFix(GnssFix),
    Attitude(Attitude),
    Imu(ImuSample),
}

/// One record of the nav stream: its device, its time of validity and what it says.
#[derive(Clone, Debug, PartialEq)]
pub struct NavRecord {
    pub device: Arc<str>,
    pub stamp: Stamp,
    pub data: NavData,
}

/// The JSON line of a record (docs/NAV.md): times in integer nanoseconds on TAI.
#[derive(Serialize)]
pub struct Line<'a> {
    tai_ns: i64,
    sigma_ns: i64,
    clock: ClockSource,
    device: &'a str,
    #[serde(flatten)]
    data: &'a NavData,
}

impl NavRecord {
    /// What the JSON line holds.
    pub fn json_line(&self) -> Line<'_> {
        Line {
            tai_ns: self.stamp.t.ns(),
            sigma_ns: self.stamp.sigma_ns,
            clock: self.stamp.source,
            device: &self.device,
            data: &self.data,
        }
    }

    /// The record as one JSON object (no newline).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string(&self.json_line())
    }
}
