//! A non-repetitive scan pattern for the emulated AVIA / HORIZON: six lines swept along a
//! Lissajous figure whose two frequencies have an irrational ratio, so the figure never
//! closes and coverage of the field of view grows with integration time, as with the real
//! devices' rotating prisms. Sample i is fired at i x 4 167 ns (240 000 points/s).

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
/// Sweep frequencies, Hz; their ratio is irrational (golden ratio).
const F_AZ: f64 = 10.0;
const F_EL: f64 = 10.0 * 1.618_033_988_749_895;

/// The pattern of one device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScanPattern {
    pub fov: Fov,
}

impl ScanPattern {
    /// Unit direction (sensor frame: x forward, y left, z up) of sample `i`.
    pub fn direction(&self, i: u64) -> Vector3<f64> {
        let t = (i * POINT_INTERVAL_NS) as f64 * 1e-9;
        let line = (i % LINES) as f64;
        let tau = std::f64::consts::TAU;
        // The six lines are offset in phase so they fill different parts of the figure.
        let az = 0.5 * self.fov.horizontal_deg * (tau * F_AZ * t + line).sin();
        let el = 0.5 * self.fov.vertical_deg * (tau * F_EL * t + 0.7 * line).sin();
        let (az, el) = (az.to_radians(), el.to_radians());
        Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stays_inside_the_field_of_view_and_covers_it() {
        for fov in [Fov::AVIA, Fov::HORIZON] {
            let p = ScanPattern { fov };
            let (mut min_az, mut max_az, mut min_el, mut max_el) = (0f64, 0f64, 0f64, 0f64);
            for i in 0..240_000 {
                let d = p.direction(i);
                assert!((d.norm() - 1.0).abs() < 1e-12);
                let az = d.y.atan2(d.x).to_degrees();
                let el = d.z.asin().to_degrees();
                (min_az, max_az) = (min_az.min(az), max_az.max(az));
                (min_el, max_el) = (min_el.min(el), max_el.max(el));
            }
            assert!(
                max_az <= fov.horizontal_deg / 2.0 + 1e-9
                    && max_az > fov.horizontal_deg / 2.0 - 0.5
            );
            assert!(min_az >= -fov.horizontal_deg / 2.0 - 1e-9);
            assert!(
                max_el <= fov.vertical_deg / 2.0 + 1e-9 && min_el < -fov.vertical_deg / 2.0 + 0.5
            );
        }
    }

    #[test]
    fn does_not_repeat_after_one_sweep_period() {
        let p = ScanPattern { fov: Fov::AVIA };
        // 0.1 s later (one azimuth period) the same sample index mod 6 points elsewhere.
        let n = 100_000_000 / POINT_INTERVAL_NS;
        let a = p.direction(6);
        let b = p.direction(6 + n - n % 6);
        assert!((a - b).norm() > 1e-3);
    }
}
