//! Fusion stages end to end: the column azimuth convention against real Ouster goldens,
//! synthetic dual-OS1-32 frames through sync -> merge -> fill, and the comparison of the
//! two fill methods on a scene with depth edges (figures quoted in docs/FUSION.md).

use std::f64::consts::{PI, TAU};
use std::path::PathBuf;

use nalgebra::{Point3, Vector3};
use twinfuse::fuse::fill::{EdgeAwareFill, FillStats, PaperFill};
use twinfuse::fuse::frame::{FusedFrame, mask};
use twinfuse::fuse::merge::{OrganizedMerger, destagger_azimuth_offset_deg};
use twinfuse::fuse::sync::{FrameSync, SyncConfig, SyncedSet};
use twinfuse::fuse::synthetic::{HolePattern, Scene, dual_os1_32};
use twinfuse::scan::Scan;
use twinfuse::time::{ClockSource, Stamp, Timestamp};

const P: i64 = 50_000_000;

use twinfuse_testdata::shared_data;

fn json(path: &PathBuf) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d).to_degrees()
}

#[test]
fn destaggered_column_azimuth_matches_ouster_goldens() {
    // Sensor-frame XYZ from ouster-sdk: azimuth of destaggered column c must be
    // 2 pi (1 - c/W) + pi (the lidar->sensor 180 deg yaw) + the metadata's offset.
    let cases = [
        "OS-1-32-G_v2.1.1_1024x10",
        "OS-2-32-U0_v2.0.0_1024x10",
        "OS-0-128-U1_v2.3.0_1024x10",
    ];
    let mut offsets = Vec::new();
    for stem in cases {
        let (Some(meta), Some(golden)) = (
            shared_data(&format!("ouster/{stem}.json")),
            shared_data(&format!("ouster/golden/{stem}.golden.json")),
        ) else {
            return;
        };
        let (meta, golden) = (json(&meta), json(&golden));
        let nums = |v: &serde_json::Value| -> Vec<f64> {
            v.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        let shifts: Vec<i32> = nums(&meta["data_format"]["pixel_shift_by_row"])
            .iter()
            .map(|&s| s as i32)
            .collect();
        let beam_az: Vec<f32> = nums(&meta["beam_azimuth_angles"])
            .iter()
            .map(|&a| a as f32)
            .collect();
        let w = golden["columns_per_frame"].as_u64().unwrap() as usize;
        let offset = destagger_azimuth_offset_deg(&shifts, &beam_az, w).unwrap();
        offsets.push(offset);
        let mut checked = 0;
        for frame in golden["frames"].as_array().unwrap() {
            for s in frame["samples"].as_array().unwrap() {
                let (x, y) = (s["x"].as_f64().unwrap(), s["y"].as_f64().unwrap());
                let c = s["col_destaggered"].as_f64().unwrap();
                let want = TAU * (1.0 - c / w as f64) + PI + f64::from(offset).to_radians();
                let d = angle_diff_deg(y.atan2(x), want);
                assert!(d < 1.0, "{stem}: column {c} off by {d} deg");
                checked += 1;
            }
        }
        assert!(checked >= 64, "{stem}: {checked} samples");
    }
    // The offset is a per-model constant (cancels between identical sensors only).
    assert!(offsets[2] - offsets[1] > 5.0, "{offsets:?}");
}

/// The rig's two scans of frame `k` (B 3 ms after A), with holes from seed `k` if asked.
fn dual_frame(scene: &Scene, baseline_m: f64, k: u32, holes: bool) -> [Scan; 2] {
    let mut i = 0;
    dual_os1_32(baseline_m).map(|s| {
        let t = i64::from(k) * P + i * 3_000_000;
        let seed = u64::from(k) * 2 + i as u64;
        let mask = holes.then(|| HolePattern::realistic(seed).mask(32, 1024));
        i += 1;
        let stamp = Stamp::new(Timestamp::from_ns(t), 1_000, ClockSource::Ptp);
        scene.render(&s, k, stamp, P, mask.as_deref())
    })
}

fn merged(scene: &Scene, baseline_m: f64, k: u32, holes: bool) -> FusedFrame {
    let merger = OrganizedMerger::new(dual_os1_32(baseline_m).to_vec()).unwrap();
    let [a, b] = dual_frame(scene, baseline_m, k, holes);
    let set = SyncedSet {
        seq: u64::from(k),
        pair_error_ns: b.stamp.t.diff_ns(a.stamp.t),
        reference: a.stamp.t,
        scans: vec![Some(a), Some(b)],
    };
    let mut out = merger.new_frame();
    merger.merge_into(&set, &mut out).unwrap();
    out
}

#[test]
fn dual_os1_frames_through_sync_and_merge() {
    let scene = Scene::street();
    let sensors = dual_os1_32(0.3);
    let merger = OrganizedMerger::new(sensors.to_vec()).unwrap();
    let mut sync = FrameSync::new(2, SyncConfig::for_period(P)).unwrap();
    let mut out = merger.new_frame();
    let mut frames = 0;
    for k in 0..3 {
        let [a, b] = dual_frame(&scene, 0.3, k, true);
        sync.push(0, a).unwrap();
        sync.push(1, b).unwrap();
        let now = Timestamp::from_ns(i64::from(k + 1) * P + 5_000_000);
        while let Some(set) = sync.poll(now) {
            merger.merge_into(&set, &mut out).unwrap();
            frames += 1;
            assert_eq!((out.height, out.width), (64, 1024));
            assert!(out.verdict.is_complete());
            assert_eq!(out.verdict.pair_error_ns, 3_000_000);
            // Rows alternate between the sensors (half-spacing interleave).
            for (r, &(index, row)) in merger.row_map().iter().enumerate() {
                assert_eq!((index, row), (r % 2, r / 2));
            }
            let mut measured = 0;
            for i in 0..out.mask.len() {
                if out.mask[i] != mask::MEASURED {
                    continue;
                }
                measured += 1;
                let pose = &sensors[out.source[i] as usize].vehicle_t_sensor;
                let origin = Point3::from(pose.translation.vector);
                let p = Point3::new(
                    f64::from(out.x[i]),
                    f64::from(out.y[i]),
                    f64::from(out.z[i]),
                );
                let d = p - origin;
                let r = f64::from(out.range_m[i]);
                assert!(
                    (d.norm() - r).abs() < 2e-3,
                    "pixel {i}: {} vs {r}",
                    d.norm()
                );
                // The vehicle-frame point lies on the scene surface along its own ray.
                let hit = scene.cast(&origin, &(d / d.norm())).unwrap();
                assert!((hit - r).abs() < 5e-3, "pixel {i}: scene {hit} vs {r}");
                if r > 25.0 {
                    // Far points: azimuth from the vehicle origin matches the column
                    // (parallax of the 15 cm offsets < 0.5 deg, half a column 0.18 deg).
                    let c = (i % 1024) as f64;
                    let want = TAU * (1.0 - c / 1024.0) + PI;
                    assert!(angle_diff_deg(p.y.atan2(p.x), want) < 0.8, "pixel {i}");
                }
            }
            let share = measured as f64 / out.mask.len() as f64;
            assert!((0.6..0.9).contains(&share), "measured share {share}");
        }
    }
    // Complete pairs go out at once, without waiting for a timeout.
    assert_eq!(frames, 3);
}

#[derive(Debug, Default)]
struct FillReport {
    stats: FillStats,
    /// Hole pixels where the truth has a return: what a fill should restore.
    holes: usize,
    /// Hole pixels filled, and their range error against the truth.
    filled: usize,
    rms_m: f64,
    median_abs_m: f64,
    p95_abs_m: f64,
    /// RMS distance of the filled vehicle-frame point from the true one.
    rms_xyz_m: f64,
    /// Filled on the wrong surface: more than max(0.5 m, 5 %) from the truth.
    wrong: usize,
    /// Floating between surfaces: that far from the truth of the pixel and of each of its
    /// 4-neighbours (a point on none of the surfaces around it).
    floating: usize,
    /// Filled where the truth has no return (sky).
    into_nothing: usize,
}

fn compare(baseline_m: f64, fill: impl Fn(&mut FusedFrame) -> FillStats) -> FillReport {
    let scene = Scene::street();
    let mut report = FillReport::default();
    let mut errs = Vec::new();
    let mut sq_xyz = 0.0;
    for k in 0..4 {
        let truth = merged(&scene, baseline_m, k, false);
        let mut f = merged(&scene, baseline_m, k, true);
        let s = fill(&mut f);
        report.stats.candidates += s.candidates;
        report.stats.filled += s.filled;
        report.stats.rejected += s.rejected;
        report.stats.no_neighbour += s.no_neighbour;
        let (h, w) = (f.height, f.width);
        let far = |got: f64, t: f64| (got - t).abs() > (0.05 * t).max(0.5);
        for i in 0..f.mask.len() {
            let truth_has = truth.mask[i] == mask::MEASURED;
            if f.mask[i] != mask::MEASURED && truth_has {
                report.holes += 1;
            }
            if f.mask[i] != mask::FILLED {
                continue;
            }
            if !truth_has {
                report.into_nothing += 1;
                continue;
            }
            let (got, want) = (f64::from(f.range_m[i]), f64::from(truth.range_m[i]));
            report.filled += 1;
            errs.push((got - want).abs());
            let d = |a: &[f32], b: &[f32]| f64::from(a[i] - b[i]);
            sq_xyz +=
                d(&f.x, &truth.x).powi(2) + d(&f.y, &truth.y).powi(2) + d(&f.z, &truth.z).powi(2);
            report.wrong += usize::from(far(got, want));
            let (r, c) = (i / w, i % w);
            let around = [
                Some(i),
                Some(r * w + (c + w - 1) % w),
                Some(r * w + (c + 1) % w),
                (r > 0).then(|| i - w),
                (r + 1 < h).then(|| i + w),
            ];
            let on_a_surface = around
                .into_iter()
                .flatten()
                .any(|j| truth.mask[j] == mask::MEASURED && !far(got, f64::from(truth.range_m[j])));
            report.floating += usize::from(!on_a_surface);
        }
    }
    errs.sort_by(f64::total_cmp);
    let q = |p: f64| errs.get(((errs.len() as f64 - 1.0) * p) as usize).copied();
    report.rms_m = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt();
    report.rms_xyz_m = (sq_xyz / errs.len().max(1) as f64).sqrt();
    report.median_abs_m = q(0.5).unwrap_or(0.0);
    report.p95_abs_m = q(0.95).unwrap_or(0.0);
    report
}

#[test]
fn fill_comparison_on_street_scene() {
    // Co-located sensors isolate the fill; 30 cm side by side adds the parallax comb at
    // object borders (alternate rows see different surfaces), which no 4-neighbour fill
    // can undo.
    for baseline_m in [0.0, 0.3] {
        let paper = compare(baseline_m, |f| PaperFill.fill(f).unwrap());
        let edge = compare(baseline_m, |f| EdgeAwareFill::default().fill(f).unwrap());
        let loose = EdgeAwareFill {
            relative: 0.1,
            ..EdgeAwareFill::default()
        };
        let edge_loose = compare(baseline_m, |f| loose.fill(f).unwrap());
        println!("baseline {baseline_m} m, 4 frames of 64 x 1024:");
        for (name, r) in [
            ("paper", &paper),
            ("edge_aware", &edge),
            ("edge_aware relative 0.1", &edge_loose),
        ] {
            println!(
                "  {name:>23}: holes {} filled {} | range rms {:.3} m, median {:.3} m, p95 {:.3} m \
                 | xyz rms {:.3} m | wrong {} floating {} into_nothing {} | rejected {}",
                r.holes,
                r.filled,
                r.rms_m,
                r.median_abs_m,
                r.p95_abs_m,
                r.rms_xyz_m,
                r.wrong,
                r.floating,
                r.into_nothing,
                r.stats.rejected,
            );
        }
        assert_eq!(paper.stats.candidates, edge.stats.candidates);
        assert_eq!(paper.holes, edge.holes);
        assert!(paper.floating > 100, "the scene must have edges: {paper:?}");
        assert!(edge.floating * 20 < paper.floating, "{edge:?} vs {paper:?}");
        assert!(edge.wrong < paper.wrong, "{edge:?} vs {paper:?}");
        assert!(edge.rms_m < paper.rms_m, "{edge:?} vs {paper:?}");
        assert!(edge.into_nothing * 5 < paper.into_nothing, "{edge:?}");
        // Most holes are on smooth surfaces and still get filled.
        assert!(edge.filled * 10 > paper.filled * 7, "{edge:?}");
        // A looser relative bound fills more of the slanted ground.
        assert!(edge_loose.filled > edge.filled, "{edge_loose:?}");
        assert!(edge_loose.floating * 20 < paper.floating, "{edge_loose:?}");
    }
}

#[test]
fn synthetic_scene_geometry() {
    // The street scene itself: the near wall ahead at 6 m, ground below, sky above.
    let scene = Scene::street();
    let o = Point3::new(0.0, 0.0, 1.9);
    assert!((scene.cast(&o, &Vector3::x()).unwrap() - 6.0).abs() < 1e-9);
    assert!((scene.cast(&o, &-Vector3::z()).unwrap() - 1.9).abs() < 1e-9);
    assert_eq!(scene.cast(&o, &Vector3::z()), None);
    let back = scene.cast(&o, &-Vector3::x()).unwrap();
    assert!((back - 30.0).abs() < 1e-9, "{back}");
}
