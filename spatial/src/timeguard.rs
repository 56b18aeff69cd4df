//! The time guarantee: the mobile cloud (already in the map frame) is compared with the fixed
//! frames at offsets -k..+k around its stamp. The RMSE of nearest-neighbour distances over
//! the overlap is smallest at the true offset; a parabola through the mean squares around the
//! minimum refines it below one frame period. It is guaranteed only when that minimum is
//! distinct (ratio test) and the scene has surfaces facing every direction (feature test).

use std::num::NonZero;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::cloud::{IndexedCloud, Point};
use crate::covariance::local_shape;

/// One fixed frame of the window: its offset in frame periods from the mobile stamp
/// (fixed stamp = mobile stamp + offset x period) and its indexed points.
#[derive(Clone, Copy)]
pub struct FixedFrame<'a> {
    pub offset: i32,
    pub cloud: &'a IndexedCloud,
}

/// Settings of the time guarantee.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeSettings {
    /// Distances are clamped here (m) and a mobile point is in the overlap when some fixed
    /// frame has a neighbour this close.
    pub max_distance: f32,
    /// Distinct: best mean square / best mean square two or more frames away at most this.
    pub max_ratio: f64,
    /// Feature test: isotropy of the surface normals (see [`TimeGuarantee::isotropy`]) at
    /// least this.
    pub min_isotropy: f64,
    /// Neighbours for each normal of the feature measure.
    pub normal_k: usize,
    /// At most this many overlap points (evenly strided) enter the feature measure.
    pub feature_samples: usize,
}

impl Default for TimeSettings {
    /// Thresholds set on the synthetic scenes of this module's tests.
    fn default() -> Self {
        Self {
            max_distance: 1.0,
            max_ratio: 0.9,
            min_isotropy: 0.1,
            normal_k: 10,
            feature_samples: 2000,
        }
    }
}

/// The score of one fixed frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CandidateScore {
    pub offset: i32,
    /// RMSE (m) of the clamped nearest-neighbour distances over the overlap.
    pub rmse: f64,
    /// Overlap points with a neighbour within `max_distance` in this frame.
    pub matched: usize,
}

/// Why the time is not guaranteed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeReason {
    /// No mobile point near any fixed frame, or no fixed frame.
    NoOverlap,
    /// The minimum is at the window's edge (or its neighbour is missing): the true offset may
    /// lie outside, and no parabola can be fitted.
    MinimumAtEdge { offset: i32 },
    /// The best frame is not clearly better than those two or more frames away.
    NotDistinct { ratio: f64, required: f64 },
    /// The surfaces do not face every direction, so a position error along the weak one
    /// would look like a time offset.
    FeaturePoor { isotropy: f64, required: f64 },
}

/// The time guarantee's verdict.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeVerdict {
    Guaranteed,
    NotGuaranteed(TimeReason),
}

/// The outcome for one mobile frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeGuarantee {
    /// One per fixed frame, by offset.
    pub candidates: Vec<CandidateScore>,
    pub overlap: usize,
    /// Offset of the best frame.
    pub best: i32,
    /// The refined offset in frame periods: the mobile frame's true time is its stamp plus
    /// this many periods.
    pub offset_frames: f64,
    /// One-sigma uncertainty of `offset_frames` (frame periods) from the scatter of the
    /// per-point squared distances around the minimum (delta method on the parabola's
    /// vertex, see [`vertex_sigma`]); infinite when no parabola was fitted.
    pub offset_sigma_frames: f64,
    /// Best mean square over the best mean square two or more frames away (1 if none).
    pub ratio: f64,
    /// 3 x the smallest eigenvalue of the planarity-weighted scatter matrix of the surface
    /// normals over the overlap (1 = normals in all directions, 0 = none along some axis).
    pub isotropy: f64,
    pub verdict: TimeVerdict,
}

