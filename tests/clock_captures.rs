//! The clock model on real captures (issue 6): the Xsens einride logs carry, in every
//! message, SampleTimeFine (the MTi's own 10 kHz counter) and UtcTime (GNSS-derived) of the
//! same instant, so the free-running model fed (SampleTimeFine, UtcTime) pairs must find a
//! constant offset, no skew and no step.

use twinfuse::time::check_pairs;
use twinfuse_testdata::shared_data;
use twinfuse_xsens::{Decoder, Output};

/// (SampleTimeFine in ns, UtcTime in Unix ns) of every message with a valid UTC time,
/// ordered by sample time (GNSS messages arrive out of order, doc §d.2).
fn pairs(file: &str) -> Option<Vec<(i64, i64)>> {
    let bytes = std::fs::read(shared_data(&format!("xsens/{file}"))?).unwrap();
    let mut dec = Decoder::new();
    let mut out = Vec::new();
    let mut take = |o: Output<'_>| {
        if let Output::Data { sample, .. } = o
            && let (Some(stf), Some(utc)) = (sample.sample_time_fine, sample.utc_time)
            && utc.is_valid_utc()
            && let Some(ns) = utc.unix_nanos()
        {
            out.push((i64::from(stf) * 100_000, ns));
        }
    };
    dec.push(&bytes, 0, &mut take);
    dec.finish(0, &mut take);
    out.sort_unstable();
    Some(out)
}

#[test]
fn xsens_sample_time_fine_maps_to_utc_by_a_constant_offset() {
    for k in 1..=5 {
        let file = format!("einride{k}.output.bin");
        let Some(p) = pairs(&file) else { return };
        assert!(p.len() >= 50, "{file}: {} pairs", p.len());
        let c = check_pairs(&p).unwrap();
        eprintln!(
            "{file}: {} pairs, offset {:.4} s of day, skew {:.4} ppm, max residual {} ns",
            c.pairs,
            c.offset_ns.rem_euclid(86_400e9) * 1e-9,
            c.skew_ppm,
            c.max_residual_ns
        );
        assert_eq!(c.steps, 0, "{file}");
        assert!(c.skew_ppm.abs() < 0.01, "{file}: {c:?}");
        // Both times have 0.1 ms steps and mark the same instant: the fit is exact (0 ns
        // measured); 1 us leaves room for the model's float arithmetic only.
        assert!(c.max_residual_ns <= 1_000, "{file}: {c:?}");
        // The shared notes (gnss_imu.md d.2) give this offset for every einride message.
        let of_day = c.offset_ns.rem_euclid(86_400e9);
        assert!(
            (of_day - 44_473.809_6e9).abs() < 1_000.0,
            "{file}: {of_day} ns"
        );
    }
}
