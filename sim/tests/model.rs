//! Sensor model and configuration: exact trajectory, OS1-32 beam tables that interleave,
//! stagger consistent with azimuths, metadata and config round trips, config errors,
//! motion during the sweep, moving objects in the data.

mod common;

use common::*;
use twinfuse_ouster::SensorInfo;
use twinfuse_sim::clock::{ClockModel, Motor};
use twinfuse_sim::scene::ObjectClass;
use twinfuse_sim::trajectory::Trajectory;
use twinfuse_sim::{SimConfig, SimError, Simulation};

#[test]
fn trajectory_is_exact_and_continuous() {
    let tr = Trajectory::street_demo();
    let p = tr.pose(4.0);
    assert_eq!((p.x, p.y, p.yaw_rad), (20.0, 0.95, 0.0));
    // After the S: heading back to 0 and shifted left by 2 (1 - cos(0.08)) / 0.004.
    let p = tr.pose(12.0);
    assert!(p.yaw_rad.abs() < 1e-12);
    let shift = 2.0 * (1.0 - 0.08f64.cos()) / 0.004;
    assert!((p.y - 0.95 - shift).abs() < 1e-9, "{}", p.y);
    assert!((p.x - 20.0 - 2.0 * 0.08f64.sin() / 0.004).abs() < 1e-9);
    // Mid-arc: heading = curvature * arc length.
    assert!((tr.pose(6.0).yaw_rad - 0.004 * 10.0).abs() < 1e-12);
    // Speed 5 m/s everywhere (finite differences), continuous at segment joins.
    for t in [0.5, 3.999, 4.0, 7.9, 8.0, 11.99, 12.0, 15.0, -1.0] {
        let (a, b) = (tr.pose(t - 1e-6), tr.pose(t + 1e-6));
        let v = (b.x - a.x).hypot(b.y - a.y) / 2e-6;
        assert!((v - 5.0).abs() < 1e-5, "t {t}: {v}");
    }
}

#[test]
fn two_units_interleave_and_shifts_follow_azimuths() {
    let sim = Simulation::new(SimConfig::dual_os1_32_demo(), 0.1).unwrap();
    let (l, r) = (info(&sim, 0), info(&sim, 1));
    assert_eq!(l.beam_altitude_angles.len(), 32);
    let top = l.beam_altitude_angles[0];
    let bottom = l.beam_altitude_angles[31];
    assert!(
        (20.9..21.1).contains(&top) && (-22.1..-21.9).contains(&bottom),
        "{top} {bottom}"
    );
    // Merged by altitude, rows alternate left, right, left, ...
    let mut all: Vec<(f64, usize)> = l
        .beam_altitude_angles
        .iter()
        .map(|a| (*a, 0))
        .chain(r.beam_altitude_angles.iter().map(|a| (*a, 1)))
        .collect();
    all.sort_by(|a, b| b.0.total_cmp(&a.0));
    assert!(
        all.iter().enumerate().all(|(i, (_, s))| *s == i % 2),
        "{all:?}"
    );
    for info in [&l, &r] {
        for (az, shift) in info
            .beam_azimuth_angles
            .iter()
            .zip(&info.format.pixel_shift_by_row)
        {
            // Firmware-style: round(az * W / 360) of the nominal azimuth; scatter < 0.5 column.
            assert!(
                (az * 1024.0 / 360.0 - f64::from(*shift)).abs() < 0.5,
                "{az} {shift}"
            );
            assert!([12, 4, -4, -12].contains(shift));
        }
        assert_eq!(info.lidar_mode.to_string(), "1024x20");
        assert_eq!(
            info.format.udp_profile_lidar.as_str(),
            "RNG19_RFL8_SIG16_NIR16"
        );
    }
    // Units differ by calibration scatter (seeded by serial) but keep the OS1 pattern.
    assert_ne!(l.beam_azimuth_angles, r.beam_azimuth_angles);
}

#[test]
fn metadata_round_trips_through_the_driver() {
    let sim = Simulation::new(SimConfig::dual_os1_32_demo(), 0.1).unwrap();
    for i in 0..2 {
        let os = sim.ouster(i).unwrap();
        let parsed = SensorInfo::from_json(&os.info().to_json()).unwrap();
        assert_eq!(&parsed, os.info());
        assert_eq!(
            parsed.timestamp_mode.as_str(),
            ["TIME_FROM_PTP_1588", "TIME_FROM_INTERNAL_OSC"][i]
        );
        assert_eq!(parsed.prod_sn, os.config().prod_sn);
        assert_eq!(parsed.udp_dest, "10.5.0.1");
    }
}

