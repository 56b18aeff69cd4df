//! twinfuse: a daemon that connects directly to LiDARs, GNSS receivers and AHRS units,
//! puts every measurement on one vouched-for clock and emits fused point-cloud frames.
//!
//! One-way flow (see DESIGN.md): `ingest` (sockets, captures) -> `drivers/*` (sans-IO
//! decoders) -> `time` (common timebase) -> bounded queues -> `fuse` (one fixed-rate
//! processing thread) -> `sink` (files), each sink behind its own queue.

pub mod alloc;
pub mod batch;
pub mod config;
pub mod demo;
pub mod fuse;
pub use twinfuse_geo as geo;
pub mod ingest;
pub mod map4d;
pub mod nav;
pub mod pipeline;
pub mod roadside;
pub mod scan;
pub mod sink;
pub mod time;
