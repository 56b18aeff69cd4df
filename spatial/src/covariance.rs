//! Per-point covariances from the k nearest neighbours, regularised to a plane as in
//! Segal et al. 2009 (eigenvalues replaced by (eps, 1, 1)): the distribution G-ICP matches,
//! and the local normal and planarity the time guarantee's feature measure uses.

use std::num::NonZero;
use std::sync::OnceLock;

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::cellgrid::CellGrid;
use crate::cloud::{IndexedCloud, Point};

/// Eigenvalue given to the normal direction (the in-plane ones are 1); small_gicp's value.
pub const PLANE_EPSILON: f64 = 1e-3;

/// The local shape around one point.
#[derive(Clone, Copy, Debug)]
pub struct LocalShape {
    /// Sample covariance of the neighbours (m^2).
    pub covariance: Matrix3<f64>,
    /// Unit normal: eigenvector of the smallest eigenvalue.
    pub normal: Vector3<f64>,
    /// (l2 - l3) / l1 with l1 >= l2 >= l3 the eigenvalues: 1 for a plane, 0 for a line or
    /// an isotropic blob.
    pub planarity: f64,
    /// Eigenvalues, ascending.
    pub eigenvalues: [f64; 3],
    eigenvectors: Matrix3<f64>,
}

impl LocalShape {
    /// The plane-regularised covariance: same axes, eigenvalues (eps, 1, 1).
    pub fn regularised(&self) -> Matrix3<f64> {
        let v = &self.eigenvectors;
        let d = Matrix3::from_diagonal(&Vector3::new(PLANE_EPSILON, 1.0, 1.0));
        v * d * v.transpose()
    }
}

/// Shape of the `k` neighbours of `q` in `cloud` (the point itself included when it is in
/// the cloud); `None` with fewer than 3 neighbours. `scratch` is reused between calls.
/// `hint_radius` only speeds the search: the k nearest are first sought within it and, when
/// fewer are there, in the whole cloud, so the neighbours are the same for any hint
/// (`f32::INFINITY` for none).
pub fn local_shape(
    cloud: &IndexedCloud,
    q: &Point,
    k: NonZero<usize>,
    hint_radius: f32,
    scratch: &mut Vec<(u32, f32)>,
) -> Option<LocalShape> {
    cloud.knn_within_into(q, hint_radius, k, scratch);
    if scratch.len() < k.get() && hint_radius.is_finite() {
        cloud.knn_into(q, k, scratch);
    }
    shape_of(cloud.points(), q, scratch.iter().map(|n| n.0))
}

/// Shape of `neighbours` (indices into `points`) around `q`; `None` with fewer than 3.
pub fn shape_of(
    points: &[Point],
    q: &Point,
    neighbours: impl IntoIterator<Item = u32>,
) -> Option<LocalShape> {
    // Relative to the query point: f32 coordinates far from the origin keep their precision.
    let o = Vector3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]));
    let mut sum = Vector3::zeros();
    let mut outer = Matrix3::zeros();
    let mut count = 0usize;
    for j in neighbours {
        count += 1;
        let p = points.get(j as usize)?;
        let d = Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) - o;
        sum += d;
        outer += d * d.transpose();
    }
    if count < 3 {
        return None;
    }
    let n = count as f64;
    let mean = sum / n;
    let covariance = (outer - mean * mean.transpose() * n) / n;
    let (eigenvalues, eigenvectors) = symmetric_eigen(&covariance);
    let eigenvalues = eigenvalues.map(|l| l.max(0.0));
    let l1 = eigenvalues[2];
    let planarity = if l1 > 0.0 {
        (eigenvalues[1] - eigenvalues[0]) / l1
    } else {
        0.0
    };
    Some(LocalShape {
        covariance,
        normal: eigenvectors.column(0).into_owned(),
        planarity,
        eigenvalues,
        eigenvectors,
    })
}

