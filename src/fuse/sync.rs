//! Frame synchronisation of 2..N spinning LiDARs on the common timebase: groups the frames
//! whose stamps lie within a tolerance of each other, lets a lagging stream skip ahead and a
//! silent stream time out, so no sensor can stall the others.

use std::collections::VecDeque;

use crate::scan::Scan;
use crate::time::Timestamp;

/// Pairing rule and limits; all durations in nanoseconds on the common timebase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SyncConfig {
    /// Nominal frame period of the sensors (50 ms at 20 Hz).
    pub period_ns: i64,
    /// Frames belong to one set when their stamps differ by strictly less than this.
    pub tolerance_ns: i64,
    /// A set missing a stream goes out once the loop clock is this far past its oldest stamp.
    pub timeout_ns: i64,
    /// Frames kept per stream; pushing into a full queue drops the oldest (counted).
    pub queue_depth: usize,
}

impl SyncConfig {
    /// Defaults for a period: tolerance = period / 2 (at most one candidate per stream, see
    /// docs/FUSION.md), timeout = 2 periods (a partner stamped up to half a period later
    /// is complete one period after its stamp, plus half a period for transport), depth 4.
    pub const fn for_period(period_ns: i64) -> Self {
        Self {
            period_ns,
            tolerance_ns: period_ns / 2,
            timeout_ns: period_ns.saturating_mul(2),
            queue_depth: 4,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SyncError {
    #[error("frame sync needs at least one stream")]
    NoStreams,
    #[error("sync config: {field} must be positive, got {value}")]
    NotPositive { field: &'static str, value: i64 },
    #[error("stream {stream} does not exist (frame sync has {n_streams} streams)")]
    UnknownStream { stream: usize, n_streams: usize },
}

/// One synchronised group: `scans[i]` is stream i's frame, `None` when it did not arrive.
#[derive(Clone, Debug)]
pub struct SyncedSet {
    /// Sequence number of the set (0, 1, 2, ...), also the fused frame's `seq`.
    pub seq: u64,
    pub scans: Vec<Option<Scan>>,
    /// Largest minus smallest stamp of the present frames.
    pub pair_error_ns: i64,
    /// The earliest present stamp.
    pub reference: Timestamp,
}

impl SyncedSet {
    pub fn is_complete(&self) -> bool {
        self.scans.iter().all(Option::is_some)
    }
    /// Stream indices whose frame is missing from this set.
    pub fn missing(&self) -> impl Iterator<Item = usize> + '_ {
        self.scans
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.is_none().then_some(i))
    }
}

#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StreamCounters {
    pub received: u64,
    /// Frames that went out in a set.
    pub emitted: u64,
    /// Frames older than what the other streams already provide (lagging stream skipped
    /// ahead), or not newer than the stream's previous frame.
    pub dropped_stale: u64,
    /// Frames pushed out of a full queue.
    pub dropped_overflow: u64,
    /// Sets that went out without this stream.
    pub missing: u64,
}

impl StreamCounters {
    pub fn dropped(&self) -> u64 {
        self.dropped_stale + self.dropped_overflow
    }
}

#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SyncCounters {
    pub sets: u64,
    pub complete_sets: u64,
    pub partial_sets: u64,
    pub streams: Vec<StreamCounters>,
}

/// How one stream relates to the set anchored at the oldest queued frame.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Its head frame is within tolerance of the anchor.
    Member,
    /// Its head frame is later than the anchor's window: it has nothing for this set.
    Passed,
    /// Nothing queued: its frame may still come, until the timeout.
    Waiting,
}

/// The synchronisation stage: `push` frames as they are assembled, `poll` with the loop's
/// clock until it returns `None`, sleep until `poll_timeout`.
#[derive(Debug)]
pub struct FrameSync {
    cfg: SyncConfig,
    queues: Vec<VecDeque<Scan>>,
    last_reference: Option<Timestamp>,
    counters: SyncCounters,
}

impl FrameSync {
    pub fn new(n_streams: usize, cfg: SyncConfig) -> Result<Self, SyncError> {
        if n_streams == 0 {
            return Err(SyncError::NoStreams);
        }
        for (field, value) in [
            ("period_ns", cfg.period_ns),
            ("tolerance_ns", cfg.tolerance_ns),
            ("timeout_ns", cfg.timeout_ns),
            (
                "queue_depth",
                i64::try_from(cfg.queue_depth).unwrap_or(i64::MAX),
            ),
        ] {
            if value <= 0 {
                return Err(SyncError::NotPositive { field, value });
            }
        }
        Ok(Self {
            cfg,
            queues: (0..n_streams)
                .map(|_| VecDeque::with_capacity(cfg.queue_depth))
                .collect(),
            last_reference: None,
            counters: SyncCounters {
                streams: vec![StreamCounters::default(); n_streams],
                ..SyncCounters::default()
            },
        })
    }

