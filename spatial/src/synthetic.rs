//! Reproducible synthetic scenes for the tests and benches: planar patches (ground, facades,
//! boxes for cars and poles) sampled at a surface density with Gaussian noise along the
//! normal. Two samplings of one scene differ like two scans of it. A 20-line SplitMix64 is
//! used instead of `rand` so a seed gives the same cloud whatever `rand` version is locked.

use crate::cloud::Point;

/// SplitMix64 (Steele et al. 2014).
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// A parallelogram `origin + a u + b v`, a, b in [0, 1].
#[derive(Clone, Copy, Debug)]
pub struct Patch {
    pub origin: [f64; 3],
    pub u: [f64; 3],
    pub v: [f64; 3],
}

impl Patch {
    fn area_and_normal(&self) -> (f64, [f64; 3]) {
        let (u, v) = (self.u, self.v);
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let a = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if a > 0.0 {
            (a, [n[0] / a, n[1] / a, n[2] / a])
        } else {
            (0.0, [0.0, 0.0, 1.0])
        }
    }

    /// The patch moved by `d`.
    pub fn shifted(&self, d: [f64; 3]) -> Self {
        Self {
            origin: [
                self.origin[0] + d[0],
                self.origin[1] + d[1],
                self.origin[2] + d[2],
            ],
            ..*self
        }
    }
}

/// A horizontal rectangle `[x0, x1] x [y0, y1]` at height `z`.
pub fn ground(x: [f64; 2], y: [f64; 2], z: f64) -> Patch {
    Patch {
        origin: [x[0], y[0], z],
        u: [x[1] - x[0], 0.0, 0.0],
        v: [0.0, y[1] - y[0], 0.0],
    }
}

/// A vertical wall from `a` to `b` (x, y) between heights `z0` and `z1`.
pub fn wall(a: [f64; 2], b: [f64; 2], z: [f64; 2]) -> Patch {
    Patch {
        origin: [a[0], a[1], z[0]],
        u: [b[0] - a[0], b[1] - a[1], 0.0],
        v: [0.0, 0.0, z[1] - z[0]],
    }
}

/// The four sides and the top of a box standing on `z0`: centre (x, y), size (length along
/// the heading `yaw`, width, height).
pub fn boxed(centre: [f64; 2], size: [f64; 3], yaw: f64, z0: f64) -> Vec<Patch> {
    let (s, c) = yaw.sin_cos();
    let corner = |a: f64, b: f64| {
        [
            centre[0] + c * a * size[0] / 2.0 - s * b * size[1] / 2.0,
            centre[1] + s * a * size[0] / 2.0 + c * b * size[1] / 2.0,
        ]
    };
    let (p0, p1, p2, p3) = (
        corner(-1.0, -1.0),
        corner(1.0, -1.0),
        corner(1.0, 1.0),
        corner(-1.0, 1.0),
    );
    let z = [z0, z0 + size[2]];
    vec![
        wall(p0, p1, z),
        wall(p1, p2, z),
        wall(p2, p3, z),
        wall(p3, p0, z),
        Patch {
            origin: [p0[0], p0[1], z[1]],
            u: [p1[0] - p0[0], p1[1] - p0[1], 0.0],
            v: [p3[0] - p0[0], p3[1] - p0[1], 0.0],
        },
    ]
}

/// Samples `patches` at `density` points per m^2 with `noise` m standard deviation along
/// each patch's normal.
pub fn sample(patches: &[Patch], density: f64, noise: f64, rng: &mut Rng) -> Vec<Point> {
    let mut out = Vec::new();
    for p in patches {
        let (area, n) = p.area_and_normal();
        let count = (area * density).round() as usize;
        for _ in 0..count {
            let (a, b, e) = (rng.uniform(), rng.uniform(), rng.normal() * noise);
            let q: [f64; 3] =
                std::array::from_fn(|i| p.origin[i] + a * p.u[i] + b * p.v[i] + e * n[i]);
            out.push([q[0] as f32, q[1] as f32, q[2] as f32]);
        }
    }
    out
}

/// A street canyon like the shared registration pair's: ground with kerbs, two facades with
/// set-backs, a cross wall, parked cars and poles. About 40 x 16 x 8 m around the origin.
pub fn street() -> Vec<Patch> {
    let mut s = vec![
        ground([-20.0, 20.0], [-8.0, 8.0], 0.0),
        // Kerbs: 15 cm steps along both sides.
        wall([-20.0, -5.0], [20.0, -5.0], [0.0, 0.15]),
        wall([-20.0, 5.0], [20.0, 5.0], [0.0, 0.15]),
        // Facades with a set-back.
        wall([-20.0, -8.0], [0.0, -8.0], [0.0, 8.0]),
        wall([0.0, -8.0], [0.0, -9.5], [0.0, 8.0]),
        wall([0.0, -9.5], [20.0, -9.5], [0.0, 8.0]),
        wall([-20.0, 8.0], [5.0, 8.0], [0.0, 6.0]),
        wall([5.0, 8.0], [5.0, 9.0], [0.0, 6.0]),
        wall([5.0, 9.0], [20.0, 9.0], [0.0, 6.0]),
        // The cross wall closing the street.
        wall([20.0, -9.5], [20.0, 9.0], [0.0, 5.0]),
    ];
    for (x, y, yaw) in [(-12.0, -6.5, 0.0), (-4.0, -6.5, 0.05), (9.0, 6.5, -0.03)] {
        s.extend(boxed([x, y], [4.4, 1.8, 1.5], yaw, 0.0));
    }
    for x in [-15.0, -5.0, 5.0, 15.0] {
        s.extend(boxed([x, -5.3], [0.15, 0.15, 4.0], 0.0, 0.0));
    }
    s
}

/// A corridor: floor and two parallel walls along x, nothing across. Position along x is
/// unobservable.
pub fn corridor() -> Vec<Patch> {
    vec![
        ground([-20.0, 20.0], [-2.0, 2.0], 0.0),
        wall([-20.0, -2.0], [20.0, -2.0], [0.0, 3.0]),
        wall([-20.0, 2.0], [20.0, 2.0], [0.0, 3.0]),
    ]
}

/// A single flat plane: x, y and yaw are unobservable.
pub fn plane() -> Vec<Patch> {
    vec![ground([-20.0, 20.0], [-20.0, 20.0], 0.0)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn density_noise_and_reproducibility() {
        let g = [ground([0.0, 10.0], [0.0, 10.0], 1.0)];
        let a = sample(&g, 50.0, 0.02, &mut Rng::new(7));
        assert_eq!(a.len(), 5000);
        assert_eq!(a, sample(&g, 50.0, 0.02, &mut Rng::new(7)));
        let mean = a.iter().map(|p| f64::from(p[2])).sum::<f64>() / a.len() as f64;
        let sd = (a
            .iter()
            .map(|p| (f64::from(p[2]) - mean).powi(2))
            .sum::<f64>()
            / a.len() as f64)
            .sqrt();
        assert!(
            (mean - 1.0).abs() < 0.002 && (sd - 0.02).abs() < 0.002,
            "{mean} {sd}"
        );
        assert!(
            a.iter()
                .all(|p| (0.0..=10.0).contains(&p[0]) && (0.0..=10.0).contains(&p[1]))
        );
        let b = boxed([0.0, 0.0], [4.0, 2.0, 1.0], 0.0, 0.0);
        let area: f64 = b.iter().map(|p| p.area_and_normal().0).sum();
        assert!((area - (2.0 * 4.0 + 2.0 * 2.0 + 8.0)).abs() < 1e-9);
    }
}
