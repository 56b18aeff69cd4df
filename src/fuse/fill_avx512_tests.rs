//! The AVX-512 row fill against the scalar reference `fill::fill_rows` on random frames:
//! every mask value, missing rows and stray NO_SOURCE pixels, -0.0 and NaN in the channels,
//! times small, on both sides of 2^30 (where the sum leaves u32) and near u32::MAX; whole
//! frames and one row at a time; shapes from 1 x 1 to 64 x 1024.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::*;
use crate::fuse::fill::{EdgeAwareFill, fill_rows};
use crate::time::{ClockSource, Stamp, Timestamp};

fn has_avx512() -> bool {
    is_x86_feature_detected!("avx512f")
        && is_x86_feature_detected!("avx512bw")
        && is_x86_feature_detected!("avx512vl")
        && is_x86_feature_detected!("popcnt")
}

/// A frame as the merge leaves it in the fill's eyes: a MEASURED pixel has a finite range;
/// anything else may hold anything. `holes` is the share of EMPTY pixels.
fn random_frame(h: usize, w: usize, holes: f64, rng: &mut StdRng) -> FusedFrame {
    let mut f = FusedFrame::empty(h, w, Stamp::new(Timestamp::from_ns(0), 0, ClockSource::Ptp));
    let missing_row = (h > 2).then(|| rng.random_range(0..h));
    for i in 0..h * w {
        let m = if rng.random_bool(holes) {
            mask::EMPTY
        } else {
            [
                mask::MEASURED,
                mask::MEASURED,
                mask::MEASURED,
                mask::FILLED,
                3,
            ][rng.random_range(0..5)]
        };
        f.mask[i] = m;
        f.source[i] = if Some(i / w) == missing_row || rng.random_bool(0.01) {
            NO_SOURCE
        } else {
            rng.random_range(0..2)
        };
        let value = |rng: &mut StdRng| match rng.random_range(0..20) {
            0 => -0.0,
            1 => 0.0,
            2 if m != mask::MEASURED => f32::NAN,
            _ => rng.random_range(-50.0..50.0),
        };
        for c in f.float_channels_mut() {
            c[i] = value(rng);
        }
        // Ranges of neighbours close enough to agree now and then.
        f.range_m[i] = if m == mask::MEASURED {
            10.0 + rng.random_range(0.0..1.0f32) * if rng.random_bool(0.7) { 0.2 } else { 30.0 }
        } else {
            value(rng)
        };
        // One regime per block of 3 rows x 37 columns, so that a pixel's four neighbours
        // mostly share it: whole chunks take the u32 sum, others the f64 one, and sums of
        // four times near 2^30 fall on both sides of 2^32.
        f.t_rel_ns[i] = match ((i / w) / 3 + (i % w) / 37) % 4 {
            0 => rng.random_range(0..50_000_000),
            1 => (1 << 30) - 4 + rng.random_range(0..8),
            2 => u32::MAX - rng.random_range(0..1000),
            _ => rng.random(),
        };
    }
    f
}

fn bits(f: &FusedFrame) -> Vec<u32> {
    let mut v = Vec::new();
    for c in [
        &f.x,
        &f.y,
        &f.z,
        &f.range_m,
        &f.signal,
        &f.reflectivity,
        &f.near_ir,
    ] {
        v.extend(c.iter().map(|x| x.to_bits()));
    }
    v.extend(&f.t_rel_ns);
    v.extend(f.mask.iter().map(|&m| u32::from(m)));
    v.extend(f.source.iter().map(|&s| u32::from(s)));
    v
}

fn rules() -> [Rule; 3] {
    let edge = |e: EdgeAwareFill| Rule::EdgeAware {
        abs: e.max_range_diff_m,
        rel: e.relative,
    };
    [
        Rule::Paper,
        edge(EdgeAwareFill::default()),
        edge(EdgeAwareFill {
            max_range_diff_m: 0.05,
            relative: 0.5,
        }),
    ]
}

