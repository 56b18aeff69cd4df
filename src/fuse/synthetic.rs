//! Synthetic destaggered scans of a known scene (ground, boxes, an enclosing wall) with a
//! reproducible no-return pattern: ground truth for the fusion tests, benches and the
//! fill comparison in docs/FUSION.md.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::merge::MergeSensor;
use crate::scan::{Scan, SensorId};
use crate::time::Stamp;

/// A scan of `beam_altitude_deg.len()` x `width` pixels with no return anywhere; per-pixel
/// time is its column's time, columns evenly spread over `period_ns`.
pub fn blank_scan(
    sensor: SensorId,
    frame_id: u32,
    stamp: Stamp,
    width: usize,
    beam_altitude_deg: Vec<f32>,
    period_ns: i64,
) -> Scan {
    let height = beam_altitude_deg.len();
    let n = height * width;
    let col_dt = period_ns.max(0) as f64 / width.max(1) as f64;
    let t_rel_ns = (0..n)
        .map(|i| ((i % width) as f64 * col_dt) as u32)
        .collect();
    Scan {
        sensor,
        frame_id,
        height,
        width,
        stamp,
        beam_altitude_deg,
        range_mm: vec![0; n],
        signal: vec![0; n],
        reflectivity: vec![0; n],
        near_ir: vec![0; n],
        x: vec![f32::NAN; n],
        y: vec![f32::NAN; n],
        z: vec![f32::NAN; n],
        t_rel_ns,
        valid_columns: width,
        missing_packets: 0,
    }
}

/// Sets pixel (row, col) to a return at `range_m` along `dir` (unit, sensor frame).
pub fn set_return(scan: &mut Scan, row: usize, col: usize, range_m: f64, dir: Vector3<f64>) {
    let i = row * scan.width + col;
    let mm = (range_m * 1000.0).round().max(1.0);
    let r = mm / 1000.0;
    scan.range_mm[i] = mm as u32;
    scan.x[i] = (r * dir.x) as f32;
    scan.y[i] = (r * dir.y) as f32;
    scan.z[i] = (r * dir.z) as f32;
    scan.signal[i] = (2.0e5 / (1.0 + r * r)).min(65535.0) as u16;
    scan.reflectivity[i] = 100;
    scan.near_ir[i] = 500;
}

/// Clears pixel (row, col) to no return.
pub fn clear_return(scan: &mut Scan, row: usize, col: usize) {
    let i = row * scan.width + col;
    scan.range_mm[i] = 0;
    scan.signal[i] = 0;
    scan.reflectivity[i] = 0;
    scan.near_ir[i] = 0;
    scan.x[i] = f32::NAN;
    scan.y[i] = f32::NAN;
    scan.z[i] = f32::NAN;
}

/// Sensor-frame unit ray of destaggered pixel (row, col): azimuth
/// `2 pi (1 - col / W) + pi + offset`, elevation the row's beam altitude.
pub fn pixel_ray(sensor: &MergeSensor, row: usize, col: usize) -> Option<Vector3<f64>> {
    let phi = f64::from(*sensor.beam_altitude_deg.get(row)?).to_radians();
    let w = sensor.width as f64;
    let az = TAU * (1.0 - col as f64 / w) + PI + f64::from(sensor.azimuth_offset_deg).to_radians();
    Some(Vector3::new(
        phi.cos() * az.cos(),
        phi.cos() * az.sin(),
        phi.sin(),
    ))
}

/// `n` beams evenly spaced from `top_deg` down to `bottom_deg`.
pub fn uniform_altitudes(n: usize, top_deg: f32, bottom_deg: f32) -> Vec<f32> {
    let step = if n > 1 {
        (top_deg - bottom_deg) / (n - 1) as f32
    } else {
        0.0
    };
    (0..n).map(|i| top_deg - i as f32 * step).collect()
}

/// An axis-aligned box in the vehicle frame, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Aabb {
    /// Slab test: distance along `dir` to the first hit from outside.
    fn hit(&self, o: &Point3<f64>, d: &Vector3<f64>) -> Option<f64> {
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for k in 0..3 {
            let inv = 1.0 / d[k];
            let (a, b) = ((self.min[k] - o[k]) * inv, (self.max[k] - o[k]) * inv);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        (t0 <= t1 && t0 > 0.0).then_some(t0)
    }
}

/// Ground plane z = 0, boxes standing on it, and a vertical cylinder wall around the origin.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub boxes: Vec<Aabb>,
    pub wall_radius_m: f64,
    pub wall_height_m: f64,
    pub max_range_m: f64,
}

impl Scene {
    /// A street: a near wall ahead, parked cars on both sides, poles, buildings at 30 m.
    pub fn street() -> Self {
        let car = |x: f64, y: f64| Aabb {
            min: [x, y - 0.9, 0.0],
            max: [x + 4.5, y + 0.9, 1.5],
        };
        let pole = |x: f64, y: f64| Aabb {
            min: [x - 0.15, y - 0.15, 0.0],
            max: [x + 0.15, y + 0.15, 4.0],
        };
        Self {
            boxes: vec![
                Aabb {
                    min: [6.0, -3.0, 0.0],
                    max: [6.5, 3.0, 2.5],
                },
                car(-12.0, 4.5),
                car(-5.0, 4.5),
                car(9.0, -4.5),
                car(-9.0, -4.5),
                pole(3.0, 6.0),
                pole(-3.0, -6.0),
                pole(15.0, 6.5),
            ],
            wall_radius_m: 30.0,
            // Lower than the top beams reach at 30 m: the upper rows see sky (no return).
            wall_height_m: 8.0,
            max_range_m: 120.0,
        }
    }

