//! The degeneracy check of a registration: the eigenvalues of its Gauss-Newton Hessian made
//! unit-free, so "this direction is constrained 100x less than the best one" means the same
//! in a street, a corridor or on a plane, and the weakest direction can be named.

use nalgebra::{Matrix6, SymmetricEigen, Vector3};

use crate::se3::skew;

/// A direction of the rigid motion, in the source frame about the inliers' centroid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    RotationX,
    RotationY,
    /// Yaw, for a z-up source.
    RotationZ,
    TranslationX,
    TranslationY,
    TranslationZ,
}

impl Direction {
    /// In the order of the [rotation; translation] perturbation.
    const AXES: [Direction; 6] = [
        Direction::RotationX,
        Direction::RotationY,
        Direction::RotationZ,
        Direction::TranslationX,
        Direction::TranslationY,
        Direction::TranslationZ,
    ];

    /// Index in the [rotation; translation] perturbation.
    pub fn axis(self) -> usize {
        Self::AXES.iter().position(|&d| d == self).unwrap_or(5)
    }

    fn from_axis(i: usize) -> Self {
        Self::AXES
            .get(i)
            .copied()
            .unwrap_or(Direction::TranslationZ)
    }
}

/// The Hessian's conditioning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Degeneracy {
    /// Eigenvalues of the normalised Hessian divided by the largest, ascending (the last is
    /// 1). Small values are directions the cost barely constrains.
    pub relative_eigenvalues: [f64; 6],
    /// The motion the smallest eigenvalue belongs to (its eigenvector's largest component).
    pub weakest: Direction,
    /// Share of the weakest eigenvector on that component (1 = a pure axis).
    pub weakest_purity: f64,
    /// Lever arms (m) that put rotations about x, y and z on the scale of translations:
    /// the RMS distance of the inliers from each axis through their centroid. Why one per
    /// axis: a long, narrow cloud (a corridor, a street seen down its length) rolls about
    /// its length with a lever of metres, not of its length, and one isotropic lever would
    /// call that roll weak.
    pub lever_m: [f64; 3],
}

/// Takes axis `i` out of `h`: its row and column zeroed and its diagonal set to `d`, so a
/// solve takes no step along it and an eigen-analysis sees it at `d`.
pub(crate) fn pin_axis(h: &mut Matrix6<f64>, i: usize, d: f64) {
    for k in 0..6 {
        h[(i, k)] = 0.0;
        h[(k, i)] = 0.0;
    }
    h[(i, i)] = d;
}

/// Normalises `h` (ordered [rotation; translation] about the source origin) to rotations about
/// `centroid`, scaled by `lever_m` (per rotation axis) into metres of displacement, and
/// decomposes it.
pub fn analyse(h: &Matrix6<f64>, centroid: &Vector3<f64>, lever_m: [f64; 3]) -> Degeneracy {
    analyse_holding(h, centroid, lever_m, &[false; 6])
}

/// As [`analyse`], for a registration that held some axes: after normalising, they are
/// taken out (rows and columns zeroed, diagonals the largest of the others), so the rest
/// are judged given them. A held translation is held about the centroid
/// here, which is stricter than about the source origin (it leaves yaw about the centroid
/// free): the check errs towards "not guaranteed".
pub fn analyse_holding(
    h: &Matrix6<f64>,
    centroid: &Vector3<f64>,
    lever_m: [f64; 3],
    held: &[bool; 6],
) -> Degeneracy {
    // [w; v_origin] = A [w; v_centroid], from p + w x (p - c) + v_c = p + w x p + (v_c + c x w).
    let mut a = Matrix6::identity();
    a.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(centroid));
    let lever = lever_m.map(|l| if l > 0.0 { l } else { 1.0 });
    let s = Matrix6::from_diagonal(&nalgebra::Vector6::new(
        1.0 / lever[0],
        1.0 / lever[1],
        1.0 / lever[2],
        1.0,
        1.0,
        1.0,
    ));
    let mut hn = s * a.transpose() * h * a * s;
    let free = hn;
    let d = (0..6)
        .filter(|&k| !held[k])
        .map(|k| free[(k, k)])
        .fold(0.0, f64::max);
    for i in (0..6).filter(|&i| held[i]) {
        pin_axis(&mut hn, i, d);
    }
    let eig = SymmetricEigen::new(0.5 * (hn + hn.transpose()));
    let mut order = [0usize, 1, 2, 3, 4, 5];
    order.sort_by(|&x, &y| eig.eigenvalues[x].total_cmp(&eig.eigenvalues[y]));
    let largest = eig.eigenvalues[order[5]];
    let relative_eigenvalues = order.map(|i| {
        if largest > 0.0 {
            (eig.eigenvalues[i] / largest).max(0.0)
        } else {
            0.0
        }
    });
    let v = eig.eigenvectors.column(order[0]);
    let (axis, purity) = (0..6)
        .map(|i| (i, v[i] * v[i]))
        .fold((0, 0.0), |best, x| if x.1 > best.1 { x } else { best });
    Degeneracy {
        relative_eigenvalues,
        weakest: Direction::from_axis(axis),
        weakest_purity: purity,
        lever_m: lever,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_unconstrained_axis_is_named() {
        let mut h = Matrix6::from_diagonal(&nalgebra::Vector6::new(5.0, 5.0, 5.0, 1.0, 1e-4, 1.0));
        h[(0, 3)] = 0.1;
        h[(3, 0)] = 0.1;
        let d = analyse(&h, &Vector3::zeros(), [1.0; 3]);
        assert_eq!(d.weakest, Direction::TranslationY);
        assert!(d.relative_eigenvalues[0] < 1e-4);
        assert!((d.relative_eigenvalues[5] - 1.0).abs() < 1e-12);
        let d = analyse(&Matrix6::zeros(), &Vector3::zeros(), [0.0; 3]);
        assert_eq!(d.relative_eigenvalues, [0.0; 6]);
    }

    #[test]
    fn moving_the_centre_of_rotation_removes_the_coupling() {
        // Points at c = (10, 0, 0) constrained in every direction about c: the Hessian about
        // the origin couples yaw with y; about c it is diagonal again.
        let c = Vector3::new(10.0, 0.0, 0.0);
        let hc = Matrix6::identity();
        let mut a = Matrix6::identity();
        a.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&c));
        let ainv = a.try_inverse().unwrap();
        let h_origin = ainv.transpose() * hc * ainv;
        let d = analyse(&h_origin, &c, [1.0; 3]);
        for e in d.relative_eigenvalues {
            assert!((e - 1.0).abs() < 1e-9, "{:?}", d.relative_eigenvalues);
        }
    }
}
