//! Maps a free-running sensor counter onto the host clock from (sensor time, receive time)
//! pairs. Queueing only ever delays a packet, so the true offset lies on the *lower envelope*
//! of the pairs: we keep per-bucket minima and fit the lower convex hull edge that spans the
//! mean sensor time (the LP estimator of Moon, Skelly and Towsley), giving offset and skew.

use std::collections::VecDeque;

/// Length of one bucket of sensor time whose minimum delay is kept.
const BUCKET_NS: i64 = 250_000_000;
/// How many buckets (of sensor time) the fit looks back over.
const MAX_BUCKETS: usize = 120;
/// Below this span of sensor time a skew estimate is noise (a 0.1 s capture would claim
/// hundreds of ppm), so the fit is offset-only.
const MIN_SKEW_SPAN_NS: i64 = 2_000_000_000;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Point {
    sensor_ns: i64,
    /// host_rx - sensor time.
    delay_ns: i64,
}

/// The fitted map host = sensor + offset + skew * (sensor - anchor).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockFit {
    pub anchor_sensor_ns: i64,
    pub offset_ns: f64,
    /// Dimensionless rate error (host seconds per sensor second, minus one).
    pub skew: f64,
    /// One sigma of the fit: spread of the bucket minima above the line.
    pub sigma_ns: f64,
}

impl ClockFit {
    pub fn map(&self, sensor_ns: i64) -> i64 {
        let dx = (sensor_ns - self.anchor_sensor_ns) as f64;
        sensor_ns + (self.offset_ns + self.skew * dx).round() as i64
    }
}

/// Online lower-envelope estimator of a free-running clock against the host clock.
#[derive(Clone, Debug, Default)]
pub struct EnvelopeEstimator {
    buckets: VecDeque<Point>,
    fit: Option<ClockFit>,
    samples: u64,
}

impl EnvelopeEstimator {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }

    pub fn fit(&self) -> Option<ClockFit> {
        self.fit
    }

    /// Adds one pair. A sensor clock that runs backwards (reboot) restarts the estimate.
    pub fn push(&mut self, sensor_ns: i64, host_rx_ns: i64) {
        self.samples += 1;
        let p = Point {
            sensor_ns,
            delay_ns: host_rx_ns.wrapping_sub(sensor_ns),
        };
        let bucket = sensor_ns.div_euclid(BUCKET_NS);
        match self.buckets.back_mut() {
            Some(last) if last.sensor_ns.div_euclid(BUCKET_NS) == bucket => {
                if p.delay_ns < last.delay_ns {
                    *last = p;
                } else {
                    return;
                }
            }
            Some(last) if last.sensor_ns.div_euclid(BUCKET_NS) > bucket => {
                self.buckets.clear();
                self.buckets.push_back(p);
            }
            _ => {
                self.buckets.push_back(p);
                if self.buckets.len() > MAX_BUCKETS {
                    self.buckets.pop_front();
                }
            }
        }
        self.fit = Some(self.refit());
    }

    fn refit(&self) -> ClockFit {
        let pts: Vec<Point> = self.buckets.iter().copied().collect();
        let anchor = pts[pts.len() - 1].sensor_ns;
        let span = anchor - pts[0].sensor_ns;
        let line = if span >= MIN_SKEW_SPAN_NS {
            lower_hull_line(&pts)
        } else {
            None
        };
        let (offset, skew) = match line {
            Some((a, b)) => (a.delay_ns as f64 + b * (anchor - a.sensor_ns) as f64, b),
            None => (
                pts.iter().map(|p| p.delay_ns).min().unwrap_or(0) as f64,
                0.0,
            ),
        };
        // Residuals above the line are queueing delay plus jitter of the minima; their
        // mean is a fair one-sigma for where the true offset sits.
        let mut sum = 0.0;
        for p in &pts {
            sum += p.delay_ns as f64 - (offset + skew * (p.sensor_ns - anchor) as f64);
        }
        let sigma = (sum / pts.len() as f64).max(1_000.0);
        ClockFit {
            anchor_sensor_ns: anchor,
            offset_ns: offset,
            skew,
            sigma_ns: sigma,
        }
    }
}

/// The lower hull edge that spans the mean sensor time: the line under all points that
/// minimises the summed distance to them. Returns its start point and slope.
fn lower_hull_line(pts: &[Point]) -> Option<(Point, f64)> {
    if pts.len() < 2 {
        return None;
    }
    let mut hull: Vec<Point> = Vec::with_capacity(pts.len());
    for &p in pts {
        while hull.len() >= 2 {
            let a = hull[hull.len() - 2];
            let b = hull[hull.len() - 1];
            let cross = (b.sensor_ns - a.sensor_ns) as f64 * (p.delay_ns - a.delay_ns) as f64
                - (b.delay_ns - a.delay_ns) as f64 * (p.sensor_ns - a.sensor_ns) as f64;
            if cross <= 0.0 {
                hull.pop();
            } else {
                break;
            }
        }
        hull.push(p);
    }
    let mean = pts.iter().map(|p| p.sensor_ns as f64).sum::<f64>() / pts.len() as f64;
    for w in hull.windows(2) {
        if (w[1].sensor_ns as f64) >= mean {
            let slope =
                (w[1].delay_ns - w[0].delay_ns) as f64 / (w[1].sensor_ns - w[0].sensor_ns) as f64;
            return Some((w[0], slope));
        }
    }
    None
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
}
