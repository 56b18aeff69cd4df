//! The real Tele-15 capture (PTP, data type 2 + IMU) against the reference decoder: every
//! datagram's header, stamp, sums, tags, first/last point and the listed points exactly; the
//! interval estimator on its real stamps; parse -> emit reproduces every datagram.

mod common;

use twinfuse_livox::{
    ClockKind, DataPacket, Decoded, DeviceType, IntervalSource, PointBuffer, PointDecoder,
    RawReturn, TimeSyncStatus, emit_imu, emit_points,
};

#[test]
fn every_datagram_matches_the_reference_decode() {
    let (Some(pcap), Some(exp)) = (
        common::shared(common::TELE15_PCAP),
        common::shared(common::TELE15_EXPECTED),
    ) else {
        return;
    };
    let datagrams = common::udp_datagrams(&pcap);
    let expected = common::expected(&exp);
    assert_eq!(datagrams.len(), 600);
    assert_eq!(expected.len(), 600);
    let mut dec = PointDecoder::new(DeviceType::Tele15, IntervalSource::Nominal);
    let mut points = PointBuffer::with_capacity(60_000);
    let (mut imu, mut pts) = (0, 0);
    for (i, (d, e)) in datagrams.iter().zip(&expected).enumerate() {
        assert_eq!(common::u64_of(e, "frame"), i as u64);
        let decoded = dec.decode(&d.payload, &mut points).unwrap();
        match decoded {
            Decoded::Imu { time, .. } => {
                assert_eq!(d.src_port, 60003);
                assert_eq!(time.clock, ClockKind::Ptp);
                imu += 1;
            }
            Decoded::Points(p) => {
                assert_eq!(d.src_port, 60001);
                assert_eq!(p.header.status.time_sync(), TimeSyncStatus::Ptp);
                pts += 1;
            }
        }
        common::check_data(e, &d.payload, &decoded, &points, &format!("datagram {i}"));
    }
    assert_eq!((pts, imu), (556, 44));
    let s = dec.stats();
    assert_eq!(s.returns, 53_376);
    assert_eq!(s.empty_returns, 32);
    assert_eq!(s.by_data_type[2], 556);
    assert_eq!(s.by_data_type[6], 44);
    assert_eq!(s.by_timestamp_type[1], 600);
    assert_eq!(s.errors.total(), 0);
    assert_eq!(points.len(), 53_376);
}

#[test]
fn estimated_interval_is_the_measured_step() {
    let Some(pcap) = common::shared(common::TELE15_PCAP) else {
        return;
    };
    let mut dec = PointDecoder::new(DeviceType::Tele15, IntervalSource::Estimated);
    let mut points = PointBuffer::new();
    let mut estimated = 0;
    let mut last = None;
    for d in common::udp_datagrams(&pcap) {
        points.clear();
        if let Decoded::Points(p) = dec.decode(&d.payload, &mut points).unwrap() {
            estimated += usize::from(p.interval_estimated);
            last = Some(p.interval_ps);
        }
    }
    let ps = last.unwrap();
    println!("Tele-15 estimated sample interval: {ps} ps (nominal 4 167 000)");
    // README: packets 397 920 - 400 800 ns apart, median 399 340 -> about 4 160 ns/sample.
    assert!((4_150_000..4_166_000).contains(&ps), "{ps}");
    assert_eq!(estimated, 556 - 7, "nominal only until 8 packets are seen");
}

#[test]
fn parse_then_emit_reproduces_every_datagram() {
    let Some(pcap) = common::shared(common::TELE15_PCAP) else {
        return;
    };
    let mut out = vec![0u8; 1500];
    for (i, d) in common::udp_datagrams(&pcap).iter().enumerate() {
        let pkt = DataPacket::new_checked(&d.payload[..]).unwrap();
        let header = pkt.header();
        let n = if header.data_type.is_imu() {
            emit_imu(&header, &pkt.imu().unwrap(), &mut out).unwrap()
        } else {
            let returns: Vec<RawReturn> = pkt.raw_returns().unwrap().map(|r| r.ret).collect();
            emit_points(&header, &returns, &mut out).unwrap()
        };
        assert_eq!(&out[..n], &d.payload[..], "datagram {i}");
    }
}
