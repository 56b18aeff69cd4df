//! Puts one sensor's own timestamps on the common timebase. PTP stamps map directly
//! (with the grandmaster's timescale named in config); free-running counters are mapped
//! to the host clock by the lower-envelope estimator over (sensor time, receive time).
//! The estimator runs for PTP sensors too, as a monitor: steps between the sensor and the
//! host, a PTP clock falling back to its boot counter, or drifting against a synchronised
//! host are faults, flagged on the stamps they touch, after which the model re-converges.

use super::envelope::{ClockFit, EnvelopeEstimator};
use super::faults::{FaultEvent, StepDetector};
use super::host::HostClock;
use super::{ClockFlags, ClockSource, Stamp, Timestamp};

/// Below this a "PTP" stamp is still the counter since power-on (before the first sync):
/// 2001-09-09 in ns since 1970.
const EPOCH_PLAUSIBLE_NS: u64 = 1_000_000_000_000_000_000;

/// Ouster MAN1: a PTP-locked sensor is within 50 us of its master.
const PTP_SIGMA_NS: i64 = 50_000;

/// Steps smaller than this (or than [`STEP_SIGMAS`] fit sigmas) are absorbed as offset
/// changes: host receive times cannot see them through queueing jitter.
const MIN_STEP_NS: f64 = 1_000_000.0;
const STEP_SIGMAS: f64 = 8.0;
/// Stamps made within this host time after a confirmed step carry [`ClockFlags::STEP`]:
/// the frame that spans the step is finished and mapped within it.
const STEP_HOLD_NS: i64 = 1_000_000_000;
/// A PTP clock and a synchronised host agree in rate within a few ppm; beyond this over
/// [`DRIFT_SPAN_NS`] the sensor is free-running on its oscillator (lost master, holdover).
const MAX_LOCKED_SKEW: f64 = 20e-6;
const DRIFT_SPAN_NS: i64 = 10_000_000_000;

/// How the sensor's clock is disciplined, from its metadata (`timestamp_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorTimebase {
    /// PTP-disciplined; `utc` says the grandmaster distributes UTC rather than TAI.
    Ptp { utc: bool },
    /// A counter that only the host clock can place (internal oscillator, unlocked sync).
    FreeRunning,
}

/// Faults seen on one sensor's clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ClockFaultCounts {
    /// Confirmed steps (each restarted the model).
    pub steps: u64,
    /// Episodes of pairs outside the envelope (confirmed or not).
    pub suspects: u64,
    /// Times a PTP-mode sensor went from locked to not locked.
    pub sync_losses: u64,
    /// Stamps beyond the i64 nanosecond range, ignored.
    pub invalid: u64,
}

/// Maps a sensor's raw nanosecond stamps to [`Stamp`]s.
#[derive(Clone, Debug)]
pub struct SensorClock {
    timebase: SensorTimebase,
    host: HostClock,
    estimator: EnvelopeEstimator,
    detector: StepDetector,
    /// The newest observed stamp needed the estimator (a PTP sensor not yet locked).
    unlocked: bool,
    /// Somebody who can see the sensor's lock state (HTTP API, status packets) says lost.
    lock_lost_hint: bool,
    /// PTP stamps drift against the synchronised host.
    drifting: bool,
    last_sensor_ns: Option<i64>,
    last_host_ns: i64,
    step_until_host_ns: Option<i64>,
    faults: ClockFaultCounts,
}

impl SensorClock {
    pub fn new(timebase: SensorTimebase, host: HostClock) -> Self {
        Self {
            timebase,
            host,
            estimator: EnvelopeEstimator::new(),
            detector: StepDetector::new(),
            unlocked: false,
            lock_lost_hint: false,
            drifting: false,
            last_sensor_ns: None,
            last_host_ns: 0,
            step_until_host_ns: None,
            faults: ClockFaultCounts::default(),
        }
    }

    pub fn timebase(&self) -> SensorTimebase {
        self.timebase
    }

    pub fn estimator(&self) -> &EnvelopeEstimator {
        &self.estimator
    }

    pub fn host(&self) -> &HostClock {
        &self.host
    }

    pub fn faults(&self) -> ClockFaultCounts {
        self.faults
    }

    /// The host clock's newest state (from [`super::host::probe`] in live runs).
    pub fn set_host(&mut self, host: HostClock) {
        self.host = host;
    }

    /// What a lock-state source (Ouster `/api/v1/time/ptp`, Livox status) says.
    pub fn set_lock_lost(&mut self, lost: bool) {
        if lost && !self.lock_lost_hint && !self.unlocked {
            self.faults.sync_losses += 1;
        }
        self.lock_lost_hint = lost;
    }