fn assert_matches_scalar(h: usize, w: usize, holes: f64, seed: u64) {
    let mut rng = StdRng::seed_from_u64(seed);
    let frame = random_frame(h, w, holes, &mut rng);
    for rule in rules() {
        let mut want = frame.clone();
        let mut want_stats = FillStats::default();
        fill_rows(&mut want, 0..h, rule, &mut want_stats).unwrap();
        // Whole frame in one call, and one row at a time bottom-up (any order of rows gives
        // one pass: a fill never reads what it writes).
        let mut whole = frame.clone();
        let mut whole_stats = FillStats::default();
        // SAFETY: checked by the caller.
        unsafe { fill_rows_avx512(&mut whole, 0..h, rule, &mut whole_stats) }.unwrap();
        let mut by_row = frame.clone();
        let mut row_stats = FillStats::default();
        for row in (0..h).rev() {
            // SAFETY: as above.
            unsafe { fill_rows_avx512(&mut by_row, row..row + 1, rule, &mut row_stats) }.unwrap();
        }
        let what = format!("{h} x {w}, holes {holes}, seed {seed}, {rule:?}");
        assert!(bits(&whole) == bits(&want), "{what}: pixels differ");
        assert!(
            bits(&by_row) == bits(&want),
            "{what}: pixels differ row by row"
        );
        assert_eq!(whole_stats, want_stats, "{what}");
        assert_eq!(row_stats, want_stats, "{what}");
        if matches!(rule, Rule::Paper) && h * w >= 64 {
            assert!(want_stats.filled > 0, "{what}: nothing filled");
        }
    }
}

#[test]
fn avx512_fill_equals_scalar_fill() {
    if !has_avx512() {
        eprintln!("no AVX-512 on this CPU: AVX-512 fill not tested");
        return;
    }
    // One column (left = right = the pixel itself), one row (first = last row), partial
    // chunks, the wrap columns, the full frame.
    let shapes = [
        (1, 1),
        (2, 1),
        (1, 16),
        (3, 2),
        (3, 17),
        (5, 48),
        (4, 100),
        (7, 1000),
        (64, 1024),
    ];
    for (k, &(h, w)) in shapes.iter().enumerate() {
        for (j, holes) in [0.1, 0.5, 0.9].into_iter().enumerate() {
            assert_matches_scalar(h, w, holes, 100 * k as u64 + j as u64);
        }
    }
}

#[test]
fn all_measured_or_all_empty_rows_fill_nothing_or_everything_possible() {
    if !has_avx512() {
        eprintln!("no AVX-512 on this CPU: AVX-512 fill not tested");
        return;
    }
    let stamp = Stamp::new(Timestamp::from_ns(0), 0, ClockSource::Ptp);
    let mut full = FusedFrame::empty(3, 32, stamp);
    full.mask.fill(mask::MEASURED);
    full.source.fill(0);
    for c in full.float_channels_mut() {
        c.fill(1.0);
    }
    let before = bits(&full);
    let mut stats = FillStats::default();
    // SAFETY: checked above.
    unsafe { fill_rows_avx512(&mut full, 0..3, Rule::Paper, &mut stats) }.unwrap();
    assert_eq!(stats, FillStats::default());
    assert!(bits(&full) == before);
    // Middle row empty: every pixel takes the mean of the rows above and below.
    full.mask[32..64].fill(mask::EMPTY);
    full.range_m[..32].fill(3.0);
    full.t_rel_ns[..32].fill(u32::MAX);
    full.t_rel_ns[64..].fill(u32::MAX - 1);
    // SAFETY: checked above.
    unsafe { fill_rows_avx512(&mut full, 1..2, Rule::Paper, &mut stats) }.unwrap();
    assert_eq!((stats.candidates, stats.filled), (32, 32));
    assert!(full.mask[32..64].iter().all(|&m| m == mask::FILLED));
    assert!(full.range_m[32..64].iter().all(|&r| r == 2.0));
    assert!(full.t_rel_ns[32..64].iter().all(|&t| t == u32::MAX - 1));
}
