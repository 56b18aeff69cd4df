//! The clock models on simulated streams with known truth: a sensor clock with offset,
//! skew, symmetric timestamp jitter and one-sided queueing delay, packets at 640/s (an
//! Ouster 1024x10 stream). Accuracy and stated uncertainty, steps of every kind, a lost PTP
//! master, and a stream across the 2016-12-31 leap second.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use twinfuse::time::{
    ClockFlags, ClockSource, HostClock, LeapTable, SensorClock, SensorTimebase, Stamp, Timestamp,
};

const PERIOD_NS: i64 = 1_562_500; // 640 packets/s
const S: i64 = 1_000_000_000;
/// Constant path latency: indistinguishable from offset, so the models map to the host
/// time a packet without queueing would have arrived (true time + this).
const LATENCY_NS: i64 = 20_000;
const HOST_EPOCH_NS: i64 = 1_700_000_037 * S;

#[derive(Clone, Copy, Debug)]
enum Queueing {
    /// Uniform 0..1 ms.
    Uniform,
    /// Mostly short, a long tail up to 1 ms (u^4).
    Heavy,
    /// Exponential, mean 300 us, capped at 5 ms.
    Exponential,
    /// Uniform 0..1 ms, plus a 20 ms burst of +8 ms every 3 s.
    Bursty,
}

struct Stream {
    rng: StdRng,
    skew: f64,
    sensor0: i64,
    jitter_ns: f64,
    queueing: Queueing,
}

impl Stream {
    fn new(seed: u64, skew: f64, queueing: Queueing) -> Self {
        Self {
            rng: StdRng::seed_from_u64(seed),
            skew,
            sensor0: 3_577 * S + seed as i64 * 7_919,
            jitter_ns: 3_000.0,
            queueing,
        }
    }

    /// Packet `k`: (sensor time, host receive time, true host time of the sample + latency).
    fn packet(&mut self, k: i64) -> (i64, i64, i64) {
        let true_host = HOST_EPOCH_NS + k * PERIOD_NS;
        let sensor = self.sensor0 + k * PERIOD_NS + (self.skew * (k * PERIOD_NS) as f64) as i64;
        let u: f64 = self.rng.random();
        let queue = match self.queueing {
            Queueing::Uniform => u * 1e6,
            Queueing::Heavy => u.powi(4) * 1e6,
            Queueing::Exponential => (-(1.0 - u).ln() * 300e3).min(5e6),
            Queueing::Bursty => {
                let in_burst = (k * PERIOD_NS) % (3 * S) < 20_000_000;
                u * 1e6 + if in_burst { 8e6 } else { 0.0 }
            }
        };
        // Symmetric timestamp noise (interrupt moderation, clock reads).
        let jitter = (self.rng.random::<f64>() - 0.5) * 2.0 * self.jitter_ns;
        let target = true_host + LATENCY_NS;
        (sensor, target + (queue + jitter) as i64, target)
    }
}

fn free_running() -> SensorClock {
    // Host sigma 0 so the stamps' sigma is the fit's own and can be checked against truth.
    SensorClock::new(SensorTimebase::FreeRunning, HostClock::configured(0))
}

fn feed(clock: &mut SensorClock, sensor: i64, host: i64) -> Stamp {
    clock.observe(sensor as u64, Timestamp::from_ns(host));
    clock.map(sensor as u64).expect("mapped after a pair")
}