    /// The fit the stamps are mapped with, `None` while they need none (PTP locked).
    pub fn mapping_fit(&self) -> Option<ClockFit> {
        if self.maps_directly() {
            None
        } else {
            self.estimator.fit()
        }
    }

    /// The host-vs-sensor fit, also for PTP sensors (monitor).
    pub fn host_fit(&self) -> Option<ClockFit> {
        self.estimator.fit()
    }

    fn maps_directly(&self) -> bool {
        matches!(self.timebase, SensorTimebase::Ptp { .. })
            && !self.unlocked
            && !self.lock_lost_hint
            && !self.drifting
    }

    /// Feeds one (sensor stamp, host receive time) pair, e.g. a packet's last column.
    pub fn observe(&mut self, sensor_ns: u64, host_rx: Timestamp) {
        let Ok(s) = i64::try_from(sensor_ns) else {
            self.faults.invalid += 1;
            return;
        };
        let h = host_rx.ns();
        let unlocked = self.is_free_running(sensor_ns);
        if self.last_sensor_ns.is_some() && unlocked != self.unlocked {
            // PTP lock gained or lost: the counter changed base, a new model starts.
            if unlocked {
                self.faults.sync_losses += 1;
            }
            self.restart(s, h, false);
        } else if self
            .last_sensor_ns
            .is_some_and(|last| s < last.saturating_sub(MIN_STEP_NS as i64))
        {
            // A clock never runs backwards: reboot or backward jump, no need to wait.
            self.faults.suspects += 1;
            self.restart(s, h, true);
        } else if let Some(fit) = self.estimator.fit() {
            let residual = h.wrapping_sub(s).wrapping_sub(fit.base_ns) as f64 - fit.floor_rel(s);
            let threshold = MIN_STEP_NS.max(STEP_SIGMAS * fit.sigma_at(s));
            let was_suspect = self.detector.is_suspect();
            match self.detector.check(s, h, residual, threshold) {
                FaultEvent::Normal => self.estimator.push(s, h),
                FaultEvent::Suspect => {
                    if !was_suspect && self.detector.is_suspect() {
                        self.faults.suspects += 1;
                    }
                }
                FaultEvent::Step { sensor_ns, host_ns } => {
                    // While the model is young, pairs below its floor are the first
                    // unqueued packets after a queued start as often as a step: start
                    // again without calling it a fault (its stamps say converging).
                    let fault = fit.skew_fitted || residual > 0.0;
                    self.restart(sensor_ns, host_ns, fault);
                    if sensor_ns != s {
                        self.estimator.push(s, h);
                    }
                }
            }
        } else {
            self.estimator.push(s, h);
        }
        self.unlocked = unlocked;
        self.last_sensor_ns = Some(s);
        self.last_host_ns = h;
        self.drifting = self.is_drifting();
    }

    fn restart(&mut self, s: i64, h: i64, step: bool) {
        self.estimator.reset();
        self.detector.reset();
        self.estimator.push(s, h);
        self.drifting = false;
        if step {
            self.faults.steps += 1;
            self.step_until_host_ns = Some(h.saturating_add(STEP_HOLD_NS));
        }
    }

    fn is_drifting(&self) -> bool {
        if self.unlocked || !matches!(self.timebase, SensorTimebase::Ptp { .. }) {
            return false;
        }
        if !self.host.is_synchronised() {
            return false;
        }
        let drifting = self.estimator.fit().is_some_and(|f| {
            f.skew_fitted && f.span_ns >= DRIFT_SPAN_NS && f.skew.abs() > MAX_LOCKED_SKEW
        });
        drifting || (self.drifting && self.estimator.fit().is_some_and(|f| !f.skew_fitted))
    }

