//! The two sources of the time guarantee judged apart and then together: the probe's body
//! alone and the mobile points near other moving objects alone, each through the full test;
//! a time is given when one is guaranteed, or both are and agree.

use crate::cloud::Point;

use super::{BodyWindow, FixedFrame, TimeGuarantee, TimeReason, TimeSettings, TimeVerdict};

impl TimeSettings {
    /// Why apart, not pooled into one curve: on the roadside scenario some 700 mobile
    /// points near passers-by, whose distances to the fixed frames scatter by 0.2-0.4 m,
    /// outweighed the body's few hundred points whose curve had a clean minimum, and the
    /// pooled minimum moved by one or two frames into three false guarantees. Apart, each
    /// source stands or falls by its own ratio and feature tests; two guaranteed sources
    /// that disagree by more than three combined sigmas give no time at all. `floor_frames`
    /// is the sigma (frame periods) each source has beyond its statistics (correlated
    /// points, the registration's error along the track): it enters the agreement test and
    /// the weights, not the sources' own sigmas.
    pub fn evaluate_sources(
        &self,
        mobile: &[Point],
        fixed: &[FixedFrame<'_>],
        body: Option<&BodyWindow<'_>>,
        floor_frames: f64,
    ) -> TimeGuarantee {
        let from_body = body.map(|b| self.evaluate_with_body(&[], fixed, Some(b)));
        let from_mobile = (!mobile.is_empty()).then(|| self.evaluate(mobile, fixed));
        let ok = |g: &TimeGuarantee| g.verdict == TimeVerdict::Guaranteed;
        match (from_body, from_mobile) {
            (Some(b), Some(m)) if ok(&b) && ok(&m) => combine(b, &m, floor_frames),
            (Some(b), Some(m)) if ok(&m) && !ok(&b) => with_other(m, &b),
            (Some(b), Some(m)) => with_other(b, &m),
            (Some(b), None) => b,
            (None, Some(m)) => m,
            (None, None) => self.evaluate(&[], fixed),
        }
    }
}

/// `g` as the answer, with the other source's counts kept for the record.
fn with_other(mut g: TimeGuarantee, other: &TimeGuarantee) -> TimeGuarantee {
    g.overlap = g.overlap.max(other.overlap);
    g.body_points = g.body_points.max(other.body_points);
    if g.heading_normal.is_none() {
        g.heading_normal = other.heading_normal;
    }
    if g.isotropy == 0.0 {
        g.isotropy = other.isotropy;
    }
    if g.body_rmse.is_none() {
        g.body_rmse = other.body_rmse;
    }
    g
}

/// Both guaranteed: the inverse-variance mean when they agree within three combined
/// sigmas, otherwise no guarantee.
fn combine(body: TimeGuarantee, mobile: &TimeGuarantee, floor: f64) -> TimeGuarantee {
    let floor = if floor.is_finite() { floor } else { 0.0 };
    let (sb0, sm0) = (body.offset_sigma_frames, mobile.offset_sigma_frames);
    let (sb, sm) = (sb0.hypot(floor), sm0.hypot(floor));
    let (ob, om) = (body.offset_frames, mobile.offset_frames);
    let mut out = with_other(body, mobile);
    out.isotropy = mobile.isotropy;
    let spread = (sb * sb + sm * sm).sqrt();
    if !spread.is_finite() || (ob - om).abs() > 3.0 * spread {
        out.verdict = TimeVerdict::NotGuaranteed(TimeReason::SourcesDisagree {
            body_frames: ob,
            mobile_frames: om,
        });
        return out;
    }
    let (wb, wm) = (1.0 / (sb * sb), 1.0 / (sm * sm));
    out.offset_frames = (wb * ob + wm * om) / (wb + wm);
    // The statistical sigma of the weighted mean; the caller adds the floor once, because
    // its main part (the registration's error along the track) is common to both sources.
    out.offset_sigma_frames = (wb * wb * sb0 * sb0 + wm * wm * sm0 * sm0).sqrt() / (wb + wm);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guaranteed(offset: f64, sigma: f64) -> TimeGuarantee {
        TimeGuarantee {
            candidates: Vec::new(),
            overlap: 0,
            body_points: 0,
            best: offset.round() as i32,
            offset_frames: offset,
            offset_sigma_frames: sigma,
            ratio: 0.5,
            isotropy: 0.0,
            body_rmse: None,
            heading_normal: None,
            verdict: TimeVerdict::Guaranteed,
        }
    }

    #[test]
    fn agreeing_sources_are_averaged_by_their_weights_and_disagreeing_ones_refused() {
        let body = TimeGuarantee {
            body_points: 300,
            body_rmse: Some(0.03),
            ..guaranteed(-0.20, 0.05)
        };
        let mobile = TimeGuarantee {
            overlap: 500,
            isotropy: 0.4,
            ..guaranteed(-0.30, 0.10)
        };
        let g = combine(body.clone(), &mobile, 0.0);
        assert_eq!(g.verdict, TimeVerdict::Guaranteed);
        // Weights 400 and 100.
        assert!(
            (g.offset_frames - -0.22).abs() < 1e-12,
            "{}",
            g.offset_frames
        );
        assert!((g.offset_sigma_frames - 0.2f64.sqrt() / 10.0).abs() < 1e-12);
        assert_eq!(
            (g.body_points, g.overlap, g.body_rmse),
            (300, 500, Some(0.03))
        );
        let far = guaranteed(0.40, 0.05);
        match combine(body.clone(), &far, 0.0).verdict {
            TimeVerdict::NotGuaranteed(TimeReason::SourcesDisagree { .. }) => {}
            v => panic!("{v:?}"),
        }
        // A floor that both share widens the agreement test.
        assert_eq!(combine(body, &far, 0.2).verdict, TimeVerdict::Guaranteed);
    }
}
