//! What the stage holds between ticks: preprocessed fixed frames by stamp (the time
//! guarantee's window), mobile frames waiting for their window, and the probe's recent GNSS
//! fixes and attitudes, looked up (interpolated) at a mobile stamp.

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};
use twinfuse_geo::{Geodetic, LocalEnu};
use twinfuse_spatial::{GroundGrid, IndexedCloud, Point};

use super::preprocess::Motion;
use crate::batch::PointBatch;
use crate::nav::{LeverArmStatus, NavData, NavRecord};
use crate::time::Timestamp;

/// One fixed frame in the map frame (site-local), voxel-downsampled and indexed.
pub struct FixedFrame {
    pub seq: u64,
    pub stamp: Timestamp,
    pub cloud: IndexedCloud,
    /// Indices into `cloud.points()` of its dynamic points in clusters (moving objects;
    /// empty before the base map).
    pub dynamic: Vec<u32>,
    /// Thread CPU time its preprocessing took, ns.
    pub preprocess_cpu_ns: u64,
}

impl FixedFrame {
    pub fn dynamic_points(&self) -> Vec<Point> {
        self.dynamic
            .iter()
            .filter_map(|&i| self.cloud.points().get(i as usize).copied())
            .collect()
    }

    /// The dynamic points less those under `ground`'s clearance: floor a vehicle shadowed
    /// while the base map was built is "dynamic" for metres around it but is no object.
    /// The second value counts the points dropped.
    pub fn dynamic_objects(&self, ground: Option<(&GroundGrid, f32)>) -> (Vec<Point>, usize) {
        let mut d = self.dynamic_points();
        let before = d.len();
        if let Some((g, clearance)) = ground.filter(|(_, c)| *c > 0.0) {
            d.retain(|p| !g.is_ground(p, clearance));
        }
        let dropped = before - d.len();
        (d, dropped)
    }
}

/// Fixed frames ordered by stamp; old ones are dropped once no mobile frame can need them.
#[derive(Default)]
pub struct FixedFrames {
    frames: VecDeque<FixedFrame>,
}

impl FixedFrames {
    pub fn push(&mut self, f: FixedFrame) {
        // Frames of one device arrive in stamp order; an out-of-order one is put in place.
        let at = self
            .frames
            .iter()
            .rposition(|g| g.stamp <= f.stamp)
            .map_or(0, |i| i + 1);
        self.frames.insert(at, f);
    }

    pub fn newest_stamp(&self) -> Option<Timestamp> {
        self.frames.back().map(|f| f.stamp)
    }

    /// The frame stamped exactly `t`.
    pub fn at(&self, t: Timestamp) -> Option<&FixedFrame> {
        self.frames.iter().find(|f| f.stamp == t)
    }

