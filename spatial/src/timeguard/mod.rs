//! The time guarantee: a mobile frame, placed in the map by the position guarantee, is
//! compared with the fixed frames at offsets -k..+k around its stamp. The mean of clamped
//! squared distances is smallest at the true offset; a parabola through the minimum and its
//! neighbours refines it below one frame period. It is guaranteed only when that minimum is
//! distinct (ratio test) and what was compared can show the time (feature tests).
//!
//! Two sources of squared distances, each analysed as a curve ([`curve`]):
//! - mobile points near moving objects against each fixed frame's nearest neighbours;
//! - the probe's own body ([`body`]): each fixed frame's dynamic points near the body box
//!   placed at the registered pose, by their distance to the box's surface.
//!
//! [`TimeSettings::evaluate_with_body`] pools both into one curve;
//! [`TimeSettings::evaluate_sources`], what the daemon uses, judges them apart and then
//! together (see there for why). Each source has its own feature test, because either
//! could pull a minimum where its weak direction lets it: a body whose seen faces carry too
//! little normal along its heading, and mobile points whose normals are not isotropic.

use std::num::NonZero;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rayon::prelude::*;

use crate::cloud::{IndexedCloud, Point};
use crate::covariance::local_shape;

pub mod body;
pub mod curve;
mod sources;

pub use body::{BodyFrame, BodyScore, BodyWindow};
use curve::{CurveFrame, Sums};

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
    /// A fixed frame's dynamic point is a body point when it lies inside the body box or
    /// within this (m) of its surface.
    pub body_gate: f32,
    /// Body feature test: mean over the window's body points of (face normal . heading)^2
    /// at least this, or the body is left out of the curve.
    pub min_heading_normal: f64,
    /// Body weight over the window's frames at least this, or the body is left out of the
    /// curve: the sum over its points of (face normal . heading)^2, each point counted by how
    /// much of the body's motion along its heading it sees. Why not a point count: a few
    /// hundred points on the body's sides (parallel to its motion) put the minimum tens of
    /// milliseconds off, as many on its front or back do not.
    pub min_body_weight: f64,
    /// Body fit: RMSE (m) of the body points at the best offset at most this, or the
    /// registered pose disagrees with where the fixed scanner saw the body.
    pub max_body_rmse: f64,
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
            body_gate: 1.0,
            min_heading_normal: 0.05,
            // On the roadside scenario (seeds 1-3 and a lap, 229 time estimates), bodies of
            // weight 18-73 (200-320 points seen from the side at the east turn) gave errors up
            // to 3.5 of their sigmas and 56 ms; from 74 up (144-3 329 points) none was beyond
            // 0.95 sigma. Bodies of 400 points or more weighed at least 141.
            min_body_weight: 100.0,
            // About a frame's travel at 1.5 m/s: a body seen where the box is lies within
            // noise and one frame's smear of its faces.
            // Three times the AVIA's 2 cm range noise. On the roadside scenario bodies where
            // the registration was right fitted to 0.02-0.05 m; one 7 cm off across the
            // track fitted at 0.069 m, registrations 0.2-3 m off at 0.09 m and worse.
            max_body_rmse: 0.06,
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
    /// This frame's body points that entered the curve.
    pub body_points: usize,
}

