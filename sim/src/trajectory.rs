//! The ego vehicle's true motion: constant speed along piecewise constant-curvature
//! segments, integrated in closed form so the pose at any instant is exact.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One stretch of driving with constant curvature (1/m, positive turns left).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    pub duration_s: f64,
    pub curvature_per_m: f64,
}

/// Planar pose of the vehicle frame (x forward, y left, z up) in the world frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehiclePose {
    pub t_s: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub yaw_rad: f64,
}

impl VehiclePose {
    /// `world_T_vehicle`.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.x, self.y, self.z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_rad),
        )
    }
}

/// Trajectory definition; after the last segment the vehicle keeps driving straight, and
/// before t = 0 it is extrapolated straight backwards.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    pub start_x: f64,
    pub start_y: f64,
    pub start_yaw_rad: f64,
    /// Height of the vehicle frame origin above the ground plane (fixed).
    pub z_m: f64,
    pub speed_mps: f64,
    pub segments: Vec<Segment>,
}

/// Advances a planar pose by arc length `s` along constant curvature `k`.
fn advance(x: f64, y: f64, yaw: f64, k: f64, s: f64) -> (f64, f64, f64) {
    if (k * s).abs() < 1e-12 {
        // Straight (or curvature too small for the closed form to stay accurate).
        let (sn, cs) = yaw.sin_cos();
        return (x + s * cs, y + s * sn, yaw + k * s);
    }
    let yaw1 = yaw + k * s;
    (
        x + (yaw1.sin() - yaw.sin()) / k,
        y - (yaw1.cos() - yaw.cos()) / k,
        yaw1,
    )
}

impl Trajectory {
    /// The demo drive: starts in the ego lane of [`crate::scene::Scene::street`], 5 m/s,
    /// straight 4 s, then a gentle S (curvature +-0.004 1/m for 4 s each, ~1.6 m to the
    /// left), then straight. 20 s cover 100 m.
    pub fn street_demo() -> Self {
        Self {
            start_x: 0.0,
            start_y: crate::scene::EGO_LANE_Y - 0.8,
            start_yaw_rad: 0.0,
            z_m: 0.0,
            speed_mps: 5.0,
            segments: vec![
                Segment {
                    duration_s: 4.0,
                    curvature_per_m: 0.0,
                },
                Segment {
                    duration_s: 4.0,
                    curvature_per_m: 0.004,
                },
                Segment {
                    duration_s: 4.0,
                    curvature_per_m: -0.004,
                },
            ],
        }
    }

    /// Exact pose at true time `t_s` (seconds since simulation start).
    pub fn pose(&self, t_s: f64) -> VehiclePose {
        let v = self.speed_mps;
        let (mut x, mut y, mut yaw) = (self.start_x, self.start_y, self.start_yaw_rad);
        let mut t0 = 0.0;
        if t_s > 0.0 {
            for seg in &self.segments {
                let dt = seg.duration_s.max(0.0);
                if t_s <= t0 + dt {
                    (x, y, yaw) = advance(x, y, yaw, seg.curvature_per_m, v * (t_s - t0));
                    t0 = t_s;
                    break;
                }
                (x, y, yaw) = advance(x, y, yaw, seg.curvature_per_m, v * dt);
                t0 += dt;
            }
        }
        // Remaining time (after the segments, or negative time) is straight driving.
        (x, y, yaw) = advance(x, y, yaw, 0.0, v * (t_s - t0));
        VehiclePose {
            t_s,
            x,
            y,
            z: self.z_m,
            yaw_rad: yaw,
        }
    }
}
