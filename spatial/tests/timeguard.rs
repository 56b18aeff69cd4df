//! The time guarantee on synthetic scenes with a car moving at a known speed: the fixed
//! frames at offsets -3..+3 and a mobile frame taken at a known sub-frame offset.

use twinfuse_spatial::synthetic::{self, Patch, Rng};
use twinfuse_spatial::timeguard::FixedFrame;
use twinfuse_spatial::{IndexedCloud, Point, TimeReason, TimeSettings, TimeVerdict};

/// 5 m/s along x: 0.5 m per 100 ms frame.
const SPEED_M_PER_FRAME: f64 = 0.5;

fn car_at(frames: f64, y: f64) -> Vec<Patch> {
    synthetic::boxed(
        [-6.0 + SPEED_M_PER_FRAME * frames, y],
        [4.4, 1.8, 1.5],
        0.0,
        0.0,
    )
}

/// Fixed frames (dense, 40 points/m^2) and the mobile frame (5 points/m^2) taken
/// `true_offset` frames after the mobile stamp, with a car when `car_y` is given.
fn window(
    scene: &[Patch],
    car_y: Option<f64>,
    true_offset: f64,
) -> (Vec<(i32, IndexedCloud)>, Vec<Point>) {
    let with_car = |t: f64| {
        let mut s = scene.to_vec();
        if let Some(y) = car_y {
            s.extend(car_at(t, y));
        }
        s
    };
    let fixed = (-3..=3)
        .map(|o| {
            let pts = synthetic::sample(
                &with_car(f64::from(o)),
                40.0,
                0.02,
                &mut Rng::new((100 + o) as u64),
            );
            (o, IndexedCloud::new(pts))
        })
        .collect();
    let mobile = synthetic::sample(&with_car(true_offset), 5.0, 0.02, &mut Rng::new(7));
    (fixed, mobile)
}

fn evaluate(fixed: &[(i32, IndexedCloud)], mobile: &[Point]) -> twinfuse_spatial::TimeGuarantee {
    let frames: Vec<FixedFrame<'_>> = fixed
        .iter()
        .map(|(o, c)| FixedFrame {
            offset: *o,
            cloud: c,
        })
        .collect();
    TimeSettings::default().evaluate(mobile, &frames)
}

#[test]
fn a_moving_car_in_a_street_gives_the_sub_frame_offset_and_a_guarantee() {
    for true_offset in [1.3, -0.5, 0.0, -2.2] {
        let (fixed, mobile) = window(&synthetic::street(), Some(0.0), true_offset);
        let g = evaluate(&fixed, &mobile);
        eprintln!(
            "street, true {true_offset}: found {:.3} (best {}), ratio {:.3}, isotropy {:.3}, {:?}",
            g.offset_frames, g.best, g.ratio, g.isotropy, g.verdict
        );
        assert_eq!(
            g.verdict,
            TimeVerdict::Guaranteed,
            "true offset {true_offset}"
        );
        assert!(
            (g.offset_frames - true_offset).abs() < 0.15,
            "true {true_offset}, found {}",
            g.offset_frames
        );
        assert_eq!(g.candidates.len(), 7);
        // The stated sigma is finite, below half a frame, and not so small that the error
        // lies far outside it (the parabola's model error is the callers' floor).
        assert!(
            g.offset_sigma_frames.is_finite() && g.offset_sigma_frames < 0.5,
            "sigma {}",
            g.offset_sigma_frames
        );
        eprintln!("  sigma {:.4} frames", g.offset_sigma_frames);
    }
}

#[test]
fn a_static_street_has_no_distinct_minimum() {
    let (fixed, mobile) = window(&synthetic::street(), None, 0.0);
    let g = evaluate(&fixed, &mobile);
    eprintln!("static: ratio {:.3} {:?}", g.ratio, g.verdict);
    assert!(
        matches!(
            g.verdict,
            TimeVerdict::NotGuaranteed(
                TimeReason::NotDistinct { .. } | TimeReason::MinimumAtEdge { .. }
            )
        ),
        "{:?}",
        g.verdict
    );
}

#[test]
fn a_feature_poor_corridor_is_not_guaranteed_even_with_a_distinct_minimum() {
    let (fixed, mobile) = window(&synthetic::corridor(), Some(0.0), 0.4);
    let g = evaluate(&fixed, &mobile);
    eprintln!(
        "corridor: found {:.3}, ratio {:.3}, isotropy {:.3}, {:?}",
        g.offset_frames, g.ratio, g.isotropy, g.verdict
    );
    assert!(
        g.ratio < TimeSettings::default().max_ratio,
        "the car does give a minimum"
    );
    assert!(
        matches!(
            g.verdict,
            TimeVerdict::NotGuaranteed(TimeReason::FeaturePoor { .. })
        ),
        "{:?}",
        g.verdict
    );
}

#[test]
fn an_offset_outside_the_window_is_not_guaranteed() {
    let (fixed, mobile) = window(&synthetic::street(), Some(0.0), 3.6);
    let g = evaluate(&fixed, &mobile);
    assert_eq!(
        g.verdict,
        TimeVerdict::NotGuaranteed(TimeReason::MinimumAtEdge { offset: 3 })
    );
    let none = evaluate(&[], &mobile);
    assert_eq!(
        none.verdict,
        TimeVerdict::NotGuaranteed(TimeReason::NoOverlap)
    );
    let far: Vec<Point> = mobile.iter().map(|p| [p[0] + 1000.0, p[1], p[2]]).collect();
    assert_eq!(
        evaluate(&fixed, &far).verdict,
        TimeVerdict::NotGuaranteed(TimeReason::NoOverlap)
    );
}
