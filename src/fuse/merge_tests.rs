//! Tests of the organized merge on hand-made scans: row order, column shift (sign pinned),
//! channels and vehicle transform, missing sensors, buffer reuse, errors.

use super::*;
use crate::fuse::synthetic::{blank_scan, pixel_ray, set_return};
use nalgebra::{Translation3, UnitQuaternion};

const W: usize = 8;
const P: i64 = 50_000_000;

fn iso(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

fn sensor(id: SensorId, alt: &[f32], pose: Isometry3<f64>) -> MergeSensor {
    MergeSensor::new(id, W, alt.to_vec(), pose)
}

/// Every pixel a return at 10 m along its ray; signal encodes (sensor, row, col).
fn full_scan(cfg: &MergeSensor, t_ns: i64) -> Scan {
    let stamp = Stamp::new(Timestamp::from_ns(t_ns), 100, ClockSource::Ptp);
    let mut s = blank_scan(cfg.sensor, 7, stamp, W, cfg.beam_altitude_deg.clone(), P);
    for row in 0..s.height {
        for col in 0..W {
            set_return(&mut s, row, col, 10.0, pixel_ray(cfg, row, col).unwrap());
            s.signal[row * W + col] = cfg.sensor * 1000 + (row * 100 + col) as u16;
        }
    }
    s
}

fn set_of(scans: Vec<Option<Scan>>) -> SyncedSet {
    let present = || scans.iter().flatten().map(|s| s.stamp.t);
    let (lo, hi) = (present().min().unwrap(), present().max().unwrap());
    SyncedSet {
        seq: 42,
        pair_error_ns: hi.diff_ns(lo),
        reference: lo,
        scans,
    }
}

#[test]
fn identical_sensors_interleave_rows() {
    let alt = [10.0, 0.0, -10.0];
    let m = OrganizedMerger::new(vec![
        sensor(0, &alt, iso(0.0, 0.5, 2.0, 0.0, 0.0, 0.0)),
        sensor(1, &alt, iso(0.0, -0.5, 2.0, 0.0, 0.0, 0.3)),
    ])
    .unwrap();
    assert_eq!(
        m.row_map(),
        &[(0, 0), (1, 0), (0, 1), (1, 1), (0, 2), (1, 2)]
    );
    assert_eq!((m.height(), m.width()), (6, W));
}

#[test]
fn rows_follow_vehicle_elevation_after_pitch() {
    // Sensor 1 pitched nose-down by 5 deg: its beams drop by 5 deg at the forward
    // direction (a positive rotation about +y turns +x towards -z).
    let m = OrganizedMerger::new(vec![
        sensor(0, &[10.0, 0.0, -10.0], iso(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
        sensor(
            1,
            &[7.0, -3.0],
            iso(0.0, 0.0, 0.0, 0.0, 5f64.to_radians(), 0.0),
        ),
    ])
    .unwrap();
    let e = m.sensors()[1].vehicle_elevation_deg(0).unwrap();
    assert!((e - 2.0).abs() < 1e-9, "{e}");
    // Vehicle elevations: 10, 2, 0, -8, -10.
    assert_eq!(m.row_map(), &[(0, 0), (1, 0), (0, 1), (1, 1), (0, 2)]);
}

#[test]
fn positive_yaw_shifts_columns_down_pixel_by_pixel() {
    // Yawed +90 deg (facing vehicle +y, left): its forward column W/2 must land in
    // output column W/4, where the vehicle-frame azimuth is +90 deg.
    let cfg = [
        sensor(0, &[0.0], iso(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
        sensor(
            1,
            &[-1.0],
            iso(0.0, 0.0, 0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2),
        ),
    ];
    let m = OrganizedMerger::new(cfg.to_vec()).unwrap();
    assert_eq!(m.column_shift(0), Some(0));
    assert_eq!(m.column_shift(1), Some(W / 4));
    let set = set_of(vec![
        Some(full_scan(&cfg[0], 0)),
        Some(full_scan(&cfg[1], 0)),
    ]);
    let mut out = m.new_frame();
    m.merge_into(&set, &mut out).unwrap();
    for c in 0..W {
        assert_eq!(out.signal[c], c as f32);
        assert_eq!(out.signal[W + c], (1000 + (c + W / 4) % W) as f32);
    }
    assert_eq!(out.signal[W + W / 4], (1000 + W / 2) as f32);
    // Every output pixel points where its column says, in the vehicle frame.
    for r in 0..2 {
        for c in 0..W {
            let i = r * W + c;
            let az = f64::from(out.y[i]).atan2(f64::from(out.x[i]));
            let want = TAU * (1.0 - c as f64 / W as f64) + std::f64::consts::PI;
            let d = (az - want).rem_euclid(TAU);
            assert!(d.min(TAU - d) < 1e-5, "row {r} col {c}: {az} vs {want}");
        }
    }
}

#[test]
fn channels_frame_times_and_vehicle_transform() {
    let cfg = [
        sensor(3, &[0.0], iso(1.0, 2.0, 3.0, 0.0, 0.0, 0.0)),
        sensor(
            5,
            &[-1.0],
            iso(0.0, 0.0, 1.0, 0.0, 0.0, std::f64::consts::PI),
        ),
    ];
    let m = OrganizedMerger::new(cfg.to_vec()).unwrap();
    let mut a = full_scan(&cfg[0], 1_000_000);
    let b = full_scan(&cfg[1], 1_004_000);
    crate::fuse::synthetic::clear_return(&mut a, 0, 2);
    let set = set_of(vec![Some(a.clone()), Some(b.clone())]);
    let mut out = m.new_frame();
    m.merge_into(&set, &mut out).unwrap();
    assert_eq!(out.seq, 42);
    assert_eq!(out.stamp, a.stamp);
    assert_eq!(out.verdict.pair_error_ns, 4_000);
    assert!(out.verdict.is_complete());
    assert_eq!(out.inputs[1].sensor, 5);
    assert_eq!(out.inputs[1].frame_id, Some(7));
    for c in 0..W {
        let i = c;
        if c == 2 {
            assert_eq!(out.mask[i], mask::EMPTY);
            assert!(out.x[i].is_nan() && out.range_m[i].is_nan() && out.signal[i].is_nan());
            assert_eq!(out.t_rel_ns[i], 0);
        } else {
            assert_eq!(out.mask[i], mask::MEASURED);
            assert!((out.x[i] - (a.x[c] + 1.0)).abs() < 1e-5);
            assert!((out.y[i] - (a.y[c] + 2.0)).abs() < 1e-5);
            assert!((out.z[i] - (a.z[c] + 3.0)).abs() < 1e-5);
            assert_eq!(out.range_m[i], 10.0);
            assert_eq!(out.reflectivity[i], f32::from(a.reflectivity[c]));
            assert_eq!(out.near_ir[i], f32::from(a.near_ir[c]));
            assert_eq!(out.t_rel_ns[i], a.t_rel_ns[c]);
        }
        assert_eq!(out.source[i], 0);
        // Sensor b (yaw 180 deg, shift W/2), 4 us later than the reference.
        let j = W + c;
        let src = (c + W / 2) % W;
        assert_eq!(out.source[j], 1);
        assert!((out.x[j] + b.x[src]).abs() < 1e-5);
        assert!((out.y[j] + b.y[src]).abs() < 1e-5);
        assert!((out.z[j] - (b.z[src] + 1.0)).abs() < 1e-5);
        assert_eq!(out.t_rel_ns[j], b.t_rel_ns[src] + 4_000);
    }
}

#[test]
fn missing_sensor_rows_are_empty_and_listed() {
    let alt = [1.0, -1.0];
    let cfg = [
        sensor(0, &alt, Isometry3::identity()),
        sensor(9, &alt, Isometry3::identity()),
    ];
    let m = OrganizedMerger::new(cfg.to_vec()).unwrap();
    let mut out = m.new_frame();
    let full = set_of(vec![
        Some(full_scan(&cfg[0], 0)),
        Some(full_scan(&cfg[1], 0)),
    ]);
    m.merge_into(&full, &mut out).unwrap();
    let part = set_of(vec![Some(full_scan(&cfg[0], 0)), None]);
    m.merge_into(&part, &mut out).unwrap();
    assert_eq!(out.verdict.missing_sensors, vec![9]);
    assert_eq!(out.inputs[1].frame_id, None);
    assert_eq!(out.inputs[1].stamp, None);
    for (r, &(index, _)) in m.row_map().iter().enumerate() {
        for i in r * W..(r + 1) * W {
            if index == 1 {
                assert_eq!((out.mask[i], out.source[i]), (mask::EMPTY, NO_SOURCE));
                assert!(out.x[i].is_nan() && out.range_m[i].is_nan());
            } else {
                assert_eq!((out.mask[i], out.source[i]), (mask::MEASURED, 0));
            }
        }
    }
}

#[test]
fn merging_again_reuses_buffers() {
    let cfg = [sensor(0, &[0.0, 1.0], Isometry3::identity())];
    let m = OrganizedMerger::new(cfg.to_vec()).unwrap();
    let set = set_of(vec![Some(full_scan(&cfg[0], 0))]);
    let mut out = m.new_frame();
    m.merge_into(&set, &mut out).unwrap();
    let ptrs = (out.x.as_ptr(), out.mask.as_ptr(), out.inputs.as_ptr());
    m.merge_into(&set, &mut out).unwrap();
    assert_eq!(
        ptrs,
        (out.x.as_ptr(), out.mask.as_ptr(), out.inputs.as_ptr())
    );
}

#[test]
fn bad_configuration_and_inputs_are_errors() {
    let a = sensor(0, &[0.0], Isometry3::identity());
    let mut b = sensor(1, &[0.0], Isometry3::identity());
    b.width = W * 2;
    assert_eq!(
        OrganizedMerger::new(vec![a.clone(), b]).unwrap_err(),
        MergeError::WidthMismatch {
            index: 1,
            width: 2 * W,
            expected: W
        }
    );
    assert_eq!(
        OrganizedMerger::new(vec![]).unwrap_err(),
        MergeError::NoSensors
    );
    let mut nan = a.clone();
    nan.beam_altitude_deg[0] = f32::NAN;
    assert!(matches!(
        OrganizedMerger::new(vec![nan]),
        Err(MergeError::BadAltitude { index: 0, row: 0 })
    ));

    let m = OrganizedMerger::new(vec![a.clone()]).unwrap();
    let mut out = m.new_frame();
    let good = full_scan(&a, 0);
    let two = set_of(vec![Some(good.clone()), Some(good.clone())]);
    assert_eq!(
        m.merge_into(&two, &mut out),
        Err(MergeError::SetSize {
            got: 2,
            expected: 1
        })
    );
    let mut short = good.clone();
    short.near_ir.pop();
    assert_eq!(
        m.merge_into(&set_of(vec![Some(short)]), &mut out),
        Err(MergeError::ScanShape {
            index: 0,
            field: "near_ir",
            len: W - 1,
            expected: W
        })
    );
    let mut other = good.clone();
    other.sensor = 4;
    assert!(matches!(
        m.merge_into(&set_of(vec![Some(other)]), &mut out),
        Err(MergeError::SensorMismatch { got: 4, .. })
    ));
    let mut empty = set_of(vec![Some(good)]);
    empty.scans[0] = None;
    assert_eq!(m.merge_into(&empty, &mut out), Err(MergeError::EmptySet));
}

#[test]
fn azimuth_offset_from_metadata() {
    // OS1-32-G rows 0 and 8: shifts 0 and 24, beam azimuths -4.22 and 4.27 deg.
    let d = destagger_azimuth_offset_deg(&[0, 24], &[-4.22, 4.27], 1024).unwrap();
    assert!((d - (4.22 + 360.0 * 24.0 / 1024.0 - 4.27) / 2.0).abs() < 1e-5);
    assert_eq!(destagger_azimuth_offset_deg(&[0], &[], 1024), None);
}
