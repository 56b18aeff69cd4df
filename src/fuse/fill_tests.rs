//! Tests of the NaN fill on hand-made matrices with known answers: the paper's mean, the
//! edge-aware choice, column wrap, missing rows, no cascade, configuration and shape errors.

use super::*;
use crate::time::{ClockSource, Stamp, Timestamp};

const N: f32 = f32::NAN;

/// A frame from a range grid (NaN = empty); other channels derived from the range so
/// means can be checked; rows listed in `missing` belong to an absent sensor.
fn frame(h: usize, w: usize, ranges: &[f32], missing: &[usize]) -> FusedFrame {
    assert_eq!(ranges.len(), h * w);
    let m = |f: fn(f32) -> f32| ranges.iter().map(|&r| f(r)).collect::<Vec<_>>();
    let measured = |i: usize| !ranges[i].is_nan();
    FusedFrame {
        seq: 0,
        height: h,
        width: w,
        stamp: Stamp::new(Timestamp::from_ns(0), 0, ClockSource::Ptp),
        x: m(|r| r),
        y: m(|r| 2.0 * r),
        z: m(|r| -r),
        range_m: ranges.to_vec(),
        signal: m(|r| 10.0 * r),
        reflectivity: m(|r| r + 1.0),
        near_ir: m(|r| r - 1.0),
        t_rel_ns: (0..h * w)
            .map(|i| {
                if measured(i) {
                    100 * (i as u32 % w as u32)
                } else {
                    0
                }
            })
            .collect(),
        source: (0..h * w)
            .map(|i| {
                if missing.contains(&(i / w)) {
                    NO_SOURCE
                } else {
                    0
                }
            })
            .collect(),
        mask: (0..h * w)
            .map(|i| {
                if measured(i) {
                    mask::MEASURED
                } else {
                    mask::EMPTY
                }
            })
            .collect(),
        inputs: Vec::new(),
        verdict: Default::default(),
    }
}

fn assert_filled(f: &FusedFrame, i: usize, range: f32, t: u32) {
    assert_eq!(f.mask[i], mask::FILLED, "pixel {i}");
    assert!(
        (f.range_m[i] - range).abs() < 1e-5,
        "{} vs {range}",
        f.range_m[i]
    );
    assert!((f.x[i] - range).abs() < 1e-5);
    assert!((f.y[i] - 2.0 * range).abs() < 1e-5);
    assert!((f.z[i] + range).abs() < 1e-5);
    assert!((f.signal[i] - 10.0 * range).abs() < 1e-4);
    assert!((f.reflectivity[i] - (range + 1.0)).abs() < 1e-5);
    assert!((f.near_ir[i] - (range - 1.0)).abs() < 1e-5);
    assert_eq!(f.t_rel_ns[i], t);
}

#[test]
fn paper_single_hole_is_mean_of_four_neighbours() {
    // Diagonals (100) must not take part.
    #[rustfmt::skip]
    let mut f = frame(3, 3, &[
        100.0, 1.0, 100.0,
        2.0,   N,   3.0,
        100.0, 4.0, 100.0,
    ], &[]);
    let s = PaperFill.fill(&mut f).unwrap();
    assert_eq!((s.candidates, s.filled), (1, 1));
    // Times: up/down at col 1 (100 each), left col 0 (0), right col 2 (200).
    assert_filled(&f, 4, 2.5, 100);
}

#[test]
fn hole_at_wrap_column_uses_last_column() {
    #[rustfmt::skip]
    let mut f = frame(2, 4, &[
        N,   2.0, 9.0, 4.0,
        6.0, 9.0, 9.0, 9.0,
    ], &[]);
    PaperFill.fill(&mut f).unwrap();
    // Right 2 (t 100), left wraps to col 3: 4 (t 300), down 6 (t 0); no row above.
    assert_filled(&f, 0, 4.0, 133);
    let mut g = frame(1, 4, &[1.0, 2.0, 3.0, N], &[]);
    PaperFill.fill(&mut g).unwrap();
    // Right wraps to col 0.
    assert_filled(&g, 3, 2.0, 100);
}

#[test]
fn hole_next_to_an_edge() {
    // Near surface at 5 m on the left and above/below, far at 20 m on the right.
    #[rustfmt::skip]
    let cells = [
        5.0, 5.0, 20.0,
        5.0, N,   20.0,
        5.0, 5.0, 20.0,
    ];
    let mut paper = frame(3, 3, &cells, &[]);
    PaperFill.fill(&mut paper).unwrap();
    assert_filled(&paper, 4, 8.75, 100);

    let mut edge = frame(3, 3, &cells, &[]);
    let s = EdgeAwareFill::default().fill(&mut edge).unwrap();
    assert_eq!(s.filled, 1);
    // Left/right disagree, up/down agree: interpolated vertically.
    assert_filled(&edge, 4, 5.0, 100);
}