    pub fn drop_before(&mut self, t: Timestamp) {
        while self.frames.front().is_some_and(|f| f.stamp < t) {
            self.frames.pop_front();
        }
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

/// Mobile frames waiting until the fixed frames of their window have arrived.
#[derive(Default)]
pub struct PendingMobile {
    frames: VecDeque<PointBatch>,
}

impl PendingMobile {
    pub fn push(&mut self, b: PointBatch) {
        self.frames.push_back(b);
    }

    pub fn front(&self) -> Option<&PointBatch> {
        self.frames.front()
    }

    pub fn pop(&mut self) -> Option<PointBatch> {
        self.frames.pop_front()
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// A GNSS fix with the lever arm applied, as the identification's hint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hint {
    pub position: Geodetic,
    pub h_acc_m: f64,
}

/// The probe's nav records, in time order (the nav stream releases them so).
#[derive(Default)]
pub struct NavHistory {
    fixes: VecDeque<(Timestamp, Geodetic, f64)>,
    attitudes: VecDeque<(Timestamp, UnitQuaternion<f64>)>,
    pub fixes_without_lever_arm: u64,
    pub unusable_fixes: u64,
}

impl NavHistory {
    /// Takes the records of the configured GNSS and AHRS devices.
    pub fn push(&mut self, r: &NavRecord, gnss: &str, ahrs: &str) {
        match &r.data {
            NavData::GnssFix(f) if &*r.device == gnss => {
                if !f.usable {
                    self.unusable_fixes += 1;
                    return;
                }
                if f.lever_arm != LeverArmStatus::Applied {
                    // Still usable as a hint: the gate is metres wide, the arm decimetres.
                    self.fixes_without_lever_arm += 1;
                }
                let g = Geodetic::new(f.lat_deg, f.lon_deg, f.height_m);
                insert_ordered(&mut self.fixes, (r.stamp.t, g, f.h_acc_m), |e| e.0);
            }
            NavData::Attitude(a) if &*r.device == ahrs => {
                let [w, x, y, z] = a.q_enu_vehicle;
                let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
                insert_ordered(&mut self.attitudes, (r.stamp.t, q), |e| e.0);
            }
            _ => {}
        }
    }

    /// The fix at `t`, linearly interpolated between the two around it (or the nearest one
    /// within `max_age_ns`).
    pub fn hint_at(&self, t: Timestamp, max_age_ns: i64) -> Option<Hint> {
        let (a, b) = around(&self.fixes, t, |e| e.0)?;
        match (a, b) {
            (Some(a), Some(b)) if b.0.diff_ns(a.0) <= 2 * max_age_ns => {
                let s = frac(a.0, b.0, t);
                let lerp = |x: f64, y: f64| x + (y - x) * s;
                Some(Hint {
                    position: Geodetic::new(
                        lerp(a.1.lat_deg, b.1.lat_deg),
                        lerp(a.1.lon_deg, b.1.lon_deg),
                        lerp(a.1.h_m, b.1.h_m),
                    ),
                    h_acc_m: a.2.max(b.2),
                })
            }
            (a, b) => [a, b]
                .into_iter()
                .flatten()
                .filter(|e| t.diff_ns(e.0).abs() <= max_age_ns)
                .min_by_key(|e| t.diff_ns(e.0).abs())
                .map(|e| Hint {
                    position: e.1,
                    h_acc_m: e.2,
                }),
        }
    }

    /// True when both a fix and an attitude at or after `t` have arrived: live, nav lags
    /// the LiDAR by the receivers' latency, so a frame's lookups wait for it.
    pub fn covers(&self, t: Timestamp) -> bool {
        let newest = |v: Option<Timestamp>| v.is_some_and(|n| n >= t);
        newest(self.fixes.back().map(|e| e.0)) && newest(self.attitudes.back().map(|e| e.0))
    }

    /// The probe's forward speed and yaw rate at `t`: differences over +-`half_ns` of the
    /// GNSS track (projected on the heading) and of the AHRS yaw, shortened to the span both
    /// streams cover. Why shortened, not clamped: at the start of the records the lookup at
    /// `t - half_ns` falls back to the first fix, and dividing its displacement by the whole
    /// window gave 0.1-0.9 of the speed and even its opposite. `None` when less than
    /// `half_ns` is covered, or with fixes off the ellipsoid's range.
    pub fn motion_at(&self, t: Timestamp, half_ns: i64, max_age_ns: i64) -> Option<Motion> {
        let first = self.fixes.front()?.0.max(self.attitudes.front()?.0);
        let last = self.fixes.back()?.0.min(self.attitudes.back()?.0);
        let t0 = t.saturating_add_ns(-half_ns).max(first);
        let t1 = t.saturating_add_ns(half_ns).min(last);
        let span_ns = t1.diff_ns(t0);
        if span_ns < half_ns {
            return None;
        }
        let (a, b) = (self.hint_at(t0, max_age_ns)?, self.hint_at(t1, max_age_ns)?);
        let (qa, qb) = (
            self.attitude_at(t0, max_age_ns)?,
            self.attitude_at(t1, max_age_ns)?,
        );
        let dt = span_ns as f64 * 1e-9;
        // The displacement in the tangent plane at the first fix (the AHRS yaw is ENU).
        let d = LocalEnu::new(a.position)
            .and_then(|enu| enu.forward(b.position))
            .ok()?;
        let (east, north) = (d.x, d.y);
        let (ya, yb) = (qa.euler_angles().2, qb.euler_angles().2);
        let turn = wrap(yb - ya);
        let yaw = ya + 0.5 * turn;
        Some(Motion {
            speed_mps: (east * yaw.cos() + north * yaw.sin()) / dt,
            yaw_rate: turn / dt,
        })
    }

    /// The attitude (vehicle -> ENU) at `t`, slerped between the two around it.
    pub fn attitude_at(&self, t: Timestamp, max_age_ns: i64) -> Option<UnitQuaternion<f64>> {
        let (a, b) = around(&self.attitudes, t, |e| e.0)?;
        match (a, b) {
            (Some(a), Some(b)) if b.0.diff_ns(a.0) <= 2 * max_age_ns => {
                Some(a.1.slerp(&b.1, frac(a.0, b.0, t)))
            }
            (a, b) => [a, b]
                .into_iter()
                .flatten()
                .filter(|e| t.diff_ns(e.0).abs() <= max_age_ns)
                .min_by_key(|e| t.diff_ns(e.0).abs())
                .map(|e| e.1),
        }
    }

    /// Forgets records older than `t`, keeping the last one before it for interpolation.
    pub fn drop_before(&mut self, t: Timestamp) {
        while self.fixes.get(1).is_some_and(|e| e.0 < t) {
            self.fixes.pop_front();
        }
        while self.attitudes.get(1).is_some_and(|e| e.0 < t) {
            self.attitudes.pop_front();
        }
    }
}

fn insert_ordered<T>(q: &mut VecDeque<T>, e: T, key: impl Fn(&T) -> Timestamp) {
    let t = key(&e);
    let at = q.iter().rposition(|x| key(x) <= t).map_or(0, |i| i + 1);
    q.insert(at, e);
}

/// The entries just before (at or before) and just after `t`; `None` when empty.
fn around<T>(
    q: &VecDeque<T>,
    t: Timestamp,
    key: impl Fn(&T) -> Timestamp,
) -> Option<(Option<&T>, Option<&T>)> {
    if q.is_empty() {
        return None;
    }
    let after = q.partition_point(|e| key(e) <= t);
    let before = after.checked_sub(1).and_then(|i| q.get(i));
    Some((before, q.get(after)))
}

fn frac(a: Timestamp, b: Timestamp, t: Timestamp) -> f64 {
    let span = b.diff_ns(a);
    if span <= 0 {
        0.0
    } else {
        (t.diff_ns(a) as f64 / span as f64).clamp(0.0, 1.0)
    }
}

/// The points of a batch as f32 triples, non-finite ones dropped by the consumers.
pub fn batch_points(b: &PointBatch, out: &mut Vec<Point>) {
    out.clear();
    out.extend(
        b.x.iter()
            .zip(&b.y)
            .zip(&b.z)
            .map(|((&x, &y), &z)| [x, y, z]),
    );
}

/// Applies `t` to every point, in f64 so site-local metres keep their precision.
pub fn transform_into(t: &nalgebra::Isometry3<f64>, points: &[Point], out: &mut Vec<Point>) {
    out.clear();
    let r = t.rotation.to_rotation_matrix().into_inner();
    let tr = t.translation.vector;
    out.extend(points.iter().map(|p| {
        let q = r * Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) + tr;
        [q.x as f32, q.y as f32, q.z as f32]
    }));
}
