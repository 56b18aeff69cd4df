//! Objects that move along piecewise-linear waypoint paths; the pose at any time is an
//! exact function (linear interpolation, yaw along the current segment).

use serde::{Deserialize, Serialize};

use super::shapes::BoxShape;

/// A position the object passes at a given time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    pub t_s: f64,
    pub x: f64,
    pub y: f64,
}

/// Planar pose of a moving object's footprint centre.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanarPose {
    pub x: f64,
    pub y: f64,
    pub yaw_rad: f64,
}

/// A waypoint path: before the first waypoint the object waits there, after the last one
/// it stays at the last; yaw follows the direction of travel and is kept while standing.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    waypoints: Vec<Waypoint>,
    /// Heading of segment i (from waypoint i to i+1); a zero-length segment inherits.
    seg_yaw: Vec<f64>,
    start_yaw: f64,
}

impl Path {
    /// `waypoints` must be non-empty with strictly increasing times; a single waypoint is
    /// a parked object with heading `initial_yaw_rad`.
    pub fn new(waypoints: Vec<Waypoint>, initial_yaw_rad: f64) -> Option<Self> {
        if waypoints.is_empty() || waypoints.windows(2).any(|w| w[1].t_s <= w[0].t_s) {
            return None;
        }
        let mut seg_yaw = Vec::with_capacity(waypoints.len().saturating_sub(1));
        let mut last = initial_yaw_rad;
        for w in waypoints.windows(2) {
            let (dx, dy) = (w[1].x - w[0].x, w[1].y - w[0].y);
            if dx.hypot(dy) > 1e-9 {
                last = dy.atan2(dx);
            }
            seg_yaw.push(last);
        }
        // Standing before departure the object already faces its first direction of travel.
        let start_yaw = seg_yaw.first().copied().unwrap_or(initial_yaw_rad);
        Some(Self {
            waypoints,
            seg_yaw,
            start_yaw,
        })
    }

    pub fn waypoints(&self) -> &[Waypoint] {
        &self.waypoints
    }

    pub fn pose(&self, t_s: f64) -> PlanarPose {
        let w = &self.waypoints;
        let Some(&first) = w.first() else {
            return PlanarPose {
                x: 0.0,
                y: 0.0,
                yaw_rad: self.start_yaw,
            };
        };
        if w.len() == 1 || t_s <= first.t_s {
            return PlanarPose {
                x: first.x,
                y: first.y,
                yaw_rad: self.start_yaw,
            };
        }
        // Binary search: a vehicle body sampled every few centimetres has thousands.
        let i = w.partition_point(|p| p.t_s < t_s);
        let seg = i.wrapping_sub(1);
        if let (Some(a), Some(b), Some(&yaw_rad)) = (w.get(seg), w.get(i), self.seg_yaw.get(seg)) {
            let f = (t_s - a.t_s) / (b.t_s - a.t_s);
            return PlanarPose {
                x: a.x + f * (b.x - a.x),
                y: a.y + f * (b.y - a.y),
                yaw_rad,
            };
        }
        let last = w[w.len() - 1];
        // Past the last waypoint: stay there.
        PlanarPose {
            x: last.x,
            y: last.y,
            yaw_rad: self.seg_yaw.last().copied().unwrap_or(self.start_yaw),
        }
    }
}

/// A box (pedestrian, car) whose footprint centre follows a [`Path`]. `half[0]` is along
/// the direction of travel.
#[derive(Clone, Debug, PartialEq)]
pub struct MovingBox {
    pub path: Path,
    pub half: [f64; 2],
    pub z: [f64; 2],
}

impl MovingBox {
    pub fn at(&self, t_s: f64) -> BoxShape {
        let p = self.path.pose(t_s);
        BoxShape {
            center: [p.x, p.y],
            half: self.half,
            yaw_rad: p.yaw_rad,
            z: self.z,
        }
    }
}
