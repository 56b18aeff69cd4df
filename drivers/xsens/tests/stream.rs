//! The receive path on real and damaged streams: chunking (down to 1 byte) gives identical
//! output; injected noise, a flipped byte, a cut-off end and broken MTData2 packets are each
//! reported once with their offset while every good message survives; every real MTData2
//! message re-emits to the same bytes; the MTi-G-700 capture's one gap is visible.

mod common;

use common::{CAPTURES, read, run};
use twinfuse_xsens::{
    DataError, FrameRepr, FramingError, MessageId, Sample, emit_mtdata2,
    xdi::{CoordinateFrame, DataId, DataType, Precision},
};

/// (offset, bytes) of every message of a clean capture.
fn frames(bytes: &[u8]) -> Vec<(usize, Vec<u8>)> {
    let mut d = twinfuse_xsens::Deframer::new();
    let mut out = Vec::new();
    let mut m = d.push(bytes);
    while let Some(ev) = m.next() {
        if let twinfuse_xsens::Event::Message { offset, frame } = ev {
            out.push((offset as usize, frame.as_bytes().to_vec()));
        }
    }
    out
}

#[test]
fn chunk_size_does_not_change_the_output() {
    for capture in CAPTURES {
        let Some(bytes) = read(capture) else { return };
        let (whole, dw) = run(&bytes, bytes.len());
        for chunk in [1, 2, 3, 7, 64, 1000] {
            let (part, dp) = run(&bytes, chunk);
            assert_eq!(part, whole, "{capture}: chunks of {chunk}");
            assert_eq!(dp.framing(), dw.framing(), "{capture}: chunks of {chunk}");
        }
    }
}

#[test]
fn noise_between_messages_is_skipped_and_reported() {
    let Some(bytes) = read("einride5.output.bin") else {
        return;
    };
    let (clean, _) = run(&bytes, 4096);
    let mut noisy = Vec::new();
    let mut noise_at = Vec::new();
    let mut shifted = Vec::new();
    for (i, (_, f)) in frames(&bytes).iter().enumerate() {
        if i % 3 == 1 {
            // Noise without a preamble, of varying length.
            noise_at.push((noisy.len() as u64, (i % 11 + 1) as u64));
            noisy.extend((0..=(i % 11)).map(|k| (k * 37 + i) as u8 % 0xF0));
        }
        shifted.push(noisy.len() as u64);
        noisy.extend_from_slice(f);
    }
    for chunk in [1, 5, 4096] {
        let (out, dec) = run(&noisy, chunk);
        let samples: Vec<&Sample> = out.data.iter().map(|(_, s)| s).collect();
        let expected: Vec<&Sample> = clean.data.iter().map(|(_, s)| s).collect();
        assert_eq!(samples, expected, "chunks of {chunk}");
        let offsets: Vec<u64> = out.data.iter().map(|(o, _)| *o).collect();
        assert_eq!(offsets, shifted);
        let skipped: Vec<(u64, u64)> = out
            .framing
            .iter()
            .map(|e| match *e {
                FramingError::Skipped { offset, len } => (offset, len),
                other => panic!("unexpected {other:?}"),
            })
            .collect();
        assert_eq!(skipped, noise_at, "chunks of {chunk}");
        assert_eq!(dec.framing().skipped_runs, noise_at.len() as u64);
    }
}

