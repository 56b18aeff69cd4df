//! The verdicts' reasons as the one-line text of the JSON record: what failed, the measured
//! value and the threshold it missed, so a "not guaranteed" is understood without the code.

use twinfuse_spatial::{PositionReason, PositionVerdict, TimeReason, TimeVerdict};

pub fn position(v: &PositionVerdict) -> Option<String> {
    let PositionVerdict::NotGuaranteed(r) = v else {
        return None;
    };
    Some(match r {
        PositionReason::TooFewInliers { ratio, required } => {
            format!("too few inliers: ratio {ratio:.3} < {required}")
        }
        PositionReason::NotConverged { iterations } => {
            format!("G-ICP not converged in {iterations} iterations")
        }
        PositionReason::Degenerate {
            direction,
            relative_eigenvalue,
            required,
        } => format!(
            "degenerate along {direction:?}: relative eigenvalue {relative_eigenvalue:.2e} < {required}"
        ),
    })
}

pub fn time(v: &TimeVerdict) -> Option<String> {
    let TimeVerdict::NotGuaranteed(r) = v else {
        return None;
    };
    Some(match r {
        TimeReason::NoOverlap => "no overlap with any fixed frame of the window".into(),
        TimeReason::NoBodyPoints { gate } => format!(
            "no body points within {gate} m of the registered body in any fixed frame of the \
             window, and no mobile point near a moving object"
        ),
        TimeReason::MinimumAtEdge { offset } => {
            format!("RMSE minimum at the window's edge (offset {offset} frames)")
        }
        TimeReason::NotDistinct { ratio, required } => {
            format!("minimum not distinct: ratio {ratio:.3} > {required}")
        }
        TimeReason::FeaturePoor { isotropy, required } => {
            format!("feature-poor scene: normal isotropy {isotropy:.3} < {required}")
        }
        TimeReason::BodyMisfit { rmse, required } => format!(
            "body misfit: at the best offset the body points lie {rmse:.3} m RMS from the body \
             at the registered pose > {required}"
        ),
        TimeReason::FeaturePoorAlongHeading {
            heading_normal,
            required,
        } => format!(
            "body feature-poor along its heading: mean (normal . heading)^2 {heading_normal:.3} \
             < {required}, and no mobile point near a moving object"
        ),
        TimeReason::TooLittleBody { weight, required } => format!(
            "too little of the body faces its heading in the window: weight {weight:.0} < \
             {required} (body points x mean (normal . heading)^2), and no mobile point near a \
             moving object"
        ),
        TimeReason::SourcesDisagree {
            body_frames,
            mobile_frames,
        } => format!(
            "the body and the passers-by disagree: offsets {body_frames:.2} and \
             {mobile_frames:.2} frames"
        ),
    })
}
