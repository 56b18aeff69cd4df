//! The AVX2 merge against the baseline one: same bits in every channel, at odd widths, with
//! a sensor missing, and on recycled frames (which must equal a fresh frame's result).

use super::*;
use crate::fuse::fill::FillConfig;
use crate::fuse::merge::MergeSensor;
use crate::fuse::synthetic::{HolePattern, Scene, dual_os1_32};
use crate::time::{ClockSource, Stamp};

const P: i64 = 50_000_000;

pub(super) fn rig(width: usize) -> Vec<MergeSensor> {
    let mut sensors = dual_os1_32(0.3).to_vec();
    for s in &mut sensors {
        s.width = width;
    }
    sensors
}

/// Street scene (sky above: whole empty stretches) with holes; `missing` drops an input.
pub(super) fn set(sensors: &[MergeSensor], seed: u64, missing: Option<usize>) -> SyncedSet {
    let scene = Scene::street();
    let scans = sensors
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let h =
                HolePattern::realistic(seed + i as u64).mask(s.beam_altitude_deg.len(), s.width);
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

/// Every per-pixel channel as bits (NaN payloads included).
pub(super) fn bits(f: &FusedFrame) -> Vec<Vec<u32>> {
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

/// Merges `set` with every instruction set into `out` and checks each against the
/// baseline merge into a fresh frame.
fn assert_isas_agree(m: &OrganizedMerger, set: &SyncedSet, out: &mut FusedFrame, what: &str) {
    let base = OrganizedMerger {
        isa: Isa::Baseline,
        ..m.clone()
    };
    let mut want = base.new_frame();
    base.merge_into(set, &mut want).unwrap();
    for isa in Isa::available() {
        let m = OrganizedMerger { isa, ..m.clone() };
        m.merge_into(set, out).unwrap();
        assert!(bits(out) == bits(&want), "{what} {isa:?}: pixels differ");
        assert_eq!(
            (out.seq, out.stamp, &out.inputs, &out.verdict),
            (want.seq, want.stamp, &want.inputs, &want.verdict)
        );
    }
}

#[test]
fn instruction_sets_agree_bit_for_bit() {
    for width in [1, 7, 9, 17, 100, 1024] {
        let m = OrganizedMerger::new(rig(width)).unwrap();
        let mut out = m.new_frame();
        assert_isas_agree(
            &m,
            &set(&rig(width), 3, None),
            &mut out,
            &format!("width {width}"),
        );
        for missing in [0, 1] {
            let s = set(&rig(width), 8, Some(missing));
            assert_isas_agree(
                &m,
                &s,
                &mut out,
                &format!("width {width}, {missing} missing"),
            );
        }
    }
}

#[test]
fn recycled_frames_give_a_fresh_frames_result() {
    let m = OrganizedMerger::new(rig(1024)).unwrap();
    let a = set(&rig(1024), 21, None);
    let b = set(&rig(1024), 22, Some(1));
    // A frame that held a filled frame, one with a missing sensor, and one of another shape.
    let mut out = m.new_frame();
    m.merge_into(&a, &mut out).unwrap();
    FillConfig::default().apply(&mut out).unwrap();
    assert_isas_agree(&m, &b, &mut out, "after a filled frame");
    assert_isas_agree(&m, &a, &mut out, "after a partial frame");
    let small = OrganizedMerger::new(rig(64)).unwrap();
    let mut other = small.new_frame();
    small
        .merge_into(&set(&rig(64), 1, None), &mut other)
        .unwrap();
    assert_isas_agree(&m, &a, &mut other, "after a smaller frame");
}
