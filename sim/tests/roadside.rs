//! The roadside scenario checked against known answers by reading its files back with the
//! drivers: georeferenced fixed pose, lever arm, GNSS and AHRS values within their noise,
//! mobile stamps offset by exactly the clock offset, frame truth as the daemon cuts
//! frames, who sees the vehicle, determinism and generation time.

mod roadside_decode;

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::{Point3, UnitQuaternion, Vector3};
use roadside_decode::{garden, open_roof, read_livox, scenario};
use twinfuse_livox::DeviceType;
use twinfuse_sim::livox::{Fov, POINT_INTERVAL_NS, ScanPattern};
use twinfuse_sim::roadside::site::{Site, iso_of};
use twinfuse_sim::roadside::vehicle::Probe;
use twinfuse_sim::roadside::*;
use twinfuse_sim::scene::{BoxShape, ObjectClass, Ray, Scene};

const TAI_MINUS_UTC_NS: i64 = 37_000_000_000;

fn read_truth(dir: &std::path::Path) -> Vec<ProbeFrameTruth> {
    std::fs::read_to_string(dir.join(TRUTH_FILE))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The vehicle body at true time `t_s`, from the same model the generator drives.
fn vehicle_box(probe: &Probe, t_s: f64, size: [f64; 3]) -> BoxShape {
    let v = probe.vehicle_pose(t_s);
    let (_, _, yaw) = v.rotation.euler_angles();
    BoxShape {
        center: [v.translation.x, v.translation.y],
        half: [size[0] / 2.0, size[1] / 2.0],
        yaw_rad: yaw,
        z: [0.0, size[2]],
    }
}

#[test]
fn the_fixed_scanners_survey_pose_round_trips_to_its_world_pose() {
    let (_, f) = garden();
    let site = Site::new().unwrap();
    let fx = &f.fixed;
    let back = site
        .pose_from_survey(&fx.position, fx.heading_deg, fx.pitch_deg, fx.roll_deg)
        .unwrap();
    let world = iso_of(&fx.pose_world);
    assert!((back.translation.vector - world.translation.vector).norm() < 1e-6);
    assert!(back.rotation.angle_to(&world.rotation) < 1e-9);
    // Facing the garden's centre from the south-west corner: heading about 45 deg (the
    // meridian convergence 13 m from the origin is microradians), 20 deg down, 4 m up.
    assert!((fx.heading_deg - 45.0).abs() < 0.01, "{}", fx.heading_deg);
    assert!((fx.pitch_deg - 20.0).abs() < 1e-9 && fx.roll_deg.abs() < 1e-9);
    let up = site.to_world(&fx.position).unwrap().z;
    assert!((up - 4.0).abs() < 1e-6);
    assert!((fx.position.h_m - f.world_origin.h_m - 4.0).abs() < 1e-3);
    assert_eq!(f.jprcs_zone, 9);
}

#[test]
fn the_antenna_is_29_cm_from_the_lidar() {
    let (_, f) = garden();
    let a = Vector3::from(f.probe.antenna_in_vehicle_m);
    let l = Vector3::from(f.probe.lidar_to_vehicle.position_m);
    assert!(((a - l).norm() - 0.29).abs() < 1e-12, "{}", (a - l).norm());
}

#[test]
fn ubx_epochs_decode_to_the_true_antenna_positions_within_rtk_noise() {
    let (dir, f) = garden();
    let bytes = std::fs::read(dir.join(&f.probe.gnss_log)).unwrap();
    let probe = Probe::new(f.duration_s);
    let site = Site::new().unwrap();
    let mut dec = twinfuse_ubx::GnssDecoder::new();
    dec.push(&bytes);
    dec.finish();
    let (mut n, mut sum_h2, mut sum_v2) = (0, 0.0, 0.0);
    while let Some(out) = dec.next() {
        let twinfuse_ubx::Output::Ubx(m) = out else {
            panic!("{out:?}")
        };
        let twinfuse_ubx::Message::NavHpPosLlh(h) = m.message else {
            continue;
        };
        let gps = m.epoch.unwrap();
        // TAI = GPS + 19 s; the daemon's TAI count is Unix-like from the GPS epoch.
        let tai = 315_964_800_000_000_000 + gps.tai_ns();
        let t_s = (tai - f.start_tai_ns) as f64 * 1e-9;
        assert_eq!((tai - f.start_tai_ns) % GNSS_PERIOD_NS, 0);
        let got = site
            .to_world(&GeodeticDeg {
                lat_deg: h.lat_deg(),
                lon_deg: h.lon_deg(),
                h_m: h.height_ellipsoid_m(),
            })
            .unwrap();
        let d = got - probe.antenna_world(t_s);
        assert!(
            d.xy().norm() < 6.0 * H_SIGMA_M && d.z.abs() < 5.0 * V_SIGMA_M,
            "{d}"
        );
        sum_h2 += d.xy().norm_squared();
        sum_v2 += d.z * d.z;
        n += 1;
    }
    let s = dec.stats();
    let d = s.demux;
    assert_eq!(
        (
            d.checksum_errors(),
            d.length_errors(),
            d.garbage_bytes,
            d.truncated_bytes
        ),
        (0, 0, 0, 0)
    );
    assert_eq!((s.decode_errors, s.unknown_codes), (0, 0));
    assert_eq!(n, 30);
    assert_eq!(s.ubx.get(&(0x01, 0x07)), Some(&30));
    assert_eq!(s.ubx.get(&(0x01, 0x61)), Some(&30));
    // RMS near the stated sigmas (per horizontal axis 1 cm, vertical 2 cm).
    let rms_h = (sum_h2 / (2.0 * n as f64)).sqrt();
    let rms_v = (sum_v2 / n as f64).sqrt();
    assert!(
        rms_h > 0.5 * H_SIGMA_M && rms_h < 1.6 * H_SIGMA_M,
        "{rms_h}"
    );
    assert!(
        rms_v > 0.5 * V_SIGMA_M && rms_v < 1.6 * V_SIGMA_M,
        "{rms_v}"
    );
}

#[test]
fn mt_quaternions_are_the_true_attitude_within_the_stated_noise() {
    let (dir, f) = garden();
    let bytes = std::fs::read(dir.join(&f.probe.ahrs_log)).unwrap();
    let probe = Probe::new(f.duration_s);
    let mut dec = twinfuse_xsens::Decoder::new();
    let mut errs = Vec::new();
    let mut counters = Vec::new();
    let mut handle = |o: twinfuse_xsens::Output<'_>| {
        let twinfuse_xsens::Output::Data { sample, .. } = o else {
            panic!("not MTData2")
        };
        let utc = sample.utc_time.unwrap();
        let tai = utc.unix_nanos().unwrap() + TAI_MINUS_UTC_NS;
        let t_s = (tai - f.start_tai_ns) as f64 * 1e-9;
        let [w, x, y, z] = sample.quaternion.unwrap().values;
        let got = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let truth = probe.vehicle_pose(t_s).rotation;
        let (r, p, yaw) = (truth.inverse() * got).euler_angles();
        errs.push([r, p, yaw].map(f64::to_degrees));
        counters.push(sample.packet_counter.unwrap());
        assert!(sample.acceleration.is_some() && sample.rate_of_turn.is_some());
        assert!(sample.sample_time_fine.is_some());
    };
    dec.push(&bytes, 0, &mut handle);
    dec.finish(0, &mut handle);
    assert_eq!(errs.len(), 300);
    assert!(counters.windows(2).all(|w| w[1] == w[0].wrapping_add(1)));
    for (axis, sigma) in ATTITUDE_SIGMA_DEG.iter().enumerate() {
        let e: Vec<f64> = errs.iter().map(|e| e[axis]).collect();
        let max = e.iter().fold(0f64, |m, v| m.max(v.abs()));
        let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
        assert!(max < 5.0 * sigma, "axis {axis}: max {max} deg");
        // Noise is really there: the white part alone is 0.6 sigma.
        assert!(rms > 0.3 * sigma, "axis {axis}: rms {rms} deg");
    }
}

