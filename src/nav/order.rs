//! Sample-time order for the nav stream. Devices report out of arrival order (an Xsens
//! GNSS message is stamped ~42 ms before the IMU message sent just before it), so records
//! wait in a heap until the newest stamp seen is a window past them. The release point
//! depends only on the records, never on read sizes or wall time: replay output is the
//! same at any chunk size.

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

use crate::time::Timestamp;

use super::NavRecord;

/// Records held longer than this behind the newest stamp are released.
pub const DEFAULT_WINDOW_NS: i64 = 500_000_000;
/// Held records beyond this are released oldest first (a device whose clock runs far
/// ahead of another's must not grow the heap without bound).
const MAX_PENDING: usize = 16_384;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct OrderStats {
    pub released: u64,
    /// Records older than what had already been released: sent on at once, out of order.
    pub late: u64,
    /// Records released early because too many were held.
    pub overflow: u64,
}

struct Pending {
    t: Timestamp,
    seq: u64,
    record: NavRecord,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        (self.t, self.seq) == (other.t, other.seq)
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.t, self.seq).cmp(&(other.t, other.seq))
    }
}

pub struct NavOrder {
    heap: BinaryHeap<Reverse<Pending>>,
    seq: u64,
    window_ns: i64,
    newest: Option<Timestamp>,
    released_until: Option<Timestamp>,
    stats: OrderStats,
}

impl NavOrder {
    pub fn new(window_ns: i64) -> Self {
        Self {
            heap: BinaryHeap::new(),
            seq: 0,
            window_ns,
            newest: None,
            released_until: None,
            stats: OrderStats::default(),
        }
    }

    pub fn stats(&self) -> OrderStats {
        self.stats
    }

    /// Takes one record; calls `out` with every record now due, in sample-time order
    /// (ties in arrival order).
    pub fn push(&mut self, record: NavRecord, out: &mut impl FnMut(NavRecord)) {
        let t = record.stamp.t;
        if self.released_until.is_some_and(|r| t < r) {
            self.stats.late += 1;
            self.stats.released += 1;
            out(record);
            return;
        }
        self.newest = Some(self.newest.map_or(t, |n| n.max(t)));
        self.seq += 1;
        self.heap.push(Reverse(Pending {
            t,
            seq: self.seq,
            record,
        }));
        let due = self
            .newest
            .map_or(t, |n| n.saturating_add_ns(-self.window_ns));
        self.release(Some(due), out);
        while self.heap.len() > MAX_PENDING {
            self.stats.overflow += 1;
            self.pop_one(out);
        }
    }

    /// Releases everything held (end of input).
    pub fn flush(&mut self, out: &mut impl FnMut(NavRecord)) {
        self.release(None, out);
    }

    fn release(&mut self, due: Option<Timestamp>, out: &mut impl FnMut(NavRecord)) {
        while let Some(Reverse(p)) = self.heap.peek() {
            if due.is_some_and(|d| p.t > d) {
                break;
            }
            self.pop_one(out);
        }
    }

    fn pop_one(&mut self, out: &mut impl FnMut(NavRecord)) {
        if let Some(Reverse(p)) = self.heap.pop() {
            self.released_until = Some(self.released_until.map_or(p.t, |r| r.max(p.t)));
            self.stats.released += 1;
            out(p.record);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::{ImuSample, NavData};
    use crate::time::{ClockSource, Stamp};

    fn rec(t: i64, n: u16) -> NavRecord {
        NavRecord {
            device: "imu".into(),
            stamp: Stamp::new(Timestamp::from_ns(t), 0, ClockSource::Gnss),
            data: NavData::Imu(ImuSample {
                acc_mps2: None,
                gyro_radps: None,
                free_acc_mps2: None,
                packet_counter: Some(n),
            }),
        }
    }

    #[test]
    fn releases_in_sample_time_order_after_the_window() {
        let mut o = NavOrder::new(100);
        let mut got = Vec::new();
        let mut out = |r: NavRecord| got.push(r.stamp.t.ns());
        for (t, n) in [(10, 0), (20, 1), (5, 2), (20, 3), (130, 4), (300, 5)] {
            o.push(rec(t, n), &mut out);
        }
        // 300 - 100 = 200 released everything up to 130.
        assert_eq!(got, [5, 10, 20, 20, 130]);
        o.push(rec(100, 6), &mut out);
        o.flush(&mut out);
        assert_eq!(got, [5, 10, 20, 20, 130, 100, 300]);
        assert_eq!(o.stats().late, 1);
        assert_eq!(o.stats().released, 7);
    }
}
