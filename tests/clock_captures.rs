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

/// The real Tele-15 capture: every packet's PTP stamp (the site grandmaster distributes UTC)
/// against the capture host's receive time. The shared README measures the LiDAR stamp
/// 0.59-1.31 ms before the capture time; the daemon's clock model must see the same: PTP
/// mapped directly, each stamp that much before its receive time, and the receive-time
/// monitor's lower envelope at the smallest delay, with no step or suspect episode.
#[test]
fn livox_ptp_stamps_sit_just_before_the_capture_times() {
    use twinfuse::config::LivoxModel;
    use twinfuse::ingest::capture::CaptureReader;
    use twinfuse::pipeline::livox_clock::LivoxClock;
    use twinfuse::time::{ClockFlags, ClockSource};
    use twinfuse_livox::{ClockKind, Decoded, IntervalSource, PointBuffer, PointDecoder};

    let Some(pcap) = shared_data("livox/tele15_ptp_type2_imu_first600.pcap") else {
        return;
    };
    let mut reader = CaptureReader::open(&pcap).unwrap();
    let mut decoder = PointDecoder::new(LivoxModel::Tele15.device_type(), IntervalSource::Nominal);
    let mut points = PointBuffer::with_capacity(128);
    let mut clock = LivoxClock::new(true, 100_000_000);
    let mut lags_ns = Vec::new();
    while let Some(d) = reader.next_datagram() {
        let d = d.unwrap();
        points.clear();
        let Decoded::Points(p) = decoder.decode(&d.payload, &mut points).unwrap() else {
            continue;
        };
        assert_eq!(p.time.clock, ClockKind::Ptp);
        clock.observe(p.time.clock, p.time.ns, d.host_rx);
        let stamp = clock.map(p.time, d.host_rx).unwrap();
        assert_eq!(stamp.source, ClockSource::Ptp);
        assert_eq!(stamp.flags, ClockFlags::empty(), "packet {}", lags_ns.len());
        lags_ns.push(d.host_rx.diff_ns(stamp.t));
    }
    assert_eq!(lags_ns.len(), 556);
    let (min, max) = (
        *lags_ns.iter().min().unwrap(),
        *lags_ns.iter().max().unwrap(),
    );
    eprintln!("Tele-15: receive - PTP stamp {min}..{max} ns over 556 packets");
    assert!((585_000..600_000).contains(&min), "{min}");
    assert!((1_300_000..1_320_000).contains(&max), "{max}");
    let m = clock.section();
    assert_eq!(m.source, "PTP (grandmaster on UTC)");
    assert!(m.offset_ns.is_none(), "PTP maps directly");
    assert_eq!((m.steps, m.suspects, m.sync_losses), (0, 0, 0));
    // The monitor pairs raw UTC-based stamps with TAI receive times: 37 s + the floor delay.
    let floor = m.host_offset_ns.unwrap() - 37e9;
    assert!(
        (500_000.0..=min as f64 + 1_000.0).contains(&floor),
        "{floor}"
    );
    assert!(m.host_skew_ppm.unwrap().abs() < 200.0, "{m:?}");
}
