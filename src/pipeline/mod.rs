//! The processing loop and its drivers: `build` makes the core from config, `processor`
//! is the core shared by live and replay, `replay` and `live` feed it from captures or
//! sockets and tick it on the capture clock or the wall clock.

pub mod build;
pub mod fusion_stage;
pub mod inspect;
pub mod live;
pub mod livox_build;
pub mod livox_clock;
pub mod livox_frames;
#[cfg(target_os = "linux")]
pub mod livox_live;
pub mod livox_source;
pub mod ouster_source;
pub mod processor;
pub mod replay;
pub mod route;
pub mod serial_inspect;
pub mod serial_live;
pub mod serial_replay;
pub mod serial_source;
mod serial_ublox;
mod serial_xsens;

pub use build::{BuildError, SensorSetup, add_sinks, build_processor, load_sensors};
pub use processor::{Processor, ProcessorSummary, ScanSummary, SensorReport};
pub use replay::{ReplayOptions, ReplayReport, replay};
pub use route::{Channel, Router};
