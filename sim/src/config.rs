//! Simulation configuration (serde): the world, the trajectory, the network and the
//! sensors; `SimConfig::dual_os1_32_demo()` is the project's demo rig.

use serde::{Deserialize, Serialize};

use crate::clock::ClockModel;
use crate::ouster::{BeamTable, Mounting, OusterConfig, PacketLoss, ReturnModel};
use crate::sensor::NetworkModel;
use crate::trajectory::Trajectory;

/// Which scene to build.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneConfig {
    /// [`crate::scene::Scene::street`].
    #[default]
    Street,
}

/// One sensor; tagged by `kind` so later kinds (Livox, GNSS, AHRS) slot in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SensorConfig {
    Ouster(OusterConfig),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Seeds every random draw (noise, dropouts, loss, network jitter).
    pub seed: u64,
    /// TAI nanoseconds of true time 0.
    pub start_tai_ns: i64,
    /// Error of the host's UTC clock (pcap record times).
    #[serde(default)]
    pub host_clock_offset_ns: i64,
    #[serde(default)]
    pub network: NetworkModel,
    #[serde(default)]
    pub scene: SceneConfig,
    pub trajectory: Trajectory,
    pub sensors: Vec<SensorConfig>,
}

/// 2026-01-01T00:00:00 UTC on TAI (UTC + 37 s).
pub const DEMO_START_TAI_NS: i64 = 1_767_225_600_000_000_000 + 37_000_000_000;

impl OusterConfig {
    /// An OS1-32 (Rev7 geometry, FW 3.1, RNG19 profile, 1024x20) at `mounting`.
    pub fn os1_32(name: &str, prod_sn: u64, mounting: Mounting, clock: ClockModel) -> Self {
        Self {
            name: name.into(),
            prod_line: "OS-1-32-U2".into(),
            prod_sn,
            init_id: (prod_sn.wrapping_mul(2_654_435_761) & 0xFF_FFFF) as u32,
            beams: 32,
            altitude_offset_deg: 0.0,
            beam_scatter_deg: [0.03, 0.05],
            lidar_mode: "1024x20".into(),
            profile: "RNG19_RFL8_SIG16_NIR16".into(),
            fw_rev: "v3.1.0".into(),
            mounting,
            clock,
            motor_phase_deg: 0.0,
            frame_id_start: 0,
            udp_port_lidar: 7502,
            udp_port_imu: 7503,
            source_ip: [10, 5, 0, 11],
            dest_ip: [10, 5, 0, 1],
            returns: ReturnModel::default(),
            loss: PacketLoss::default(),
        }
    }
}

impl SimConfig {
    /// The demo rig: two identical-model OS1-32 side by side on the roof (0.3 m either
    /// side of the centre line, 1.3 m ahead of the rear axle, 1.9 m up, level), the right
    /// unit's beams offset down by half a beam spacing so the 64 rows interleave.
    /// Clocks: left PTP-locked (+1.5 us, +0.2 ppm), right free-running (booted 1845.3 s
    /// earlier, -23 ppm). Motor phases 0 and 137 deg; the right unit's frame_id starts at
    /// 65530 so the 16-bit wrap happens in the first second.
    pub fn dual_os1_32_demo() -> Self {
        let half_step = BeamTable::os1_spacing_deg(32) / 2.0;
        let mut left = OusterConfig::os1_32(
            "os1_left",
            992_234_000_101,
            Mounting {
                xyz_m: [1.3, 0.3, 1.9],
                rpy_deg: [0.0, 0.0, 0.0],
            },
            ClockModel::ptp(1_500, 0.2),
        );
        left.frame_id_start = 1200;
        let mut right = OusterConfig::os1_32(
            "os1_right",
            992_234_000_102,
            Mounting {
                xyz_m: [1.3, -0.3, 1.9],
                rpy_deg: [0.0, 0.0, 0.0],
            },
            ClockModel::internal_osc(1845.3, -23.0),
        );
        right.altitude_offset_deg = -half_step;
        right.motor_phase_deg = 137.0;
        right.frame_id_start = 65530;
        right.udp_port_lidar = 7504;
        right.udp_port_imu = 7505;
        right.source_ip = [10, 5, 0, 12];
        Self {
            seed: 0x7477_696e_6675_7365,
            start_tai_ns: DEMO_START_TAI_NS,
            host_clock_offset_ns: 0,
            network: NetworkModel::default(),
            scene: SceneConfig::Street,
            trajectory: Trajectory::street_demo(),
            sensors: vec![SensorConfig::Ouster(left), SensorConfig::Ouster(right)],
        }
    }
}