    pub fn config(&self) -> &SyncConfig {
        &self.cfg
    }

    pub fn counters(&self) -> &SyncCounters {
        &self.counters
    }

    pub fn n_streams(&self) -> usize {
        self.queues.len()
    }

    /// Queues stream `stream`'s next assembled frame (in stamp order per stream).
    pub fn push(&mut self, stream: usize, scan: Scan) -> Result<(), SyncError> {
        let n_streams = self.queues.len();
        let (Some(queue), Some(count)) = (
            self.queues.get_mut(stream),
            self.counters.streams.get_mut(stream),
        ) else {
            return Err(SyncError::UnknownStream { stream, n_streams });
        };
        count.received += 1;
        let t = scan.stamp.t;
        // A frame whose set already went out (or would lie before it) can never be paired.
        let behind_emitted = self
            .last_reference
            .is_some_and(|r| t.diff_ns(r) < self.cfg.tolerance_ns);
        let not_newer = queue.back().is_some_and(|b| t <= b.stamp.t);
        if behind_emitted || not_newer {
            count.dropped_stale += 1;
            return Ok(());
        }
        if queue.len() >= self.cfg.queue_depth {
            queue.pop_front();
            count.dropped_overflow += 1;
        }
        queue.push_back(scan);
        Ok(())
    }

    /// Emits the next synchronised set if one is decided at loop time `now`; call again
    /// until it returns `None`.
    pub fn poll(&mut self, now: Timestamp) -> Option<SyncedSet> {
        loop {
            let (anchor, t0) = self.anchor()?;
            let waiting = (0..self.queues.len()).any(|j| self.role(j, t0) == Role::Waiting);
            if waiting && now.diff_ns(t0) < self.cfg.timeout_ns {
                return None;
            }
            let members = (0..self.queues.len())
                .filter(|&j| self.role(j, t0) == Role::Member)
                .count();
            if members == 1 && !waiting && self.queues.len() > 1 {
                // Every other stream has moved past this frame: its stream lags, skip ahead.
                // The decision compares current stamps only, so no correction accumulates.
                self.queues[anchor].pop_front();
                self.counters.streams[anchor].dropped_stale += 1;
                continue;
            }
            return Some(self.emit(t0));
        }
    }

    /// When `poll` next has something to do: a time at or before the loop's clock means
    /// now; `None` means only a `push` can change anything.
    pub fn poll_timeout(&self) -> Option<Timestamp> {
        let (_, t0) = self.anchor()?;
        let waiting = (0..self.queues.len()).any(|j| self.role(j, t0) == Role::Waiting);
        Some(if waiting {
            t0.saturating_add_ns(self.cfg.timeout_ns)
        } else {
            t0
        })
    }

    /// Forgets queued frames and the last emitted time (after a clock jump or a replay restart).
    pub fn reset(&mut self) {
        self.queues.iter_mut().for_each(VecDeque::clear);
        self.last_reference = None;
    }

    /// The oldest queued frame across streams (ties: lowest stream index).
    fn anchor(&self) -> Option<(usize, Timestamp)> {
        self.queues
            .iter()
            .enumerate()
            .filter_map(|(i, q)| q.front().map(|s| (i, s.stamp.t)))
            .min_by_key(|&(i, t)| (t, i))
    }

    fn role(&self, stream: usize, t0: Timestamp) -> Role {
        match self.queues[stream].front() {
            None => Role::Waiting,
            Some(s) if s.stamp.t.diff_ns(t0) < self.cfg.tolerance_ns => Role::Member,
            Some(_) => Role::Passed,
        }
    }

    fn emit(&mut self, t0: Timestamp) -> SyncedSet {
        let mut scans = Vec::with_capacity(self.queues.len());
        let mut latest = t0;
        for j in 0..self.queues.len() {
            let scan = if self.role(j, t0) == Role::Member {
                self.queues[j].pop_front()
            } else {
                None
            };
            let count = &mut self.counters.streams[j];
            match &scan {
                Some(s) => {
                    count.emitted += 1;
                    latest = latest.max(s.stamp.t);
                }
                None => count.missing += 1,
            }
            scans.push(scan);
        }
        let set = SyncedSet {
            seq: self.counters.sets,
            scans,
            pair_error_ns: latest.diff_ns(t0),
            reference: t0,
        };
        self.counters.sets += 1;
        if set.is_complete() {
            self.counters.complete_sets += 1;
        } else {
            self.counters.partial_sets += 1;
        }
        self.last_reference = Some(t0);
        set
    }
}

#[cfg(test)]
#[path = "sync_tests.rs"]
mod tests;