#[test]
fn mobile_stamps_and_capture_times_are_offset_by_exactly_the_clock_offset() {
    let (dir, f) = garden();
    let offset = f.probe.clock_offset_ns;
    assert_eq!(offset, -63_250_117);
    for (capture, device, off, ip) in [
        (&f.probe.lidar, DeviceType::Horizon, offset, "192.168.1.155"),
        (&f.fixed.lidar, DeviceType::Avia, 0, "192.168.1.154"),
    ] {
        let (packets, errors) = read_livox(&dir.join(&capture.capture), device);
        assert_eq!(errors, 0);
        assert_eq!(packets.len() as u64, 3_000_000_000 / POINT_INTERVAL_NS / 96);
        for (k, p) in packets.iter().enumerate() {
            let true_first = f.start_tai_ns + (k as u64 * 96 * POINT_INTERVAL_NS) as i64;
            assert_eq!(p.stamp_ns as i64, true_first + off, "packet {k}");
            // Captured after its last sample by the link delay, on the same (mobile) clock.
            let last_utc = true_first + off - TAI_MINUS_UTC_NS + 95 * POINT_INTERVAL_NS as i64;
            let delay = p.capture_ns - last_utc;
            assert!((150_000..2_000_000).contains(&delay), "packet {k}: {delay}");
            assert_eq!(ip_text(p.src_ip), ip);
            assert_eq!(p.dst_port, capture.host_data_port);
        }
    }
}

