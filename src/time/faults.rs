//! Clock-step detection on (sensor time, receive time) pairs against the envelope fit:
//! queueing only delays, so pairs *below* the floor mean a step at once (confirmed by a
//! few in a row), while pairs *above* it are a step only when none comes back down for a
//! whole second of host time (queueing bursts always drain).

/// Pairs below the floor in a row that confirm a step.
const BELOW_CONFIRM: u32 = 3;
/// Host time all pairs must stay above the floor to confirm a step.
const ABOVE_CONFIRM_NS: i64 = 1_000_000_000;
/// ... and at least this many pairs.
const ABOVE_CONFIRM_PAIRS: u32 = 3;
/// Pairs above the floor become a suspicion (flagged) only after this much host time: a
/// single late packet or a short burst is queueing, not a clock fault.
const ABOVE_SUSPECT_NS: i64 = 100_000_000;

/// What one pair says about the clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultEvent {
    /// Inside the envelope.
    Normal,
    /// Outside it, not yet confirmed: keep the old model, flag the stamps.
    Suspect,
    /// A confirmed step; the new model starts from this (sensor, host) pair, the lowest
    /// delay seen since the step began.
    Step { sensor_ns: i64, host_ns: i64 },
}

#[derive(Clone, Debug, Default)]
pub struct StepDetector {
    below: u32,
    above: u32,
    above_since_host_ns: Option<i64>,
    last_host_ns: i64,
    /// Lowest-delay pair since the suspicion began.
    seed: Option<(i64, i64)>,
}

impl StepDetector {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Pairs are below the floor, or have stayed above it long enough to doubt the clock.
    pub fn is_suspect(&self) -> bool {
        self.below > 0
            || self
                .above_since_host_ns
                .is_some_and(|t0| self.last_host_ns.wrapping_sub(t0) >= ABOVE_SUSPECT_NS)
    }

    /// `residual_ns`: the pair's delay minus the fit's floor there; `threshold_ns`: how far
    /// outside the floor counts (the caller's step size of interest, several sigma).
    pub fn check(
        &mut self,
        sensor_ns: i64,
        host_ns: i64,
        residual_ns: f64,
        threshold_ns: f64,
    ) -> FaultEvent {
        self.last_host_ns = host_ns;
        let below = residual_ns < -threshold_ns;
        let above = residual_ns > threshold_ns;
        if !below && !above {
            self.reset();
            return FaultEvent::Normal;
        }
        if below {
            self.above = 0;
            self.above_since_host_ns = None;
            if self.below == 0 {
                self.seed = None;
            }
            self.below += 1;
        } else {
            if self.below > 0 {
                self.seed = None;
            }
            self.below = 0;
            self.above += 1;
            self.above_since_host_ns.get_or_insert(host_ns);
        }
        let delay = host_ns.wrapping_sub(sensor_ns);
        match self.seed {
            Some((s, h)) if h.wrapping_sub(s) <= delay => {}
            _ => self.seed = Some((sensor_ns, host_ns)),
        }
        let confirmed = self.below >= BELOW_CONFIRM
            || (self.above >= ABOVE_CONFIRM_PAIRS
                && self
                    .above_since_host_ns
                    .is_some_and(|t0| host_ns.wrapping_sub(t0) >= ABOVE_CONFIRM_NS));
        match (confirmed, self.seed) {
            (true, Some((sensor_ns, host_ns))) => {
                self.reset();
                FaultEvent::Step { sensor_ns, host_ns }
            }
            _ => FaultEvent::Suspect,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn below_confirms_after_three() {
        let mut d = StepDetector::new();
        assert_eq!(d.check(0, 100, 0.0, 10.0), FaultEvent::Normal);
        assert_eq!(d.check(1, 50, -60.0, 10.0), FaultEvent::Suspect);
        assert_eq!(d.check(2, 48, -65.0, 10.0), FaultEvent::Suspect);
        assert_eq!(
            d.check(3, 52, -60.0, 10.0),
            FaultEvent::Step {
                sensor_ns: 2,
                host_ns: 48
            }
        );
        assert!(!d.is_suspect());
        assert_eq!(d.check(4, 40, -60.0, 10.0), FaultEvent::Suspect);
        assert!(d.is_suspect());
    }

    #[test]
    fn one_outlier_is_only_suspect() {
        let mut d = StepDetector::new();
        assert_eq!(d.check(1, 50, -60.0, 10.0), FaultEvent::Suspect);
        assert_eq!(d.check(2, 100, 1.0, 10.0), FaultEvent::Normal);
        assert_eq!(d.check(3, 50, -60.0, 10.0), FaultEvent::Suspect);
    }

    #[test]
    fn above_needs_a_whole_second() {
        let mut d = StepDetector::new();
        let ms = 1_000_000;
        for k in 0..=9 {
            let t = k * 100 * ms;
            assert_eq!(d.check(t, t + 5 * ms, 5e6, 1e6), FaultEvent::Suspect, "{k}");
            assert_eq!(d.is_suspect(), k >= 1, "{k}");
        }
        // A burst drained: one pair back at the floor clears the suspicion.
        assert_eq!(d.check(1000 * ms, 1000 * ms, 0.0, 1e6), FaultEvent::Normal);
        for k in 0..10 {
            let t = (2000 + k * 100) * ms;
            assert_eq!(d.check(t, t + 5 * ms, 5e6, 1e6), FaultEvent::Suspect);
        }
        let t = 3100 * ms;
        assert_eq!(
            d.check(t, t + 4 * ms, 4e6, 1e6),
            FaultEvent::Step {
                sensor_ns: t,
                host_ns: t + 4 * ms
            }
        );
    }
}
