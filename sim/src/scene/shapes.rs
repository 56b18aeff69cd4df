//! Convex analytic primitives (yawed boxes, vertical cylinders) with exact ray intersection,
//! and a cheap 2D bounding-circle test that culls moving objects before the exact test.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A ray in the world frame; `dir` must be a unit vector so parameters are metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vector3<f64>,
    pub dir: Vector3<f64>,
}

impl Ray {
    pub fn new(origin: Vector3<f64>, dir: Vector3<f64>) -> Self {
        Self { origin, dir }
    }
    pub fn at(&self, t: f64) -> Vector3<f64> {
        self.origin + self.dir * t
    }
}

/// A box extruded vertically from `z[0]` to `z[1]`, footprint rotated by `yaw_rad` about +z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxShape {
    pub center: [f64; 2],
    /// Half length along the box's own x (after yaw) and half width along its y.
    pub half: [f64; 2],
    pub yaw_rad: f64,
    pub z: [f64; 2],
}

/// A vertical cylinder (pole, trunk) from `z[0]` to `z[1]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cylinder {
    pub center: [f64; 2],
    pub radius: f64,
    pub z: [f64; 2],
}

/// Parameter interval [lo, hi] of a ray inside a convex set, or `None` when it misses.
type Span = Option<(f64, f64)>;

/// Interval where `lo <= o + t d <= hi` along one axis. Zero direction means the ray is
/// either always inside the slab or never.
#[inline]
fn slab(o: f64, d: f64, lo: f64, hi: f64) -> Span {
    if d.abs() < 1e-300 {
        return (o >= lo && o <= hi).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let inv = 1.0 / d;
    let a = (lo - o) * inv;
    let b = (hi - o) * inv;
    Some(if a <= b { (a, b) } else { (b, a) })
}

#[inline]
fn intersect(a: Span, b: Span) -> Span {
    let (a0, a1) = a?;
    let (b0, b1) = b?;
    let lo = a0.max(b0);
    let hi = a1.min(b1);
    (lo <= hi).then_some((lo, hi))
}

/// First parameter in (t_min, t_max) where the ray crosses the boundary of a convex set
/// given its inside-interval: the entry, or the exit if the ray starts inside.
#[inline]
fn first_boundary(span: Span, t_min: f64, t_max: f64) -> Option<f64> {
    let (lo, hi) = span?;
    if lo > t_min {
        (lo < t_max).then_some(lo)
    } else if hi > t_min {
        (hi < t_max).then_some(hi)
    } else {
        None
    }
}

impl BoxShape {
    /// Axis-aligned box from its min/max corners in x and y.
    pub fn aabb(x: [f64; 2], y: [f64; 2], z: [f64; 2]) -> Self {
        Self {
            center: [(x[0] + x[1]) * 0.5, (y[0] + y[1]) * 0.5],
            half: [(x[1] - x[0]).abs() * 0.5, (y[1] - y[0]).abs() * 0.5],
            yaw_rad: 0.0,
            z,
        }
    }

    /// Nearest boundary crossing in (t_min, t_max), exact (slab method in the box frame).
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        self.intersect_with_rotation(ray, c, s, t_min, t_max)
    }

    /// As [`Self::intersect`] with the yaw's cosine and sine precomputed.
    #[inline]
    pub(crate) fn intersect_with_rotation(
        &self,
        ray: &Ray,
        cos: f64,
        sin: f64,
        t_min: f64,
        t_max: f64,
    ) -> Option<f64> {
        let px = ray.origin.x - self.center[0];
        let py = ray.origin.y - self.center[1];
        // Rotate by -yaw into the box frame.
        let ox = cos * px + sin * py;
        let oy = -sin * px + cos * py;
        let dx = cos * ray.dir.x + sin * ray.dir.y;
        let dy = -sin * ray.dir.x + cos * ray.dir.y;
        let span = intersect(
            intersect(
                slab(ox, dx, -self.half[0], self.half[0]),
                slab(oy, dy, -self.half[1], self.half[1]),
            ),
            slab(ray.origin.z, ray.dir.z, self.z[0], self.z[1]),
        );
        first_boundary(span, t_min, t_max)
    }

    /// Whether a world point is inside or on the box (tests and truth checks).
    pub fn contains(&self, p: &Vector3<f64>, tol: f64) -> bool {
        let (s, c) = self.yaw_rad.sin_cos();
        let px = p.x - self.center[0];
        let py = p.y - self.center[1];
        let lx = c * px + s * py;
        let ly = -s * px + c * py;
        lx.abs() <= self.half[0] + tol
            && ly.abs() <= self.half[1] + tol
            && p.z >= self.z[0] - tol
            && p.z <= self.z[1] + tol
    }

    /// Distance from a point to the box surface (0 on the surface), for tests.
    pub fn surface_distance(&self, p: &Vector3<f64>) -> f64 {
        let (s, c) = self.yaw_rad.sin_cos();
        let px = p.x - self.center[0];
        let py = p.y - self.center[1];
        let q = [
            (c * px + s * py).abs() - self.half[0],
            (-s * px + c * py).abs() - self.half[1],
            (p.z - (self.z[0] + self.z[1]) * 0.5).abs() - (self.z[1] - self.z[0]) * 0.5,
        ];
        let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
        let inside = q[0].max(q[1]).max(q[2]).min(0.0);
        (outside + inside).abs()
    }

    pub fn bound(&self) -> Bound {
        Bound {
            center: self.center,
            radius: self.half[0].hypot(self.half[1]),
            z: self.z,
        }
    }
}

