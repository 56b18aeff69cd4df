//! The time guarantee of one mobile frame: what shows the time, against the fixed frames
//! stamped at offsets -k..+k frame periods from its stamp. That is the probe's own body,
//! placed where the position guarantee says it was, against each frame's dynamic points, and
//! the registered points near moving objects; the offset and its sigma in nanoseconds.

use nalgebra::{Isometry3, Translation3};
use twinfuse_spatial::timeguard::FixedFrame as WindowFrame;
use twinfuse_spatial::{
    BodyFrame, BodyWindow, GroundGrid, IndexedCloud, OrientedBox, Point, TimeGuarantee,
    TimeSettings,
};

use crate::time::Timestamp;

use super::buffers::{FixedFrame, FixedFrames};

/// The guarantee in the daemon's units.
pub struct TimeResult {
    pub guarantee: TimeGuarantee,
    /// Estimated true time minus the claimed stamp, ns.
    pub offset_ns: i64,
    /// One-sigma uncertainty of `offset_ns`: the statistical part and the floor in quadrature.
    pub sigma_ns: i64,
    /// Fixed frames of the window that were there.
    pub frames: usize,
}

/// The fixed frames stamped at offsets -k..+k frame periods from a mobile stamp that are
/// there, with their dynamic points (taken once for both uses below).
pub struct TimeWindow<'a> {
    period_ns: i64,
    frames: Vec<(i32, &'a FixedFrame)>,
    dynamic: Vec<Vec<Point>>,
}

impl<'a> TimeWindow<'a> {
    /// `ground`: the base map's ground and the clearance under which a dynamic point is
    /// newly seen floor, not a moving object. Why drop it: floor a vehicle shadowed while the
    /// base map was built is "dynamic" for metres around the probe; it is static, so it
    /// only dilutes the curve (on the scenario, hundreds of mobile points near it flattened
    /// the minimum into false guarantees).
    pub fn new(
        stamp: Timestamp,
        period_ns: i64,
        k: u32,
        fixed: &'a FixedFrames,
        ground: Option<(&GroundGrid, f32)>,
    ) -> Self {
        let k = k as i32;
        let frames: Vec<(i32, &FixedFrame)> = (-k..=k)
            .filter_map(|o| {
                let t = stamp.saturating_add_ns(i64::from(o) * period_ns);
                fixed.at(t).map(|f| (o, f))
            })
            .collect();
        let dynamic = frames
            .iter()
            .map(|(_, f)| f.dynamic_objects(ground).0)
            .collect();
        Self {
            period_ns,
            frames,
            dynamic,
        }
    }

    /// The registered mobile points within `radius` of a dynamic point of any frame of the
    /// window that is not on the probe's own `body` (within `body_gate` of it). Why not the
    /// body: the mobile scanner does not see its own body, so mobile points near it are the
    /// ground and scenery around the vehicle, static points that only dilute the curve (on
    /// the street without passers-by they were all the mobile points, with a normal
    /// isotropy of 0.016 that failed the feature test); the body enters as its own source.
    /// Why only these: a static point's distance to the fixed frames is the same at every
    /// offset up to sampling noise, so the static scene only adds a constant to every
    /// candidate's mean square and drowns the minimum (on the street scene of the tests the
    /// ratio test saw 0.97 with the whole cloud).
    pub fn near_moving(
        &self,
        mobile_in_map: &[Point],
        radius: f32,
        body: &OrientedBox,
        body_gate: f32,
    ) -> Vec<Point> {
        let gate = f64::from(body_gate);
        // A NaN distance fails the comparison: non-finite points are left out.
        let moving: Vec<Point> = self
            .dynamic
            .iter()
            .flatten()
            .filter(|p| body.surface_distance(p).distance > gate)
            .copied()
            .collect();
        let moving = IndexedCloud::new(moving);
        mobile_in_map
            .iter()
            .filter(|p| moving.nearest_within(p, radius).is_some())
            .copied()
            .collect()
    }

    /// Runs the time guarantee of `mobile_in_map` (points near other moving objects) and the
    /// probe `body` where the registration put it.
    pub fn guarantee(
        &self,
        mobile_in_map: &[Point],
        body: OrientedBox,
        settings: &TimeSettings,
        sigma_floor_ns: f64,
    ) -> TimeResult {
        let window: Vec<WindowFrame<'_>> = self
            .frames
            .iter()
            .map(|&(offset, f)| WindowFrame {
                offset,
                cloud: &f.cloud,
            })
            .collect();
        let body_frames: Vec<BodyFrame<'_>> = self
            .frames
            .iter()
            .zip(&self.dynamic)
            .map(|(&(offset, _), d)| BodyFrame { offset, dynamic: d })
            .collect();
        let body = BodyWindow {
            body,
            frames: &body_frames,
        };
        let floor_frames = sigma_floor_ns / self.period_ns as f64;
        let guarantee =
            settings.evaluate_sources(mobile_in_map, &window, Some(&body), floor_frames);
        let period = self.period_ns as f64;
        let offset_ns = (guarantee.offset_frames * period).round() as i64;
        let stat = guarantee.offset_sigma_frames * period;
        let sigma = (stat * stat + sigma_floor_ns * sigma_floor_ns).sqrt();
        TimeResult {
            frames: window.len(),
            offset_ns,
            sigma_ns: if sigma.is_finite() {
                sigma.round() as i64
            } else {
                i64::MAX
            },
            guarantee,
        }
    }
}

/// The probe body as a box in the map frame: `size` (length along the vehicle's x, width,
/// height) centred at `body_centre` in the vehicle frame of `map_t_vehicle`.
pub fn body_box(
    map_t_vehicle: &Isometry3<f64>,
    body_centre: &nalgebra::Vector3<f64>,
    size: [f64; 3],
) -> OrientedBox {
    OrientedBox::new(map_t_vehicle * Translation3::from(*body_centre), size)
}
