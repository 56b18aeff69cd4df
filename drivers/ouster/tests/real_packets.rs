//! Real packets: parse -> emit gives back the capture's bytes (all described bits, and every
//! byte where the firmware sets no undocumented bits), CRC on crc_test, the thermal and
//! shot-limiting header of shot_limiting_test, and two sensors on one port told apart by serial.

mod common;

use twinfuse_ouster::{
    CrcStatus, Field, FrameAssembler, LidarPacket, LidarProfile, PacketError, PacketFormat,
    SensorInfo, identify,
};

fn info(meta: &str) -> Option<SensorInfo> {
    let path = common::shared(meta)?;
    Some(SensorInfo::from_json(&common::read_text(&path)).unwrap())
}

fn lidar_packets(stem: &str, fmt: &PacketFormat) -> Option<Vec<Vec<u8>>> {
    let pcap = common::shared(&format!("{stem}.pcap"))?;
    Some(
        common::udp_datagrams(&pcap)
            .into_iter()
            .map(|d| d.payload)
            .filter(|p| p.len() == fmt.lidar_packet_size())
            .collect(),
    )
}

/// Per byte, the bits the format table describes (fields written by `emit_lidar`).
fn described_bits(fmt: &PacketFormat) -> Vec<u8> {
    let mut mask = vec![0u8; fmt.lidar_packet_size()];
    let mut mark = |base: usize, f: Field| {
        let bits = f.mask << f.shift;
        for b in 0..usize::from(f.width) {
            mask[base + f.offset + b] |= (bits >> (8 * b)) as u8;
        }
    };
    if let Some(h) = fmt.header {
        for f in [
            h.packet_type,
            h.frame_id,
            h.init_id,
            h.prod_sn,
            h.alert_flags,
            h.countdown_thermal_shutdown,
            h.countdown_shot_limiting,
            h.thermal_shutdown,
            h.shot_limiting,
        ] {
            mark(0, f);
        }
    }
    for c in 0..fmt.columns_per_packet {
        let base = fmt.column_offset(c);
        let cl = fmt.column;
        for f in [
            Some(cl.timestamp),
            Some(cl.measurement_id),
            Some(cl.status),
            cl.frame_id,
            cl.encoder,
        ]
        .into_iter()
        .flatten()
        {
            mark(base, f);
        }
        for r in 0..fmt.pixels_per_column {
            let pb = fmt.pixel_offset(c, r);
            let p = fmt.pixel;
            for f in [
                Some(p.range),
                Some(p.reflectivity),
                Some(p.near_ir),
                p.signal,
                p.range2,
                p.reflectivity2,
                p.signal2,
            ]
            .into_iter()
            .flatten()
            {
                mark(pb, f);
            }
        }
    }
    mask
}

/// How many of the golden captures have their packets re-emitted: all but the windowed ones
/// (their packets cover only part of a frame, which the round trip does not need).
const ROUND_TRIP: usize = 9;

#[test]
fn parse_then_emit_reproduces_real_packets() {
    for &(stem, meta) in &common::GOLDEN_CAPTURES[..ROUND_TRIP] {
        let Some(info) = info(meta) else { return };
        let fmt = PacketFormat::new(&info).unwrap();
        let Some(packets) = lidar_packets(stem, &fmt) else {
            return;
        };
        assert!(!packets.is_empty(), "{stem}");
        let mask = described_bits(&fmt);
        let (mut cols, mut px) = (Vec::new(), Vec::new());
        let mut out = vec![0u8; fmt.lidar_packet_size()];
        let mut identical = 0;
        for p in &packets {
            let pkt = LidarPacket::new_checked(&p[..], &fmt).unwrap();
            pkt.parse_into(&mut cols, &mut px);
            fmt.emit_lidar(&pkt.header_repr(), &cols, &px, &mut out)
                .unwrap();
            let n = fmt.lidar_packet_size();
            for (i, ((&a, &b), &m)) in p
                .iter()
                .zip(&out)
                .zip(&mask)
                .enumerate()
                .take(n - fmt.footer_size.min(8))
            {
                assert_eq!(a & m, b & m, "{stem}: byte {i} differs in described bits");
                assert_eq!(b & !m, 0, "{stem}: byte {i}: emit sets undescribed bits");
            }
            // The footer (filler or CRC over the bytes above) must match whenever the body
            // does; with undescribed flag bits the CRC differs and must still be valid.
            let n = p.len();
            if fmt.footer_size > 0 {
                if p[..n - 8] == out[..n - 8] {
                    assert_eq!(p[n - 8..], out[n - 8..], "{stem}: footer");
                }
                let status = LidarPacket::new_checked(&out[..], &fmt).unwrap().crc();
                assert!(
                    !matches!(status, CrcStatus::Invalid { .. }),
                    "{stem}: emitted CRC"
                );
            }
            // Where the firmware set no bit outside the table, every byte must come back.
            let fully_described = p[..n - fmt.footer_size.min(8)]
                .iter()
                .zip(&mask)
                .all(|(&a, &m)| a & !m == 0);
            if fully_described {
                assert_eq!(*p, out, "{stem}: fully described packet not reproduced");
            }
            identical += usize::from(*p == out);
        }
        eprintln!(
            "{stem}: {identical}/{} packets byte-identical",
            packets.len()
        );
        // Formats whose firmware leaves every undescribed bit zero come back byte for byte.
        if stem == "crc_test" {
            assert_eq!(identical, packets.len(), "{stem}");
        }
    }
}