#[test]
fn false_preambles_in_noise_lose_no_message() {
    let Some(bytes) = read("einride1.output.bin") else {
        return;
    };
    let (clean, _) = run(&bytes, 4096);
    let mut noisy = Vec::new();
    for (i, (_, f)) in frames(&bytes).iter().enumerate() {
        if i % 10 == 5 {
            // A preamble and header promising 0x40 bytes, and one promising 2000 (extended).
            noisy.extend_from_slice(&[0xFA, 0xFF, 0x36, 0x40, 0x01]);
            noisy.extend_from_slice(&[0xFA, 0xFF, 0x36, 0xFF, 0x07, 0xD0]);
        }
        noisy.extend_from_slice(f);
    }
    // A false preamble whose extended length is above the maximum.
    noisy.extend_from_slice(&[0xFA, 0xFF, 0x36, 0xFF, 0x09, 0x00]);
    for chunk in [1, 13, 4096] {
        let (out, dec) = run(&noisy, chunk);
        let samples: Vec<&Sample> = out.data.iter().map(|(_, s)| s).collect();
        let expected: Vec<&Sample> = clean.data.iter().map(|(_, s)| s).collect();
        assert_eq!(samples, expected, "chunks of {chunk}");
        let st = dec.framing();
        assert!(st.checksum_errors >= 10, "{st:?}");
        assert_eq!(st.length_errors, 1, "{st:?}");
        assert_eq!(st.messages, clean.data.len() as u64);
    }
}

#[test]
fn one_bad_checksum_costs_one_message() {
    let Some(bytes) = read("einride4.output.bin") else {
        return;
    };
    let fr = frames(&bytes);
    let (victim, ref vbytes) = fr[40];
    let mut broken = bytes.clone();
    broken[victim + 10] ^= 0x01;
    for chunk in [1, 4096] {
        let (out, dec) = run(&broken, chunk);
        assert_eq!(out.data.len(), fr.len() - 1);
        assert!(out.data.iter().all(|(o, _)| *o != victim as u64));
        assert_eq!(
            out.framing,
            vec![
                FramingError::Checksum {
                    offset: victim as u64,
                    mid: MessageId::MtData2,
                    len: vbytes.len() - 5,
                },
                FramingError::Skipped {
                    offset: victim as u64,
                    len: vbytes.len() as u64,
                },
            ]
        );
        assert_eq!(dec.framing().checksum_errors, 1);
    }
}

#[test]
fn a_cut_off_end_is_a_truncation_at_the_last_preamble() {
    let Some(bytes) = read("einride3.output.bin") else {
        return;
    };
    let fr = frames(&bytes);
    let (last, ref lbytes) = fr[fr.len() - 1];
    let cut = &bytes[..last + lbytes.len() / 2];
    for chunk in [1, 4096] {
        let (out, dec) = run(cut, chunk);
        assert_eq!(out.data.len(), fr.len() - 1);
        assert_eq!(
            out.framing,
            vec![
                FramingError::Truncated {
                    offset: last as u64,
                    end: cut.len() as u64
                },
                FramingError::Skipped {
                    offset: last as u64,
                    len: (cut.len() - last) as u64
                },
            ]
        );
        assert_eq!(dec.framing().truncated, 1);
        assert_eq!(dec.framing().bytes, cut.len() as u64);
    }
}

/// A framed MTData2 payload made of raw packets.
fn mtdata2_frame(packets: &[(u16, &[u8])]) -> Vec<u8> {
    let mut payload = Vec::new();
    for (xdi, data) in packets {
        payload.extend_from_slice(&xdi.to_be_bytes());
        payload.push(data.len() as u8);
        payload.extend_from_slice(data);
    }
    let mut out = Vec::new();
    FrameRepr::new(MessageId::MtData2, &payload)
        .emit_vec(&mut out)
        .unwrap();
    out
}

#[test]
fn unknown_data_ids_are_counted_and_skipped() {
    let msg = mtdata2_frame(&[
        (0x1020, &[0x12, 0x34]),
        (0x4040, &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]), // AccelerationHR: not decoded
        (0xA010, &[0; 20]),                                 // RawAccGyrMagTemp: not decoded
        (0x1060, &[0, 0, 0x27, 0x10]),
    ]);
    let (out, dec) = run(&msg, 3);
    assert!(out.partial.is_empty() && out.framing.is_empty());
    let s = &out.data[0].1;
    assert_eq!(s.packet_counter, Some(0x1234));
    assert_eq!(s.sample_time_fine, Some(10_000));
    assert_eq!(s.unknown_packets, 2);
    assert_eq!(dec.inventory().unknown_packets, 2);
    assert_eq!(dec.inventory().data_id_count(DataId(0x4040)), 1);
}

