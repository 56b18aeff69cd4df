//! The SE(3) exponential used to apply a Gauss-Newton step [rotation; translation] on the
//! right of the current transform, T <- T exp(delta), as small_gicp does.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3, Vector6};

/// The skew-symmetric matrix with `[w]x v = w x v`.
#[inline]
pub(crate) fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// exp of the twist `[omega; v]` (rad, m).
pub(crate) fn exp(delta: &Vector6<f64>) -> Isometry3<f64> {
    let w = Vector3::new(delta[0], delta[1], delta[2]);
    let v = Vector3::new(delta[3], delta[4], delta[5]);
    let theta2 = w.norm_squared();
    let theta = theta2.sqrt();
    let k = skew(&w);
    // Left Jacobian of SO(3); Taylor terms below 1e-5 rad where the closed form cancels.
    let (a, b) = if theta < 1e-5 {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        (
            (1.0 - theta.cos()) / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    let jl = Matrix3::identity() + k * a + k * k * b;
    Isometry3::from_parts(
        Translation3::from(jl * v),
        UnitQuaternion::from_scaled_axis(w),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pure_translation_and_pure_rotation() {
        let t = exp(&Vector6::new(0.0, 0.0, 0.0, 1.0, 2.0, 3.0));
        assert!((t.translation.vector - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-15);
        let r = exp(&Vector6::new(
            0.0,
            0.0,
            std::f64::consts::FRAC_PI_2,
            0.0,
            0.0,
            0.0,
        ));
        let p = r * nalgebra::Point3::new(1.0, 0.0, 0.0);
        assert!((p.coords - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn screw_motion_matches_the_integrated_flow() {
        // Integrating a constant body twist in small steps converges to exp.
        let d = Vector6::new(0.3, -0.2, 0.5, 1.0, -0.5, 0.25);
        let steps = 100_000;
        let mut t = Isometry3::identity();
        let small = exp(&(d / steps as f64));
        for _ in 0..steps {
            t *= small;
        }
        let e = exp(&d);
        assert!((t.translation.vector - e.translation.vector).norm() < 1e-9);
        assert!(t.rotation.angle_to(&e.rotation) < 1e-9);
        // Continuous across the small-angle branch: a 2e-8 rad change moves (1, 1, 0) by
        // about 1e-8 m, a mismatch of the branches would show as more.
        let a = exp(&Vector6::new(0.999e-5, 0.0, 0.0, 1.0, 1.0, 0.0));
        let b = exp(&Vector6::new(1.001e-5, 0.0, 0.0, 1.0, 1.0, 0.0));
        assert!((a.translation.vector - b.translation.vector).norm() < 3e-8);
    }
}
