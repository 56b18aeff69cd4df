//! Maps a free-running sensor counter onto the host clock from (sensor time, receive time)
//! pairs. Queueing only ever delays a packet, so the true offset lies on the *lower envelope*
//! of the pairs: we keep per-bucket minima and fit the lower convex hull edge that spans the
//! mean sensor time (the LP estimator of Moon, Skelly and Towsley), giving offset and skew,
//! and a one-sigma from how far the minima sit above that line and how many pairs made them.

use std::collections::VecDeque;

/// Length of one bucket of sensor time whose minimum delay is kept.
const BUCKET_NS: i64 = 250_000_000;
/// How many buckets (of sensor time) the fit looks back over.
const MAX_BUCKETS: usize = 120;
/// Below this span of sensor time a skew estimate is noise (a 0.1 s capture would claim
/// hundreds of ppm), so the fit is offset-only.
const MIN_SKEW_SPAN_NS: i64 = 2_000_000_000;
/// Rate error a sensor oscillator may have before a skew is fitted (Ouster MAN1 +-90 ppm,
/// Xsens +-15 ppm, host crystals ~+-50 ppm; their difference stays under this).
const MAX_SKEW: f64 = 150e-6;
/// Queueing delay assumed before any is seen (one pseudo-sample): a busy LAN and scheduler.
const PRIOR_QUEUEING_NS: f64 = 1_000_000.0;
/// The sigma never claims better than kernel receive timestamps resolve.
const MIN_SIGMA_NS: f64 = 1_000.0;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Bucket {
    /// The minimum's pair: sensor time and host_rx - sensor time.
    sensor_ns: i64,
    delay_ns: i64,
    count: u32,
    /// Sum over the bucket's pairs of their delay above the minimum.
    excess_ns: f64,
}

impl Bucket {
    fn new(sensor_ns: i64, delay_ns: i64) -> Self {
        Self {
            sensor_ns,
            delay_ns,
            count: 1,
            excess_ns: 0.0,
        }
    }

    /// Expected height of the minimum above the true floor: for n delays of mean excess m
    /// the minimum sits about m / n above it; twice that, with one prior pseudo-sample, so
    /// the few-sample start is not over-trusted.
    fn floor_sigma(&self) -> f64 {
        let n = f64::from(self.count);
        let mean_excess = (self.excess_ns + PRIOR_QUEUEING_NS) / n;
        2.0 * mean_excess / n
    }
}

/// The fitted map host = sensor + base + offset_rel + skew * (sensor - anchor).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockFit {
    pub anchor_sensor_ns: i64,
    /// Integer part of the offset at the anchor (kept apart: epoch-scale offsets do not fit
    /// an f64 to the nanosecond).
    pub base_ns: i64,
    pub offset_rel_ns: f64,
    /// Dimensionless rate error (host seconds per sensor second, minus one).
    pub skew: f64,
    /// One sigma of the floor at the anchor.
    pub sigma_ns: f64,
    /// Sensor time the fit spans and whether it spanned enough to fit a skew.
    pub span_ns: i64,
    pub skew_fitted: bool,
    /// Mean sensor time of the buckets, relative to the anchor (<= 0).
    centroid_rel_ns: f64,
}

impl ClockFit {
    /// Host time minus sensor time at the anchor, ns.
    pub fn offset_ns(&self) -> f64 {
        self.base_ns as f64 + self.offset_rel_ns
    }

    /// Predicted minimum delay (host - sensor) at `sensor_ns`, relative to `base_ns`.
    pub fn floor_rel(&self, sensor_ns: i64) -> f64 {
        self.offset_rel_ns + self.skew * sensor_ns.wrapping_sub(self.anchor_sensor_ns) as f64
    }

    pub fn map(&self, sensor_ns: i64) -> i64 {
        sensor_ns
            .wrapping_add(self.base_ns)
            .wrapping_add(self.floor_rel(sensor_ns).round() as i64)
    }

