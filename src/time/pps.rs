//! GNSS-synchronised sensors: a PPS edge latched by the sensor's counter, labelled with
//! its GNSS time (u-blox TIM-TP announces the next pulse; or an NMEA sentence), gives
//! (counter, TAI) pairs one second apart; between pulses the counter is mapped by the rate
//! of the last two. Plain numbers in: the decoders live elsewhere.

use super::{ClockFlags, ClockSource, Stamp, Timestamp};

/// Rate error a sensor's counter may have (as for the envelope estimator).
const MAX_RATE_ERROR: f64 = 150e-6;
/// Pulses further apart than this (missed pulses) still give a rate; beyond it the counter
/// is in holdover and its stamps are flagged.
const HOLDOVER_NS: i64 = 10_000_000_000;
/// Counter and pulse times disagree by more than rate error allows plus this: the counter
/// jumped or the pulse was labelled with the wrong second.
const STEP_SLACK_NS: i64 = 1_000_000;

#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PpsError {
    /// The GNSS label and the host receive time disagree by more than a second plus three
    /// host sigmas: the TIM-TP belongs to another pulse.
    #[error("PPS label {pulse} is {diff_ns} ns from its host receive time: wrong second")]
    Mislabelled { pulse: Timestamp, diff_ns: i64 },
    #[error("PPS pulse {pulse} is not after the previous one")]
    NotMonotonic { pulse: Timestamp },
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Pulse {
    tai: Timestamp,
    counter_ns: i64,
}

/// One sensor's counter against PPS pulses.
#[derive(Clone, Debug, Default)]
pub struct PpsClock {
    last: Option<Pulse>,
    /// TAI seconds per counter second, minus one, from the last two pulses.
    rate_error: Option<f64>,
    pulse_sigma_ns: i64,
    steps: u64,
    restarted: bool,
}

impl PpsClock {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One pulse: its time on TAI (from TIM-TP via [`super::gps::tim_tp_pulse`], qErr
    /// already added), the host time its label arrived, the sensor's latched counter (ns),
    /// the pulse's own one sigma (TIM-TP qErr, cable, latch jitter) and the host's sigma.
    pub fn on_pulse(
        &mut self,
        pulse: Timestamp,
        host_rx: Timestamp,
        counter_ns: i64,
        pulse_sigma_ns: i64,
        host_sigma_ns: i64,
    ) -> Result<(), PpsError> {
        let diff_ns = host_rx.diff_ns(pulse);
        if diff_ns.unsigned_abs() > 1_000_000_000 + 3 * host_sigma_ns.unsigned_abs() {
            return Err(PpsError::Mislabelled { pulse, diff_ns });
        }
        let p = Pulse {
            tai: pulse,
            counter_ns,
        };
        self.pulse_sigma_ns = pulse_sigma_ns.max(0);
        self.restarted = false;
        let Some(prev) = self.last else {
            self.last = Some(p);
            return Ok(());
        };
        let dt = pulse.diff_ns(prev.tai);
        if dt <= 0 {
            return Err(PpsError::NotMonotonic { pulse });
        }
        let dc = counter_ns.wrapping_sub(prev.counter_ns);
        let allowed = (MAX_RATE_ERROR * dt as f64) as i64 + STEP_SLACK_NS;
        if (dt - dc).abs() > allowed {
            self.steps += 1;
            self.rate_error = None;
            self.restarted = true;
        } else {
            self.rate_error = Some(dt as f64 / dc as f64 - 1.0);
        }
        self.last = Some(p);
        Ok(())
    }

    /// A counter value on TAI; `None` before the first pulse.
    pub fn map(&self, counter_ns: i64) -> Option<Stamp> {
        let last = self.last?;
        let dc = counter_ns.wrapping_sub(last.counter_ns);
        let mut flags = ClockFlags::empty();
        if self.restarted {
            flags |= ClockFlags::STEP;
        }
        let (rate, rate_sigma) = match self.rate_error {
            // Two pulses each good to the pulse sigma over about a second.
            Some(r) => (r, 2.0 * self.pulse_sigma_ns as f64 * 1e-9),
            None => {
                flags |= ClockFlags::CONVERGING;
                (0.0, MAX_RATE_ERROR)
            }
        };
        if dc.abs() > HOLDOVER_NS {
            flags |= ClockFlags::SYNC_LOST;
        }
        let t = last
            .tai
            .saturating_add_ns(dc.saturating_add((rate * dc as f64).round() as i64));
        let sigma = self.pulse_sigma_ns + (rate_sigma * dc.abs() as f64).ceil() as i64;
        Some(Stamp::new(t, sigma, ClockSource::Pps).with_flags(flags))
    }
}

/// A PPS edge's GNSS label (u-blox TIM-TP: "the next pulse is at T") and the host time the
/// label arrived.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PulseLabel {
    pub pulse: Timestamp,
    pub label_rx: Timestamp,
}

/// Labels a pulse can be announced this long before its edge (TIM-TP comes once per pulse,
/// after the previous edge) plus slack for a missed message.
const LABEL_LEAD_MAX_NS: i64 = 1_500_000_000;
const LABELS_KEPT: usize = 8;

