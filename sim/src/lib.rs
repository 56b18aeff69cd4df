//! twinfuse-sim: a sensor simulator for twinfuse's demo and tests.
//!
//! Layers: [`scene`] (analytic world, exact ray casts) and [`trajectory`] (ego motion) form
//! the [`sensor::World`]; sensor models ([`ouster`]) fire rays at their own firing times,
//! stamp them with their own [`clock`] and encode real packets with the driver crates;
//! [`simulation::Simulation`] merges the streams lazily in host arrival order; [`output`]
//! writes them to pcap or streams them over UDP; [`truth`] records what really happened;
//! [`http_sensor`] fakes the Ouster HTTP configuration API; [`roadside`] writes issue 7's
//! fixed-AVIA / probe-vehicle scenario (Livox, UBX and Xbus files plus truth) to a directory.
//! Call order: `SimConfig` -> `Simulation::new` -> `packets()` / `truth()` -> output.

pub mod clock;
pub mod config;
mod error;
pub mod http_sensor;
pub mod livox;
pub mod ouster;
pub mod output;
pub mod roadside;
pub mod scene;
pub mod sensor;
pub mod simulation;
pub mod trajectory;
pub mod truth;

pub use config::{SensorConfig, SimConfig};
pub use error::SimError;
pub use output::{LiveStreamer, stream_live, write_pcap};
pub use sensor::{SensorModel, SimPacket, World};
pub use simulation::Simulation;
pub use truth::Truth;
