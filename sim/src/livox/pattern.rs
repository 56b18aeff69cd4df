//! The emulated AVIA / HORIZON scan pattern as a Risley-prism pair: two wedge prisms of
//! equal deflection rotating in opposite directions at rates with an irrational ratio, so
//! the beam draws a rosette that never closes and the covered part of the field of view
//! grows with integration time, as with the real devices. The unit disk of the pair is
//! scaled to the model's field of view; the six lasers see the rosette turned by 60
//! degrees each. Sample i is fired at i x 4 167 ns (240 000 points/s).

use nalgebra::Vector3;

/// Field of view of a model, degrees (horizontal, vertical).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fov {
    pub horizontal_deg: f64,
    pub vertical_deg: f64,
}

impl Fov {
    /// Livox AVIA: 70.4 x 77.2 deg (non-repetitive pattern).
    pub const AVIA: Fov = Fov {
        horizontal_deg: 70.4,
        vertical_deg: 77.2,
    };
    /// Livox HORIZON: 81.7 x 25.1 deg.
    pub const HORIZON: Fov = Fov {
        horizontal_deg: 81.7,
        vertical_deg: 25.1,
    };
}

/// Sample interval of the 240 kHz models, ns.
pub const POINT_INTERVAL_NS: u64 = 4_167;
const LINES: u64 = 6;
/// Prism rotation rates, Hz. Opposite signs give the rosette (petals through the centre);
/// the ratio is minus the golden ratio, so no whole number of turns of one prism is ever a
/// whole number of turns of the other and the figure never repeats.
const PRISM_1_HZ: f64 = 117.0;
const PRISM_2_HZ: f64 = -117.0 / 1.618_033_988_749_895;

/// The pattern of one device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScanPattern {
    pub fov: Fov,
}

impl ScanPattern {
    /// Beam deflection of sample `i` as a point of the unit disk: the sum of the two
    /// prisms' deflections (small-angle Risley model, each prism half the maximum).
    pub fn deflection(i: u64) -> (f64, f64) {
        let t = (i * POINT_INTERVAL_NS) as f64 * 1e-9;
        let tau = std::f64::consts::TAU;
        let line = tau * (i % LINES) as f64 / LINES as f64;
        let a1 = tau * PRISM_1_HZ * t + line;
        let a2 = tau * PRISM_2_HZ * t + line;
        (0.5 * (a1.cos() + a2.cos()), 0.5 * (a1.sin() + a2.sin()))
    }

