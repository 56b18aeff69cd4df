//! The seed paper's roadside setup in the simulator: a fixed, georeferenced AVIA and a probe
//! vehicle carrying a HORIZON, a ZED-F9P and an MTi-G-710. `facts` holds the file contract
//! (scenario facts and per-frame truth) shared with the daemon and its evaluator;
//! [`generate`] writes a scenario directory in the devices' real formats.

mod ahrs;
mod clock;
mod daemon_config;
pub mod facts;
mod generate;
mod gnss;
mod lidar;
pub mod live;
pub mod scene;
pub mod site;
mod timeline;
pub mod vehicle;

pub use ahrs::{ATTITUDE_SIGMA_DEG, SAMPLE_PERIOD_NS as AHRS_PERIOD_NS};
pub use daemon_config::CONFIG_FILE;
pub use facts::{
    FACTS_FILE, FixedFacts, GeodeticDeg, LivoxFacts, Pose, ProbeFacts, ProbeFrameTruth,
    ScenarioFacts, TRUTH_FILE,
};
pub use generate::{
    AHRS_LOG, FIXED_CAPTURE, GNSS_LOG, Generated, MAX_CLOCK_OFFSET_NS, PROBE_CAPTURE,
    RoadsideOptions, generate, generate_timed,
};
pub use gnss::{EPOCH_PERIOD_NS as GNSS_PERIOD_NS, H_SIGMA_M, V_SIGMA_M};
pub use lidar::RANGE_SIGMA_M;
pub use timeline::SerialTimeline;
