//! The time guarantee from the probe's own body: a 2.0 x 1.2 x 1.6 m box driving at 1.5 m/s
//! (0.15 m per 100 ms frame), sampled in fixed frames at offsets -3..+3 on the faces a fixed
//! scanner sees, against the box placed where the mobile frame's true time puts it.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use twinfuse_spatial::synthetic::{self, Patch, Rng};
use twinfuse_spatial::timeguard::FixedFrame;
use twinfuse_spatial::{
    BodyFrame, BodyWindow, IndexedCloud, OrientedBox, Point, TimeGuarantee, TimeReason,
    TimeSettings, TimeVerdict,
};

const SIZE: [f64; 3] = [2.0, 1.2, 1.6];
const M_PER_FRAME: f64 = 0.15;

/// The probe: heading `yaw`, at `start` at frame 0, moving `speed` m per frame.
#[derive(Clone, Copy)]
struct Probe {
    start: [f64; 2],
    yaw: f64,
    speed: f64,
}

impl Probe {
    /// Starting at the origin, heading `yaw_deg`.
    fn from_origin(yaw_deg: f64, speed: f64) -> Probe {
        Probe {
            start: [0.0, 0.0],
            yaw: yaw_deg.to_radians(),
            speed,
        }
    }

    fn centre(&self, frames: f64) -> [f64; 2] {
        let d = self.speed * frames;
        [
            self.start[0] + d * self.yaw.cos(),
            self.start[1] + d * self.yaw.sin(),
        ]
    }

    /// The body box where it is `frames` frames after frame 0, off by `error` (m, map).
    fn body(&self, frames: f64, error: [f64; 3]) -> OrientedBox {
        let c = self.centre(frames);
        OrientedBox::new(
            Isometry3::from_parts(
                Translation3::new(c[0] + error[0], c[1] + error[1], SIZE[2] / 2.0 + error[2]),
                UnitQuaternion::from_euler_angles(0.0, 0.0, self.yaw),
            ),
            SIZE,
        )
    }

    /// The faces of the box a scanner at `scanner` sees (a convex body: those facing it).
    fn seen_faces(&self, frames: f64, scanner: [f64; 3]) -> Vec<Patch> {
        let c = self.centre(frames);
        let centre = Vector3::new(c[0], c[1], SIZE[2] / 2.0);
        synthetic::boxed(c, SIZE, self.yaw, 0.0)
            .into_iter()
            .filter(|p| {
                let (u, v) = (Vector3::from(p.u), Vector3::from(p.v));
                let mid = Vector3::from(p.origin) + (u + v) / 2.0;
                let mut n = u.cross(&v);
                if n.dot(&(mid - centre)) < 0.0 {
                    n = -n;
                }
                n.dot(&(Vector3::from(scanner) - mid)) > 0.0
            })
            .collect()
    }
}

/// Dynamic points of fixed frames -3..=3 (100 points/m^2, 2 cm noise).
fn fixed_frames(probe: &Probe, scanner: [f64; 3]) -> Vec<(i32, Vec<Point>)> {
    sampled_frames(probe, scanner, 100.0)
}

/// As [`fixed_frames`], at `density` points/m^2.
fn sampled_frames(probe: &Probe, scanner: [f64; 3], density: f64) -> Vec<(i32, Vec<Point>)> {
    (-3..=3)
        .map(|o| {
            let faces = probe.seen_faces(f64::from(o), scanner);
            let pts = synthetic::sample(&faces, density, 0.02, &mut Rng::new((50 + o) as u64));
            (o, pts)
        })
        .collect()
}

fn evaluate(frames: &[(i32, Vec<Point>)], body: OrientedBox) -> TimeGuarantee {
    let body_frames: Vec<BodyFrame<'_>> = frames
        .iter()
        .map(|(o, p)| BodyFrame {
            offset: *o,
            dynamic: p,
        })
        .collect();
    let window = BodyWindow {
        body,
        frames: &body_frames,
    };
    TimeSettings::default().evaluate_with_body(&[], &[], Some(&window))
}

/// The AVIA on its mast in the south-west, 12 m away and 4 m up.
const CORNER: [f64; 3] = [-10.0, -7.0, 4.0];

