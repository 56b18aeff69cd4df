//! Sample-time order for the nav stream. Devices report out of arrival order (an Xsens
//! GNSS message is stamped ~42 ms before the IMU message sent just before it), and several
//! devices interleave, so records wait in a heap until every device's newest stamp is a
//! window past them. In replay the release point depends only on the records, never on
//! read sizes: output is the same at any chunk size. Live, a silent device must not hold
//! the others back, so the loop also releases what is older than a bound of host time.

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;
use std::sync::Arc;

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

/// One device feeding the stage: its newest stamp, and whether it has ended (a log read
/// to its end no longer holds the others back).
struct Source {
    name: Arc<str>,
    newest: Option<Timestamp>,
    done: bool,
}

pub struct NavOrder {
    heap: BinaryHeap<Reverse<Pending>>,
    seq: u64,
    window_ns: i64,
    sources: Vec<Source>,
    released_until: Option<Timestamp>,
    stats: OrderStats,
}

impl NavOrder {
    pub fn new(window_ns: i64) -> Self {
        Self {
            heap: BinaryHeap::new(),
            seq: 0,
            window_ns,
            sources: Vec::new(),
            released_until: None,
            stats: OrderStats::default(),
        }
    }

    pub fn stats(&self) -> OrderStats {
        self.stats
    }

    /// Announces a device whose records are to come (replay: every device with a log), so
    /// nothing is released before it has said how far it is.
    pub fn expect(&mut self, device: &str) {
        self.source(device);
    }

    /// A device has no more records (its log ended).
    pub fn source_done(&mut self, device: &str, out: &mut impl FnMut(NavRecord)) {
        self.source(device).done = true;
        self.release_due(out);
    }

    /// Releases everything stamped before `t` whatever the devices say (live: the loop's
    /// bound on how long a record may wait for a silent device).
    pub fn release_before(&mut self, t: Timestamp, out: &mut impl FnMut(NavRecord)) {
        while let Some(Reverse(p)) = self.heap.peek() {
            if p.t >= t {
                break;
            }
            self.pop_one(out);
        }
    }

    fn source(&mut self, device: &str) -> &mut Source {
        let i = match self.sources.iter().position(|s| &*s.name == device) {
            Some(i) => i,
            None => {
                self.sources.push(Source {
                    name: device.into(),
                    newest: None,
                    done: false,
                });
                self.sources.len() - 1
            }
        };
        &mut self.sources[i]
    }

    /// The release point: a window before the slowest running device's newest stamp;
    /// `None` (hold all) while a running device has said nothing; everything once all ended.
    fn due(&self) -> Option<Option<Timestamp>> {
        let mut due: Option<Timestamp> = None;
        let mut running = false;
        for s in self.sources.iter().filter(|s| !s.done) {
            running = true;
            let n = s.newest?;
            due = Some(due.map_or(n, |d| d.min(n)));
        }
        if !running {
            return Some(None);
        }
        due.map(|d| Some(d.saturating_add_ns(-self.window_ns)))
    }

    fn release_due(&mut self, out: &mut impl FnMut(NavRecord)) {
        if let Some(due) = self.due() {
            self.release(due, out);
        }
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
        let source = self.source(&record.device);
        source.newest = Some(source.newest.map_or(t, |n| n.max(t)));
        self.seq += 1;
        self.heap.push(Reverse(Pending {
            t,
            seq: self.seq,
            record,
        }));
        self.release_due(out);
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
        rec_of("imu", t, n)
    }

    fn rec_of(device: &str, t: i64, n: u16) -> NavRecord {
        NavRecord {
            device: device.into(),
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
        let got = std::cell::RefCell::new(Vec::new());
        let mut out = |r: NavRecord| got.borrow_mut().push(r.stamp.t.ns());
        for (t, n) in [(10, 0), (20, 1), (5, 2), (20, 3), (130, 4), (300, 5)] {
            o.push(rec(t, n), &mut out);
        }
        // 300 - 100 = 200 released everything up to 130.
        assert_eq!(*got.borrow(), [5, 10, 20, 20, 130]);
        o.push(rec(100, 6), &mut out);
        o.flush(&mut out);
        assert_eq!(*got.borrow(), [5, 10, 20, 20, 130, 100, 300]);
        assert_eq!(o.stats().late, 1);
        assert_eq!(o.stats().released, 7);
    }

    #[test]
    fn waits_for_every_expected_device() {
        let mut o = NavOrder::new(100);
        o.expect("gnss");
        o.expect("imu");
        let got = std::cell::RefCell::new(Vec::new());
        let mut out = |r: NavRecord| {
            got.borrow_mut()
                .push((r.device.to_string(), r.stamp.t.ns()))
        };
        // The GNSS log is read first and runs far ahead: nothing leaves until the IMU has
        // spoken, then only what both have passed.
        for t in [1000, 2000, 3000] {
            o.push(rec_of("gnss", t, 0), &mut out);
        }
        o.push(rec_of("imu", 900, 0), &mut out);
        o.push(rec_of("imu", 1500, 1), &mut out);
        o.source_done("imu", &mut out);
        o.source_done("gnss", &mut out);
        let times: Vec<i64> = got.borrow().iter().map(|g| g.1).collect();
        assert_eq!(times, [900, 1000, 1500, 2000, 3000]);
        assert_eq!(o.stats().late, 0);
    }

    #[test]
    fn live_bound_releases_behind_a_silent_device() {
        let mut o = NavOrder::new(100);
        o.expect("silent");
        let got = std::cell::RefCell::new(Vec::new());
        let mut out = |r: NavRecord| got.borrow_mut().push(r.stamp.t.ns());
        o.push(rec(10, 0), &mut out);
        o.push(rec(20, 1), &mut out);
        assert!(got.borrow().is_empty());
        o.release_before(Timestamp::from_ns(15), &mut out);
        assert_eq!(*got.borrow(), [10]);
    }
}
