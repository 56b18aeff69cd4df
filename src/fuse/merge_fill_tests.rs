//! The one-pass merge + fill against `merge_into` followed by `FillConfig::apply`: same bits,
//! same counts, for every method and instruction set, at odd shapes (one row, one column,
//! frame borders, column wrap), with a sensor missing, and on recycled frames.

use super::tests::{bits, rig, set};
use super::*;
use crate::fuse::fill::{EdgeAwareFill, FillMethod};
use crate::fuse::frame::mask;
use crate::fuse::merge::MergeSensor;
use crate::fuse::synthetic::{blank_scan, pixel_ray, set_return};
use crate::time::{ClockSource, Stamp};
use nalgebra::Isometry3;

fn methods() -> [FillConfig; 4] {
    let with = |method| FillConfig {
        method,
        ..FillConfig::default()
    };
    [
        with(FillMethod::None),
        with(FillMethod::Paper),
        with(FillMethod::EdgeAware),
        FillConfig {
            method: FillMethod::EdgeAware,
            edge_aware: EdgeAwareFill {
                max_range_diff_m: 0.1,
                relative: 0.1,
            },
        },
    ]
}

fn isas() -> Vec<Isa> {
    Isa::available()
}

/// The reference: baseline merge into a fresh frame, then the fill on its own.
fn two_calls(m: &OrganizedMerger, set: &SyncedSet, fill: &FillConfig) -> (FusedFrame, FillStats) {
    let base = OrganizedMerger {
        isa: Isa::Baseline,
        ..m.clone()
    };
    let mut f = base.new_frame();
    base.merge_into(set, &mut f).unwrap();
    let stats = fill.apply(&mut f).unwrap();
    (f, stats)
}

/// `merge_fill_into` with every instruction set into `out` (recycled from whatever it held)
/// gives the two calls' frame and counts.
fn assert_one_pass_agrees(m: &OrganizedMerger, set: &SyncedSet, out: &mut FusedFrame, what: &str) {
    for fill in methods() {
        let (want, want_stats) = two_calls(m, set, &fill);
        for isa in isas() {
            let m = OrganizedMerger { isa, ..m.clone() };
            let stats = m.merge_fill_into(set, &fill, out).unwrap();
            assert!(
                bits(out) == bits(&want),
                "{what} {isa:?} {fill:?}: pixels differ"
            );
            assert_eq!(stats, want_stats, "{what} {isa:?} {fill:?}");
            assert_eq!(
                (out.seq, out.stamp, &out.inputs, &out.verdict),
                (want.seq, want.stamp, &want.inputs, &want.verdict)
            );
        }
    }
}

/// The dual OS1-32 rig cut to `beams` beams per sensor and `width` columns.
fn small_rig(beams: usize, width: usize) -> Vec<MergeSensor> {
    let mut sensors = rig(width);
    for s in &mut sensors {
        s.beam_altitude_deg.truncate(beams);
    }
    sensors
}

#[test]
fn one_pass_equals_merge_then_fill_at_odd_shapes() {
    // 1 beam each: 2 rows (both are first and last neighbours); 1 column: left = right =
    // the pixel's own column; odd widths put holes on the wrap column.
    for (beams, width) in [(1, 1), (1, 5), (2, 1), (3, 7), (5, 17), (32, 9), (4, 100)] {
        let sensors = small_rig(beams, width);
        let m = OrganizedMerger::new(sensors.clone()).unwrap();
        let mut out = m.new_frame();
        for (seed, missing) in [(3, None), (8, Some(0)), (9, Some(1))] {
            let what = format!("{beams} beams x {width}, {missing:?} missing");
            assert_one_pass_agrees(&m, &set(&sensors, seed, missing), &mut out, &what);
        }
    }
}

#[test]
fn one_pass_equals_merge_then_fill_on_full_frames() {
    let sensors = rig(1024);
    let m = OrganizedMerger::new(sensors.clone()).unwrap();
    // Recycled: a frame that held a filled full frame, then a partial one, then one of
    // another shape.
    let mut out = m.new_frame();
    assert_one_pass_agrees(&m, &set(&sensors, 31, None), &mut out, "full");
    assert_one_pass_agrees(&m, &set(&sensors, 32, Some(1)), &mut out, "partial");
    assert_one_pass_agrees(&m, &set(&sensors, 33, Some(0)), &mut out, "partial");
    let small = OrganizedMerger::new(small_rig(3, 64)).unwrap();
    let mut other = small.new_frame();
    small
        .merge_fill_into(
            &set(&small_rig(3, 64), 1, None),
            &FillConfig::default(),
            &mut other,
        )
        .unwrap();
    assert_one_pass_agrees(&m, &set(&sensors, 34, None), &mut other, "other shape");
}