impl TimeSettings {
    /// Scores every fixed frame and gives the verdict. `fixed` may be in any order.
    pub fn evaluate(&self, mobile: &[Point], fixed: &[FixedFrame<'_>]) -> TimeGuarantee {
        let mut frames: Vec<FixedFrame<'_>> = fixed.to_vec();
        frames.sort_by_key(|f| f.offset);
        let max_sq = self.max_distance * self.max_distance;
        // Squared clamped distances, one row per frame.
        let mut d2: Vec<Vec<f32>> = Vec::with_capacity(frames.len());
        for f in &frames {
            d2.push(
                mobile
                    .iter()
                    .map(|p| f.cloud.nearest(p).map_or(f32::INFINITY, |(_, d)| d))
                    .collect(),
            );
        }
        let in_overlap: Vec<bool> = (0..mobile.len())
            .map(|i| {
                d2.iter()
                    .any(|row| row.get(i).is_some_and(|&d| d <= max_sq))
            })
            .collect();
        let overlap = in_overlap.iter().filter(|&&o| o).count();
        let mut mse = Vec::with_capacity(frames.len());
        let mut candidates = Vec::with_capacity(frames.len());
        for (f, row) in frames.iter().zip(&d2) {
            let (mut sum, mut matched) = (0f64, 0usize);
            for (&d, _) in row.iter().zip(&in_overlap).filter(|(_, o)| **o) {
                sum += f64::from(d.min(max_sq));
                matched += usize::from(d <= max_sq);
            }
            let m = sum / overlap.max(1) as f64;
            mse.push(m);
            candidates.push(CandidateScore {
                offset: f.offset,
                rmse: m.sqrt(),
                matched,
            });
        }
        let mut out = TimeGuarantee {
            candidates,
            overlap,
            best: 0,
            offset_frames: 0.0,
            offset_sigma_frames: f64::INFINITY,
            ratio: 1.0,
            isotropy: 0.0,
            verdict: TimeVerdict::NotGuaranteed(TimeReason::NoOverlap),
        };
        let best_i = (0..mse.len()).min_by(|&a, &b| mse[a].total_cmp(&mse[b]));
        let (Some(bi), true) = (best_i, overlap > 0) else {
            return out;
        };
        out.best = frames[bi].offset;
        let rival = frames
            .iter()
            .zip(&mse)
            .filter(|(f, _)| (f.offset - out.best).abs() >= 2)
            .map(|(_, &m)| m)
            .fold(f64::INFINITY, f64::min);
        out.ratio = if rival.is_finite() && rival > 0.0 {
            mse[bi] / rival
        } else {
            1.0
        };
        out.isotropy = self.isotropy(mobile, &in_overlap, frames[bi].cloud);
        let neighbours = (bi.checked_sub(1), bi + 1);
        let refined = match (neighbours.0, mse.get(neighbours.1)) {
            (Some(l), Some(&yr))
                if frames[l].offset == out.best - 1
                    && frames[neighbours.1].offset == out.best + 1 =>
            {
                let (yl, y0) = (mse[l], mse[bi]);
                let curvature = yl - 2.0 * y0 + yr;
                Some(if curvature > 0.0 {
                    (0.5 * (yl - yr) / curvature).clamp(-0.5, 0.5)
                } else {
                    0.0
                })
            }
            _ => None,
        };
        out.offset_frames = f64::from(out.best) + refined.unwrap_or(0.0);
        if refined.is_some()
            && let (Some(l), Some(row_r)) = (neighbours.0, d2.get(neighbours.1))
            && let (Some(row_l), Some(row_0)) = (d2.get(l), d2.get(bi))
        {
            out.offset_sigma_frames =
                vertex_sigma([row_l, row_0, row_r], &in_overlap, max_sq).min(0.5);
        }
        out.verdict = if refined.is_none() {
            TimeVerdict::NotGuaranteed(TimeReason::MinimumAtEdge { offset: out.best })
        } else if out.ratio > self.max_ratio {
            TimeVerdict::NotGuaranteed(TimeReason::NotDistinct {
                ratio: out.ratio,
                required: self.max_ratio,
            })
        } else if out.isotropy < self.min_isotropy {
            TimeVerdict::NotGuaranteed(TimeReason::FeaturePoor {
                isotropy: out.isotropy,
                required: self.min_isotropy,
            })
        } else {
            TimeVerdict::Guaranteed
        };
        out
    }

    /// Why normals: the nearest-neighbour distance of a point on a surface only measures
    /// displacement along that surface's normal. If no surface faces some direction, a
    /// position error along it costs nothing in the RMSE, and a moving object's displacement
    /// along it can be traded for a time offset. The smallest eigenvalue of the normals'
    /// scatter matrix is the share of surface facing the worst-covered direction; planarity
    /// weights keep vegetation and edges (random normals) from faking coverage. The normals
    /// come from the fixed frame, the better-sampled cloud.
    fn isotropy(&self, mobile: &[Point], in_overlap: &[bool], fixed: &IndexedCloud) -> f64 {
        let Some(k) = NonZero::new(self.normal_k.max(3)) else {
            return 0.0;
        };
        let overlap: Vec<&Point> = mobile
            .iter()
            .zip(in_overlap)
            .filter(|(_, o)| **o)
            .map(|(p, _)| p)
            .collect();
        let stride = overlap.len().div_ceil(self.feature_samples.max(1)).max(1);
        let mut scatter = Matrix3::zeros();
        let mut weight = 0.0;
        let mut scratch = Vec::with_capacity(k.get());
        for p in overlap.iter().step_by(stride) {
            let Some(shape) = local_shape(fixed, p, k, 4.0 * self.max_distance, &mut scratch)
            else {
                continue;
            };
            let n: Vector3<f64> = shape.normal;
            scatter += n * n.transpose() * shape.planarity;
            weight += shape.planarity;
        }
        if weight <= 0.0 {
            return 0.0;
        }
        let eig = SymmetricEigen::new(scatter / weight);
        (3.0 * eig.eigenvalues.min()).clamp(0.0, 1.0)
    }
}

/// One-sigma uncertainty (frame periods) of the parabola vertex through the mean squares at
/// offsets -1, 0, +1 around the minimum. With a = m(-1) - m(0) and b = m(+1) - m(0) the vertex
/// is 0.5 (a - b) / (a + b); a and b are means over the overlap of per-point differences of
/// squared distances, so their variances and covariance come from those per-point
/// differences (the static scene cancels in them). Points are taken as independent, which
/// neighbouring points on one object are not: callers add a floor for that.
fn vertex_sigma(rows: [&Vec<f32>; 3], in_overlap: &[bool], max_sq: f32) -> f64 {
    let [l, c, r] = rows;
    let (mut n, mut sa, mut sb, mut saa, mut sbb, mut sab) = (0f64, 0f64, 0f64, 0f64, 0f64, 0f64);
    for (((&dl, &d0), &dr), _) in l.iter().zip(c).zip(r).zip(in_overlap).filter(|(_, o)| **o) {
        let d0 = f64::from(d0.min(max_sq));
        let a = f64::from(dl.min(max_sq)) - d0;
        let b = f64::from(dr.min(max_sq)) - d0;
        n += 1.0;
        sa += a;
        sb += b;
        saa += a * a;
        sbb += b * b;
        sab += a * b;
    }
    if n < 2.0 {
        return f64::INFINITY;
    }
    let (a, b) = (sa / n, sb / n);
    let var_a = (saa / n - a * a).max(0.0) / n;
    let var_b = (sbb / n - b * b).max(0.0) / n;
    let cov = (sab / n - a * b) / n;
    let s = a + b;
    if s <= 0.0 {
        return f64::INFINITY;
    }
    let var = (b * b * var_a + a * a * var_b - 2.0 * a * b * cov) / s.powi(4);
    var.max(0.0).sqrt()
}
