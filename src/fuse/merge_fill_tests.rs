//! The fused pass against the reference (merge, then the whole-frame fill): same bits in
//! every channel and the same counts, on both instruction sets, at the row ends and column
//! wrap, with a sensor missing, and on recycled frames.

use super::*;
use crate::fuse::fill::{EdgeAwareFill, FillMethod};
use crate::fuse::frame::mask;
use crate::fuse::merge::MergeSensor;
use crate::fuse::synthetic::{HolePattern, Scene, dual_os1_32};
use crate::time::{ClockSource, Stamp};

const P: i64 = 50_000_000;

fn rig(width: usize) -> Vec<MergeSensor> {
    let mut sensors = dual_os1_32(0.3).to_vec();
    for s in &mut sensors {
        s.width = width;
    }
    sensors
}

/// Street scene (sky above: whole empty stretches) with holes; `missing` drops an input.
fn set(sensors: &[MergeSensor], holes: HolePattern, missing: Option<usize>) -> SyncedSet {
    let scene = Scene::street();
    let scans = sensors
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let h = HolePattern {
                seed: holes.seed + i as u64,
                ..holes
            }
            .mask(s.beam_altitude_deg.len(), s.width);
            let t = Timestamp::from_ns(i as i64 * 3_000_000);
            let scan = scene.render(s, 1, Stamp::new(t, 1_000, ClockSource::Ptp), P, Some(&h));
            (missing != Some(i)).then_some(scan)
        })
        .collect();
    SyncedSet {
        seq: 5,
        pair_error_ns: 3_000_000,
        reference: Timestamp::from_ns(0),
        scans,
    }
}

fn configs() -> [FillConfig; 4] {
    let with = |method, edge_aware| FillConfig { method, edge_aware };
    let loose = EdgeAwareFill {
        max_range_diff_m: 0.5,
        relative: 0.1,
    };
    [
        with(FillMethod::Paper, EdgeAwareFill::default()),
        with(FillMethod::EdgeAware, EdgeAwareFill::default()),
        with(FillMethod::EdgeAware, loose),
        with(FillMethod::None, EdgeAwareFill::default()),
    ]
}

fn isas() -> Vec<Isa> {
    let mut v = vec![Isa::Baseline];
    if Isa::detect() != Isa::Baseline {
        v.push(Isa::detect());
    }
    v
}

/// Every per-pixel channel as bits (NaN payloads included).
fn bits(f: &FusedFrame) -> Vec<Vec<u32>> {
    let mut f = f.clone();
    let mut v: Vec<Vec<u32>> = f
        .float_channels_mut()
        .iter()
        .map(|c| c.iter().map(|x| x.to_bits()).collect())
        .collect();
    v.push(f.t_rel_ns.clone());
    v.push(f.source.iter().map(|&s| u32::from(s)).collect());
    v.push(f.mask.iter().map(|&m| u32::from(m)).collect());
    v
}

fn reference(m: &OrganizedMerger, set: &SyncedSet, cfg: &FillConfig) -> (FusedFrame, FillStats) {
    let mut f = m.new_frame();
    m.merge_into(set, &mut f).unwrap();
    let stats = cfg.apply(&mut f).unwrap();
    (f, stats)
}

fn assert_fused_matches(m: &OrganizedMerger, set: &SyncedSet, out: &mut FusedFrame, what: &str) {
    for cfg in configs() {
        let (want, want_stats) = reference(m, set, &cfg);
        for isa in isas() {
            let m = OrganizedMerger { isa, ..m.clone() };
            let stats = m.merge_fill_into(set, out, &cfg).unwrap();
            assert_eq!(stats, want_stats, "{what} {cfg:?} {isa:?}");
            assert!(
                bits(out) == bits(&want),
                "{what} {cfg:?} {isa:?}: pixels differ"
            );
            assert_eq!(
                (out.seq, out.stamp, &out.inputs, &out.verdict),
                (want.seq, want.stamp, &want.inputs, &want.verdict)
            );
        }
    }
}

#[test]
fn fused_pass_equals_merge_then_fill() {
    let m = OrganizedMerger::new(rig(1024)).unwrap();
    let s = set(&rig(1024), HolePattern::realistic(3), None);
    let mut out = m.new_frame();
    assert_fused_matches(&m, &s, &mut out, "street");
    let (f, stats) = reference(&m, &s, &configs()[1]);
    // The scene exercises every outcome of the edge-aware rule.
    assert!(stats.filled > 1000 && stats.rejected > 100 && stats.no_neighbour > 100);
    assert!(f.mask.iter().any(|&v| v == mask::FILLED));
}

#[test]
fn fused_pass_at_row_ends_column_wrap_and_odd_widths() {
    // Dense holes put candidates in the first and last rows and columns; widths that are
    // not a multiple of the chunk, or too narrow for an interior chunk, take every path.
    let dense = HolePattern {
        seed: 40,
        scattered: 0.35,
        patches: 12,
        max_patch: (3, 5),
    };
    for width in [1, 2, 7, 9, 10, 17, 26, 64, 100] {
        let m = OrganizedMerger::new(rig(width)).unwrap();
        let s = set(&rig(width), dense, None);
        let mut out = m.new_frame();
        assert_fused_matches(&m, &s, &mut out, &format!("width {width}"));
        let first = &out.mask[..width];
        let last = &out.mask[out.mask.len() - width..];
        assert!(width < 9 || first.iter().chain(last).any(|&v| v != mask::MEASURED));
    }
}

#[test]
fn fused_pass_with_a_sensor_missing() {
    let m = OrganizedMerger::new(rig(1024)).unwrap();
    for missing in [0, 1] {
        let s = set(&rig(1024), HolePattern::realistic(8), Some(missing));
        let mut out = m.new_frame();
        assert_fused_matches(&m, &s, &mut out, &format!("missing {missing}"));
        // Rows of the missing sensor: row 0 is sensor 0's, row 1 sensor 1's.
        assert!(
            out.mask[missing * 1024..(missing + 1) * 1024]
                .iter()
                .all(|&v| v == mask::EMPTY)
        );
    }
}

#[test]
fn fused_pass_on_recycled_frames() {
    let m = OrganizedMerger::new(rig(1024)).unwrap();
    let a = set(&rig(1024), HolePattern::realistic(21), None);
    let b = set(&rig(1024), HolePattern::realistic(22), Some(1));
    // A frame that held a filled frame, one with a missing sensor, and one of another shape.
    let mut out = m.new_frame();
    m.merge_fill_into(&a, &mut out, &FillConfig::default())
        .unwrap();
    assert_fused_matches(&m, &b, &mut out, "after a full frame");
    assert_fused_matches(&m, &a, &mut out, "after a partial frame");
    let small = OrganizedMerger::new(rig(64)).unwrap();
    let mut other = small.new_frame();
    small
        .merge_fill_into(
            &set(&rig(64), HolePattern::realistic(1), None),
            &mut other,
            &FillConfig::default(),
        )
        .unwrap();
    assert_fused_matches(&m, &a, &mut other, "after a smaller frame");
}