#[test]
fn edge_aware_rejects_when_no_pair_is_consistent() {
    // A corner: near up-left, far down-right; and a lone neighbour.
    #[rustfmt::skip]
    let mut f = frame(3, 4, &[
        9.0, 5.0,  9.0,  N,
        5.0, N,    20.0, N,
        9.0, 20.0, 9.0,  N,
    ], &[]);
    let s = EdgeAwareFill::default().fill(&mut f).unwrap();
    assert_eq!(f.mask[5], mask::EMPTY);
    assert!(f.range_m[5].is_nan());
    // Col 3: (0,3) has left 9 and right (wrap) 9 -> filled; (1,3) has left 20 and
    // right 5 only -> rejected; (2,3) left 9, right 9 -> filled.
    assert_eq!(f.mask[3], mask::FILLED);
    assert_eq!(f.mask[7], mask::EMPTY);
    assert_eq!(f.mask[11], mask::FILLED);
    assert_eq!((s.candidates, s.filled, s.rejected), (4, 2, 2));

    let mut lone = frame(1, 3, &[N, 7.0, N], &[]);
    // Left/right of (0,0) are (0,2) (empty) and (0,1): one neighbour only.
    let s = EdgeAwareFill::default().fill(&mut lone).unwrap();
    assert_eq!((s.filled, s.rejected), (0, 2));
    let mut lone_paper = frame(1, 3, &[N, 7.0, N], &[]);
    assert_eq!(PaperFill.fill(&mut lone_paper).unwrap().filled, 2);
}

#[test]
fn edge_aware_relative_tolerance_admits_far_planes() {
    // 50 m vs 51 m: more than 0.3 m but within 3 %.
    let mut f = frame(1, 3, &[50.0, N, 51.0], &[]);
    EdgeAwareFill::default().fill(&mut f).unwrap();
    assert_filled(&f, 1, 50.5, 100);
    let strict = EdgeAwareFill {
        max_range_diff_m: 0.3,
        relative: 0.0,
    };
    let mut g = frame(1, 3, &[50.0, N, 51.0], &[]);
    assert_eq!(strict.fill(&mut g).unwrap().rejected, 1);
}

#[test]
fn missing_sensor_row_is_not_filled_nor_used() {
    #[rustfmt::skip]
    let cells = [
        1.0, 1.0, 1.0,
        N,   N,   N,
        3.0, N,   3.0,
    ];
    for method in [FillMethod::Paper, FillMethod::EdgeAware] {
        let mut f = frame(3, 3, &cells, &[1]);
        let cfg = FillConfig {
            method,
            ..FillConfig::default()
        };
        let s = cfg.apply(&mut f).unwrap();
        assert_eq!(s.candidates, 1, "{method:?}");
        assert!(f.mask[3..6].iter().all(|&m| m == mask::EMPTY));
        assert!(f.range_m[3..6].iter().all(|r| r.is_nan()));
        // (2,1) from left/right only; the row above is absent.
        assert_filled(&f, 7, 3.0, 100);
    }
}

#[test]
fn filled_pixels_do_not_feed_other_holes() {
    let mut f = frame(1, 5, &[2.0, N, N, 4.0, 8.0], &[]);
    PaperFill.fill(&mut f).unwrap();
    // (0,1) sees only 2.0, (0,2) sees only 4.0: no cascade.
    assert_filled(&f, 1, 2.0, 0);
    assert_filled(&f, 2, 4.0, 300);
}

#[test]
fn none_method_and_config_parsing() {
    let mut f = frame(1, 3, &[1.0, N, 1.0], &[]);
    let none = FillConfig {
        method: FillMethod::None,
        ..FillConfig::default()
    };
    assert_eq!(none.apply(&mut f).unwrap(), FillStats::default());
    assert_eq!(f.mask[1], mask::EMPTY);
    assert_eq!(FillConfig::default().method, FillMethod::EdgeAware);
    let cfg: FillConfig = serde_json::from_str(r#"{"method":"paper","relative":0.1}"#).unwrap();
    assert_eq!(cfg.method, FillMethod::Paper);
    assert_eq!(cfg.edge_aware.relative, 0.1);
    assert_eq!(cfg.edge_aware.max_range_diff_m, 0.3);
    assert!(serde_json::from_str::<FillConfig>(r#"{"method":"bilinear"}"#).is_err());
}

#[test]
fn reciprocal_division_of_time_sums_is_exact() {
    let max = 4 * u64::from(u32::MAX);
    let edges = (0..200_000).chain(max - 200_000..=max);
    let spread = (0..200_000u64).map(|k| k.wrapping_mul(0x9E37_79B9_7F4A_7C15) % (max + 1));
    for t in edges.chain(spread) {
        for (n, &div) in DIV.iter().enumerate().skip(1) {
            let q = (u128::from(t) * u128::from(div)) >> 63;
            assert_eq!(q, u128::from(t / n as u64), "{t} / {n}");
        }
    }
}

#[test]
fn absurd_dimensions_are_an_error() {
    let mut f = frame(1, 3, &[1.0, N, 1.0], &[]);
    (f.height, f.width) = (usize::MAX, 2);
    assert_eq!(
        PaperFill.fill(&mut f),
        Err(FillError::TooLarge {
            height: usize::MAX,
            width: 2
        })
    );
}

#[test]
fn inconsistent_frame_is_an_error() {
    let mut f = frame(1, 3, &[1.0, N, 1.0], &[]);
    f.mask.pop();
    assert_eq!(
        PaperFill.fill(&mut f),
        Err(FillError::Shape {
            field: "mask",
            len: 2,
            expected: 3
        })
    );
}