/// Per scenario: share of stamps whose true error is within 3 sigma, and the worst error
/// after 10 s.
#[test]
fn estimator_accuracy_and_honest_sigma_on_simulated_streams() {
    let scenarios = [
        (1, 40e-6, Queueing::Uniform),
        (2, -90e-6, Queueing::Uniform),
        (3, 90e-6, Queueing::Heavy),
        (4, -15e-6, Queueing::Exponential),
        (5, 5e-6, Queueing::Bursty),
        (6, 0.0, Queueing::Heavy),
        (7, 60e-6, Queueing::Exponential),
        (8, -40e-6, Queueing::Bursty),
    ];
    for (seed, skew, q) in scenarios {
        let mut stream = Stream::new(seed, skew, q);
        let mut clock = free_running();
        let (mut inside, mut total, mut worst_after_10s) = (0u64, 0u64, 0i64);
        for k in 0..640 * 30 {
            let (sensor, host, target) = stream.packet(k);
            let st = feed(&mut clock, sensor, host);
            let err = st.t.ns() - target;
            total += 1;
            inside += u64::from(err.abs() <= 3 * st.sigma_ns);
            if k >= 640 * 10 {
                worst_after_10s = worst_after_10s.max(err.abs());
                assert!(!st.flags.contains(ClockFlags::CONVERGING), "{seed}: {k}");
            }
            assert!(
                !st.flags.intersects(ClockFlags::STEP),
                "seed {seed} {q:?}: false step at packet {k}"
            );
        }
        let share = inside as f64 / total as f64;
        let fit = clock.mapping_fit().unwrap();
        println!(
            "seed {seed} skew {:+.0} ppm {q:?}: within 3 sigma {:.3} %, worst after 10 s {:.1} us, skew fit {:+.2} ppm, sigma {:.1} us",
            skew * 1e6,
            share * 100.0,
            worst_after_10s as f64 * 1e-3,
            fit.skew * 1e6,
            fit.sigma_ns * 1e-3
        );
        assert!(
            share >= 0.99,
            "seed {seed} {q:?}: only {share} within 3 sigma"
        );
        assert!(
            worst_after_10s < 50_000,
            "seed {seed} {q:?}: worst error {worst_after_10s} ns after 10 s"
        );
        assert!(
            (fit.skew + skew).abs() < 3e-6,
            "seed {seed}: skew {}",
            fit.skew
        );
        assert_eq!(clock.faults().steps, 0);
    }
}

/// The figure on its own: 10 s of packets at 640/s with 1 ms queueing jitter.
#[test]
fn error_under_50_us_after_10_s() {
    let mut stream = Stream::new(11, 35e-6, Queueing::Uniform);
    let mut clock = free_running();
    let mut last = (0, 0);
    for k in 0..640 * 10 {
        let (sensor, host, target) = stream.packet(k);
        let st = feed(&mut clock, sensor, host);
        last = (st.t.ns(), target);
    }
    let err = last.0 - last.1;
    assert!(err.abs() < 50_000, "error {err} ns after 10 s");
}

/// Checks that every jump of the mapped times against physical time is flagged.
fn assert_no_silent_jump(prev: &mut Option<(i64, i64)>, st: &Stamp, target: i64, k: i64) {
    if let Some((pt, ptarget)) = *prev {
        let jump = (st.t.ns() - pt) - (target - ptarget);
        if jump.abs() > 1_000_000 {
            assert!(
                st.flags
                    .intersects(ClockFlags::STEP | ClockFlags::SUSPECT | ClockFlags::CONVERGING),
                "packet {k}: output jumped {jump} ns unflagged ({:?})",
                st.flags
            );
        }
    }
    *prev = Some((st.t.ns(), target));
}

#[derive(Clone, Copy, Debug)]
enum Fault {
    SensorForward,
    SensorBackward,
    HostStepForward,
    HostStepBack,
    Reboot,
}

