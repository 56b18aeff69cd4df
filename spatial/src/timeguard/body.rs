//! The probe's own body as a source of the time guarantee: the fixed scanner sees it in every
//! frame, and the position guarantee says where it was at the mobile frame's true time. Each
//! fixed frame's dynamic points near the body placed there are scored by their squared
//! distance to its faces, and the faces seen say whether its motion is observable.

use crate::cloud::Point;
use crate::obox::OrientedBox;

use super::curve::Sums;

/// One fixed frame's dynamic points (moving objects, map frame) and its offset in frame
/// periods from the mobile stamp.
#[derive(Clone, Copy, Debug)]
pub struct BodyFrame<'a> {
    pub offset: i32,
    pub dynamic: &'a [Point],
}

/// The body at the registered pose and the fixed frames to score against it.
#[derive(Clone, Copy, Debug)]
pub struct BodyWindow<'a> {
    /// The body box where the registration put it at the mobile frame's true time; its x
    /// axis is the direction of travel.
    pub body: OrientedBox,
    pub frames: &'a [BodyFrame<'a>],
}

/// The body's score in one fixed frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyScore {
    /// Clamped squared face-plane distances (m^2) of the points within the gate.
    pub sums: Sums,
    /// Sum over those points of (normal of the nearest face plane . travel direction)^2.
    pub heading_normal_sum: f64,
}

impl BodyScore {
    /// Mean over the points of (n . heading)^2: 1 when every point is on the front or the
    /// back, 0 when all are on the sides and the roof. `None` without points.
    pub fn heading_normal(&self) -> Option<f64> {
        (self.sums.n > 0).then(|| self.heading_normal_sum / self.sums.n as f64)
    }
}

/// Scores `dynamic` against `body`: a point enters when it lies inside the box or within
/// `gate` of its surface (exact distance); it is scored by its squared distance to the
/// nearest face plane ([`OrientedBox::face_plane_distance`], which keeps the curve
/// symmetric about the true offset), clamped at `max_distance`^2 so another object within
/// the gate weighs no more than a point at the clamp; that face's normal feeds the heading
/// share.
pub fn score(body: &OrientedBox, dynamic: &[Point], gate: f32, max_distance: f32) -> BodyScore {
    let gate = f64::from(gate);
    let max_sq = f64::from(max_distance).powi(2);
    let mut out = BodyScore::default();
    for p in dynamic {
        let d = body.surface_distance(p).distance;
        // A NaN distance (non-finite point) is not within the gate either.
        if d.is_nan() || d > gate {
            continue;
        }
        let s = body.face_plane_distance(p);
        out.sums.add((s.distance * s.distance).min(max_sq));
        // The box's x axis is the heading, so n . heading is the normal's x in box axes.
        out.heading_normal_sum += s.normal_in_box.x * s.normal_in_box.x;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    #[test]
    fn gate_clamp_and_heading_share() {
        let body = OrientedBox::new(
            Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.8), UnitQuaternion::identity()),
            [2.0, 1.2, 1.6],
        );
        let points = [
            [1.1, 0.0, 0.8],  // 0.1 in front: normal along the heading
            [0.0, 0.65, 0.8], // 0.05 beside: normal across
            [0.0, 0.0, 1.6],  // on the roof
            [0.0, 2.0, 0.8],  // 1.4 beside: clamped at 0.5^2 (gate 1.5)
            [5.0, 0.0, 0.8],  // outside the gate
            [f32::NAN, 0.0, 0.0],
        ];
        let s = score(&body, &points, 1.5, 0.5);
        assert_eq!(s.sums.n, 4);
        let expect = 0.01 + 0.0025 + 0.0 + 0.25;
        assert!((s.sums.sum - expect).abs() < 1e-6, "{s:?}");
        assert!((s.heading_normal().unwrap() - 0.25).abs() < 1e-9);
        assert_eq!(score(&body, &[], 1.0, 1.0).heading_normal(), None);
    }
}
