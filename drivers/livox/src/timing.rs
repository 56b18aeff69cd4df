//! Point-interval estimator: the real sample step differs from the nominal one (Tele-15 under
//! PTP: about 4 160 ns, not 4 167), so it is measured as the slope of consecutive packet
//! stamps over a window of contiguous packets on one clock.

use crate::data::time::{ClockKind, SensorTime};

/// Packets in the regression window (64 x 96 samples x 4.167 us = 25.6 ms of baseline).
const WINDOW: usize = 64;
/// Packets needed before the estimate is used.
const MIN_PACKETS: usize = 8;
/// A gap further than this from the nominal step (in 1/1000) breaks contiguity: packet loss,
/// a clock jump, a PPS restart.
const TOLERANCE_PERMILLE: u64 = 100;

/// Slope of packet stamps against sample count, over the last `WINDOW` contiguous packets.
#[derive(Clone, Debug)]
pub struct IntervalEstimator {
    nominal_ps: u64,
    /// (stamp ns, samples in that packet), oldest first from `head`.
    ring: [(u64, u32); WINDOW],
    head: usize,
    len: usize,
    /// Sum of the samples of every packet in the window but the newest.
    samples_before_newest: u64,
    clock: Option<ClockKind>,
    /// Times the window was restarted (gaps, clock changes, rewinds).
    pub resets: u64,
}

impl IntervalEstimator {
    pub fn new(nominal_ps: u64) -> IntervalEstimator {
        IntervalEstimator {
            nominal_ps,
            ring: [(0, 0); WINDOW],
            head: 0,
            len: 0,
            samples_before_newest: 0,
            clock: None,
            resets: 0,
        }
    }

    #[inline]
    fn newest(&self) -> Option<(u64, u32)> {
        (self.len > 0).then(|| self.ring[(self.head + self.len - 1) % WINDOW])
    }

    fn restart(&mut self, stamp: u64, samples: u32, clock: ClockKind) {
        if self.len > 0 {
            self.resets += 1;
        }
        self.head = 0;
        self.len = 1;
        self.ring[0] = (stamp, samples);
        self.samples_before_newest = 0;
        self.clock = Some(clock);
    }

    /// Feeds the stamp of a point packet and its sample count.
    #[inline]
    pub fn observe(&mut self, time: SensorTime, samples: u32) {
        if matches!(time.clock, ClockKind::Unknown(_)) || samples == 0 {
            return;
        }
        let Some((last, last_samples)) = self.newest() else {
            return self.restart(time.ns, samples, time.clock);
        };
        let expected = u64::from(last_samples) * self.nominal_ps / 1000;
        let tol = expected * TOLERANCE_PERMILLE / 1000;
        let contiguous = self.clock == Some(time.clock)
            && time.ns > last
            && (time.ns - last).abs_diff(expected) <= tol;
        if !contiguous {
            return self.restart(time.ns, samples, time.clock);
        }
        if self.len == WINDOW {
            let (_, oldest_samples) = self.ring[self.head];
            self.samples_before_newest -= u64::from(oldest_samples);
            self.head = (self.head + 1) % WINDOW;
            self.len -= 1;
        }
        self.samples_before_newest += u64::from(last_samples);
        self.ring[(self.head + self.len) % WINDOW] = (time.ns, samples);
        self.len += 1;
    }

    /// Estimated sample interval in ps, once `MIN_PACKETS` contiguous packets were seen.
    #[inline]
    pub fn interval_ps(&self) -> Option<u64> {
        if self.len < MIN_PACKETS || self.samples_before_newest == 0 {
            return None;
        }
        let (oldest, _) = self.ring[self.head];
        let (newest, _) = self.newest()?;
        Some((newest - oldest) * 1000 / self.samples_before_newest)
    }

    /// Packets in the current window.
    pub fn window_len(&self) -> usize {
        self.len
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ptp(ns: u64) -> SensorTime {
        SensorTime {
            ns,
            clock: ClockKind::Ptp,
        }
    }

    #[test]
    fn measures_a_slow_step() {
        let mut e = IntervalEstimator::new(4_167_000);
        let mut t = 1_000_000_000u64;
        for i in 0..100u64 {
            // True step 4 160 ns with +-1.5 us of jitter on every stamp.
            let jitter = [0i64, 1500, -1500, 700][(i % 4) as usize];
            e.observe(ptp(t.saturating_add_signed(jitter)), 96);
            t += 96 * 4160;
            if i < 7 {
                assert_eq!(e.interval_ps(), None);
            }
        }
        let ps = e.interval_ps().unwrap();
        assert!(ps.abs_diff(4_160_000) < 1_000, "{ps}");
    }

    #[test]
    fn gaps_and_clock_changes_restart() {
        let mut e = IntervalEstimator::new(4_167_000);
        for i in 0..10u64 {
            e.observe(ptp(i * 400_000), 96);
        }
        assert!(e.interval_ps().is_some());
        // One packet lost: 800 us gap.
        e.observe(ptp(10 * 400_000 + 400_000), 96);
        assert_eq!((e.window_len(), e.resets, e.interval_ps()), (1, 1, None));
        e.observe(
            SensorTime {
                ns: 5_200_000,
                clock: ClockKind::GpsUtc,
            },
            96,
        );
        assert_eq!(e.resets, 2);
        // Rewind (PPS restart).
        e.observe(
            SensorTime {
                ns: 100,
                clock: ClockKind::GpsUtc,
            },
            96,
        );
        assert_eq!(e.resets, 3);
    }
}
