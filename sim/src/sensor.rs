//! What every simulated sensor kind shares: the world it observes, the packets it sends
//! and the [`SensorModel`] trait the simulation merges streams through.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::scene::Scene;
use crate::trajectory::Trajectory;
use crate::truth::SensorTruth;

/// TAI - UTC (since 2017); host clocks run on UTC, sensors on PTP run on TAI.
pub const TAI_MINUS_UTC_NS: i64 = 37_000_000_000;

/// The host's UTC clock, ns since the Unix epoch (0 before it): what live outputs pace by.
pub fn host_unix_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// How a datagram travels from a sensor to the host that records or receives it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetworkModel {
    /// Fixed delay from a packet's last column to its arrival at the host.
    pub latency_us: f64,
    /// Mean of an exponential extra delay (switch queues, interrupt coalescing).
    pub jitter_us: f64,
}

impl Default for NetworkModel {
    fn default() -> Self {
        Self {
            latency_us: 150.0,
            jitter_us: 50.0,
        }
    }
}

impl NetworkModel {
    /// Transit time of one packet in seconds.
    pub fn delay_s(&self, rng: &mut impl Rng) -> f64 {
        let u: f64 = rng.random();
        // Inverse-CDF exponential; 1 - u is in (0, 1] so the log is finite.
        let extra = -self.jitter_us.max(0.0) * (1.0 - u).ln();
        (self.latency_us.max(0.0) + extra) * 1e-6
    }
}

/// Everything sensors observe, shared read-only by all sensor streams.
#[derive(Clone, Debug)]
pub struct World {
    pub scene: Scene,
    pub trajectory: Trajectory,
    /// TAI nanoseconds of true time 0.
    pub start_tai_ns: i64,
    /// Error of the host's UTC clock (what pcap records and receive stamps read).
    pub host_clock_offset_ns: i64,
    pub network: NetworkModel,
    pub seed: u64,
}

impl World {
    /// Host UTC clock reading (Unix ns) at true time `t_s`.
    pub fn host_time_ns(&self, t_s: f64) -> i64 {
        self.start_tai_ns - TAI_MINUS_UTC_NS
            + self.host_clock_offset_ns
            + (t_s * 1e9).round() as i64
    }
}

/// One datagram as the host would receive it.
#[derive(Clone, Debug, PartialEq)]
pub struct SimPacket {
    /// True time the sensor sent it (after its last measurement), seconds since start.
    pub true_time_s: f64,
    /// Host UTC clock (Unix ns) when it arrives: true send time + network delay.
    pub host_time_ns: i64,
    /// Index of the sensor in the configuration.
    pub sensor: usize,
    /// Destination UDP port (from the sensor's metadata).
    pub port: u16,
    /// Frame the packet belongs to and its first measurement id (spinning lidars).
    pub frame_id: u32,
    pub first_measurement_id: u16,
    pub payload: Vec<u8>,
}

/// A simulated sensor: a deterministic, lazily generated packet stream plus its truth.
pub trait SensorModel: Send + Sync {
    fn name(&self) -> &str;
    /// Metadata document the real device would serve (JSON), if the kind has one.
    fn metadata_json(&self) -> Option<String>;
    /// Source IPv4 address used when the stream is written as a capture.
    fn source_ip(&self) -> [u8; 4];
    /// Destination UDP port of its data stream (from its metadata).
    fn udp_port(&self) -> u16;
    /// Ground truth of this sensor over `[0, duration_s)`.
    fn truth(&self, world: &World, duration_s: f64) -> SensorTruth;
    /// Packets sent in `[0, duration_s)`, in send order. `index` is the sensor's position
    /// in the simulation (copied into [`SimPacket::sensor`]).
    fn packets<'a>(
        &'a self,
        world: &'a World,
        index: usize,
        duration_s: f64,
    ) -> Box<dyn Iterator<Item = Result<SimPacket, crate::SimError>> + Send + 'a>;
    /// Downcast for Ouster-specific truth queries.
    fn as_ouster(&self) -> Option<&crate::ouster::OusterSim> {
        None
    }
}

/// SplitMix64: derives independent, reproducible seeds for (sensor, stream, packet).
pub fn mix_seed(a: u64, b: u64, c: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ c.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
