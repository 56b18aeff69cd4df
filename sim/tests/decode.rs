//! Packets decode with the real driver (FrameAssembler + XyzLut) back to what was cast:
//! noise-free ranges to the millimetre, points on the surfaces that were hit.

mod common;

use common::*;
use nalgebra::{Point3, Vector3};
use twinfuse_ouster::XyzLut;
use twinfuse_sim::Simulation;

#[test]
fn noiseless_frames_decode_to_the_cast_ranges_and_surfaces() {
    let sim = Simulation::new(noiseless_demo(), 0.16).unwrap();
    let packets = collect(&sim);
    let truth = sim.truth();
    for sensor in 0..2 {
        let os = sim.ouster(sensor).unwrap();
        let lut = XyzLut::new(&info(&sim, sensor));
        let (frames, asm) = decode(&sim, &packets, sensor);
        assert_eq!(
            asm.stats().crc_errors + asm.stats().size_errors + asm.stats().id_mismatch,
            0
        );
        let complete: Vec<_> = frames.iter().filter(|f| f.is_complete()).collect();
        assert!(
            complete.len() >= 2,
            "sensor {sensor}: {} complete frames",
            complete.len()
        );
        let mut checked = 0usize;
        let mut misses = 0usize;
        for f in complete {
            let ft = truth.sensors[sensor]
                .frames
                .iter()
                .find(|t| t.frame_id == f.frame_id)
                .unwrap();
            let (w, h) = (f.width, f.height);
            let mut x = vec![0f32; w * h];
            let mut y = vec![0f32; w * h];
            let mut z = vec![0f32; w * h];
            lut.compute(&f.range_mm, &mut x, &mut y, &mut z);
            for col in 0..w {
                let t = os.column_true_time(ft.revolution, col as u16);
                assert_eq!(
                    f.column_timestamp[col],
                    os.sensor_timestamp_ns(t, sim.world())
                );
                let world_t_sensor =
                    sim.world().trajectory.pose(t).isometry() * os.vehicle_t_sensor();
                for row in 0..h {
                    let i = row * w + col;
                    let rt = sim.ray_truth(sensor, row, col as u16, t).unwrap();
                    let r = f.range_mm[i];
                    match rt.range_m {
                        None => {
                            assert_eq!(r, 0, "row {row} col {col}: no truth return but {r} mm");
                            misses += 1;
                        }
                        Some(tr) => {
                            assert!(
                                (f64::from(r) - tr * 1000.0).abs() <= 0.5 + 1e-6,
                                "row {row} col {col}: {r} mm vs {tr} m"
                            );
                            let hit = rt.hit.unwrap();
                            assert_eq!(f.reflectivity[i], u16::from(hit.reflectivity));
                            // Decoded point (f32 LUT) in the world at the column's time lies on
                            // the hit object's surface, within mm quantisation + f32 rounding.
                            let p_s =
                                Point3::new(f64::from(x[i]), f64::from(y[i]), f64::from(z[i]));
                            let p_w: Vector3<f64> = (world_t_sensor * p_s).coords;
                            let d = sim
                                .world()
                                .scene
                                .surface_distance(hit.object_id, &p_w, t)
                                .unwrap();
                            assert!(
                                d < 2e-3,
                                "row {row} col {col}: {d} m off object {}",
                                hit.object_id
                            );
                            // And it matches the truth point in the vehicle frame.
                            let p_v = os.vehicle_t_sensor() * p_s;
                            assert!((p_v.coords - rt.point_vehicle.unwrap()).norm() < 2e-3);
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(
            checked > 40_000,
            "sensor {sensor}: {checked} returns checked, {misses} sky"
        );
        assert!(misses > 1000, "some beams see the sky: {misses}");
    }
}

#[test]
fn noisy_ranges_scatter_with_the_configured_sigma_and_dropouts() {
    let mut cfg = noiseless_demo();
    let o = ouster_mut(&mut cfg, 0);
    o.returns.range_sigma_m = 0.02;
    o.returns.dropout_probability = 0.05;
    let sim = Simulation::new(cfg, 0.11).unwrap();
    let packets = collect(&sim);
    let truth = sim.truth();
    let os = sim.ouster(0).unwrap();
    let (frames, _) = decode(&sim, &packets, 0);
    let (mut n, mut sum, mut sum2, mut dropped) = (0f64, 0f64, 0f64, 0f64);
    for f in frames.iter().filter(|f| f.is_complete()) {
        let ft = truth.sensors[0]
            .frames
            .iter()
            .find(|t| t.frame_id == f.frame_id)
            .unwrap();
        for col in 0..f.width {
            let t = os.column_true_time(ft.revolution, col as u16);
            for row in 0..f.height {
                let Some(tr) = sim.ray_truth(0, row, col as u16, t).unwrap().range_m else {
                    continue;
                };
                let r = f.range_mm[row * f.width + col];
                if r == 0 {
                    dropped += 1.0;
                    continue;
                }
                let e = f64::from(r) * 1e-3 - tr;
                n += 1.0;
                sum += e;
                sum2 += e * e;
            }
        }
    }
    let mean = sum / n;
    let sd = (sum2 / n - mean * mean).sqrt();
    let rate = dropped / (n + dropped);
    assert!(mean.abs() < 0.001, "bias {mean}");
    assert!((sd - 0.02).abs() < 0.001, "sigma {sd}");
    assert!((rate - 0.05).abs() < 0.005, "dropout rate {rate}");
}

#[test]
fn legacy_profile_and_other_modes_decode() {
    for (mode, profile) in [
        ("512x10", "LEGACY"),
        ("2048x10", "RNG19_RFL8_SIG16_NIR16"),
        ("1024x10", "LEGACY"),
    ] {
        let mut cfg = noiseless_demo();
        cfg.sensors.truncate(1);
        let o = ouster_mut(&mut cfg, 0);
        o.lidar_mode = mode.into();
        o.profile = profile.into();
        let sim = Simulation::new(cfg, 0.25).unwrap();
        let packets = collect(&sim);
        let truth = sim.truth();
        let (frames, asm) = decode(&sim, &packets, 0);
        let st = asm.stats();
        assert_eq!(
            st.crc_errors + st.size_errors + st.type_errors + st.column_errors + st.id_mismatch,
            0,
            "{mode} {profile}: {st:?}"
        );
        let f = frames
            .iter()
            .find(|f| f.is_complete())
            .unwrap_or_else(|| panic!("{mode} {profile}: no complete frame"));
        let ft = truth.sensors[0]
            .frames
            .iter()
            .find(|t| t.frame_id == f.frame_id)
            .unwrap();
        let os = sim.ouster(0).unwrap();
        assert_eq!(
            f.width,
            mode.split('x').next().unwrap().parse::<usize>().unwrap()
        );
        for col in (0..f.width).step_by(7) {
            let t = os.column_true_time(ft.revolution, col as u16);
            for row in 0..f.height {
                let tr = sim
                    .ray_truth(0, row, col as u16, t)
                    .unwrap()
                    .range_m
                    .map_or(0.0, |r| r * 1000.0);
                let r = f64::from(f.range_mm[row * f.width + col]);
                assert!(
                    (r - tr).abs() <= 0.5 + 1e-6,
                    "{mode} {profile} row {row} col {col}: {r} vs {tr}"
                );
            }
        }
    }
}