#[test]
fn steps_are_detected_flagged_and_reconverge() {
    for fault in [
        Fault::SensorForward,
        Fault::SensorBackward,
        Fault::HostStepForward,
        Fault::HostStepBack,
        Fault::Reboot,
    ] {
        let mut stream = Stream::new(21, 30e-6, Queueing::Uniform);
        let mut clock = free_running();
        let at = 640 * 15;
        let mut prev = None;
        let mut flagged_near_step = 0;
        let mut worst_late = 0i64;
        for k in 0..640 * 40 {
            let (mut sensor, mut host, mut target) = stream.packet(k);
            let physical = target;
            if k >= at {
                match fault {
                    Fault::SensorForward => sensor += 50_000_000,
                    Fault::SensorBackward => sensor -= 50_000_000,
                    Fault::Reboot => sensor = sensor - stream.sensor0 - 15 * S + 2 * S,
                    Fault::HostStepForward => {
                        host += 100_000_000;
                        target += 100_000_000;
                    }
                    Fault::HostStepBack => {
                        host -= 100_000_000;
                        target -= 100_000_000;
                    }
                }
            }
            let st = feed(&mut clock, sensor, host);
            if k < at {
                assert!(
                    st.flags.is_empty() || k < 640 * 3,
                    "{fault:?}: {k} {:?}",
                    st.flags
                );
            } else if k < at + 640 * 2 {
                flagged_near_step +=
                    u64::from(st.flags.intersects(ClockFlags::STEP | ClockFlags::SUSPECT));
            }
            if k >= at + 640 * 12 {
                worst_late = worst_late.max((st.t.ns() - target).abs());
            }
            // Physical time never jumps: any jump of the output must be flagged (a host
            // step's is, when it is confirmed; after that the model follows the host).
            assert_no_silent_jump(&mut prev, &st, physical, k);
        }
        assert_eq!(clock.faults().steps, 1, "{fault:?}");
        assert!(
            flagged_near_step > 0,
            "{fault:?}: nothing flagged around the step"
        );
        assert!(
            worst_late < 50_000,
            "{fault:?}: {worst_late} ns 12 s after the step"
        );
    }
}

fn ptp_clock() -> SensorClock {
    let synced = HostClock {
        sync: twinfuse::time::HostSync::Ntp,
        sigma_ns: 1_000_000,
        kernel_tai_offset_s: Some(37),
        basis: "test".into(),
    };
    SensorClock::new(SensorTimebase::Ptp { utc: false }, synced)
}

/// PTP stamps map directly; a step of the PTP time (re-convergence) is flagged; when the
/// master is lost the sensor drifts on its oscillator, which the monitor sees against the
/// synchronised host, and stamps go through the host clock flagged `sync_lost`.
#[test]
fn ptp_step_and_lost_master() {
    let mut rng = StdRng::seed_from_u64(3);
    let mut clock = ptp_clock();
    let tai0 = HOST_EPOCH_NS;
    let (step_at, lost_at) = (640 * 20, 640 * 40);
    let mut ptp_offset = 0i64;
    let (mut step_flagged, mut lost_flagged_at) = (false, None);
    for k in 0..640 * 80 {
        let true_t = tai0 + k * PERIOD_NS;
        if k == step_at {
            ptp_offset += 5_000_000;
        }
        if k >= lost_at {
            // Holdover on a 60 ppm oscillator.
            ptp_offset += (60e-6 * PERIOD_NS as f64) as i64;
        }
        let sensor = true_t + ptp_offset;
        let host = true_t + LATENCY_NS + (rng.random::<f64>() * 1e6) as i64;
        clock.observe(sensor as u64, Timestamp::from_ns(host));
        let st = clock.map(sensor as u64).unwrap();
        if k < step_at {
            assert_eq!(st.source, ClockSource::Ptp);
            assert_eq!(st.t.ns(), sensor);
            assert!(st.flags.is_empty(), "{k}: {:?}", st.flags);
        }
        if (step_at..step_at + 640 * 2).contains(&k) && st.flags.contains(ClockFlags::STEP) {
            step_flagged = true;
        }
        if k >= lost_at && lost_flagged_at.is_none() && st.flags.contains(ClockFlags::SYNC_LOST) {
            lost_flagged_at = Some(k);
            assert_eq!(st.source, ClockSource::FreeRunning);
        }
    }
    assert!(step_flagged, "PTP step not flagged");
    let lost = lost_flagged_at.expect("lost master never flagged");
    println!(
        "lost master flagged {:.1} s after it happened",
        (lost - lost_at) as f64 / 640.0
    );
    assert!(lost - lost_at < 640 * 30);
    assert!(clock.describe().contains("lost its master"));
}

