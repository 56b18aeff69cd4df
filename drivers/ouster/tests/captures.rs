//! Every unfragmented capture with a golden file (ouster-sdk 1.0.1 output): frame ids,
//! valid columns, column timestamps, range sums exactly; XYZ sums to 1e-3 relative; every
//! sampled pixel's XYZ within 0.5 mm and its destaggered column.

mod common;

use serde_json::Value;
use twinfuse_ouster::{FrameAssembler, LidarFrame, SensorInfo, XyzLut, destagger};

struct Decoded {
    info: SensorInfo,
    frames: Vec<LidarFrame>,
    asm: FrameAssembler,
}

fn decode(stem: &str, meta: &str) -> Option<(Decoded, Value)> {
    let pcap = common::shared(&format!("{stem}.pcap"))?;
    let meta = common::shared(meta)?;
    let golden = common::shared(&format!("golden/{stem}.golden.json"))?;
    let info = SensorInfo::from_json(&common::read_text(&meta)).unwrap();
    let golden: Value = serde_json::from_str(&common::read_text(&golden)).unwrap();
    let mut asm = FrameAssembler::new(&info).unwrap();
    let size = asm.format().lidar_packet_size();
    let mut frames = Vec::new();
    for d in common::udp_datagrams(&pcap) {
        if d.payload.len() != size {
            continue; // IMU (or other) datagrams
        }
        asm.push(&d.payload).unwrap();
        frames.extend(std::iter::from_fn(|| asm.pop_frame()));
    }
    frames.extend(asm.flush());
    frames.extend(std::iter::from_fn(|| asm.pop_frame()));
    Some((Decoded { info, frames, asm }, golden))
}

fn u64_of(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not u64: {v}"))
}