#[test]
fn crc_test_capture_has_valid_crcs_and_a_flipped_byte_fails() {
    let Some(info) = info("crc_test.json") else {
        return;
    };
    let fmt = PacketFormat::new(&info).unwrap();
    assert!(fmt.crc_required());
    let Some(packets) = lidar_packets("crc_test", &fmt) else {
        return;
    };
    assert_eq!(packets.len(), 34);
    let valid = packets
        .iter()
        .filter(|p| LidarPacket::new_checked(&p[..], &fmt).unwrap().crc() == CrcStatus::Valid)
        .count();
    assert_eq!(valid, 34);

    let mut asm = FrameAssembler::new(&info).unwrap();
    for (i, p) in packets.iter().enumerate() {
        if i == 5 {
            let mut bad = p.clone();
            bad[1000] ^= 0x40;
            let status = LidarPacket::new_checked(&bad[..], &fmt).unwrap().crc();
            assert!(matches!(status, CrcStatus::Invalid { .. }), "{status:?}");
            let err = asm.push(&bad).unwrap_err();
            assert!(
                matches!(err, PacketError::Crc { offset: 8440, .. }),
                "{err:?}"
            );
        }
        asm.push(p).unwrap();
    }
    let st = asm.stats();
    assert_eq!(st.crc_errors, 1);
    let first = asm.pop_frame().unwrap();
    assert!(
        first.is_complete(),
        "the rejected copy cost nothing already accepted"
    );
    assert_eq!(first.alert_flags, 0x90);
}

#[test]
fn shot_limiting_header_fields() {
    let Some(info) = info("shot_limiting_test.json") else {
        return;
    };
    let fmt = PacketFormat::new(&info).unwrap();
    let Some(packets) = lidar_packets("shot_limiting_test", &fmt) else {
        return;
    };
    assert_eq!(packets.len(), 1);
    let p = LidarPacket::new_checked(&packets[0][..], &fmt).unwrap();
    assert_eq!(p.countdown_thermal_shutdown(), 5);
    assert_eq!(p.thermal_shutdown(), 1);
    assert_eq!(p.shot_limiting(), 1);
    assert_eq!(p.alert_flags(), 0x98);
    assert_eq!(p.crc(), CrcStatus::Valid);
    assert_eq!(p.init_id(), Some(info.init_id));
    assert_eq!(p.prod_sn(), Some(info.prod_sn));
    let mut asm = FrameAssembler::new(&info).unwrap();
    asm.push(&packets[0]).unwrap();
    let f = asm.flush().unwrap();
    assert_eq!(
        (
            f.countdown_thermal_shutdown,
            f.thermal_shutdown,
            f.shot_limiting
        ),
        (5, 1, 1)
    );
    assert_eq!(f.alert_flags, 0x98);
    assert_eq!(f.missing_packets, 63);
}

#[test]
fn sensors_sharing_a_port_are_told_apart() {
    for stem in ["same_ports", "same_ports_nonlegacy", "same_ports_legacy"] {
        let (Some(a), Some(b)) = (
            info(&format!("{stem}.1.json")),
            info(&format!("{stem}.2.json")),
        ) else {
            return;
        };
        let Some(pcap) = common::shared(&format!("{stem}.pcap")) else {
            return;
        };
        let sensors = [(a, [169, 254, 92, 158]), (b, [169, 254, 238, 111])];
        let fmts: Vec<PacketFormat> = sensors
            .iter()
            .map(|(i, _)| PacketFormat::new(i).unwrap())
            .collect();
        let mut asms: Vec<FrameAssembler> = sensors
            .iter()
            .map(|(i, _)| FrameAssembler::new(i).unwrap())
            .collect();
        let mut lidar = [0usize; 2];
        for d in common::udp_datagrams(&pcap) {
            assert_eq!(d.dst_port, 7502, "{stem}: everything arrives on one port");
            // Header formats: by serial. LEGACY has no header: by size, and only where that
            // is unambiguous (otherwise the receiver must use the source address).
            let by_serial: Vec<usize> = (0..2)
                .filter(|&k| {
                    identify(&d.payload, &fmts[k])
                        .is_some_and(|id| id.prod_sn == sensors[k].0.prod_sn)
                })
                .collect();
            let k = match by_serial.as_slice() {
                [k] => *k,
                [] => match (0..2).find(|&k| {
                    fmts[k].header.is_none() && d.payload.len() == fmts[k].lidar_packet_size()
                }) {
                    Some(k) => k,
                    None => continue, // IMU datagrams
                },
                _ => panic!("{stem}: a packet matched both serials"),
            };
            assert_eq!(
                d.src, sensors[k].1,
                "{stem}: identified sensor is the sender"
            );
            if d.payload.len() == fmts[k].lidar_packet_size() {
                lidar[k] += 1;
                asms[k].push(&d.payload).unwrap();
            }
        }
        assert_eq!(lidar, [1, 1], "{stem}");
        for (k, asm) in asms.iter_mut().enumerate() {
            let f = asm.flush().unwrap();
            assert_eq!(f.packets_received, 1, "{stem} sensor {k}");
            assert!(f.valid_columns() > 0);
            if fmts[k].header.is_some() {
                assert_eq!(f.prod_sn, sensors[k].0.prod_sn);
            }
        }
        if stem == "same_ports_nonlegacy" {
            assert_eq!(fmts[0].lidar_packet_size(), fmts[1].lidar_packet_size());
            assert_eq!(
                sensors[1].0.format.udp_profile_lidar,
                LidarProfile::Rng19Rfl8Sig16Nir16Dual
            );
        }
    }
}
