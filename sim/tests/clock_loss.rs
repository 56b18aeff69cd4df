//! Sensor clocks (offset, drift, mode) as seen in the column timestamps, motor phase and
//! frame_id wrap, and packet loss producing exactly the configured missing packets.

mod common;

use common::*;
use twinfuse_sim::Simulation;
use twinfuse_sim::clock::{ClockMode, ClockModel};
use twinfuse_sim::sensor::TAI_MINUS_UTC_NS;

/// Least-squares line through (x, y).
fn fit(xs: &[f64], ys: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let sxy: f64 = xs.iter().zip(ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let slope = sxy / sxx;
    (slope, my - slope * mx)
}

#[test]
fn column_timestamps_follow_each_sensors_offset_drift_and_mode() {
    let mut cfg = noiseless_demo();
    // Exaggerated drift so it stands out over 2 s: +150 ppm and -90 ppm.
    ouster_mut(&mut cfg, 0).clock = ClockModel::ptp(25_000, 150.0);
    ouster_mut(&mut cfg, 1).clock = ClockModel::internal_osc(3577.25, -90.0);
    let sim = Simulation::new(cfg.clone(), 2.0).unwrap();
    let truth = sim.truth();
    for (s, (base, ppm)) in [
        (cfg.start_tai_ns + 25_000, 150.0),
        (3_577_250_000_000, -90.0),
    ]
    .into_iter()
    .enumerate()
    {
        let frames = &truth.sensors[s].frames;
        let xs: Vec<f64> = frames.iter().map(|f| f.true_start_s).collect();
        // Subtract in integers: epoch-scale ns do not fit an f64 mantissa.
        let ys: Vec<f64> = frames
            .iter()
            .map(|f| (f.sensor_start_ns as i64 - base) as f64)
            .collect();
        let (slope, icpt) = fit(&xs, &ys);
        let drift = (slope / 1e9 - 1.0) * 1e6;
        assert!((drift - ppm).abs() < 0.01, "sensor {s}: drift {drift} ppm");
        assert!(icpt.abs() < 20.0, "sensor {s}: offset error {icpt} ns");
        // The motor runs on the sensor's oscillator: exactly 1/fps of sensor time per frame.
        for w in frames.windows(2) {
            let d = w[1].sensor_start_ns as i64 - w[0].sensor_start_ns as i64;
            assert!(
                (d - 50_000_000).abs() <= 10,
                "sensor {s}: frame period {d} ns"
            );
        }
    }
    // PTP timestamps are TAI: about 37 s ahead of the host's UTC receive time.
    let packets = collect(&sim);
    let (frames, _) = decode(&sim, &packets, 0);
    let first = packets.iter().find(|p| p.sensor == 0).unwrap();
    let f = frames
        .iter()
        .find(|f| f.frame_id == first.frame_id)
        .unwrap();
    let col0 = f.column_timestamp[usize::from(first.first_measurement_id)] as i64;
    let lead = col0 - first.host_time_ns;
    assert!(
        (lead - TAI_MINUS_UTC_NS).abs() < 2_000_000,
        "PTP lead over host UTC {lead} ns"
    );
    // Internal oscillator: seconds since boot.
    let (frames, _) = decode(&sim, &packets, 1);
    let ts = frames[0]
        .column_timestamp
        .iter()
        .copied()
        .find(|t| *t > 0)
        .unwrap();
    assert!((3577.0e9..3578.0e9).contains(&(ts as f64)), "{ts}");
    assert_eq!(truth.sensors[1].clock.mode, ClockMode::InternalOsc);
}

#[test]
fn motor_phase_sets_the_first_column_and_frame_ids_wrap() {
    let cfg = noiseless_demo();
    let sim = Simulation::new(cfg, 0.5).unwrap();
    let packets = collect(&sim);
    // Right unit: phase 137 deg -> first full packet starts at column ceil(137/360*1024/16)*16.
    let first = packets.iter().find(|p| p.sensor == 1).unwrap();
    let expected = ((137.0 / 360.0 * 1024.0 / 16.0) as u16 + 1) * 16;
    assert_eq!(first.first_measurement_id, expected);
    assert_eq!(first.frame_id, 65530);
    let first_left = packets.iter().find(|p| p.sensor == 0).unwrap();
    assert_eq!(
        (first_left.first_measurement_id, first_left.frame_id),
        (0, 1200)
    );
    let (frames, asm) = decode(&sim, &packets, 1);
    let ids: Vec<u32> = frames.iter().map(|f| f.frame_id).collect();
    assert_eq!(
        ids,
        vec![65530, 65531, 65532, 65533, 65534, 65535, 0, 1, 2, 3, 4]
    );
    assert_eq!(asm.stats().frame_id_wraps, 1);
    // Packets are merged in host arrival order.
    assert!(
        packets
            .windows(2)
            .all(|w| w[0].host_time_ns <= w[1].host_time_ns)
    );
}

#[test]
fn listed_packets_are_missing_from_the_decoded_frames() {
    let mut cfg = noiseless_demo();
    cfg.sensors.truncate(1);
    ouster_mut(&mut cfg, 0).loss.drop = vec![3, 64, 65, 130];
    let sim = Simulation::new(cfg, 0.2).unwrap();
    let truth = sim.truth();
    let dropped: Vec<u64> = truth.sensors[0]
        .dropped_packets
        .iter()
        .map(|d| d.sequence)
        .collect();
    assert_eq!(dropped, vec![3, 64, 65, 130]);
    let packets = collect(&sim);
    assert_eq!(packets.len() as u64, truth.sensors[0].packets_sent);
    assert_eq!(packets.len(), 4 * 64 - 4);
    let (frames, asm) = decode(&sim, &packets, 0);
    assert_eq!(asm.stats().missing_packets, 4);
    for d in &truth.sensors[0].dropped_packets {
        let f = frames.iter().find(|f| f.frame_id == d.frame_id).unwrap();
        let c = usize::from(d.first_measurement_id);
        assert!((c..c + 16).all(|c| !f.column_valid[c] && f.column_timestamp[c] == 0));
        assert!(
            f.column_valid[(c + 16) % 1024] || d.sequence == 64,
            "only the listed packet is gone"
        );
    }
    let per_frame: Vec<u32> = truth.sensors[0]
        .frames
        .iter()
        .map(|f| f.packets_sent)
        .collect();
    assert_eq!(per_frame, vec![63, 62, 63, 64]);
}

#[test]
fn random_packet_loss_matches_its_probability_and_the_truth() {
    let mut cfg = noiseless_demo();
    ouster_mut(&mut cfg, 1).loss.probability = 0.1;
    let sim = Simulation::new(cfg, 1.0).unwrap();
    let truth = sim.truth();
    let packets = collect(&sim);
    let sent = packets.iter().filter(|p| p.sensor == 1).count() as u64;
    let lost = truth.sensors[1].dropped_packets.len() as u64;
    assert_eq!(sent, truth.sensors[1].packets_sent);
    let total = sent + lost;
    assert!(total > 1200, "{total}");
    let rate = lost as f64 / total as f64;
    assert!((rate - 0.1).abs() < 0.03, "loss rate {rate}");
    assert!(truth.sensors[0].dropped_packets.is_empty());
    let (_, asm) = decode(&sim, &packets, 1);
    // Frames cut by the run's start/end are incomplete too; count only inner frames.
    let inner_missing: u64 = truth.sensors[1].frames[1..truth.sensors[1].frames.len() - 1]
        .iter()
        .map(|f| u64::from(f.packets_expected - f.packets_sent))
        .sum();
    assert!(asm.stats().missing_packets >= inner_missing);
}