/// Why the time is not guaranteed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeReason {
    /// No mobile point near any fixed frame, or no fixed frame.
    NoOverlap,
    /// With the body: no fixed frame has a dynamic point within `gate` (m) of the body at
    /// the registered pose, and no mobile point is near a fixed frame.
    NoBodyPoints { gate: f32 },
    /// The minimum is at the window's edge (or its neighbour is missing): the true offset may
    /// lie outside, and no parabola can be fitted.
    MinimumAtEdge { offset: i32 },
    /// The best frame is not clearly better than those two or more frames away.
    NotDistinct { ratio: f64, required: f64 },
    /// The surfaces do not face every direction, so a position error along the weak one
    /// would look like a time offset.
    FeaturePoor { isotropy: f64, required: f64 },
    /// The faces of the body the fixed scanner saw carry too little normal along its
    /// heading (the body's displacement along its motion, which is what shows the time, is
    /// barely seen), and no mobile point was in the overlap to go on without it.
    FeaturePoorAlongHeading { heading_normal: f64, required: f64 },
    /// The fixed frames of the window hold too little of the body facing its heading
    /// (`min_body_weight`) to show the time, and no mobile point was in the overlap to go on
    /// without it.
    TooLittleBody { weight: f64, required: f64 },
    /// At the best offset the body points lie farther from the body box than a body seen
    /// where the registration put it would: the position and the fixed scanner disagree.
    BodyMisfit { rmse: f64, required: f64 },
    /// The body and the mobile points near passers-by were both guaranteed on their own
    /// but their offsets (frame periods) differ by more than three combined sigmas.
    SourcesDisagree {
        body_frames: f64,
        mobile_frames: f64,
    },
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
    /// One per fixed frame with points scored, by offset.
    pub candidates: Vec<CandidateScore>,
    /// Mobile points in the overlap (scored in every frame).
    pub overlap: usize,
    /// Body points within the gate over all frames of the window (also when the body was
    /// left out as feature-poor).
    pub body_points: usize,
    /// Offset of the best frame.
    pub best: i32,
    /// The refined offset in frame periods: the mobile frame's true time is its stamp plus
    /// this many periods.
    pub offset_frames: f64,
    /// One-sigma uncertainty of `offset_frames` (frame periods) from the scatter of the
    /// squared distances around the minimum (delta method on the parabola's vertex, see
    /// [`curve`]); infinite when no parabola was fitted.
    pub offset_sigma_frames: f64,
    /// Best mean square over the best mean square two or more frames away (1 if none).
    pub ratio: f64,
    /// 3 x the smallest eigenvalue of the planarity-weighted scatter matrix of the surface
    /// normals over the overlap (1 = normals in all directions, 0 = none along some axis).
    /// 0 when no mobile point was in the overlap.
    pub isotropy: f64,
    /// RMSE (m) of the body points at the best offset when the body entered the curve;
    /// when it was left out, the smallest over the window's frames (the position check).
    pub body_rmse: Option<f64>,
    /// Mean over the window's body points of (face normal . heading)^2; `None` without
    /// body points. Below `min_heading_normal` the body is left out of the curve.
    pub heading_normal: Option<f64>,
    pub verdict: TimeVerdict,
}

