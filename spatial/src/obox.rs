//! An oriented box (a vehicle body) and the exact distance from a point to its surface, with
//! the normal of the surface there, for scoring measured points against a body placed at a
//! known pose.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::cloud::Point;

/// A box of half-extents `half` along the axes of `map_t_box` (centre at its origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientedBox {
    /// map <- box: the box's centre and axes.
    pub map_t_box: Isometry3<f64>,
    pub half: Vector3<f64>,
}

/// Where a point is relative to the box's surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceDistance {
    /// Distance (m) to the nearest point of the surface, whether the point is inside or out.
    pub distance: f64,
    /// Unit outward normal of the surface at that nearest point, in box axes; at an edge or a
    /// corner seen from outside, the direction from it to the point.
    pub normal_in_box: Vector3<f64>,
}

impl OrientedBox {
    /// A box of outer `size` (length along x, width, height) centred at `map_t_box`.
    pub fn new(map_t_box: Isometry3<f64>, size: [f64; 3]) -> Self {
        Self {
            map_t_box,
            half: Vector3::from(size) / 2.0,
        }
    }

    /// The box's x axis (a vehicle's heading) in the map frame.
    pub fn x_axis(&self) -> Vector3<f64> {
        self.map_t_box.rotation * Vector3::x()
    }

    /// `p` (map frame) in box axes; `None` when not finite.
    fn in_box(&self, p: &Point) -> Option<Vector3<f64>> {
        let q = self
            .map_t_box
            .inverse_transform_point(&Point3::new(
                f64::from(p[0]),
                f64::from(p[1]),
                f64::from(p[2]),
            ))
            .coords;
        q.iter().all(|v| v.is_finite()).then_some(q)
    }

    /// The exact distance from `p` (map frame) to the surface. Non-finite input gives a
    /// NaN distance, which callers' gates reject.
    pub fn surface_distance(&self, p: &Point) -> SurfaceDistance {
        let Some(q) = self.in_box(p) else {
            return NOT_FINITE;
        };
        // Per axis: how far beyond the face the point lies (negative inside).
        let excess = q.abs() - self.half;
        let outside = excess.map(|e| e.max(0.0));
        let sign = q.map(|v| if v < 0.0 { -1.0 } else { 1.0 });
        let out = outside.norm();
        if out > 0.0 {
            return SurfaceDistance {
                distance: out,
                normal_in_box: outside.component_mul(&sign) / out,
            };
        }
        // Inside: the nearest face is the one with the least depth.
        let axis = excess.imax();
        let mut n = Vector3::zeros();
        n[axis] = sign[axis];
        SurfaceDistance {
            distance: -excess[axis],
            normal_in_box: n,
        }
    }

    /// The distance from `p` to the nearest of the six face planes (unbounded), with that
    /// face's outward normal. Inside the box it is the exact surface distance; outside, a
    /// point beyond a face near its edge is as near the side plane as it would be inside.
    /// Why it exists: a face displaced by d into the box is clipped by the faces next to it
    /// (the exact distance of its points near an edge is less than d) while displaced out of
    /// it is not; that asymmetry pulls a parabola's vertex by about a tenth of its spacing.
    /// Against planes both directions are clipped alike, and a point on a face parallel to
    /// a displacement stays at distance zero, so only faces facing the displacement score it.
    pub fn face_plane_distance(&self, p: &Point) -> SurfaceDistance {
        let Some(q) = self.in_box(p) else {
            return NOT_FINITE;
        };
        let depth = (q.abs() - self.half).abs();
        let axis = depth.imin();
        let mut n = Vector3::zeros();
        n[axis] = if q[axis] < 0.0 { -1.0 } else { 1.0 };
        SurfaceDistance {
            distance: depth[axis],
            normal_in_box: n,
        }
    }
}

const NOT_FINITE: SurfaceDistance = SurfaceDistance {
    distance: f64::NAN,
    normal_in_box: Vector3::new(0.0, 0.0, 0.0),
};

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-6
    }

    #[test]
    fn distances_outside_inside_and_at_corners_of_a_rotated_box() {
        // 2 x 1.2 x 1.6 m, centred at (10, 5, 0.8), heading 90 deg (x axis = map north).
        let b = OrientedBox::new(
            Isometry3::from_parts(
                Translation3::new(10.0, 5.0, 0.8),
                UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            ),
            [2.0, 1.2, 1.6],
        );
        assert!((b.x_axis() - Vector3::y()).norm() < 1e-12);
        // 0.5 m in front of the front face (box x = +1.5).
        let s = b.surface_distance(&[10.0, 6.5, 0.8]);
        assert!(close(s.distance, 0.5), "{s:?}");
        assert!((s.normal_in_box - Vector3::x()).norm() < 1e-9);
        // Inside, 0.1 m below the roof (box z = 0.7 of 0.8): the roof is nearest.
        let s = b.surface_distance(&[10.0, 5.0, 1.5]);
        assert!(close(s.distance, 0.1), "{s:?}");
        assert!((s.normal_in_box - Vector3::z()).norm() < 1e-9);
        // Inside, 0.2 m from the left side (map -x is box +y at this heading).
        let s = b.surface_distance(&[9.6, 5.3, 0.8]);
        assert!(close(s.distance, 0.2), "{s:?}");
        assert!((s.normal_in_box - Vector3::y()).norm() < 1e-9);
        // Beyond a vertical edge: 0.3 m past the back face and 0.4 m past the right side.
        let s = b.surface_distance(&[10.0 + 0.6 + 0.4, 5.0 - 1.0 - 0.3, 0.8]);
        assert!(close(s.distance, 0.5), "{s:?}");
        assert!((s.normal_in_box - Vector3::new(-0.6, -0.8, 0.0)).norm() < 1e-6);
        // Exactly on a face.
        assert!(close(b.surface_distance(&[10.0, 5.0, 1.6]).distance, 0.0));
        assert!(
            !b.surface_distance(&[f32::NAN, 0.0, 0.0])
                .distance
                .is_finite()
        );
    }

    #[test]
    fn face_plane_distance_equals_the_surface_inside_and_clips_outside() {
        let b = OrientedBox::new(
            Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.8), UnitQuaternion::identity()),
            [2.0, 1.2, 1.6],
        );
        for p in [[0.5, 0.1, 0.3], [-0.9, -0.5, 1.2], [0.0, 0.0, 0.8]] {
            let (s, f) = (b.surface_distance(&p), b.face_plane_distance(&p));
            assert!(close(s.distance, f.distance), "{p:?}: {s:?} {f:?}");
            assert_eq!(s.normal_in_box, f.normal_in_box);
        }
        // 0.15 behind the back face, 0.05 inside the right side's plane: the side is nearer.
        let f = b.face_plane_distance(&[-1.15, -0.55, 0.8]);
        assert!(close(f.distance, 0.05), "{f:?}");
        assert_eq!(f.normal_in_box, -Vector3::y());
        // Straight behind the back face: the exact distance, normal along -x.
        let f = b.face_plane_distance(&[-1.3, 0.0, 0.8]);
        assert!(close(f.distance, 0.3), "{f:?}");
        assert_eq!(f.normal_in_box, -Vector3::x());
        assert!(
            b.face_plane_distance(&[0.0, f32::INFINITY, 0.0])
                .distance
                .is_nan()
        );
    }
}