/// Eigenvalues (ascending) and unit eigenvectors (columns, in that order) of a symmetric
/// 3x3 matrix, by cyclic Jacobi rotations. Written here rather than nalgebra's
/// `SymmetricEigen` because of a measurement: the general tridiagonal-QR path was 11-16 % of
/// the G-ICP preprocessing on the street pair (perf, `benches/gicp.rs`); Jacobi on 3x3
/// converges in a few sweeps of three rotations and is accurate for small eigenvalues too.
fn symmetric_eigen(a: &Matrix3<f64>) -> ([f64; 3], Matrix3<f64>) {
    let mut m = *a;
    let mut v = Matrix3::identity();
    let scale = m.norm_squared();
    for _ in 0..JACOBI_MAX_SWEEPS {
        let off = m[(0, 1)].powi(2) + m[(0, 2)].powi(2) + m[(1, 2)].powi(2);
        if off <= JACOBI_TOLERANCE * scale {
            break;
        }
        for (p, q, r) in [(0, 1, 2), (0, 2, 1), (1, 2, 0)] {
            let apq = m[(p, q)];
            if apq == 0.0 {
                continue;
            }
            let theta = (m[(q, q)] - m[(p, p)]) / (2.0 * apq);
            // t = tan of the rotation angle, the smaller root; 1 / (2 theta) where theta^2
            // would overflow.
            let t = if theta.abs() > 1e150 {
                0.5 / theta
            } else {
                let t = 1.0 / (theta.abs() + (theta * theta + 1.0).sqrt());
                if theta < 0.0 { -t } else { t }
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            m[(p, p)] -= t * apq;
            m[(q, q)] += t * apq;
            m[(p, q)] = 0.0;
            m[(q, p)] = 0.0;
            let (arp, arq) = (m[(r, p)], m[(r, q)]);
            m[(r, p)] = c * arp - s * arq;
            m[(p, r)] = m[(r, p)];
            m[(r, q)] = s * arp + c * arq;
            m[(q, r)] = m[(r, q)];
            for row in 0..3 {
                let (vp, vq) = (v[(row, p)], v[(row, q)]);
                v[(row, p)] = c * vp - s * vq;
                v[(row, q)] = s * vp + c * vq;
            }
        }
    }
    let diagonal = [m[(0, 0)], m[(1, 1)], m[(2, 2)]];
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| diagonal[a].total_cmp(&diagonal[b]));
    (
        order.map(|i| diagonal[i]),
        Matrix3::from_columns(&order.map(|i| v.column(i).into_owned())),
    )
}

/// Off-diagonal weight (sum of squares) below which the Jacobi sweeps stop, relative to the
/// whole matrix's: about f64 precision on the off-diagonal elements.
const JACOBI_TOLERANCE: f64 = 1e-32;
/// Jacobi converges quadratically: 3x3 needs 3-5 sweeps; this bounds odd inputs (NaN).
const JACOBI_MAX_SWEEPS: usize = 12;