    /// One sigma of [`Self::map`] at `sensor_ns`: the floor's, plus the rate error carried
    /// from where the fit is anchored (the worst-case oscillator before a skew is fitted).
    pub fn sigma_at(&self, sensor_ns: i64) -> f64 {
        let dx = sensor_ns.wrapping_sub(self.anchor_sensor_ns) as f64;
        if self.skew_fitted {
            // A line through minima over the span is good to about sigma at its ends.
            let lever = (dx - self.centroid_rel_ns).abs() / (self.span_ns as f64 / 2.0);
            self.sigma_ns * (1.0 + lever)
        } else {
            self.sigma_ns + MAX_SKEW * (self.span_ns as f64 + dx.abs())
        }
    }
}

/// Online lower-envelope estimator of a free-running clock against the host clock.
#[derive(Clone, Debug, Default)]
pub struct EnvelopeEstimator {
    buckets: VecDeque<Bucket>,
    fit: Option<ClockFit>,
    samples: u64,
    /// Scratch for the hull, reused so a refit does not allocate.
    hull: Vec<(i64, i64)>,
}

impl EnvelopeEstimator {
    pub fn new() -> Self {
        Self {
            buckets: VecDeque::with_capacity(MAX_BUCKETS + 1),
            hull: Vec::with_capacity(MAX_BUCKETS + 1),
            ..Self::default()
        }
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }

    pub fn fit(&self) -> Option<ClockFit> {
        self.fit
    }

    /// Forgets everything (a clock step: the old pairs describe another clock).
    pub fn reset(&mut self) {
        self.buckets.clear();
        self.fit = None;
    }

    /// Adds one pair. A sensor clock that runs backwards (reboot) restarts the estimate.
    pub fn push(&mut self, sensor_ns: i64, host_rx_ns: i64) {
        self.samples += 1;
        let delay = host_rx_ns.wrapping_sub(sensor_ns);
        let bucket = sensor_ns.div_euclid(BUCKET_NS);
        match self.buckets.back_mut() {
            Some(last) if last.sensor_ns.div_euclid(BUCKET_NS) == bucket => {
                last.count = last.count.saturating_add(1);
                if delay < last.delay_ns {
                    // Every earlier pair now sits that much higher above the new minimum.
                    let drop = last.delay_ns.wrapping_sub(delay) as f64;
                    last.excess_ns += drop * f64::from(last.count - 1);
                    last.delay_ns = delay;
                    last.sensor_ns = sensor_ns;
                } else {
                    last.excess_ns += delay.wrapping_sub(last.delay_ns) as f64;
                    // The sigma shrinks with the count: refresh it at every doubling
                    // (a few refits per bucket), not at every pair.
                    if !last.count.is_power_of_two() {
                        return;
                    }
                }
            }
            Some(last) if last.sensor_ns.div_euclid(BUCKET_NS) > bucket => {
                self.buckets.clear();
                self.buckets.push_back(Bucket::new(sensor_ns, delay));
            }
            _ => {
                self.buckets.push_back(Bucket::new(sensor_ns, delay));
                if self.buckets.len() > MAX_BUCKETS {
                    self.buckets.pop_front();
                }
            }
        }
        self.fit = self.refit();
    }

    fn refit(&mut self) -> Option<ClockFit> {
        let (first, last) = (*self.buckets.front()?, *self.buckets.back()?);
        let anchor = last.sensor_ns;
        let base = last.delay_ns;
        let span = anchor.wrapping_sub(first.sensor_ns);
        let n = self.buckets.len() as f64;
        // Everything relative to the newest minimum: small numbers, exact in f64.
        let rel = |b: &Bucket| {
            (
                b.sensor_ns.wrapping_sub(anchor) as f64,
                b.delay_ns.wrapping_sub(base) as f64,
            )
        };
        let centroid = self.buckets.iter().map(|b| rel(b).0).sum::<f64>() / n;
        let line = if span >= MIN_SKEW_SPAN_NS {
            self.lower_hull_line(centroid, anchor, base)
        } else {
            None
        };
        let (offset_rel, skew) = match line {
            Some((x0, y0, slope)) => (y0 - slope * x0, slope),
            None => (
                self.buckets
                    .iter()
                    .map(|b| rel(b).1)
                    .fold(f64::INFINITY, f64::min),
                0.0,
            ),
        };
        let (mut resid, mut floor) = (0.0, 0.0);
        for b in &self.buckets {
            let (x, y) = rel(b);
            resid += y - (offset_rel + skew * x);
            floor += b.floor_sigma();
        }
        let sigma = (resid / n).max(floor / n).max(MIN_SIGMA_NS);
        Some(ClockFit {
            anchor_sensor_ns: anchor,
            base_ns: base,
            offset_rel_ns: offset_rel,
            skew,
            sigma_ns: sigma,
            span_ns: span,
            skew_fitted: line.is_some(),
            centroid_rel_ns: centroid,
        })
    }