fn ip_text(ip: [u8; 4]) -> String {
    format!("{}.{}.{}.{}", ip[0], ip[1], ip[2], ip[3])
}

#[test]
fn truth_lines_are_the_mobile_frames_as_the_daemon_cuts_them() {
    let (dir, f) = garden();
    let (packets, _) = read_livox(&dir.join(&f.probe.lidar.capture), DeviceType::Horizon);
    let p = f.frame_period_ns;
    let mut per_frame: BTreeMap<i64, u64> = BTreeMap::new();
    for pkt in &packets {
        for (_, t) in &pkt.points {
            *per_frame.entry((*t as i64).div_euclid(p)).or_default() += 1;
        }
    }
    let truth = read_truth(dir);
    assert_eq!(truth.len(), per_frame.len());
    let probe = Probe::new(f.duration_s);
    for (line, (&index, &points)) in truth.iter().zip(&per_frame) {
        assert_eq!(line.t_stamped_tai_ns, index * p);
        assert_eq!(line.t_true_tai_ns, index * p - f.probe.clock_offset_ns);
        assert_eq!(line.static_points + line.dynamic_points, points);
        let mid = (line.t_true_tai_ns + p / 2 - f.start_tai_ns) as f64 * 1e-9;
        let lidar = iso_of(&line.lidar_world);
        assert!(
            (lidar.translation.vector - probe.lidar_pose(mid).translation.vector).norm() < 1e-9
        );
        let v = iso_of(&line.vehicle_world);
        let lidar_in_vehicle = v.inverse() * lidar;
        assert!(
            (lidar_in_vehicle.translation.vector
                - Vector3::from(f.probe.lidar_to_vehicle.position_m))
            .norm()
                < 1e-9
        );
        assert!((line.speed_mps - 1.5).abs() < 1e-12);
    }
    assert_eq!(truth.first().map(|l| l.seq), Some(0));
    // Passers-by are seen from the vehicle in the garden.
    assert!(truth.iter().map(|l| l.dynamic_points).sum::<u64>() > 0);
}

#[test]
fn the_horizon_pattern_from_its_mount_never_meets_its_own_vehicle() {
    let probe = Probe::new(1.0);
    let mut scene = Scene::new(0);
    // The floor is no obstacle to this check: rays reaching it are fine.
    let id = scene.add_moving(ObjectClass::Vehicle, 100, probe.body(1.0).unwrap());
    let pattern = ScanPattern { fov: Fov::HORIZON };
    for i in (0..240_000).step_by(3) {
        let t = (i * POINT_INTERVAL_NS) as f64 * 1e-9;
        let pose = probe.lidar_pose(t);
        let ray = Ray::new(
            (pose * Point3::origin()).coords,
            pose.rotation * pattern.direction(i),
        );
        let hit = scene.cast_in(&scene.snapshot(t), &ray, 200.0);
        assert!(
            hit.is_none_or(|h| h.object_id != id),
            "sample {i} hits the vehicle"
        );
    }
}

/// Points of a decoded capture on the vehicle's body, per frame of stamp time.
fn vehicle_points_per_frame(
    f: &ScenarioFacts,
    packets: &[roadside_decode::LivoxPacket],
    to_world: impl Fn(f64) -> nalgebra::Isometry3<f64>,
    clock_offset_ns: i64,
) -> BTreeMap<i64, u64> {
    let probe = Probe::new(f.duration_s);
    let mut on_vehicle: BTreeMap<i64, u64> = BTreeMap::new();
    for pkt in packets {
        for (xyz, t) in &pkt.points {
            let t_s = (*t as i64 - clock_offset_ns - f.start_tai_ns) as f64 * 1e-9;
            let w = to_world(t_s) * Point3::from(Vector3::from(*xyz));
            let frame = on_vehicle
                .entry((*t as i64).div_euclid(f.frame_period_ns))
                .or_default();
            // 6 cm: three sigmas of range noise.
            if vehicle_box(&probe, t_s, f.probe.vehicle_size_m).contains(&w.coords, 0.06) {
                *frame += 1;
            }
        }
    }
    on_vehicle
}