#[test]
fn broken_packets_keep_what_came_before() {
    // Packet size runs past the payload end.
    let mut payload = vec![0x10, 0x20, 2, 0x00, 0x07, 0x20, 0x30, 12, 0, 0];
    let mut msg = Vec::new();
    FrameRepr::new(MessageId::MtData2, &payload)
        .emit_vec(&mut msg)
        .unwrap();
    let (out, dec) = run(&msg, 4096);
    assert_eq!(out.data[0].1.packet_counter, Some(7));
    assert_eq!(
        out.partial,
        vec![(
            0,
            DataError::Overrun {
                offset: 5,
                xdi: 0x2030,
                size: 12,
                left: 2
            }
        )]
    );
    assert_eq!(dec.inventory().data_errors, 1);

    // A header cut short, and a known type with the wrong size.
    payload = vec![0x10, 0x20, 2, 0x00, 0x07, 0x20];
    let (out, _) = run(&frame(&payload), 4096);
    assert_eq!(out.partial[0].1, DataError::Header { offset: 5, left: 1 });
    let (out, _) = run(&mtdata2_frame(&[(0x2030, &[0; 10])]), 4096);
    assert_eq!(
        out.partial[0].1,
        DataError::Size {
            offset: 0,
            xdi: 0x2030,
            size: 10,
            expected: 12
        }
    );
    let (out, _) = run(
        &mtdata2_frame(&[(0x7020, &[0, 0, 0, 0, 2, 0, 0, 0, 1, 2, 3, 4])]),
        4096,
    );
    assert_eq!(
        out.partial[0].1,
        DataError::Size {
            offset: 0,
            xdi: 0x7020,
            size: 12,
            expected: 16
        }
    );
}

fn frame(payload: &[u8]) -> Vec<u8> {
    let mut msg = Vec::new();
    FrameRepr::new(MessageId::MtData2, payload)
        .emit_vec(&mut msg)
        .unwrap();
    msg
}

#[test]
fn every_real_message_re_emits_to_the_same_bytes() {
    let (mut scratch, mut out) = (Vec::new(), Vec::new());
    for capture in CAPTURES {
        let Some(bytes) = read(capture) else { return };
        let fr = frames(&bytes);
        let (run_out, _) = run(&bytes, 4096);
        assert_eq!(fr.len(), run_out.data.len());
        for ((offset, original), (_, sample)) in fr.iter().zip(&run_out.data) {
            out.clear();
            emit_mtdata2(sample, &mut scratch, &mut out).unwrap();
            assert_eq!(&out, original, "{capture} @ {offset}");
        }
    }
}