#[test]
fn config_serde_round_trip_and_errors_name_the_key() {
    let cfg = SimConfig::dual_os1_32_demo();
    let text = serde_json::to_string_pretty(&cfg).unwrap();
    assert!(text.contains("\"kind\": \"ouster\"") && text.contains("TIME_FROM_PTP_1588"));
    let back: SimConfig = serde_json::from_str(&text).unwrap();
    assert_eq!(back.sensors, cfg.sensors);
    let mut bad = cfg.clone();
    ouster_mut(&mut bad, 1).profile = "RNG99".into();
    match Simulation::new(bad, 1.0) {
        Err(SimError::Config { key, .. }) => assert_eq!(key, "sensors.os1_right.profile"),
        other => panic!("{:?}", other.err()),
    }
    let mut bad = cfg.clone();
    ouster_mut(&mut bad, 0).lidar_mode = "4096x5".into();
    assert!(
        matches!(Simulation::new(bad, 1.0), Err(SimError::Config { key, .. }) if key == "sensors.os1_left.lidar_mode")
    );
    assert!(Simulation::new(cfg, -1.0).is_err());
}

#[test]
fn clock_and_motor_arithmetic() {
    let c = ClockModel::internal_osc(10.0, 100.0);
    assert_eq!(c.reading_ns(0.0, 0), 10_000_000_000);
    assert_eq!(c.reading_ns(1.0, 0), 11_000_100_000);
    assert!((c.true_time_s(11_000_100_000.0, 0) - 1.0).abs() < 1e-12);
    // 10 ns timer granularity.
    assert_eq!(c.reading_ns(1.234_567_891e-6, 0) % 10, 0);
    let p = ClockModel::ptp(-500, 0.0);
    assert_eq!(
        p.reading_ns(2.0, 1_000_000_000_000),
        1_002_000_000_000 - 500
    );
    let m = Motor {
        fps: 20.0,
        phase_deg: 90.0,
        rate: 1.0,
    };
    assert!((m.time_of(1, 0.0) - 0.0375).abs() < 1e-15);
    assert!((m.revolutions_at(m.time_of(3, 0.5)) - 3.5).abs() < 1e-12);
}

#[test]
fn vehicle_motion_during_a_sweep_is_in_the_rays() {
    let sim = Simulation::new(noiseless_demo(), 1.0).unwrap();
    // The same pixel 10 ms apart sees the ground 5 cm further along: the vehicle moves.
    let a = sim.ray_truth(0, 31, 256, 0.50).unwrap();
    let b = sim.ray_truth(0, 31, 256, 0.51).unwrap();
    assert_eq!(a.origin_vehicle, b.origin_vehicle);
    let pa = sim.world().trajectory.pose(0.50).isometry()
        * nalgebra::Point3::from(a.point_vehicle.unwrap());
    let pb = sim.world().trajectory.pose(0.51).isometry()
        * nalgebra::Point3::from(b.point_vehicle.unwrap());
    assert!(
        ((pb - pa).norm() - 0.05).abs() < 1e-3,
        "{}",
        (pb - pa).norm()
    );
    assert!(sim.ray_truth(0, 32, 0, 0.5).is_none() && sim.ray_truth(0, 0, 1024, 0.5).is_none());
}

#[test]
fn moving_objects_show_up_in_the_returns() {
    let sim = Simulation::new(noiseless_demo(), 10.0).unwrap();
    let os = sim.ouster(0).unwrap();
    let scene = &sim.world().scene;
    let mut seen = std::collections::HashSet::new();
    // Sample one revolution per second: pedestrians and the oncoming car get hit.
    for rev in (0..200).step_by(20) {
        for col in (0..1024).step_by(2) {
            let t = os.column_true_time(rev, col);
            for row in 0..32 {
                let Some(h) = sim.ray_truth(0, row, col, t).unwrap().hit else {
                    continue;
                };
                if let Some(c @ (ObjectClass::Pedestrian | ObjectClass::Car)) =
                    scene.class_of(h.object_id)
                {
                    seen.insert(c);
                }
            }
        }
    }
    assert!(
        seen.contains(&ObjectClass::Pedestrian) && seen.contains(&ObjectClass::Car),
        "{seen:?}"
    );
}
