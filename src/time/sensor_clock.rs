//! Puts one sensor's own timestamps on the common timebase. PTP stamps map directly
//! (with the grandmaster's timescale named in config); free-running counters are mapped
//! to the host clock by the lower-envelope estimator over (sensor time, receive time).

use super::envelope::EnvelopeEstimator;
use super::{ClockSource, Stamp, Timestamp};

/// Below this a "PTP" stamp is still the counter since power-on (before the first sync):
/// 2001-09-09 in ns since 1970.
const EPOCH_PLAUSIBLE_NS: u64 = 1_000_000_000_000_000_000;

/// Ouster MAN1: a PTP-locked sensor is within 50 us of its master.
const PTP_SIGMA_NS: i64 = 50_000;

/// How the sensor's clock is disciplined, from its metadata (`timestamp_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorTimebase {
    /// PTP-disciplined; `utc` says the grandmaster distributes UTC rather than TAI.
    Ptp { utc: bool },
    /// A counter that only the host clock can place (internal oscillator, unlocked sync).
    FreeRunning,
}

/// Maps a sensor's raw nanosecond stamps to [`Stamp`]s.
#[derive(Clone, Debug)]
pub struct SensorClock {
    timebase: SensorTimebase,
    host_sigma_ns: i64,
    estimator: EnvelopeEstimator,
    /// The newest observed stamp needed the estimator (a PTP sensor not yet locked).
    unlocked: bool,
}

impl SensorClock {
    pub fn new(timebase: SensorTimebase, host_sigma_ns: i64) -> Self {
        Self {
            timebase,
            host_sigma_ns,
            estimator: EnvelopeEstimator::new(),
            unlocked: false,
        }
    }

    pub fn timebase(&self) -> SensorTimebase {
        self.timebase
    }

    pub fn estimator(&self) -> &EnvelopeEstimator {
        &self.estimator
    }

    /// Feeds one (sensor stamp, host receive time) pair, e.g. a packet's last column.
    pub fn observe(&mut self, sensor_ns: u64, host_rx: Timestamp) {
        self.unlocked = self.is_free_running(sensor_ns);
        if self.unlocked {
            self.estimator.push(sensor_ns as i64, host_rx.ns());
        }
    }

    /// What the stamps are, in words, for reports.
    pub fn describe(&self) -> &'static str {
        match (self.timebase, self.unlocked) {
            (SensorTimebase::FreeRunning, _) => "free-running, mapped to the host clock",
            (SensorTimebase::Ptp { .. }, true) => {
                "PTP mode but not locked (counter since boot), mapped to the host clock"
            }
            (SensorTimebase::Ptp { utc: false }, false) => "PTP (grandmaster on TAI)",
            (SensorTimebase::Ptp { utc: true }, false) => "PTP (grandmaster on UTC)",
        }
    }

    fn is_free_running(&self, sensor_ns: u64) -> bool {
        match self.timebase {
            SensorTimebase::FreeRunning => true,
            SensorTimebase::Ptp { .. } => sensor_ns < EPOCH_PLAUSIBLE_NS,
        }
    }

    /// The common-timebase stamp of a sensor time; `None` before any observation of a
    /// free-running clock.
    pub fn map(&self, sensor_ns: u64) -> Option<Stamp> {
        if !self.is_free_running(sensor_ns) {
            let SensorTimebase::Ptp { utc } = self.timebase else {
                return None;
            };
            let ns = i64::try_from(sensor_ns).ok()?;
            let t = if utc {
                Timestamp::from_unix_utc_ns(ns)
            } else {
                Timestamp::from_ns(ns)
            };
            return Some(Stamp::new(t, PTP_SIGMA_NS, ClockSource::Ptp));
        }
        let fit = self.estimator.fit()?;
        let t = fit.map(i64::try_from(sensor_ns).ok()?);
        // The host's own error dominates; the fit's spread adds to it.
        let sigma = self.host_sigma_ns + fit.sigma_ns as i64;
        Some(Stamp::new(
            Timestamp::from_ns(t),
            sigma,
            ClockSource::FreeRunning,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ptp_tai_and_utc() {
        let tai = SensorClock::new(SensorTimebase::Ptp { utc: false }, 0);
        let s = tai.map(1_700_000_000_000_000_000).unwrap();
        assert_eq!(s.t.ns(), 1_700_000_000_000_000_000);
        assert_eq!(s.source, ClockSource::Ptp);
        let utc = SensorClock::new(SensorTimebase::Ptp { utc: true }, 0);
        let s = utc.map(1_700_000_000_000_000_000).unwrap();
        assert_eq!(s.t.ns(), 1_700_000_037_000_000_000);
    }

    #[test]
    fn unlocked_ptp_counter_is_free_running() {
        let mut c = SensorClock::new(SensorTimebase::Ptp { utc: false }, 1_000);
        assert!(c.map(5_000_000_000).is_none());
        c.observe(5_000_000_000, Timestamp::from_ns(1_700_000_000_000_000_000));
        let s = c.map(5_000_000_000).unwrap();
        assert_eq!(s.source, ClockSource::FreeRunning);
        assert_eq!(s.t.ns(), 1_700_000_000_000_000_000);
    }
}