#[test]
fn time_sums_beyond_32_bits_divide_exactly() {
    // Sensor 1 stamped 4.2 s after sensor 0: its pixel times are near (or saturated at)
    // u32::MAX, so four neighbours sum to more than 2^32 and the vector fill's f64 division
    // must still give the scalar fill's integer quotient.
    for width in [17, 1024] {
        let sensors = rig(width);
        let m = OrganizedMerger::new(sensors.clone()).unwrap();
        let mut out = m.new_frame();
        let mut s = set(&sensors, 41, None);
        if let Some(scan) = s.scans[1].as_mut() {
            scan.stamp.t = Timestamp::from_ns(4_200_000_000);
        }
        assert_one_pass_agrees(&m, &s, &mut out, &format!("width {width}, late sensor"));
        assert!(out.t_rel_ns.iter().any(|&t| t > u32::MAX - 100_000_000));
    }
}

/// One level sensor (identity pose), 3 beams x 4 columns, returns at `range(row, col)`
/// metres, `None` = hole.
fn hand_made(range: impl Fn(usize, usize) -> Option<f64>) -> (OrganizedMerger, SyncedSet) {
    let cfg = MergeSensor::new(0, 4, vec![1.0, 0.0, -1.0], Isometry3::identity());
    let stamp = Stamp::new(Timestamp::from_ns(0), 100, ClockSource::Ptp);
    let mut scan = blank_scan(0, 1, stamp, 4, cfg.beam_altitude_deg.clone(), 400);
    for row in 0..3 {
        for col in 0..4 {
            if let Some(r) = range(row, col) {
                set_return(&mut scan, row, col, r, pixel_ray(&cfg, row, col).unwrap());
            }
        }
    }
    let set = SyncedSet {
        seq: 1,
        pair_error_ns: 0,
        reference: stamp.t,
        scans: vec![Some(scan)],
    };
    (OrganizedMerger::new(vec![cfg]).unwrap(), set)
}

#[test]
fn corner_holes_take_known_means_in_one_pass() {
    // Holes at the four corners (first and last row, first and last column: the left
    // neighbour of column 0 is column 3) and one inside. Range 10 * row + col + 1.
    let hole = |r: usize, c: usize| matches!((r, c), (0, 0) | (0, 3) | (2, 0) | (2, 3) | (1, 1));
    let (m, set) = hand_made(|r, c| (!hole(r, c)).then_some((10 * r + c + 1) as f64));
    let paper = FillConfig {
        method: FillMethod::Paper,
        ..FillConfig::default()
    };
    for isa in isas() {
        let m = OrganizedMerger { isa, ..m.clone() };
        let mut out = m.new_frame();
        let s = m.merge_fill_into(&set, &paper, &mut out).unwrap();
        assert_eq!(
            (s.candidates, s.filled, s.no_neighbour),
            (5, 5, 0),
            "{isa:?}"
        );
        // Column times are 0, 100, 200, 300 ns.
        let want = [
            (0, (2.0 + 11.0) / 2.0, 50), // right (0,1) and down (1,0); (0,3) is a hole
            (3, (3.0 + 14.0) / 2.0, 250), // left (0,2), down (1,3); right wraps to a hole
            (5, (11.0 + 13.0 + 2.0 + 22.0) / 4.0, 100),
            (8, (22.0 + 11.0) / 2.0, 50), // right (2,1), up (1,0)
            (11, (23.0 + 14.0) / 2.0, 250),
        ];
        for (i, range, t) in want {
            assert_eq!(out.mask[i], mask::FILLED, "{isa:?} pixel {i}");
            assert!((out.range_m[i] - range as f32).abs() < 1e-5, "pixel {i}");
            assert_eq!(out.t_rel_ns[i], t, "pixel {i}");
        }
        assert_eq!(out.mask.iter().filter(|&&k| k == mask::MEASURED).count(), 7);
    }
}

#[test]
fn merge_error_leaves_the_frame_untouched() {
    let (m, set) = hand_made(|r, c| (r != 1 || c != 1).then_some(5.0));
    let mut out = m.new_frame();
    m.merge_fill_into(&set, &FillConfig::default(), &mut out)
        .unwrap();
    let before = bits(&out);
    let mut bad = set.clone();
    bad.scans.push(None);
    assert_eq!(
        m.merge_fill_into(&bad, &FillConfig::default(), &mut out),
        Err(MergeFillError::Merge(MergeError::SetSize {
            got: 2,
            expected: 1
        }))
    );
    assert!(bits(&out) == before);
}
