//! Puts a Livox packet's stamp on the common timebase by its clock kind: PTP through the
//! shared [`SensorClock`] (grandmaster timescale from config), GPS/UTC directly from UTC,
//! PPS by the GNSS label of its edge (u-blox TIM-TP) or else the whole second of the
//! receive time, no-sync through the envelope estimator against kernel receive times.
//! Unknown kinds are not placed.

use twinfuse_livox::{ClockKind, SensorTime};

use crate::time::{
    ClockFlags, ClockSource, HostClock, PulseLabel, PulseLabels, SensorClock, SensorTimebase,
    Stamp, Timestamp,
};

/// A PPS + GPRMC synced device is within a few microseconds of UTC (Livox Hub manual:
/// the PPS edge resets the counter); the UTC-TAI offset is the fixed current value.
const GPS_SIGMA_NS: i64 = 10_000;
/// A PPS-only stamp is exact within the second; the second itself is taken from the host
/// clock, so it is right only while the host is within half a second of UTC.
const PPS_SIGMA_NS: i64 = 10_000;
const NS_PER_S: i64 = 1_000_000_000;

/// The clocks one Livox device may stamp with, each mapped its own way.
#[derive(Clone, Debug)]
pub struct LivoxClock {
    ptp: SensorClock,
    free: SensorClock,
    host_sigma_ns: i64,
    /// Newest clock kind seen, for reports.
    last_kind: Option<ClockKind>,
    labels: PulseLabels,
}

impl LivoxClock {
    pub fn new(ptp_utc: bool, host_sigma_ns: i64) -> Self {
        Self {
            ptp: SensorClock::new(
                SensorTimebase::Ptp { utc: ptp_utc },
                HostClock::configured(host_sigma_ns),
            ),
            free: SensorClock::new(
                SensorTimebase::FreeRunning,
                HostClock::configured(host_sigma_ns),
            ),
            host_sigma_ns,
            last_kind: None,
            labels: PulseLabels::default(),
        }
    }

    pub fn pulse_label(&mut self, label: PulseLabel) {
        self.labels.push(label);
    }

    /// One (packet time, receive time) pair; `last_ns` is the time of the packet's last
    /// sample, which left the device last and so waited least.
    pub fn observe(&mut self, kind: ClockKind, last_ns: u64, host_rx: Timestamp) {
        self.last_kind = Some(kind);
        match kind {
            ClockKind::Ptp => self.ptp.observe(last_ns, host_rx),
            ClockKind::FreeRunning => self.free.observe(last_ns, host_rx),
            _ => {}
        }
    }

    /// The stamp of sensor time `t` received at `host_rx`; `None` for an unknown clock or a
    /// free-running one before its first observation.
    pub fn map(&self, t: SensorTime, host_rx: Timestamp) -> Option<Stamp> {
        match t.clock {
            ClockKind::Ptp => self.ptp.map(t.ns),
            ClockKind::FreeRunning => self.free.map(t.ns),
            ClockKind::GpsUtc => {
                let ns = i64::try_from(t.ns).ok()?;
                Some(Stamp::new(
                    Timestamp::from_unix_utc_ns(ns),
                    GPS_SIGMA_NS,
                    ClockSource::Gnss,
                ))
            }
            ClockKind::PpsSubsecond => {
                let sub = i64::try_from(t.ns).ok()?;
                if sub >= NS_PER_S {
                    return None;
                }
                let edge_host = host_rx.saturating_add_ns(-sub);
                if let Some(pulse) = self.labels.pulse_for(edge_host) {
                    return Some(Stamp::new(
                        pulse.saturating_add_ns(sub),
                        PPS_SIGMA_NS,
                        ClockSource::Pps,
                    ));
                }
                // No label: the edge is the UTC second nearest to (receive time - subsecond),
                // right only while the host is within half a second; a labelled sensor that
                // lost its labels says so.
                let edge = host_rx.to_unix_utc_ns() - sub;
                let second = (edge + NS_PER_S / 2).div_euclid(NS_PER_S) * NS_PER_S;
                let stamp = Stamp::new(
                    Timestamp::from_unix_utc_ns(second + sub),
                    PPS_SIGMA_NS,
                    ClockSource::Pps,
                );
                Some(if self.labels.is_empty() {
                    stamp
                } else {
                    stamp.with_flags(ClockFlags::SYNC_LOST)
                })
            }
            ClockKind::Unknown(_) => None,
        }
    }

