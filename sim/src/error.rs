//! Errors of the simulator: configuration, packet encoding and output I/O, each naming
//! the config key, sensor or file it concerns.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("config {key}: {reason}")]
    Config { key: String, reason: String },
    #[error("sensor {sensor}: packet encoding failed: {reason}")]
    Emit { sensor: String, reason: String },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: pcap: {reason}", path.display())]
    Pcap { path: PathBuf, reason: String },
    #[error("{}: {source}", path.display())]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("udp to {target} (sensor {sensor}): {source}")]
    Udp {
        sensor: String,
        target: std::net::SocketAddr,
        source: std::io::Error,
    },
    #[error("frame of {len} bytes cannot be built: {reason}")]
    Frame { len: usize, reason: String },
}