    /// Range of the first surface hit by the ray from `o` along unit `d`.
    pub fn cast(&self, o: &Point3<f64>, d: &Vector3<f64>) -> Option<f64> {
        let mut best = f64::INFINITY;
        if d.z < 0.0 && o.z > 0.0 {
            best = best.min(-o.z / d.z);
        }
        for b in &self.boxes {
            if let Some(t) = b.hit(o, d) {
                best = best.min(t);
            }
        }
        // |o_xy + t d_xy| = R, far root (the origin is inside the cylinder).
        let (a, b, c) = (
            d.x * d.x + d.y * d.y,
            o.x * d.x + o.y * d.y,
            o.x * o.x + o.y * o.y - self.wall_radius_m * self.wall_radius_m,
        );
        let disc = b * b - a * c;
        if a > 0.0 && disc >= 0.0 {
            let t = (-b + disc.sqrt()) / a;
            if t > 0.0 && o.z + t * d.z <= self.wall_height_m {
                best = best.min(t);
            }
        }
        (best.is_finite() && best <= self.max_range_m).then_some(best)
    }

    /// Renders what `sensor` sees of the scene; `holes` marks pixels forced to no return.
    pub fn render(
        &self,
        sensor: &MergeSensor,
        frame_id: u32,
        stamp: Stamp,
        period_ns: i64,
        holes: Option<&[bool]>,
    ) -> Scan {
        let mut scan = blank_scan(
            sensor.sensor,
            frame_id,
            stamp,
            sensor.width,
            sensor.beam_altitude_deg.clone(),
            period_ns,
        );
        let iso = &sensor.vehicle_t_sensor;
        let origin = Point3::from(iso.translation.vector);
        for row in 0..scan.height {
            for col in 0..scan.width {
                let i = row * scan.width + col;
                if holes.is_some_and(|h| h.get(i).copied().unwrap_or(false)) {
                    continue;
                }
                let Some(ds) = pixel_ray(sensor, row, col) else {
                    continue;
                };
                if let Some(t) = self.cast(&origin, &(iso.rotation * ds)) {
                    set_return(&mut scan, row, col, t, ds);
                }
            }
        }
        scan
    }
}

/// Two OS1-32 (uniform 33.2 deg vertical field, 1024 columns) `baseline_m` apart
/// side by side on a roof at 1.9 m; the second is yawed +90 deg and its beams sit half a
/// beam spacing lower, so the rows interleave as in the seed paper.
pub fn dual_os1_32(baseline_m: f64) -> [MergeSensor; 2] {
    let half_step = 33.2 / 31.0 / 2.0;
    let pose = |y: f64, yaw: f64| {
        Isometry3::from_parts(
            Translation3::new(0.2, y, 1.9),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        )
    };
    [
        MergeSensor::new(
            0,
            1024,
            uniform_altitudes(32, 16.6, -16.6),
            pose(baseline_m / 2.0, 0.0),
        ),
        MergeSensor::new(
            1,
            1024,
            uniform_altitudes(32, 16.6 - half_step, -16.6 - half_step),
            pose(-baseline_m / 2.0, FRAC_PI_2),
        ),
    ]
}

/// Reproducible no-return pattern: scattered single pixels plus rectangular patches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HolePattern {
    pub seed: u64,
    /// Probability that any pixel is a hole.
    pub scattered: f64,
    /// Number of patches and their largest size (rows, columns).
    pub patches: usize,
    pub max_patch: (usize, usize),
}

impl HolePattern {
    /// About 10 % of a 32 x 1024 scan: 5 % scattered, 5 % in patches of up to 3 x 16.
    pub fn realistic(seed: u64) -> Self {
        Self {
            seed,
            scattered: 0.05,
            patches: 110,
            max_patch: (3, 16),
        }
    }

    /// Row-major hole mask of a `height` x `width` scan.
    pub fn mask(&self, height: usize, width: usize) -> Vec<bool> {
        let mut m = vec![false; height * width];
        let mut rng = SplitMix64(self.seed);
        let threshold = (self.scattered.clamp(0.0, 1.0) * u64::MAX as f64) as u64;
        for v in m.iter_mut() {
            *v = rng.next() < threshold;
        }
        if height == 0 || width == 0 {
            return m;
        }
        for _ in 0..self.patches {
            let (r0, c0) = (rng.below(height), rng.below(width));
            let ph = 1 + rng.below(self.max_patch.0.max(1));
            let pw = 1 + rng.below(self.max_patch.1.max(1));
            for r in r0..(r0 + ph).min(height) {
                for c in c0..c0 + pw {
                    m[r * width + c % width] = true;
                }
            }
        }
        m
    }
}

/// SplitMix64: hand-written (5 lines) so the hole pattern is identical on every platform and
/// library version, which `rand`'s generators do not promise; not for anything statistical.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}