/// Plane-regularised covariances of every point of `grid` from its `k` neighbours; a
/// point with fewer than 3 neighbours gets the identity (point-to-point). The neighbours
/// are sought in `grid` within `hint_radius` (finite) and, for a point with fewer than k
/// there, in a KD-tree of the same points without bound: the k nearest for any hint. The
/// tree is built only when such a point exists (on a voxelised cloud, rarely).
pub fn plane_covariances(
    grid: &CellGrid,
    k: NonZero<usize>,
    hint_radius: f32,
) -> Vec<Matrix3<f64>> {
    let tree: OnceLock<IndexedCloud> = OnceLock::new();
    // Each point on its own: the result is the same on any number of threads.
    grid.points()
        .par_iter()
        .map_init(
            || (Vec::with_capacity(4 * k.get()), Vec::new()),
            |(scratch, fallback), p| {
                grid.knn_within_into(p, hint_radius, k.get(), scratch);
                let shape = if scratch.len() < k.get() {
                    let tree = tree.get_or_init(|| IndexedCloud::new(grid.points().to_vec()));
                    tree.knn_into(p, k, fallback);
                    shape_of(grid.points(), p, fallback.iter().map(|n| n.0))
                } else {
                    shape_of(grid.points(), p, scratch.iter().map(|n| n.index()))
                };
                shape.map_or_else(Matrix3::identity, |s| s.regularised())
            },
        )
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_on_a_tilted_plane_have_its_normal_and_the_regularised_shape() {
        let n = Vector3::new(1.0, 2.0, 2.0) / 3.0;
        let u = Vector3::new(2.0, -1.0, 0.0).normalize();
        let v = n.cross(&u);
        let pts: Vec<Point> = (0..400)
            .map(|i| {
                let p = u * f64::from(i % 20) * 0.1 + v * f64::from(i / 20) * 0.1;
                [p.x as f32, p.y as f32, p.z as f32]
            })
            .collect();
        let cloud = IndexedCloud::new(pts);
        let k = NonZero::new(20).unwrap();
        let mut s = Vec::new();
        let shape = local_shape(&cloud, &cloud.points()[210], k, f32::INFINITY, &mut s).unwrap();
        // A hint radius too small for k neighbours gives the same neighbours.
        let hinted = local_shape(&cloud, &cloud.points()[210], k, 0.05, &mut s).unwrap();
        assert_eq!(hinted.covariance, shape.covariance);
        assert!(shape.normal.dot(&n).abs() > 0.9999);
        assert!(shape.planarity > 0.2, "{}", shape.planarity);
        assert!(shape.eigenvalues[0] < 1e-10);
        let grid = CellGrid::new(cloud.points().to_vec(), 0.2).unwrap();
        let covs = plane_covariances(&grid, k, 1.0);
        let i = grid
            .points()
            .iter()
            .position(|p| *p == cloud.points()[210])
            .unwrap();
        let c = covs[i];
        assert!(((n.transpose() * c * n)[0] - PLANE_EPSILON).abs() < 1e-6);
        assert!(((u.transpose() * c * u)[0] - 1.0).abs() < 1e-6);
        assert!(((v.transpose() * c * v)[0] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn jacobi_eigen_decomposes_random_and_degenerate_matrices() {
        let mut rng = crate::synthetic::Rng::new(3);
        let mut cases: Vec<Matrix3<f64>> = (0..200)
            .map(|_| {
                let b = Matrix3::from_fn(|_, _| rng.normal());
                b * b.transpose() * 10f64.powi((rng.uniform() * 8.0) as i32 - 6)
            })
            .collect();
        let n = Vector3::new(0.3, -0.2, 0.9).normalize();
        cases.extend([
            Matrix3::zeros(),
            Matrix3::identity(),
            n * n.transpose(),
            Matrix3::identity() - n * n.transpose() * (1.0 - 1e-9),
            Matrix3::from_diagonal(&Vector3::new(3.0, 1.0, 2.0)),
        ]);
        for a in cases {
            let (l, v) = symmetric_eigen(&a);
            let reference = nalgebra::SymmetricEigen::new(a);
            let mut expected: Vec<f64> = reference.eigenvalues.iter().copied().collect();
            expected.sort_by(f64::total_cmp);
            let scale = a.norm().max(f64::MIN_POSITIVE);
            assert!(l[0] <= l[1] && l[1] <= l[2], "{l:?}");
            for i in 0..3 {
                assert!(
                    (l[i] - expected[i]).abs() <= 1e-12 * scale,
                    "{a} {l:?} {expected:?}"
                );
                let col = v.column(i);
                assert!((a * col - col * l[i]).norm() <= 1e-12 * scale, "{a} {i}");
            }
            assert!((v.transpose() * v - Matrix3::identity()).norm() < 1e-12);
        }
    }

    #[test]
    fn a_line_is_not_planar_and_two_points_have_no_shape() {
        let line = IndexedCloud::new((0..50).map(|i| [i as f32 * 0.1, 0.0, 0.0]).collect());
        let mut s = Vec::new();
        let k = NonZero::new(10).unwrap();
        let shape = local_shape(&line, &[2.0, 0.0, 0.0], k, 1.0, &mut s).unwrap();
        assert!(shape.planarity < 1e-9);
        let two = IndexedCloud::new(vec![[0.0; 3], [1.0, 0.0, 0.0]]);
        assert!(local_shape(&two, &[0.0; 3], k, 1.0, &mut s).is_none());
        let grid = CellGrid::new(two.points().to_vec(), 0.5).unwrap();
        assert_eq!(plane_covariances(&grid, k, 1.0)[0], Matrix3::identity());
    }

    #[test]
    fn points_short_of_k_neighbours_within_the_hint_get_the_unbounded_k_nearest() {
        // A sparse, tilted random patch: a 0.15 m hint holds fewer than 10 neighbours.
        let mut rng = crate::synthetic::Rng::new(5);
        let pts: Vec<Point> = (0..300)
            .map(|_| {
                let (x, y) = (rng.uniform() * 4.0, rng.uniform() * 4.0);
                [x as f32, y as f32, (0.3 * x + 0.1 * y) as f32]
            })
            .collect();
        let grid = CellGrid::new(pts, 0.1).unwrap();
        let k = NonZero::new(10).unwrap();
        let hinted = plane_covariances(&grid, k, 0.15);
        let unbounded = plane_covariances(&grid, k, 100.0);
        for (a, b) in hinted.iter().zip(&unbounded) {
            // The same neighbours, summed in another order.
            assert!((a - b).norm() < 1e-9, "{a} {b}");
        }
    }
}