#[test]
fn every_precision_and_frame_round_trips() {
    let reals3 = [
        DataType::EulerAngles,
        DataType::DeltaV,
        DataType::Acceleration,
        DataType::FreeAcceleration,
        DataType::PositionEcef,
        DataType::RateOfTurn,
        DataType::MagneticField,
        DataType::VelocityXyz,
    ];
    let precisions = [
        Precision::Float32,
        Precision::Fp1220,
        Precision::Fp1632,
        Precision::Float64,
    ];
    let frames = [
        CoordinateFrame::Enu,
        CoordinateFrame::Ned,
        CoordinateFrame::Nwu,
    ];
    let (mut scratch, mut wire) = (Vec::new(), Vec::new());
    for &prec in &precisions {
        for &cf in &frames {
            let id = |t| DataId::new(t, prec, cf);
            // Values exactly representable in every precision, so decode must give them back.
            let v3 = twinfuse_xsens::Reals {
                values: [-1.5, 0.25, 1000.0078125],
                id: DataId(0),
            };
            let mut s = Sample::default();
            let mut order = vec![DataId::plain(DataType::PacketCounter)];
            s.packet_counter = Some(65535);
            for &t in &reals3 {
                let r = twinfuse_xsens::Reals { id: id(t), ..v3 };
                match t {
                    DataType::EulerAngles => s.euler_angles = Some(r),
                    DataType::DeltaV => s.delta_v = Some(r),
                    DataType::Acceleration => s.acceleration = Some(r),
                    DataType::FreeAcceleration => s.free_acceleration = Some(r),
                    DataType::PositionEcef => s.position_ecef = Some(r),
                    DataType::RateOfTurn => s.rate_of_turn = Some(r),
                    DataType::MagneticField => s.magnetic_field = Some(r),
                    _ => s.velocity = Some(r),
                }
                order.push(id(t));
            }
            let q = [0.5, -0.5, 0.5, -0.5];
            s.quaternion = Some(twinfuse_xsens::Reals {
                values: q,
                id: id(DataType::Quaternion),
            });
            s.delta_q = Some(twinfuse_xsens::Reals {
                values: q,
                id: id(DataType::DeltaQ),
            });
            s.rotation_matrix = Some(twinfuse_xsens::Reals {
                values: [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0],
                id: id(DataType::RotationMatrix),
            });
            s.lat_lon = Some(twinfuse_xsens::Reals {
                values: [35.6875, 139.75],
                id: id(DataType::LatLon),
            });
            s.altitude_ellipsoid = Some(twinfuse_xsens::Reals {
                values: [-12.125],
                id: id(DataType::AltitudeEllipsoid),
            });
            s.temperature = Some(twinfuse_xsens::Reals {
                values: [36.8125],
                id: id(DataType::Temperature),
            });
            order.extend(
                [
                    DataType::Quaternion,
                    DataType::DeltaQ,
                    DataType::RotationMatrix,
                    DataType::LatLon,
                    DataType::AltitudeEllipsoid,
                    DataType::Temperature,
                ]
                .map(id),
            );
            s.set_order(&order);
            wire.clear();
            emit_mtdata2(&s, &mut scratch, &mut wire).unwrap();
            let (out, _) = run(&wire, 1);
            assert!(out.partial.is_empty(), "{prec:?} {cf:?}: {:?}", out.partial);
            let back = &out.data[0].1;
            assert_eq!(back, &s, "{prec:?} {cf:?}");
            assert_eq!(back.velocity.unwrap().frame(), cf);
            assert_eq!(back.lat_lon.unwrap().precision(), prec);
        }
    }
}

#[test]
fn extended_length_messages_pass_through_any_chunking() {
    let payload: Vec<u8> = (0..600)
        .flat_map(|i: u32| [0x40, 0x40, 1, i as u8]) // 150 unknown 1-byte packets
        .take(600)
        .collect();
    let msg = frame(&payload);
    assert_eq!(msg[3], 0xFF);
    for chunk in [1, 2, 5, 4096] {
        let (out, _) = run(&msg, chunk);
        assert_eq!(out.data.len(), 1);
        assert_eq!(out.data[0].1.unknown_packets, 150);
        assert!(out.framing.is_empty());
    }
}

#[test]
fn the_mti_g_700_capture_has_one_gap() {
    let Some(bytes) = read("markvilar_mti-g-700_quat_20260412.bin") else {
        return;
    };
    let (out, dec) = run(&bytes, 4096);
    let mut gaps = Vec::new();
    for w in out.data.windows(2) {
        let (a, b) = (&w[0].1, &w[1].1);
        let dc = b
            .packet_counter
            .unwrap()
            .wrapping_sub(a.packet_counter.unwrap());
        let dt = b
            .sample_time_fine
            .unwrap()
            .wrapping_sub(a.sample_time_fine.unwrap());
        if dc != 1 || dt != 100 {
            gaps.push((dc, dt));
        }
    }
    assert_eq!(gaps, vec![(22069, 8_760_500)]);
    let inv = dec.inventory();
    let span = inv.sample_time_fine.unwrap();
    assert_eq!(span.first, out.data[0].1.sample_time_fine.unwrap());
    let m = inv.mid(MessageId::MtData2);
    assert_eq!((m.count, m.first_offset), (8015, 32));
}