#[test]
fn the_mobile_lidar_sees_none_of_its_vehicle_and_the_fixed_one_sees_it_in_most_frames() {
    for (dir, f) in [garden(), open_roof()] {
        let probe = Probe::new(f.duration_s);
        let (mobile, _) = read_livox(&dir.join(&f.probe.lidar.capture), DeviceType::Horizon);
        let own =
            vehicle_points_per_frame(f, &mobile, |t| probe.lidar_pose(t), f.probe.clock_offset_ns);
        assert_eq!(own.values().sum::<u64>(), 0, "{}", f.name);

        let (fixed, _) = read_livox(&dir.join(&f.fixed.lidar.capture), DeviceType::Avia);
        let pose = iso_of(&f.fixed.pose_world);
        let seen = vehicle_points_per_frame(f, &fixed, |_| pose, 0);
        // "Most": three in four frames. A 100 ms slice of a non-repetitive pattern leaves
        // gaps, so a 2 x 1.6 m body 10-20 m away is missed in the odd frame.
        let frames_seeing = seen.values().filter(|&&n| n >= 10).count();
        eprintln!(
            "{}: fixed AVIA has >= 10 vehicle points in {frames_seeing} of {} frames, {} in all",
            f.name,
            seen.len(),
            seen.values().sum::<u64>()
        );
        assert!(
            frames_seeing * 4 >= seen.len() * 3,
            "{}: {frames_seeing} of {} frames",
            f.name,
            seen.len()
        );
    }
}

#[test]
fn the_open_roof_has_nothing_but_floor_parapet_and_the_vehicle() {
    let (dir, f) = open_roof();
    assert!(f.feature_poor && f.name == "roadside-feature-poor");
    let truth = read_truth(dir);
    // Without passers-by, and blind to its own body, the mobile LiDAR sees nothing moving.
    assert!(truth.iter().all(|l| l.dynamic_points == 0));
    // Every whole frame (24 000 samples) has the floor ahead, about half the field of view;
    // the rays above the horizon find nothing on an open roof.
    let whole: Vec<u64> = truth[1..truth.len() - 1]
        .iter()
        .map(|l| l.static_points)
        .collect();
    assert!(whole.iter().all(|&n| n > 8_000 && n < 18_000), "{whole:?}");
}

#[test]
fn same_options_give_byte_identical_files_and_another_seed_does_not() {
    let files = [
        FACTS_FILE,
        TRUTH_FILE,
        CONFIG_FILE,
        FIXED_CAPTURE,
        PROBE_CAPTURE,
        GNSS_LOG,
        AHRS_LOG,
    ];
    let read = |dir: &std::path::Path| files.map(|n| std::fs::read(dir.join(n)).unwrap());
    let opts = RoadsideOptions::new(3, 2.0);
    let (a, fa) = scenario("det-a", opts.clone());
    let (b, fb) = scenario("det-b", opts);
    assert_eq!(fa, fb);
    assert!(read(&a) == read(&b), "files differ");
    assert!(fa.probe.clock_offset_ns.abs() <= MAX_CLOCK_OFFSET_NS);
    let (c, fc) = scenario("det-c", RoadsideOptions::new(4, 2.0));
    assert_ne!(fa.probe.clock_offset_ns, fc.probe.clock_offset_ns);
    let (ra, rc) = (read(&a), read(&c));
    assert_ne!(ra[4], rc[4], "probe capture should depend on the seed");
}

#[test]
fn three_seconds_generate_in_reasonable_time() {
    let dir = tempfile::tempdir().unwrap();
    let start = Instant::now();
    generate(&RoadsideOptions::new(5, 3.0), dir.path()).unwrap();
    let took = start.elapsed();
    eprintln!("3 s roadside scenario generated in {took:?}");
    // About 1 s on a quiet 2-core machine (opt-level 1); room for a busy CI runner.
    assert!(took.as_secs_f64() < 20.0, "{took:?}");
}

#[test]
fn bad_options_are_refused_with_the_key_named() {
    let dir = tempfile::tempdir().unwrap();
    for s in [0.0, -1.0, f64::NAN, 1e9] {
        let e = generate(&RoadsideOptions::new(1, s), dir.path()).unwrap_err();
        assert!(e.to_string().contains("seconds"), "{e}");
    }
}
