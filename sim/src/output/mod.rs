//! Where simulated packets go: pcap captures with metadata and truth written beside
//! them (`pcap`), live UDP paced against the wall clock (`live`), and the framing both use.

mod frames;
mod live;
mod pcap;

pub use frames::{Endpoints, build_frames, mac_for};
pub use live::{LiveReport, LiveStreamer, loopback_targets, stream_live};
pub use pcap::{PcapOptions, write_pcap, write_pcap_with};

use std::path::{Path, PathBuf};

use crate::SimError;

/// `dir/stem.<suffix>` beside `path` (`demo.pcap` -> `demo.os1_left.json`).
pub fn sibling(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sim".into());
    path.with_file_name(format!("{stem}.{suffix}"))
}

pub(crate) fn write_file(path: &Path, text: &str) -> Result<(), SimError> {
    std::fs::write(path, text).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })
}