impl Cylinder {
    /// Nearest boundary crossing in (t_min, t_max): side quadratic intersected with the
    /// z slab, so caps are handled by the same interval logic as the box.
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        let ox = ray.origin.x - self.center[0];
        let oy = ray.origin.y - self.center[1];
        let a = ray.dir.x * ray.dir.x + ray.dir.y * ray.dir.y;
        let c = ox * ox + oy * oy - self.radius * self.radius;
        let side = if a < 1e-300 {
            (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY))
        } else {
            let b = ox * ray.dir.x + oy * ray.dir.y;
            let disc = b * b - a * c;
            if disc < 0.0 {
                None
            } else {
                // Numerically stable root pair (avoids cancellation for grazing rays).
                let sq = disc.sqrt();
                let q = -(b + b.signum() * sq);
                let (r0, r1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
                Some((r0.min(r1), r0.max(r1)))
            }
        };
        let span = intersect(side, slab(ray.origin.z, ray.dir.z, self.z[0], self.z[1]));
        first_boundary(span, t_min, t_max)
    }

    /// Distance from a point to the cylinder surface, for tests.
    pub fn surface_distance(&self, p: &Vector3<f64>) -> f64 {
        let r = (p.x - self.center[0]).hypot(p.y - self.center[1]) - self.radius;
        let h = (p.z - (self.z[0] + self.z[1]) * 0.5).abs() - (self.z[1] - self.z[0]) * 0.5;
        let outside = r.max(0.0).hypot(h.max(0.0));
        (outside + r.max(h).min(0.0)).abs()
    }

    pub fn bound(&self) -> Bound {
        Bound {
            center: self.center,
            radius: self.radius,
            z: self.z,
        }
    }
}

/// Conservative bound of an extruded shape: a circle in xy and a z range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    pub center: [f64; 2],
    pub radius: f64,
    pub z: [f64; 2],
}

/// Per-ray quantities the bound test reuses for every object.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RayPrep {
    /// Length of the ray direction's xy projection.
    pub h: f64,
    pub inv_h: f64,
}

impl RayPrep {
    pub fn new(ray: &Ray) -> Self {
        // Not `hypot`: its overflow care costs more than the whole bound test.
        let h = (ray.dir.x * ray.dir.x + ray.dir.y * ray.dir.y).sqrt();
        Self {
            h,
            inv_h: if h > 1e-300 { 1.0 / h } else { 0.0 },
        }
    }
}

impl Bound {
    /// False only if the ray provably cannot touch the bound at a parameter < `t_max`.
    #[inline]
    pub(crate) fn may_hit(&self, ray: &Ray, prep: &RayPrep, t_max: f64) -> bool {
        let oz = ray.origin.z;
        let dz = ray.dir.z;
        if (oz < self.z[0] && dz <= 0.0) || (oz > self.z[1] && dz >= 0.0) {
            return false;
        }
        let cx = self.center[0] - ray.origin.x;
        let cy = self.center[1] - ray.origin.y;
        let dist2 = cx * cx + cy * cy;
        let r2 = self.radius * self.radius;
        if dist2 <= r2 {
            return true;
        }
        if prep.h == 0.0 {
            return false;
        }
        // Along-xy distance of the closest approach, in metres of xy travel.
        let along = (cx * ray.dir.x + cy * ray.dir.y) * prep.inv_h;
        if along < 0.0 {
            return false;
        }
        let perp2 = dist2 - along * along;
        if perp2 > r2 {
            return false;
        }
        // xy travel to the circle's near side, converted to the 3D parameter.
        let enter = along - (r2 - perp2).max(0.0).sqrt();
        enter * prep.inv_h < t_max
    }
}
