//! One Livox device of the scenario written to its own capture: samples of the model's
//! non-repetitive pattern ray-cast at their true firing times from the device's true pose,
//! with range noise, packed as SDK 1 point packets (data type 2, PTP stamps on the device's
//! clock) in Ethernet/IPv4/UDP frames whose capture times are the arrivals on its host's
//! clock. Counts per frame of stamped time are kept for the ground truth.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Duration;

use nalgebra::{Isometry3, Point3};
use pcap_file::pcap::{PcapHeader, PcapPacket, PcapWriter};
use pcap_file::{DataLink, TsResolution};
use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, Normal};
use twinfuse_livox::{DataHeader, DataType, RawReturn, StatusCode, TimestampType, emit_points};

use super::scene::Layout;
use super::site::TAI_MINUS_UTC_NS;
use crate::SimError;
use crate::livox::{POINT_INTERVAL_NS, ScanPattern};
use crate::output::{Endpoints, build_frames};
use crate::scene::{Ray, Snapshot};
use crate::sensor::mix_seed;

/// Samples per type-2 packet (Livox SDK 1: 96 points of 14 bytes).
pub const SAMPLES_PER_PACKET: u64 = 96;
const MAX_RANGE_M: f64 = 200.0;
pub const RANGE_SIGMA_M: f64 = 0.02;
/// Device to host: a fixed switch/stack delay plus an exponential queueing tail.
const LATENCY_NS: f64 = 150_000.0;
const JITTER_MEAN_NS: f64 = 30_000.0;
/// Return-number bits of the tag: first return, no noise flags.
const TAG_FIRST_RETURN: u8 = 0x10;

/// What to stream.
pub struct LivoxRun<'a> {
    pub pattern: ScanPattern,
    pub layout: &'a Layout,
    /// world_T_lidar at a true time (seconds since the start).
    pub pose: &'a (dyn Fn(f64) -> Isometry3<f64> + Sync),
    pub start_tai_ns: i64,
    /// The device's and its host's clock error: stamps and capture times read true + this.
    pub clock_offset_ns: i64,
    pub seconds: f64,
    pub seed: u64,
    /// Stream id for the noise seed (0 fixed, 1 probe).
    pub stream: u64,
    pub endpoints: Endpoints,
}

/// Returns of one frame of stamped time, by what they hit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameCounts {
    pub static_points: u64,
    pub dynamic_points: u64,
}

#[derive(Clone, Debug, Default)]
pub struct StreamSummary {
    pub packets: u64,
    /// Keyed by frame index: stamped TAI ns div the frame period.
    pub frames: BTreeMap<i64, FrameCounts>,
}