#[test]
fn a_moving_body_seen_from_the_corner_gives_the_sub_frame_offset() {
    let probe = Probe::from_origin(20.0, M_PER_FRAME);
    let frames = fixed_frames(&probe, CORNER);
    for true_offset in [0.0, 0.3, -0.45, 1.2, -1.7] {
        // The registration's pose, 1 cm off.
        let g = evaluate(&frames, probe.body(true_offset, [0.01, -0.005, 0.01]));
        let err_ms = (g.offset_frames - true_offset).abs() * 100.0;
        eprintln!(
            "true {true_offset}: found {:.3} (best {}), error {err_ms:.2} ms, sigma {:.4} frames, \
             ratio {:.3}, heading normal {:?}, {} body points, {:?}",
            g.offset_frames,
            g.best,
            g.offset_sigma_frames,
            g.ratio,
            g.heading_normal,
            g.body_points,
            g.verdict
        );
        assert_eq!(g.verdict, TimeVerdict::Guaranteed, "true {true_offset}");
        // Measured 1.5 to 8.1 ms: faces displaced more than their distance to an edge are
        // clipped by the next face's plane, so the curve grows less than quadratically and
        // the three-point parabola leans toward the farther neighbour.
        assert!(err_ms < 10.0, "true {true_offset}: error {err_ms} ms");
        assert_eq!(g.overlap, 0);
        assert_eq!(g.candidates.len(), 7);
        assert!(
            g.candidates
                .iter()
                .all(|c| c.body_points > 0 && c.matched == 0)
        );
        assert!(
            g.offset_sigma_frames.is_finite() && g.offset_sigma_frames < 0.5,
            "sigma {}",
            g.offset_sigma_frames
        );
    }
}

#[test]
fn a_body_of_little_weight_is_left_out() {
    let probe = Probe::from_origin(20.0, M_PER_FRAME);
    // 1 point/m^2 instead of 100: the same faces, a few dozen points in the window.
    let frames = sampled_frames(&probe, CORNER, 1.0);
    let g = evaluate(&frames, probe.body(0.3, [0.0; 3]));
    let required = TimeSettings::default().min_body_weight;
    let weight = g.heading_normal.unwrap() * g.body_points as f64;
    assert!(g.body_points > 0 && weight < required, "{weight}");
    let TimeVerdict::NotGuaranteed(TimeReason::TooLittleBody {
        weight: w,
        required: r,
    }) = g.verdict
    else {
        panic!("{:?}", g.verdict);
    };
    assert!((w - weight).abs() < 1e-9 && r == required, "{w} {r}");
    // Left out of the curve, the body still checks the position: it fits its box at one of
    // the window's frames, and a box 0.3 m off across the track does not fit.
    let max = TimeSettings::default().max_body_rmse;
    assert!(g.body_rmse.is_some_and(|r| r < max), "{:?}", g.body_rmse);
    let off = evaluate(&frames, probe.body(0.3, [0.0, 0.3, 0.0]));
    assert!(
        off.body_rmse.is_some_and(|r| r > max),
        "{:?}",
        off.body_rmse
    );
    // The same window at full density is guaranteed (the first test): only the count differs.
    let dense = evaluate(&fixed_frames(&probe, CORNER), probe.body(0.3, [0.0; 3]));
    assert!(dense.heading_normal.unwrap() * dense.body_points as f64 >= required);
    assert_eq!(dense.verdict, TimeVerdict::Guaranteed);
}