impl TimeSettings {
    /// Scores every fixed frame with the mobile points alone and gives the verdict. `fixed`
    /// may be in any order.
    pub fn evaluate(&self, mobile: &[Point], fixed: &[FixedFrame<'_>]) -> TimeGuarantee {
        self.evaluate_with_body(mobile, fixed, None)
    }

    /// Scores every fixed frame with the pooled squared distances of the mobile points in the
    /// overlap and, when `body` is given, of each frame's dynamic points near the body (see
    /// the module docs), and gives the verdict. Frames may be in any order.
    pub fn evaluate_with_body(
        &self,
        mobile: &[Point],
        fixed: &[FixedFrame<'_>],
        body: Option<&BodyWindow<'_>>,
    ) -> TimeGuarantee {
        let mut frames: Vec<FixedFrame<'_>> = fixed.to_vec();
        frames.sort_by_key(|f| f.offset);
        let max_sq = self.max_distance * self.max_distance;
        // Squared distances, one row per frame.
        let d2: Vec<Vec<f32>> = frames
            .iter()
            .map(|f| {
                mobile
                    .par_iter()
                    .map(|p| f.cloud.nearest(p).map_or(f32::INFINITY, |(_, d)| d))
                    .collect()
            })
            .collect();
        let in_overlap: Vec<bool> = (0..mobile.len())
            .map(|i| {
                d2.iter()
                    .any(|row| row.get(i).is_some_and(|&d| d <= max_sq))
            })
            .collect();
        let overlap = in_overlap.iter().filter(|&&o| o).count();
        // The curve's offsets: every fixed frame, and every body frame.
        let mut offsets: Vec<i32> = frames.iter().map(|f| f.offset).collect();
        if let Some(b) = body {
            offsets.extend(b.frames.iter().map(|f| f.offset));
        }
        offsets.sort_unstable();
        offsets.dedup();
        let body_scores: Vec<BodyScore> = offsets
            .iter()
            .map(|&o| body.map_or_else(BodyScore::default, |b| self.body_score(b, o)))
            .collect();
        let body_points: usize = body_scores.iter().map(|s| s.sums.n).sum();
        let body_weight: f64 = body_scores.iter().map(|s| s.heading_normal_sum).sum();
        let heading_normal = (body_points > 0).then(|| body_weight / body_points as f64);
        // A body that cannot show the time is left out, so passers-by may still.
        let body_poor = heading_normal.is_some_and(|h| h < self.min_heading_normal);
        let body_sparse = body_points > 0 && body_weight < self.min_body_weight;
        let body_out = body_poor || body_sparse;
        let mut curve = Vec::with_capacity(offsets.len());
        let mut candidates = Vec::with_capacity(offsets.len());
        for (&offset, score) in offsets.iter().zip(&body_scores) {
            let row = frames
                .iter()
                .position(|f| f.offset == offset)
                .and_then(|i| d2.get(i));
            let (shared, matched) = match row {
                Some(row) => (
                    row.iter()
                        .zip(&in_overlap)
                        .filter(|(_, o)| **o)
                        .map(|(&d, _)| d.min(max_sq))
                        .collect::<Vec<f32>>(),
                    row.iter().filter(|&&d| d <= max_sq).count(),
                ),
                // A body frame without its indexed cloud cannot score the mobile points.
                None if overlap > 0 => continue,
                None => (Vec::new(), 0),
            };
            let own = if body_out {
                Sums::default()
            } else {
                score.sums
            };
            let f = CurveFrame {
                offset,
                shared,
                own,
            };
            if let Some(m) = f.mean() {
                candidates.push(CandidateScore {
                    offset,
                    rmse: m.sqrt(),
                    matched,
                    body_points: own.n,
                });
            }
            curve.push(f);
        }
        let mut out = TimeGuarantee {
            candidates,
            overlap,
            body_points,
            best: 0,
            offset_frames: 0.0,
            offset_sigma_frames: f64::INFINITY,
            ratio: 1.0,
            isotropy: 0.0,
            heading_normal,
            body_rmse: None,
            verdict: TimeVerdict::NotGuaranteed(match (body, heading_normal) {
                (Some(_), Some(h)) if body_poor => TimeReason::FeaturePoorAlongHeading {
                    heading_normal: h,
                    required: self.min_heading_normal,
                },
                (Some(_), Some(_)) if body_sparse => TimeReason::TooLittleBody {
                    weight: body_weight,
                    required: self.min_body_weight,
                },
                (Some(_), _) => TimeReason::NoBodyPoints {
                    gate: self.body_gate,
                },
                (None, _) => TimeReason::NoOverlap,
            }),
        };
        let rmse = |s: &BodyScore| (s.sums.n > 0).then(|| (s.sums.sum / s.sums.n as f64).sqrt());
        // A body left out of the curve still checks the position: it must fit its box at
        // one of the window's frames.
        if body_out {
            out.body_rmse = body_scores.iter().filter_map(rmse).min_by(f64::total_cmp);
        }
        let Some(fit) = curve::analyse(&curve) else {
            return out;
        };
        out.best = fit.best;
        out.ratio = fit.ratio;
        out.offset_frames = fit.offset_frames();
        out.offset_sigma_frames = fit.sigma_frames;
        if !body_out {
            out.body_rmse = offsets
                .iter()
                .zip(&body_scores)
                .find(|(o, _)| **o == fit.best)
                .and_then(|(_, s)| rmse(s));
        }
        let best_cloud = frames
            .iter()
            .find(|f| f.offset == fit.best)
            .map(|f| f.cloud);
        if overlap > 0
            && let Some(cloud) = best_cloud
        {
            out.isotropy = self.isotropy(mobile, &in_overlap, cloud);
        }
        out.verdict = if fit.refined.is_none() {
            TimeVerdict::NotGuaranteed(TimeReason::MinimumAtEdge { offset: out.best })
        } else if out.ratio > self.max_ratio {
            TimeVerdict::NotGuaranteed(TimeReason::NotDistinct {
                ratio: out.ratio,
                required: self.max_ratio,
            })
        } else if let Some(rmse) = out.body_rmse
            && rmse > self.max_body_rmse
        {
            TimeVerdict::NotGuaranteed(TimeReason::BodyMisfit {
                rmse,
                required: self.max_body_rmse,
            })
        } else if overlap > 0 && out.isotropy < self.min_isotropy {
            TimeVerdict::NotGuaranteed(TimeReason::FeaturePoor {
                isotropy: out.isotropy,
                required: self.min_isotropy,
            })
        } else {
            TimeVerdict::Guaranteed
        };
        out
    }

    /// The body's score in the fixed frames at `offset`.
    fn body_score(&self, b: &BodyWindow<'_>, offset: i32) -> BodyScore {
        let mut out = BodyScore::default();
        for f in b.frames.iter().filter(|f| f.offset == offset) {
            let s = body::score(&b.body, f.dynamic, self.body_gate, self.max_distance);
            out.sums.n += s.sums.n;
            out.sums.sum += s.sums.sum;
            out.sums.sum_sq += s.sums.sum_sq;
            out.heading_normal_sum += s.heading_normal_sum;
        }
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