/// A PTP (TAI) stream across 2016-12-31T23:59:60: the stamps stay evenly spaced on TAI and
/// read as 23:59:59 -> 23:59:60 -> 00:00:00 in UTC. The host's POSIX receive times repeat
/// 23:59:59 (kernel leap insertion): to the monitor that is a host step, detected and
/// flagged, twice (into and out of the repeated second), never a silent jump.
#[test]
fn leap_second_crossing_2016() {
    let leap = LeapTable::builtin();
    let start = leap
        .tai_from_utc(&"2016-12-31T23:59:50Z".parse().unwrap())
        .unwrap();
    let mut ptp = ptp_clock();
    let mut free = free_running();
    let mut rng = StdRng::seed_from_u64(9);
    let mut seconds_60 = 0;
    let mut prev_free = None;
    let mut prev_t = None;
    for k in 0..640 * 20 {
        let tai = start.ns() + k * PERIOD_NS;
        // POSIX CLOCK_REALTIME as the kernel runs it through an inserted second.
        let posix = leap.unix_ns_from_tai(Timestamp::from_ns(tai));
        let host_posix = posix + LATENCY_NS + (rng.random::<f64>() * 1e6) as i64;
        let host = Timestamp::from_unix_utc_ns(host_posix);
        ptp.observe(tai as u64, host);
        let st = ptp.map(tai as u64).unwrap();
        assert_eq!(st.t.ns(), tai);
        if let Some(p) = prev_t {
            assert_eq!(st.t.ns() - p, PERIOD_NS);
        }
        prev_t = Some(st.t.ns());
        let u = leap.utc_from_tai(st.t);
        seconds_60 += usize::from(u.second == 60);
        // A free-running counter against the same host clock.
        let counter = 900 * S + k * PERIOD_NS;
        let sf = feed(&mut free, counter, host.ns());
        assert_no_silent_jump(&mut prev_free, &sf, tai + LATENCY_NS, k);
    }
    assert_eq!(seconds_60, 640);
    let utc = leap.utc_from_tai(Timestamp::from_ns(start.ns() + 10 * S + S / 2));
    assert_eq!(utc.to_string(), "2016-12-31T23:59:60.500000000Z");
    // The host clock stepped twice as seen on TAI: back 1 s into the repeated 23:59:59
    // and forward 1 s at 00:00:00.
    assert_eq!(ptp.faults().steps, 2);
    assert_eq!(free.faults().steps, 2);
}

/// The API other decoders' real-capture checks use: (sensor ns, reference ns) pairs.
#[test]
fn pair_check_on_a_stream() {
    let mut stream = Stream::new(31, 12e-6, Queueing::Heavy);
    let pairs: Vec<(i64, i64)> = (0..640 * 20)
        .map(|k| {
            let (s, h, _) = stream.packet(k);
            (s, h)
        })
        .collect();
    let c = twinfuse::time::check_pairs(&pairs).unwrap();
    assert_eq!(c.steps, 0);
    assert!((c.skew_ppm - -12.0).abs() < 1.0, "{}", c.skew_ppm);
}

/// A fused frame reports each input's stamp whole: time, sigma, source and fault flags.
#[test]
fn fused_frames_carry_their_inputs_stamps() {
    use twinfuse::fuse::merge::OrganizedMerger;
    use twinfuse::fuse::sync::SyncedSet;
    use twinfuse::fuse::synthetic::{Scene, dual_os1_32};
    let sensors = dual_os1_32(0.3);
    let stamps = [
        Stamp::new(Timestamp::from_ns(HOST_EPOCH_NS), 50_000, ClockSource::Ptp),
        Stamp::new(
            Timestamp::from_ns(HOST_EPOCH_NS + 2_000_000),
            1_200_000,
            ClockSource::FreeRunning,
        )
        .with_flags(ClockFlags::CONVERGING | ClockFlags::HOST_UNSYNC),
    ];
    let scene = Scene::street();
    let scans = sensors
        .iter()
        .zip(stamps)
        .map(|(s, st)| Some(scene.render(s, 1, st, 50_000_000, None)))
        .collect();
    let set = SyncedSet {
        seq: 1,
        pair_error_ns: 2_000_000,
        reference: stamps[0].t,
        scans,
    };
    let merger = OrganizedMerger::new(sensors.to_vec()).unwrap();
    let mut out = merger.new_frame();
    merger.merge_into(&set, &mut out).unwrap();
    let got: Vec<Option<Stamp>> = out.inputs.iter().map(|i| i.stamp).collect();
    assert_eq!(got, stamps.map(Some));
}