    /// Unit direction (sensor frame: x forward, y left, z up) of sample `i`: the disk
    /// scaled to the field of view (azimuth, elevation).
    pub fn direction(&self, i: u64) -> Vector3<f64> {
        let (u, v) = Self::deflection(i);
        let az = (0.5 * self.fov.horizontal_deg * u).to_radians();
        let el = (0.5 * self.fov.vertical_deg * v).to_radians();
        Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn az_el(d: &Vector3<f64>) -> (f64, f64) {
        (d.y.atan2(d.x).to_degrees(), d.z.asin().to_degrees())
    }

    /// 240 000 samples per second.
    const ONE_S: u64 = 1_000_000_000 / POINT_INTERVAL_NS;

    #[test]
    fn stays_inside_the_field_of_view_and_reaches_its_edges() {
        for fov in [Fov::AVIA, Fov::HORIZON] {
            let p = ScanPattern { fov };
            let (mut min_az, mut max_az, mut min_el, mut max_el) = (0f64, 0f64, 0f64, 0f64);
            for i in 0..ONE_S {
                let d = p.direction(i);
                assert!((d.norm() - 1.0).abs() < 1e-12);
                let (az, el) = az_el(&d);
                (min_az, max_az) = (min_az.min(az), max_az.max(az));
                (min_el, max_el) = (min_el.min(el), max_el.max(el));
            }
            let (h, v) = (fov.horizontal_deg / 2.0, fov.vertical_deg / 2.0);
            assert!(max_az <= h + 1e-9 && min_az >= -h - 1e-9, "{fov:?}");
            assert!(max_el <= v + 1e-9 && min_el >= -v - 1e-9, "{fov:?}");
            // Within a degree of every edge in one second.
            assert!(max_az > h - 1.0 && min_az < -h + 1.0, "{min_az} {max_az}");
            assert!(max_el > v - 1.0 && min_el < -v + 1.0, "{min_el} {max_el}");
        }
    }

    /// Cell side of the coverage grid, degrees: about the beam divergence, fine enough that
    /// a second of samples does not fill every cell.
    const CELL_DEG: f64 = 0.2;

    /// Share of the `CELL_DEG` cells inside the field of view's ellipse that at least one
    /// sample of the first `n` hit.
    fn coverage(p: &ScanPattern, n: u64) -> f64 {
        let (w, h) = (
            (p.fov.horizontal_deg / CELL_DEG).ceil() as usize,
            (p.fov.vertical_deg / CELL_DEG).ceil() as usize,
        );
        let mut hit = vec![false; w * h];
        for i in 0..n {
            let (az, el) = az_el(&p.direction(i));
            let cx = (((az + p.fov.horizontal_deg / 2.0) / CELL_DEG) as usize).min(w - 1);
            let cy = (((el + p.fov.vertical_deg / 2.0) / CELL_DEG) as usize).min(h - 1);
            hit[cy * w + cx] = true;
        }
        let inside = |cx: usize, cy: usize| {
            let u = (cx as f64 + 0.5) * CELL_DEG / p.fov.horizontal_deg * 2.0 - 1.0;
            let v = (cy as f64 + 0.5) * CELL_DEG / p.fov.vertical_deg * 2.0 - 1.0;
            u * u + v * v <= 1.0
        };
        let (mut cells, mut covered) = (0, 0);
        for cy in 0..h {
            for cx in 0..w {
                if inside(cx, cy) {
                    cells += 1;
                    covered += usize::from(hit[cy * w + cx]);
                }
            }
        }
        covered as f64 / cells as f64
    }

    #[test]
    fn coverage_grows_with_integration_time() {
        for fov in [Fov::AVIA, Fov::HORIZON] {
            let p = ScanPattern { fov };
            let c: Vec<f64> = [ONE_S / 100, ONE_S / 10, ONE_S / 2, ONE_S]
                .iter()
                .map(|&n| coverage(&p, n))
                .collect();
            assert!(c.windows(2).all(|w| w[1] > w[0]), "{fov:?}: {c:?}");
            // A repeating pattern would stop growing after its period; this one keeps
            // filling: 1 s covers over twice what 0.1 s does (measured: AVIA 0.20 -> 0.87,
            // HORIZON 0.42 -> 0.98 of the 0.2-degree cells) and most of the field.
            assert!(c[3] > 2.0 * c[1] && c[3] > 0.8, "{fov:?}: {c:?}");
        }
    }

    #[test]
    fn does_not_repeat_within_one_second() {
        // For every lag of whole line cycles up to 1 s, some of 64 probe samples land
        // somewhere else than they did: no shift of the pattern maps it onto itself.
        let probes: Vec<u64> = (0..64).map(|k| k * 3_751 * LINES).collect();
        let at: Vec<(f64, f64)> = probes.iter().map(|&i| ScanPattern::deflection(i)).collect();
        let mut closest = f64::MAX;
        for lag in (LINES..=ONE_S).step_by(LINES as usize) {
            let worst = probes
                .iter()
                .zip(&at)
                .map(|(&i, &(u0, v0))| {
                    let (u, v) = ScanPattern::deflection(i + lag);
                    (u - u0).hypot(v - v0)
                })
                .fold(0.0, f64::max);
            closest = closest.min(worst);
        }
        // 1e-3 of the disk radius is 0.04 degree of the AVIA's field of view.
        assert!(closest > 1e-3, "{closest}");
    }
}