    /// The lower hull edge that spans the centroid: the line under all minima that
    /// minimises the summed distance to them. Returns a point on it (relative to the
    /// anchor and base) and its slope.
    fn lower_hull_line(
        &mut self,
        centroid: f64,
        anchor: i64,
        base: i64,
    ) -> Option<(f64, f64, f64)> {
        let hull = &mut self.hull;
        hull.clear();
        for b in &self.buckets {
            let p = (
                b.sensor_ns.wrapping_sub(anchor),
                b.delay_ns.wrapping_sub(base),
            );
            while hull.len() >= 2 {
                let (a, m) = (hull[hull.len() - 2], hull[hull.len() - 1]);
                let cross = (m.0 - a.0) as f64 * (p.1 - a.1) as f64
                    - (m.1 - a.1) as f64 * (p.0 - a.0) as f64;
                if cross <= 0.0 {
                    hull.pop();
                } else {
                    break;
                }
            }
            hull.push(p);
        }
        hull.windows(2)
            .find(|w| w[1].0 as f64 >= centroid)
            .map(|w| {
                let slope = (w[1].1 - w[0].1) as f64 / (w[1].0 - w[0].0) as f64;
                (w[0].0 as f64, w[0].1 as f64, slope)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    /// A sensor clock with offset and skew, packets at 640/s, exponential-ish queueing delay.
    #[test]
    fn recovers_offset_and_skew_through_queueing_delay() {
        let mut rng = StdRng::seed_from_u64(7);
        let mut est = EnvelopeEstimator::new();
        let true_offset = 1_700_000_000_000_000_000i64; // host epoch minus sensor boot
        let skew = 40e-6;
        let mut worst = 0i64;
        for i in 0..(640 * 20) {
            let sensor = 3_000_000_000_000i64 + i * 1_562_500;
            let true_host =
                sensor + true_offset + (skew * (sensor - 3_000_000_000_000) as f64) as i64;
            let queue = (rng.random::<f64>().powi(4) * 1_000_000.0) as i64;
            est.push(sensor, true_host + 20_000 + queue);
            if i > 640 * 10 {
                let err = est.fit().unwrap().map(sensor) - (true_host + 20_000);
                worst = worst.max(err.abs());
            }
        }
        assert!(worst < 50_000, "worst error {worst} ns");
        let fit = est.fit().unwrap();
        assert!((fit.skew - skew).abs() < 2e-6, "skew {}", fit.skew);
        assert!(fit.skew_fitted);
    }

    #[test]
    fn backwards_sensor_time_restarts() {
        let mut est = EnvelopeEstimator::new();
        est.push(10_000_000_000, 50_000_000_000);
        est.push(11_000_000_000, 51_000_000_000);
        est.push(1_000_000, 52_000_000_000);
        let fit = est.fit().unwrap();
        assert_eq!(fit.map(1_000_000), 52_000_000_000);
    }

    #[test]
    fn few_pairs_claim_a_wide_sigma() {
        let mut est = EnvelopeEstimator::new();
        est.push(1_000_000_000, 9_000_000_000);
        let one = est.fit().unwrap();
        assert!(one.sigma_ns >= PRIOR_QUEUEING_NS, "{}", one.sigma_ns);
        assert!(!one.skew_fitted);
        for k in 1..200 {
            est.push(1_000_000_000 + k * 1_000_000, 9_000_000_000 + k * 1_000_000);
        }
        let many = est.fit().unwrap();
        assert!(many.sigma_ns < one.sigma_ns / 50.0, "{}", many.sigma_ns);
        assert_eq!(many.map(1_100_000_000), 9_100_000_000);
    }
}
