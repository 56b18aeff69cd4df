//! A small check of a recorded clock against another, for real-capture tests: feed
//! (sensor ns, reference ns) pairs — Livox PTP stamps against pcap capture times, Xsens
//! SampleTimeFine against UtcTime — and get the fitted offset, skew, sigma and steps.

use super::host::HostClock;
use super::{SensorClock, SensorTimebase, Timestamp};

/// What [`check_pairs`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairCheck {
    pub pairs: u64,
    /// Reference minus sensor time at the newest pair, ns.
    pub offset_ns: f64,
    pub skew_ppm: f64,
    /// One sigma of the mapping at the newest pair, ns.
    pub sigma_ns: f64,
    pub steps: u64,
    /// Largest |reference - mapped sensor time| over the pairs after the first 10 % (the
    /// fit's own errors plus the reference's delay), ns.
    pub max_residual_ns: i64,
}

/// Runs the free-running model over `pairs` (sensor ns, reference ns, in order); `None`
/// for no pairs.
pub fn check_pairs(pairs: &[(i64, i64)]) -> Option<PairCheck> {
    let mut clock = SensorClock::new(SensorTimebase::FreeRunning, HostClock::configured(0));
    let skip = pairs.len() / 10;
    let mut max_residual_ns = 0i64;
    for (i, &(s, r)) in pairs.iter().enumerate() {
        let Ok(su) = u64::try_from(s) else { continue };
        clock.observe(su, Timestamp::from_ns(r));
        if i >= skip
            && let Some(st) = clock.map(su)
        {
            max_residual_ns = max_residual_ns.max(r.wrapping_sub(st.t.ns()).abs());
        }
    }
    let fit = clock.host_fit()?;
    Some(PairCheck {
        pairs: pairs.len() as u64,
        offset_ns: fit.offset_ns(),
        skew_ppm: fit.skew * 1e6,
        sigma_ns: fit.sigma_at(fit.anchor_sensor_ns),
        steps: clock.faults().steps,
        max_residual_ns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An Xsens-like record: 100 Hz samples, reference = sensor + a constant offset exactly
    /// (UtcTime and SampleTimeFine mark the same instant).
    #[test]
    fn constant_offset_is_found_exactly() {
        let pairs: Vec<(i64, i64)> = (0..6000)
            .map(|k| {
                let s = 1_000_000_000 + k * 10_000_000;
                (s, s + 44_473_809_600_000)
            })
            .collect();
        let c = check_pairs(&pairs).unwrap();
        assert_eq!(c.offset_ns, 44_473_809_600_000.0);
        assert_eq!(c.skew_ppm, 0.0);
        assert_eq!(c.steps, 0);
        assert_eq!(c.max_residual_ns, 0);
        assert!(check_pairs(&[]).is_none());
    }

    #[test]
    fn a_jump_in_the_record_is_a_step() {
        let pairs: Vec<(i64, i64)> = (0..3000)
            .map(|k| {
                let s =
                    1_000_000_000 + k * 10_000_000 + if k >= 2000 { 876_000_000_000 } else { 0 };
                (s, 1_000_000_000 + k * 10_000_000 + 5_000)
            })
            .collect();
        let c = check_pairs(&pairs).unwrap();
        assert_eq!(c.steps, 1);
    }
}