    /// What the newest stamps are, in words, for reports.
    pub fn describe(&self) -> &'static str {
        match self.last_kind {
            None => "no packet yet",
            Some(ClockKind::Ptp) => self.ptp.describe(),
            Some(ClockKind::FreeRunning) => self.free.describe(),
            Some(ClockKind::GpsUtc) => "GPS/UTC (PPS + GPRMC), TAI by the current leap offset",
            Some(ClockKind::PpsSubsecond) if !self.labels.is_empty() => {
                "PPS, seconds from the GNSS receiver's TIM-TP labels"
            }
            Some(ClockKind::PpsSubsecond) => "PPS only, whole seconds from the host clock",
            Some(ClockKind::Unknown(_)) => "unknown timestamp type, not placed",
        }
    }

    /// The model behind the newest stamps (offset, skew, sigma, faults), for reports; the
    /// PTP clock's fit is its receive-time monitor.
    pub fn section(&self) -> super::inspect::ClockSection {
        let c = match self.last_kind {
            Some(ClockKind::FreeRunning) => &self.free,
            _ => &self.ptp,
        };
        let (a, b) = (self.ptp.faults(), self.free.faults());
        let faults = crate::time::ClockFaultCounts {
            steps: a.steps + b.steps,
            suspects: a.suspects + b.suspects,
            sync_losses: a.sync_losses + b.sync_losses,
            invalid: a.invalid + b.invalid,
        };
        super::inspect::ClockSection::new(
            self.describe().to_owned(),
            c.mapping_fit(),
            c.host_fit(),
            c.host(),
            faults,
        )
    }

    pub fn free_running_fit(&self) -> Option<crate::time::ClockFit> {
        self.free.estimator().fit()
    }

    pub fn host_sigma_ns(&self) -> i64 {
        self.host_sigma_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pps_takes_the_second_from_the_host() {
        let c = LivoxClock::new(false, 1_000);
        let host = Timestamp::from_unix_utc_ns(1_700_000_000_250_000_000);
        let t = SensorTime {
            ns: 200_000_000,
            clock: ClockKind::PpsSubsecond,
        };
        let s = c.map(t, host).unwrap();
        assert_eq!(s.t.to_unix_utc_ns(), 1_700_000_000_200_000_000);
        assert_eq!(s.source, ClockSource::Pps);
        // Received just after the next edge, the stamp still belongs to the earlier second.
        let t = SensorTime {
            ns: 999_900_000,
            clock: ClockKind::PpsSubsecond,
        };
        let host = Timestamp::from_unix_utc_ns(1_700_000_001_000_100_000);
        assert_eq!(
            c.map(t, host).unwrap().t.to_unix_utc_ns(),
            1_700_000_000_999_900_000
        );
    }

    #[test]
    fn gps_utc_is_put_on_tai() {
        let c = LivoxClock::new(false, 1_000);
        let t = SensorTime {
            ns: 1_704_067_200_001_400_000,
            clock: ClockKind::GpsUtc,
        };
        let s = c.map(t, Timestamp::default()).unwrap();
        assert_eq!(s.t.ns(), 1_704_067_200_001_400_000 + 37_000_000_000);
        assert_eq!(s.source, ClockSource::Gnss);
    }

    #[test]
    fn free_running_needs_an_observation() {
        let mut c = LivoxClock::new(false, 1_000);
        let t = SensorTime {
            ns: 5_000_000_000,
            clock: ClockKind::FreeRunning,
        };
        let host = Timestamp::from_ns(1_700_000_000_000_000_000);
        assert!(c.map(t, host).is_none());
        c.observe(ClockKind::FreeRunning, 5_000_000_000, host);
        let s = c.map(t, host).unwrap();
        assert_eq!(s.source, ClockSource::FreeRunning);
        assert_eq!(s.t, host);
        assert!(
            c.map(
                SensorTime {
                    ns: 1,
                    clock: ClockKind::Unknown(2)
                },
                host
            )
            .is_none()
        );
    }
}