    /// What the stamps are, in words, for reports.
    pub fn describe(&self) -> &'static str {
        match (self.timebase, self.unlocked) {
            (SensorTimebase::FreeRunning, _) => "free-running, mapped to the host clock",
            (SensorTimebase::Ptp { .. }, true) => {
                "PTP mode but not locked (counter since boot), mapped to the host clock"
            }
            (SensorTimebase::Ptp { .. }, false) if self.lock_lost_hint || self.drifting => {
                "PTP mode but lost its master (drifting), mapped to the host clock"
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

    /// Fault flags that hold for any stamp mapped now.
    fn state_flags(&self) -> ClockFlags {
        let mut f = ClockFlags::empty();
        if self.detector.is_suspect() {
            f |= ClockFlags::SUSPECT;
        }
        if self
            .step_until_host_ns
            .is_some_and(|until| self.last_host_ns <= until)
        {
            f |= ClockFlags::STEP;
        }
        f
    }

    /// The common-timebase stamp of a sensor time; `None` before any observation of a
    /// free-running clock.
    pub fn map(&self, sensor_ns: u64) -> Option<Stamp> {
        let ns = i64::try_from(sensor_ns).ok()?;
        let mut flags = self.state_flags();
        if let SensorTimebase::Ptp { utc } = self.timebase
            && !self.is_free_running(sensor_ns)
            && !self.lock_lost_hint
            && !self.drifting
        {
            let t = if utc {
                Timestamp::from_unix_utc_ns(ns)
            } else {
                Timestamp::from_ns(ns)
            };
            return Some(Stamp::new(t, PTP_SIGMA_NS, ClockSource::Ptp).with_flags(flags));
        }
        let fit = self.estimator.fit()?;
        if !fit.skew_fitted {
            flags |= ClockFlags::CONVERGING;
        }
        if matches!(self.timebase, SensorTimebase::Ptp { .. }) {
            flags |= ClockFlags::SYNC_LOST;
        }
        if !self.host.is_synchronised() {
            flags |= ClockFlags::HOST_UNSYNC;
        }
        // The host's own error dominates; the fit's spread adds to it.
        let sigma = self
            .host
            .sigma_ns
            .saturating_add(fit.sigma_at(ns).ceil() as i64);
        Some(
            Stamp::new(
                Timestamp::from_ns(fit.map(ns)),
                sigma,
                ClockSource::FreeRunning,
            )
            .with_flags(flags),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::HostSync;

    fn host() -> HostClock {
        HostClock::configured(1_000)
    }

    #[test]
    fn ptp_tai_and_utc() {
        let tai = SensorClock::new(SensorTimebase::Ptp { utc: false }, host());
        let s = tai.map(1_700_000_000_000_000_000).unwrap();
        assert_eq!(s.t.ns(), 1_700_000_000_000_000_000);
        assert_eq!(s.source, ClockSource::Ptp);
        assert!(s.flags.is_empty());
        let utc = SensorClock::new(SensorTimebase::Ptp { utc: true }, host());
        let s = utc.map(1_700_000_000_000_000_000).unwrap();
        assert_eq!(s.t.ns(), 1_700_000_037_000_000_000);
    }

    #[test]
    fn unlocked_ptp_counter_is_free_running() {
        let mut c = SensorClock::new(SensorTimebase::Ptp { utc: false }, host());
        assert!(c.map(5_000_000_000).is_none());
        c.observe(5_000_000_000, Timestamp::from_ns(1_700_000_000_000_000_000));
        let s = c.map(5_000_000_000).unwrap();
        assert_eq!(s.source, ClockSource::FreeRunning);
        assert_eq!(s.t.ns(), 1_700_000_000_000_000_000);
        assert!(
            s.flags
                .contains(ClockFlags::SYNC_LOST | ClockFlags::CONVERGING)
        );
    }

    #[test]
    fn unsynchronised_host_is_flagged() {
        let h = HostClock::assess(None, None, None, 100_000_000);
        assert_eq!(h.sync, HostSync::Unsynchronised);
        let mut c = SensorClock::new(SensorTimebase::FreeRunning, h);
        c.observe(5_000_000_000, Timestamp::from_ns(1_700_000_000_000_000_000));
        let s = c.map(5_000_000_000).unwrap();
        assert!(s.flags.contains(ClockFlags::HOST_UNSYNC));
        assert!(s.sigma_ns >= 100_000_000);
    }

    #[test]
    fn lock_hint_maps_through_the_host() {
        let mut c = SensorClock::new(SensorTimebase::Ptp { utc: false }, host());
        let base = 1_700_000_000_000_000_000i64;
        for k in 0..100 {
            let t = base + k * 10_000_000;
            c.observe(t as u64, Timestamp::from_ns(t + 30_000));
        }
        c.set_lock_lost(true);
        let s = c.map((base + 990_000_000) as u64).unwrap();
        assert_eq!(s.source, ClockSource::FreeRunning);
        assert!(s.flags.contains(ClockFlags::SYNC_LOST));
        assert_eq!(c.faults().sync_losses, 1);
        c.set_lock_lost(false);
        assert_eq!(c.map(base as u64).unwrap().source, ClockSource::Ptp);
    }
}
