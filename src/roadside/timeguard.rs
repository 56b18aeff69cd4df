//! The time guarantee of one mobile frame: its registered points near moving objects (they
//! are what shows the time) against the fixed frames stamped at offsets -k..+k frame periods
//! from its stamp; the offset and its sigma in nanoseconds.

use twinfuse_spatial::timeguard::FixedFrame as WindowFrame;
use twinfuse_spatial::{IndexedCloud, Point, TimeGuarantee, TimeSettings};

use crate::time::Timestamp;

use super::buffers::FixedFrames;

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

/// The registered mobile points within `radius` of a dynamic point of any fixed frame of the
/// window. Why only these: a static point's distance to the fixed frames is the same at
/// every offset up to sampling noise, so the static scene only adds a constant to every
/// candidate's mean square and drowns the minimum (on the street scene of the tests the
/// ratio test saw 0.97 with the whole cloud). With nothing moving near the probe the time
/// is unobservable, and the empty selection says so ("no overlap").
pub fn near_moving(
    mobile_in_map: &[Point],
    stamp: Timestamp,
    period_ns: i64,
    k: u32,
    fixed: &FixedFrames,
    radius: f32,
) -> Vec<Point> {
    let k = i64::from(k);
    let mut moving = Vec::new();
    for o in -k..=k {
        if let Some(f) = fixed.at(stamp.saturating_add_ns(o * period_ns)) {
            moving.extend(f.dynamic_points());
        }
    }
    let moving = IndexedCloud::new(moving);
    mobile_in_map
        .iter()
        .filter(|p| moving.nearest_within(p, radius).is_some())
        .copied()
        .collect()
}

/// Runs the time guarantee for a mobile frame stamped `stamp`.
pub fn guarantee_time(
    mobile_in_map: &[Point],
    stamp: Timestamp,
    period_ns: i64,
    k: u32,
    fixed: &FixedFrames,
    settings: &TimeSettings,
    sigma_floor_ns: f64,
) -> TimeResult {
    let k = k as i32;
    let window: Vec<WindowFrame<'_>> = (-k..=k)
        .filter_map(|o| {
            let t = stamp.saturating_add_ns(i64::from(o) * period_ns);
            fixed.at(t).map(|f| WindowFrame {
                offset: o,
                cloud: &f.cloud,
            })
        })
        .collect();
    let guarantee = settings.evaluate(mobile_in_map, &window);
    let period = period_ns as f64;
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