#[test]
fn a_stationary_body_has_a_flat_curve() {
    let probe = Probe::from_origin(20.0, 0.0);
    let frames = fixed_frames(&probe, CORNER);
    let g = evaluate(&frames, probe.body(0.0, [0.0; 3]));
    eprintln!("stationary: ratio {:.3}, {:?}", g.ratio, g.verdict);
    assert!(
        g.ratio > TimeSettings::default().max_ratio,
        "ratio {}",
        g.ratio
    );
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
fn a_body_seen_only_side_on_is_feature_poor_along_its_heading() {
    // Driving east, the scanner due south below the roof: only the right side is seen.
    let probe = Probe::from_origin(0.0, M_PER_FRAME);
    let frames = fixed_frames(&probe, [0.0, -12.0, 1.0]);
    let g = evaluate(&frames, probe.body(0.4, [0.0; 3]));
    eprintln!(
        "side-on: found {:.3}, ratio {:.3}, heading normal {:?}, {:?}",
        g.offset_frames, g.ratio, g.heading_normal, g.verdict
    );
    assert!(
        matches!(
            g.verdict,
            TimeVerdict::NotGuaranteed(TimeReason::FeaturePoorAlongHeading { .. })
        ),
        "{:?}",
        g.verdict
    );
    assert!(g.heading_normal.unwrap() < TimeSettings::default().min_heading_normal);
}

#[test]
fn no_body_point_within_the_gate_says_so() {
    let probe = Probe::from_origin(0.0, M_PER_FRAME);
    let frames = fixed_frames(&probe, CORNER);
    let far = probe.body(0.0, [5.0, 0.0, 0.0]);
    let g = evaluate(&frames, far);
    assert_eq!(g.body_points, 0);
    assert_eq!(
        g.verdict,
        TimeVerdict::NotGuaranteed(TimeReason::NoBodyPoints { gate: 1.0 })
    );
}

#[test]
fn passers_by_and_the_body_pool_into_one_curve() {
    // A car passing 5 m/s beside the probe, seen by both systems, and the probe's body.
    let probe = Probe::from_origin(0.0, M_PER_FRAME);
    let true_offset = 0.6;
    let car = |frames: f64| synthetic::boxed([-6.0 + 0.5 * frames, 4.0], [4.4, 1.8, 1.5], 0.0, 0.0);
    let fixed: Vec<(i32, IndexedCloud)> = (-3..=3)
        .map(|o| {
            let pts = synthetic::sample(&car(f64::from(o)), 40.0, 0.02, &mut Rng::new(o as u64));
            (o, IndexedCloud::new(pts))
        })
        .collect();
    let mobile = synthetic::sample(&car(true_offset), 5.0, 0.02, &mut Rng::new(9));
    let body_pts = fixed_frames(&probe, CORNER);
    let windows: Vec<FixedFrame<'_>> = fixed
        .iter()
        .map(|(o, c)| FixedFrame {
            offset: *o,
            cloud: c,
        })
        .collect();
    let body_frames: Vec<BodyFrame<'_>> = body_pts
        .iter()
        .map(|(o, p)| BodyFrame {
            offset: *o,
            dynamic: p,
        })
        .collect();
    let window = BodyWindow {
        body: probe.body(true_offset, [0.0; 3]),
        frames: &body_frames,
    };
    let s = TimeSettings::default();
    let pooled = s.evaluate_with_body(&mobile, &windows, Some(&window));
    let mobile_only = s.evaluate(&mobile, &windows);
    eprintln!(
        "pooled: {:.3} sigma {:.4} ({} mobile, {} body points); mobile only: {:.3} sigma {:.4}",
        pooled.offset_frames,
        pooled.offset_sigma_frames,
        pooled.overlap,
        pooled.body_points,
        mobile_only.offset_frames,
        mobile_only.offset_sigma_frames
    );
    assert_eq!(pooled.verdict, TimeVerdict::Guaranteed, "{pooled:#?}");
    assert!(pooled.overlap > 0 && pooled.body_points > 0);
    assert_eq!(pooled.overlap, mobile_only.overlap);
    assert!((pooled.offset_frames - true_offset).abs() < 0.1);
    assert!(pooled.offset_sigma_frames < mobile_only.offset_sigma_frames);
}

#[test]
fn a_body_placed_off_where_the_scanner_saw_it_does_not_fit() {
    let probe = Probe::from_origin(20.0, M_PER_FRAME);
    let frames = fixed_frames(&probe, CORNER);
    // The registration slid 0.5 m across the heading (20 deg: across is (-sin, cos)).
    let (s, c) = 20f64.to_radians().sin_cos();
    let g = evaluate(&frames, probe.body(0.3, [-0.5 * s, 0.5 * c, 0.0]));
    eprintln!("slid: body rmse {:?}, {:?}", g.body_rmse, g.verdict);
    assert!(
        matches!(
            g.verdict,
            TimeVerdict::NotGuaranteed(TimeReason::BodyMisfit { .. })
        ),
        "{:?}",
        g.verdict
    );
    let ok = evaluate(&frames, probe.body(0.3, [0.0; 3]));
    assert!(ok.body_rmse.unwrap() < TimeSettings::default().max_body_rmse);
}
