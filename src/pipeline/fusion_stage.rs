//! The fusion stage of the loop: scans of the configured spinning LiDARs go through
//! synchronisation, organized merge and NaN fill, and leave as [`FusedFrame`]s.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::config::{FillChoice, FusionConfig};
use crate::fuse::fill::{EdgeAwareFill, FillConfig, FillMethod};
use crate::fuse::frame::FusedFrame;
use crate::fuse::merge::{MergeFillError, MergeSensor, OrganizedMerger};
use crate::fuse::sync::{FrameSync, SyncConfig};
use crate::scan::Scan;
use crate::time::Timestamp;

/// Frames kept for reuse: enough for every sink queue to hold a few without forcing new
/// allocations, few enough to bound memory (about 2.3 MB per 64 x 1024 frame).
const RECYCLE_DEPTH: usize = 8;

/// Time spent in each stage, summed over the run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct StageTimes {
    /// Merge and fill together: they run as one pass over the frame
    /// (`OrganizedMerger::merge_fill_into`, rows filled while in cache), so the time cannot
    /// be split between them.
    pub merge: Duration,
    pub frames: u64,
}

/// Quality of the produced frames, summed over the run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct FusionStats {
    pub frames: u64,
    pub complete: u64,
    pub partial: u64,
    pub pair_error_ns_sum: i128,
    pub pair_error_ns_max: i64,
    pub pixels: u64,
    pub measured: u64,
    pub filled: u64,
    pub merge_errors: u64,
    pub fill_errors: u64,
}

pub struct FusionStage {
    /// Sensor ids (indices into the config's sensor list) of the inputs, in input order.
    inputs: Vec<usize>,
    sync: FrameSync,
    merger: OrganizedMerger,
    fill: FillConfig,
    seq: u64,
    /// Frames handed out earlier, reused when no sink holds them any more.
    recycled: Vec<Arc<FusedFrame>>,
    pub times: StageTimes,
    pub stats: FusionStats,
}

#[derive(Debug, thiserror::Error)]
pub enum FusionSetupError {
    #[error("fusion: {0}")]
    Merge(#[from] crate::fuse::merge::MergeError),
    #[error("fusion: {0}")]
    Sync(#[from] crate::fuse::sync::SyncError),
}

impl FusionStage {
    /// `inputs[i]` is the sensor id of input i; `sensors[i]` its merge geometry;
    /// `period_ns` the frame period of the inputs.
    pub fn new(
        cfg: &FusionConfig,
        inputs: Vec<usize>,
        sensors: Vec<MergeSensor>,
        period_ns: i64,
    ) -> Result<Self, FusionSetupError> {
        let defaults = SyncConfig::for_period(period_ns);
        let ms = |v: Option<f64>, default: i64| v.map_or(default, |ms| (ms * 1e6) as i64);
        let sync_cfg = SyncConfig {
            tolerance_ns: ms(cfg.tolerance_ms, defaults.tolerance_ns),
            timeout_ns: ms(cfg.timeout_ms, defaults.timeout_ns),
            ..defaults
        };
        let sync = FrameSync::new(inputs.len(), sync_cfg)?;
        let merger = OrganizedMerger::new(sensors)?;
        Ok(Self {
            inputs,
            sync,
            merger,
            fill: FillConfig {
                method: match cfg.fill {
                    FillChoice::None => FillMethod::None,
                    FillChoice::Paper => FillMethod::Paper,
                    FillChoice::EdgeAware => FillMethod::EdgeAware,
                },
                edge_aware: EdgeAwareFill {
                    max_range_diff_m: cfg.edge_max_range_diff_m,
                    relative: cfg.edge_relative,
                },
            },
            seq: 0,
            recycled: Vec::new(),
            times: StageTimes::default(),
            stats: FusionStats::default(),
        })
    }

    pub fn input_of(&self, sensor: usize) -> Option<usize> {
        self.inputs.iter().position(|&s| s == sensor)
    }

    pub fn sync(&self) -> &FrameSync {
        &self.sync
    }

    pub fn push(&mut self, input: usize, scan: Scan) {
        // A push error means a malformed scan for this input; sync counts it.
        let _ = self.sync.push(input, scan);
    }

    /// Runs sync at loop time `now`; every finished set becomes a fused frame.
    /// A frame to merge into: one the sinks have let go of, else a new one. Frames are
    /// shared with the sinks through `Arc`, so a frame is reused once they all dropped it.
    fn take_frame(&mut self) -> Arc<FusedFrame> {
        match self
            .recycled
            .iter()
            .position(|f| Arc::strong_count(f) == 1 && Arc::weak_count(f) == 0)
        {
            Some(i) => self.recycled.swap_remove(i),
            None => Arc::new(self.merger.new_frame()),
        }
    }

    pub fn poll(&mut self, now: Timestamp, mut emit: impl FnMut(&Arc<FusedFrame>)) {
        while let Some(set) = self.sync.poll(now) {
            let mut shared = self.take_frame();
            let Some(frame) = Arc::get_mut(&mut shared) else {
                continue;
            };
            let t0 = Instant::now();
            match self.merger.merge_fill_into(&set, &self.fill, frame) {
                Ok(_) => {}
                Err(MergeFillError::Merge(_)) => {
                    self.stats.merge_errors += 1;
                    continue;
                }
                Err(MergeFillError::Fill(_)) => self.stats.fill_errors += 1,
            }
            self.times.merge += t0.elapsed();
            self.times.frames += 1;
            frame.seq = self.seq;
            self.seq += 1;
            self.account(&shared);
            emit(&shared);
            if self.recycled.len() < RECYCLE_DEPTH {
                self.recycled.push(shared);
            }
        }
    }

    fn account(&mut self, f: &FusedFrame) {
        use crate::fuse::frame::mask;
        let s = &mut self.stats;
        s.frames += 1;
        if f.verdict.is_complete() {
            s.complete += 1;
            s.pair_error_ns_sum += i128::from(f.verdict.pair_error_ns);
            s.pair_error_ns_max = s.pair_error_ns_max.max(f.verdict.pair_error_ns);
        } else {
            s.partial += 1;
        }
        s.pixels += f.mask.len() as u64;
        s.measured += f.mask.iter().filter(|&&m| m == mask::MEASURED).count() as u64;
        s.filled += f.mask.iter().filter(|&&m| m == mask::FILLED).count() as u64;
    }
}