pub fn write_livox(
    run: &LivoxRun<'_>,
    period_ns: i64,
    path: &Path,
) -> Result<StreamSummary, SimError> {
    let pcap_err = |e: pcap_file::PcapError| SimError::Pcap {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let io_err = |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = File::create(path).map_err(io_err)?;
    let header = PcapHeader {
        datalink: DataLink::ETHERNET,
        ts_resolution: TsResolution::NanoSecond,
        ..PcapHeader::default()
    };
    let mut writer = PcapWriter::with_header(BufWriter::new(file), header).map_err(pcap_err)?;
    let mut rng = StdRng::seed_from_u64(mix_seed(run.seed, 0x004c_4944_4152, run.stream));
    let noise = Normal::new(0.0, RANGE_SIGMA_M).map_err(|e| SimError::Config {
        key: "range_sigma".into(),
        reason: e.to_string(),
    })?;
    let total = ((run.seconds.max(0.0) * 1e9) as u64 / POINT_INTERVAL_NS) / SAMPLES_PER_PACKET;
    let stamp0 = run.start_tai_ns + run.clock_offset_ns;
    let none = RawReturn::Cartesian {
        x_mm: 0,
        y_mm: 0,
        z_mm: 0,
        reflectivity: 0,
        tag: 0,
    };
    let mut returns = [none; SAMPLES_PER_PACKET as usize];
    let mut payload = [0u8; 1400];
    let mut frames = Vec::with_capacity(1);
    let mut snap = Snapshot::default();
    let mut summary = StreamSummary::default();
    let mut last_capture_ns = i64::MIN;
    for k in 0..total {
        let first = k * SAMPLES_PER_PACKET;
        let first_ns = (first * POINT_INTERVAL_NS) as i64;
        // Movers are frozen per packet (0.4 ms: a walker moves half a millimetre).
        run.layout
            .scene
            .snapshot_into(first_ns as f64 * 1e-9, &mut snap);
        // Poses at the packet's first and last sample, interpolated between: over 0.4 ms
        // the chord of the vehicle's 4 m turn is 1e-8 m off the arc, and the trajectory
        // is then evaluated twice per packet instead of 96 times.
        let span = (SAMPLES_PER_PACKET - 1) as f64;
        let pose_a = (run.pose)(first_ns as f64 * 1e-9);
        let pose_b = (run.pose)((first_ns as f64 + span * POINT_INTERVAL_NS as f64) * 1e-9);
        for (j, r) in returns.iter_mut().enumerate() {
            let i = first + j as u64;
            let t_ns = (i * POINT_INTERVAL_NS) as i64;
            let pose = pose_a.lerp_slerp(&pose_b, j as f64 / span);
            let dir_s = run.pattern.direction(i);
            let ray = Ray::new((pose * Point3::origin()).coords, pose.rotation * dir_s);
            *r = match run.layout.scene.cast_in(&snap, &ray, MAX_RANGE_M) {
                Some(hit) => {
                    let range = (hit.range_m + noise.sample(&mut rng)).max(0.01);
                    let counts = summary
                        .frames
                        .entry((stamp0 + t_ns).div_euclid(period_ns))
                        .or_default();
                    if run.layout.is_dynamic(hit.object_id) {
                        counts.dynamic_points += 1;
                    } else {
                        counts.static_points += 1;
                    }
                    let p = dir_s * range * 1000.0;
                    RawReturn::Cartesian {
                        x_mm: p.x.round() as i32,
                        y_mm: p.y.round() as i32,
                        z_mm: p.z.round() as i32,
                        reflectivity: hit.reflectivity,
                        tag: TAG_FIRST_RETURN,
                    }
                }
                None => none,
            };
        }
        let stamp = u64::try_from(stamp0 + first_ns).map_err(|_| SimError::Config {
            key: "start_tai_ns".into(),
            reason: "stamp before the epoch".into(),
        })?;
        let header = DataHeader::single_lidar(
            StatusCode(0),
            TimestampType::Ptp,
            DataType::ExtendedCartesian,
            stamp.to_le_bytes(),
        );
        let n = emit_points(&header, &returns, &mut payload).map_err(|e| SimError::Emit {
            sensor: format!("livox stream {}", run.stream),
            reason: e.to_string(),
        })?;
        let last_ns = first_ns + ((SAMPLES_PER_PACKET - 1) * POINT_INTERVAL_NS) as i64;
        let u: f64 = rng.random();
        let delay = LATENCY_NS - JITTER_MEAN_NS * (1.0 - u).ln();
        // A NIC hands datagrams of one link over in order.
        let capture_ns =
            (run.start_tai_ns - TAI_MINUS_UTC_NS + run.clock_offset_ns + last_ns + delay as i64)
                .max(last_capture_ns + 1);
        last_capture_ns = capture_ns;
        frames.clear();
        build_frames(&run.endpoints, k as u16, &payload[..n], None, &mut frames)?;
        let ts = Duration::from_nanos(u64::try_from(capture_ns).unwrap_or(0));
        for f in &frames {
            writer
                .write_packet(&PcapPacket::new(ts, f.len() as u32, f))
                .map_err(pcap_err)?;
        }
        summary.packets += 1;
    }
    writer.into_writer().flush().map_err(io_err)?;
    Ok(summary)
}
