//! Helpers shared by the integration tests: locating the shared real captures, which are
//! read from `$TWINFUSE_SHARED_DATA` (required when set; tests skip when it is unset).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use twinfuse_sim::{SimConfig, Truth, write_pcap};

#[allow(unused_imports)]
pub use twinfuse_testdata::shared_data;

/// Seconds of the demo rig in the shared simulated capture: six full frames of the left
/// unit, partial ones on the right.
pub const SIM_SECONDS: f64 = 0.3;

// ---- the simulated capture, made once per test binary and kept in memory ----

pub struct SimCapture {
    pub pcap: Vec<u8>,
    /// (file name, text) of each sensor's metadata, in sensor order.
    pub metadata: Vec<(String, String)>,
    pub truth: Truth,
}

pub fn sim() -> &'static SimCapture {
    static SIM: OnceLock<SimCapture> = OnceLock::new();
    SIM.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("demo.pcap");
        let truth = write_pcap(SimConfig::dual_os1_32_demo(), SIM_SECONDS, &path).unwrap();
        let metadata = truth
            .sensors
            .iter()
            .map(|s| {
                let name = s.metadata_file.clone().expect("sim writes metadata");
                let text = std::fs::read_to_string(dir.path().join(&name)).unwrap();
                (name, text)
            })
            .collect();
        SimCapture {
            pcap: std::fs::read(&path).unwrap(),
            metadata,
            truth,
        }
    })
}

/// Writes `pcap` as `dir/<name>` and the sim's metadata beside it.
pub fn write_capture(dir: &Path, name: &str, pcap: &[u8]) -> (PathBuf, Vec<PathBuf>) {
    let path = dir.join(name);
    std::fs::write(&path, pcap).unwrap();
    let metas = sim()
        .metadata
        .iter()
        .map(|(file, text)| {
            let p = dir.join(file);
            std::fs::write(&p, text).unwrap();
            p
        })
        .collect();
    (path, metas)
}
