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
    /// that disagree by more than three combined sigmas give no time at all.
    pub fn evaluate_sources(
        &self,
        mobile: &[Point],
        fixed: &[FixedFrame<'_>],
        body: Option<&BodyWindow<'_>>,
    ) -> TimeGuarantee {
        let from_body = body.map(|b| self.evaluate_with_body(&[], fixed, Some(b)));
        let from_mobile = (!mobile.is_empty()).then(|| self.evaluate(mobile, fixed));
        let ok = |g: &TimeGuarantee| g.verdict == TimeVerdict::Guaranteed;
        match (from_body, from_mobile) {
            (Some(b), Some(m)) if ok(&b) && ok(&m) => combine(b, &m),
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
    g
}

/// Both guaranteed: the inverse-variance mean when they agree within three combined
/// sigmas, otherwise no guarantee.
fn combine(body: TimeGuarantee, mobile: &TimeGuarantee) -> TimeGuarantee {
    let (sb, sm) = (body.offset_sigma_frames, mobile.offset_sigma_frames);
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
    out.offset_sigma_frames = (1.0 / (wb + wm)).sqrt();
    out
}