/// The newest pulse labels, for sensors whose counter restarts at each PPS edge (Livox
/// timestamp type 4): which GNSS second an edge was is told by host-time ORDER alone (the
/// label of edge P arrives between edges P-1 and P), so the host clock may be wrong by
/// any amount. It assumes a label arrives later after its previous edge than a LiDAR packet
/// takes from the device to the host (milliseconds against sub-millisecond).
#[derive(Clone, Debug, Default)]
pub struct PulseLabels {
    labels: std::collections::VecDeque<PulseLabel>,
}

impl PulseLabels {
    pub fn push(&mut self, l: PulseLabel) {
        if self.labels.len() == LABELS_KEPT {
            self.labels.pop_front();
        }
        self.labels.push_back(l);
    }

    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The pulse of an edge the host would have seen at `edge_host` (receive time minus the
    /// counter's time since the edge): the newest label that arrived before it, if recent.
    pub fn pulse_for(&self, edge_host: Timestamp) -> Option<Timestamp> {
        self.labels
            .iter()
            .rev()
            .find(|l| l.label_rx < edge_host)
            .filter(|l| edge_host.diff_ns(l.label_rx) <= LABEL_LEAD_MAX_NS)
            .map(|l| l.pulse)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    #[test]
    fn an_edge_takes_the_label_that_came_before_it() {
        let mut l = PulseLabels::default();
        // Host clock 3.4 s behind GNSS; labels 0.2 s after each edge announce the next one.
        let host = |tai: i64| Timestamp::from_ns(tai - 3_400_000_000);
        let t0 = 1_900_000_000 * S;
        assert_eq!(l.pulse_for(host(t0)), None);
        for k in 0..10 {
            l.push(PulseLabel {
                pulse: Timestamp::from_ns(t0 + (k + 1) * S),
                label_rx: host(t0 + k * S + 200_000_000),
            });
        }
        // An edge of pulse 9 seen 0.3 ms late; one of pulse 10 just after it.
        assert_eq!(
            l.pulse_for(host(t0 + 9 * S + 300_000)),
            Some(Timestamp::from_ns(t0 + 9 * S))
        );
        assert_eq!(
            l.pulse_for(host(t0 + 10 * S + 300_000)),
            Some(Timestamp::from_ns(t0 + 10 * S))
        );
        // Labels stopped: two seconds on, no label vouches for the edge.
        assert_eq!(l.pulse_for(host(t0 + 12 * S)), None);
        // Only the newest eight are kept.
        assert_eq!(l.labels.len(), 8);
    }

    /// A counter 20 ppm fast with an arbitrary origin, pulses each second.
    #[test]
    fn maps_between_pulses() {
        let mut c = PpsClock::new();
        let t0 = 1_800_000_000 * S;
        let counter = |tai: i64| 77 * S + ((tai - t0) as f64 * (1.0 + 20e-6)) as i64;
        assert!(c.map(0).is_none());
        for k in 0..5 {
            let tai = t0 + k * S;
            c.on_pulse(
                Timestamp::from_ns(tai),
                Timestamp::from_ns(tai + 300_000_000),
                counter(tai),
                20,
                1_000_000,
            )
            .unwrap();
        }
        let want = t0 + 4 * S + 600_000_000;
        let s = c.map(counter(want)).unwrap();
        assert!((s.t.ns() - want).abs() <= 2, "{}", s.t.ns() - want);
        assert_eq!(s.source, ClockSource::Pps);
        assert!(s.flags.is_empty());
        assert!(s.sigma_ns < 100, "{}", s.sigma_ns);
    }

    #[test]
    fn counter_jump_restarts_and_wrong_second_is_refused() {
        let mut c = PpsClock::new();
        let t0 = 1_800_000_000 * S;
        let host = |t: i64| Timestamp::from_ns(t + 200_000_000);
        c.on_pulse(Timestamp::from_ns(t0), host(t0), 5 * S, 20, 1_000_000)
            .unwrap();
        c.on_pulse(
            Timestamp::from_ns(t0 + S),
            host(t0 + S),
            6 * S,
            20,
            1_000_000,
        )
        .unwrap();
        // The sensor rebooted: its counter starts again.
        c.on_pulse(
            Timestamp::from_ns(t0 + 2 * S),
            host(t0 + 2 * S),
            S / 2,
            20,
            1_000_000,
        )
        .unwrap();
        assert_eq!(c.steps(), 1);
        let s = c.map(S / 2 + 100).unwrap();
        assert_eq!(s.t.ns(), t0 + 2 * S + 100);
        assert!(s.flags.contains(ClockFlags::STEP | ClockFlags::CONVERGING));
        // A label two seconds off its arrival.
        assert_eq!(
            c.on_pulse(
                Timestamp::from_ns(t0 + 3 * S),
                host(t0 + 5 * S),
                S / 2 + S,
                20,
                1_000_000
            ),
            Err(PpsError::Mislabelled {
                pulse: Timestamp::from_ns(t0 + 3 * S),
                diff_ns: 2 * S + 200_000_000
            })
        );
    }
}