fn check_frame(stem: &str, info: &SensorInfo, f: &LidarFrame, g: &Value) {
    let ctx = format!("{stem} frame {}", f.frame_id);
    assert_eq!(u64::from(f.frame_id), u64_of(&g["frame_id"]), "{ctx}");
    assert_eq!(f.width as u64, u64_of(&g["w"]), "{ctx}");
    assert_eq!(f.height as u64, u64_of(&g["h"]), "{ctx}");
    assert_eq!(
        f.valid_columns() as u64,
        u64_of(&g["valid_columns"]),
        "{ctx}"
    );
    assert_eq!(
        f.packets_received as u64,
        u64_of(&g["packets_received"]),
        "{ctx}"
    );
    assert_eq!(f.is_complete(), g["complete"].as_bool().unwrap(), "{ctx}");

    let valid: Vec<usize> = (0..f.width).filter(|&c| f.column_valid[c]).collect();
    assert_eq!(
        valid.first().map(|&c| c as u64),
        Some(u64_of(&g["first_valid_mid"])),
        "{ctx}"
    );
    assert_eq!(
        valid.last().map(|&c| c as u64),
        Some(u64_of(&g["last_valid_mid"])),
        "{ctx}"
    );
    let ts: Vec<u64> = valid.iter().map(|&c| f.column_timestamp[c]).collect();
    // "first"/"last" are in packet (arrival) order; for wrapping windows that is not column
    // order, so compare as min/max of the valid column stamps.
    assert_eq!(
        ts.iter().min().copied(),
        Some(u64_of(&g["ts_first"])),
        "{ctx}"
    );
    assert_eq!(
        ts.iter().max().copied(),
        Some(u64_of(&g["ts_last"])),
        "{ctx}"
    );
    let ts_sum = ts.iter().fold(0u64, |a, &t| a.wrapping_add(t));
    assert_eq!(ts_sum, u64_of(&g["ts_sum_valid"]), "{ctx}");

    let range_sum: u64 = f.range_mm.iter().map(|&r| u64::from(r)).sum();
    let nonzero = f.range_mm.iter().filter(|&&r| r != 0).count() as u64;
    assert_eq!(range_sum, u64_of(&g["range_sum"]), "{ctx}");
    assert_eq!(nonzero, u64_of(&g["range_nonzero"]), "{ctx}");
    assert_eq!(nonzero, u64_of(&g["nonzero_range_px"]), "{ctx}");
    if let Some(r2) = g.get("range2_sum") {
        let s: u64 = f.range2_mm.iter().map(|&r| u64::from(r)).sum();
        let nz = f.range2_mm.iter().filter(|&&r| r != 0).count() as u64;
        assert_eq!(s, u64_of(r2), "{ctx}");
        assert_eq!(nz, u64_of(&g["range2_nonzero"]), "{ctx}");
    }

    let n = f.len();
    let (mut x, mut y, mut z) = (vec![0f32; n], vec![0f32; n], vec![0f32; n]);
    XyzLut::new(info).compute(&f.range_mm, &mut x, &mut y, &mut z);
    for (axis, (v, name)) in [(&x, "x"), (&y, "y"), (&z, "z")].into_iter().enumerate() {
        let sum: f64 = v
            .iter()
            .filter(|p| !p.is_nan())
            .map(|&p| f64::from(p))
            .sum();
        let abs: f64 = v
            .iter()
            .filter(|p| !p.is_nan())
            .map(|&p| f64::from(p).abs())
            .sum();
        let want = g["xyz_sum"][axis].as_f64().unwrap();
        let want_abs = g["xyz_abs_sum"][axis].as_f64().unwrap();
        assert!(
            (sum - want).abs() <= 1e-3 * want.abs().max(1.0),
            "{ctx} {name} sum {sum} vs {want}"
        );
        assert!(
            (abs - want_abs).abs() <= 1e-3 * want_abs.max(1.0),
            "{ctx} {name} abs {abs}"
        );
    }
    for (i, r) in f.range_mm.iter().enumerate() {
        assert_eq!(
            *r == 0,
            x[i].is_nan(),
            "{ctx}: NaN exactly where range is 0"
        );
    }

    let mut dest = vec![0u32; n];
    destagger(
        &info.format.pixel_shift_by_row,
        f.width,
        &f.range_mm,
        &mut dest,
    );
    let samples = g["samples"].as_array().unwrap();
    assert!(!samples.is_empty());
    for s in samples {
        let (row, col) = (u64_of(&s["row"]) as usize, u64_of(&s["col"]) as usize);
        let i = row * f.width + col;
        assert_eq!(
            u64::from(f.range_mm[i]),
            u64_of(&s["range_mm"]),
            "{ctx} ({row},{col})"
        );
        for (v, k) in [(&x, "x"), (&y, "y"), (&z, "z")] {
            let want = s[k].as_f64().unwrap();
            let err = (f64::from(v[i]) - want).abs();
            assert!(err <= 0.0005, "{ctx} ({row},{col}) {k}: {} vs {want}", v[i]);
        }
        let dcol = u64_of(&s["col_destaggered"]) as usize;
        assert_eq!(
            dest[row * f.width + dcol],
            f.range_mm[i],
            "{ctx} ({row},{col}) destaggered"
        );
    }
}

#[test]
fn every_capture_matches_its_golden() {
    for &(stem, meta) in common::GOLDEN_CAPTURES {
        let Some((d, golden)) = decode(stem, meta) else {
            return;
        };
        let want: Vec<u64> = golden["frame_ids"]
            .as_array()
            .unwrap()
            .iter()
            .map(u64_of)
            .collect();
        let got: Vec<u64> = d.frames.iter().map(|f| u64::from(f.frame_id)).collect();
        assert_eq!(got, want, "{stem}: frame ids");
        let gframes = golden["frames"].as_array().unwrap();
        assert_eq!(d.frames.len(), gframes.len(), "{stem}");
        for (f, g) in d.frames.iter().zip(gframes) {
            check_frame(stem, &d.info, f, g);
        }
        let st = d.asm.stats();
        assert_eq!(
            st.crc_errors + st.size_errors + st.id_mismatch,
            0,
            "{stem}: {st:?}"
        );
    }
}
