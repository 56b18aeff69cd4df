//! Bad input: corrupted CRCs, truncation at every length, unknown data types and versions,
//! and random mutations of real packets give counted, named errors, never a panic, and never
//! touch points already decoded. Inputs are built with the crate's emit side (always run)
//! and taken from the real capture (when the shared data is there).

mod common;

use twinfuse_livox::{
    DataHeader, DataType, DeviceType, FrameError, IntervalSource, Message, PacketError,
    PointBuffer, PointDecoder, RawReturn, Request, StatusCode, TimestampType, emit_points,
};

fn type2_packet() -> Vec<u8> {
    let header = DataHeader::single_lidar(
        StatusCode(0),
        TimestampType::Ptp,
        DataType::ExtendedCartesian,
        1_000_000u64.to_le_bytes(),
    );
    let returns: Vec<RawReturn> = (0..96)
        .map(|i| RawReturn::Cartesian {
            x_mm: 1000 + i,
            y_mm: -i,
            z_mm: 2 * i,
            reflectivity: i as u8,
            tag: 0x10,
        })
        .collect();
    let mut out = vec![0u8; 1362];
    let n = emit_points(&header, &returns, &mut out).unwrap();
    out.truncate(n);
    out
}

#[test]
fn truncated_data_packets_are_counted_and_keep_earlier_points() {
    let good = type2_packet();
    let mut dec = PointDecoder::new(DeviceType::Avia, IntervalSource::Nominal);
    let mut points = PointBuffer::new();
    dec.decode(&good, &mut points).unwrap();
    let before = points.clone();
    for n in 0..good.len() {
        if n >= 32 && (n - 18) % 14 == 0 {
            // Whole samples: the SDK's count-from-length rule decodes them, counted as short.
            let mut other = PointBuffer::new();
            dec.decode(&good[..n], &mut other).unwrap();
            assert_eq!(other.len(), (n - 18) / 14);
            continue;
        }
        let err = dec.decode(&good[..n], &mut points).unwrap_err();
        match n {
            0..=17 => assert_eq!(err, PacketError::Truncated { actual: n }),
            18..=31 => assert!(matches!(err, PacketError::SampleCount { samples: 0, .. })),
            _ => assert_eq!(
                err,
                PacketError::PartialSample {
                    data_type: 2,
                    offset: 18 + (n - 18) / 14 * 14,
                    actual: n,
                    sample_size: 14
                }
            ),
        }
        assert_eq!(points, before, "length {n}");
    }
    let e = dec.stats().errors;
    assert_eq!(e.truncated, 18);
    assert_eq!(e.sample_count, 14);
    assert_eq!(e.total(), 1362 - 95);
    assert_eq!(dec.stats().packets, 1 + 95);
    assert_eq!(dec.stats().short_packets, 95);
}

#[test]
fn unknown_data_type_version_and_utc_are_named() {
    let mut dec = PointDecoder::new(DeviceType::Avia, IntervalSource::Nominal);
    let mut points = PointBuffer::new();
    let mut p = type2_packet();
    p[9] = 9;
    assert_eq!(
        dec.decode(&p, &mut points),
        Err(PacketError::UnknownDataType { found: 9 })
    );
    assert_eq!(PacketError::UnknownDataType { found: 9 }.offset(), 9);
    let mut p = type2_packet();
    p[0] = 6;
    assert_eq!(
        dec.decode(&p, &mut points),
        Err(PacketError::Version { found: 6 })
    );
    let mut p = type2_packet();
    p[8] = 3;
    p[10..18].copy_from_slice(&[24, 2, 30, 0, 0, 0, 0, 0]);
    assert!(matches!(
        dec.decode(&p, &mut points),
        Err(PacketError::UtcTimestamp { .. })
    ));
    // Reserved timestamp type 2: decoded, counted as unknown.
    let mut p = type2_packet();
    p[8] = 2;
    dec.decode(&p, &mut points).unwrap();
    let s = dec.stats();
    assert_eq!(
        (
            s.errors.unknown_data_type,
            s.errors.version,
            s.errors.utc_timestamp
        ),
        (1, 1, 1)
    );
    assert_eq!(s.unknown_timestamp_type, 1);
    assert_eq!(points.len(), 96);
}

#[test]
fn corrupted_control_frames_name_the_crc() {
    let mut buf = [0u8; 64];
    let n = Message::Request(Request::Heartbeat)
        .emit(7, &mut buf)
        .unwrap();
    let frame = &buf[..n];
    let mut bad = frame.to_vec();
    bad[5] ^= 1;
    assert!(matches!(
        Message::parse_bytes(&bad),
        Err(FrameError::HeaderCrc { .. })
    ));
    let mut bad = frame.to_vec();
    bad[10] ^= 0x80;
    let err = Message::parse_bytes(&bad).unwrap_err();
    assert!(
        matches!(err, FrameError::FrameCrc { offset: 11, .. }),
        "{err:?}"
    );
    assert_eq!(err.offset(), 11);
    for len in 0..n {
        assert!(Message::parse_bytes(&frame[..len]).is_err());
    }
}

/// Deterministic xorshift so the test needs no RNG crate and always tries the same inputs.
fn xorshift(state: &mut u64) -> u64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    *state
}

/// Random byte flips and truncations of real (or, without shared data, emitted) packets and
/// frames: decode never panics, and a success appends exactly samples x echoes points.
#[test]
fn mutated_packets_never_panic() {
    let mut seeds = vec![type2_packet()];
    if let Some(pcap) = common::shared(common::TELE15_PCAP) {
        seeds.extend(
            common::udp_datagrams(&pcap)
                .into_iter()
                .take(20)
                .map(|d| d.payload),
        );
    }
    if let Some(pcap) = common::shared(common::SYNTH_PCAP) {
        seeds.extend(common::udp_datagrams(&pcap).into_iter().map(|d| d.payload));
    }
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let mut dec = PointDecoder::new(DeviceType::Horizon, IntervalSource::Estimated);
    let mut points = PointBuffer::new();
    let (mut ok, mut failed) = (0u64, 0u64);
    for round in 0..20_000 {
        let seed = &seeds[round % seeds.len()];
        let mut p = seed.clone();
        for _ in 0..1 + xorshift(&mut rng) % 4 {
            let i = (xorshift(&mut rng) as usize) % p.len();
            p[i] = xorshift(&mut rng) as u8;
        }
        if xorshift(&mut rng).is_multiple_of(4) {
            p.truncate((xorshift(&mut rng) as usize) % (p.len() + 1));
        }
        let _ = Message::parse_bytes(&p);
        let before = points.len();
        match dec.decode(&p, &mut points) {
            Ok(twinfuse_livox::Decoded::Points(pk)) => {
                let echoes = pk.header.data_type.layout().unwrap().echoes;
                assert_eq!(pk.returns, pk.samples * echoes);
                assert_eq!(points.len(), before + pk.returns);
                ok += 1;
            }
            Ok(_) => ok += 1,
            Err(_) => {
                assert_eq!(points.len(), before);
                failed += 1;
            }
        }
        if points.len() > 100_000 {
            points.clear();
        }
    }
    assert_eq!(dec.stats().errors.total(), failed);
    assert_eq!(dec.stats().packets, ok);
    assert!(failed > 0 && ok > 0);
}
