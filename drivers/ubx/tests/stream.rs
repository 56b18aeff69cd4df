//! The demultiplexer on real streams: error counts and offsets of the bad-checksum log,
//! the UBX + RTCM3 and NMEA-only logs, a log starting mid-frame, garbage injected between
//! frames, and chunking down to single bytes giving identical output.

mod common;

use common::{Rec, capture, frames, run};
use twinfuse_ubx::{FrameError, FrameErrorKind, Protocol};

const ALL: [&str; 12] = [
    "gpsd_neo-m8t_timing_timtp.ubx",
    "gpsd_zed-f9p_hpg111_hp.ubx",
    "gpsd_zed-f9p_hpg111_nmea_only.nmea",
    "gpsd_zed-f9p_hpg111_rawx_nmea.ubx",
    "gpsd_zed-f9p_hpg113_ubx_rtcm3.ubx",
    "gpsd_zed-f9p_hpg132_rtkfloat.ubx",
    "gpsd_zed-f9t_tim225_ubx_nmea.ubx",
    "pygpsclient_m8_cartrip.ubx",
    "pyubx2_mixed_nmea_ubx_epoch.ubx",
    "pyubx2_nav_badchecksum.ubx",
    "pyubx2_zed-f9p_ucenter_config.ubx",
    "pyubx2_zed-x20p_nav_all.ubx",
];

fn errors(recs: &[Rec]) -> Vec<FrameError> {
    recs.iter()
        .filter_map(|r| match r {
            Rec::FrameError(e) => Some(*e),
            _ => None,
        })
        .collect()
}

#[test]
fn bad_checksum_log_gives_one_error_and_every_good_frame() {
    let Some(bytes) = capture("pyubx2_nav_badchecksum.ubx") else {
        return;
    };
    let (recs, stats) = run(&bytes, 4096);
    assert_eq!(stats.demux.ubx_frames, 25);
    assert_eq!(stats.demux.ubx_bad_checksum, 1);
    assert_eq!(
        stats.demux.checksum_errors() + stats.demux.length_errors(),
        1
    );
    // The NAV-SAT (0x01 0x35, 524-byte payload) at byte 758 has checksum ba d3 instead of
    // 29 07 (found independently with a Python Fletcher scan); the scan restarts inside it,
    // so the 0xB5 0x62 at byte 765 of its payload must not count as a second error.
    assert_eq!(
        errors(&recs),
        vec![
            FrameError {
                kind: FrameErrorKind::BadChecksum,
                protocol: Some(Protocol::Ubx),
                offset: 758,
                len: 532,
            },
            FrameError {
                kind: FrameErrorKind::Garbage,
                protocol: None,
                offset: 758,
                len: 532,
            },
        ]
    );
    // The frame after the corrupted one is found right where the corrupted one ends.
    let next = frames(&recs)
        .into_iter()
        .find(|r| matches!(r, Rec::Ubx { offset, .. } if *offset > 758));
    assert!(
        matches!(next, Some(Rec::Ubx { offset: 1290, .. })),
        "{next:?}"
    );
}

#[test]
fn ubx_rtcm3_log_gives_all_16_ubx_and_15_rtcm3() {
    let Some(bytes) = capture("gpsd_zed-f9p_hpg113_ubx_rtcm3.ubx") else {
        return;
    };
    for chunk in [1, 7, 4096] {
        let (recs, stats) = run(&bytes, chunk);
        assert_eq!(stats.demux.ubx_frames, 16, "chunk {chunk}");
        assert_eq!(stats.demux.rtcm3_frames, 15, "chunk {chunk}");
        assert_eq!(stats.demux.checksum_errors(), 0);
        let numbers: Vec<u16> = recs
            .iter()
            .filter_map(|r| match r {
                Rec::Rtcm3 { number, .. } => *number,
                _ => None,
            })
            .collect();
        let mut sorted = numbers.clone();
        sorted.sort_unstable();
        assert_eq!(
            sorted,
            [
                1004, 1004, 1008, 1012, 1012, 1033, 1077, 1077, 1087, 1087, 1230, 1230, 1230, 4072,
                4072
            ]
        );
    }
}

#[test]
fn nmea_only_log() {
    let Some(bytes) = capture("gpsd_zed-f9p_hpg111_nmea_only.nmea") else {
        return;
    };
    let (recs, stats) = run(&bytes, 1);
    assert_eq!(stats.demux.nmea_sentences, 1015);
    assert_eq!(stats.nmea.get("GNGGA"), Some(&29));
    assert_eq!(stats.nmea.get("GPGSV"), Some(&174));
    assert_eq!(stats.demux.garbage_bytes, 0);
    assert!(errors(&recs).is_empty());
}

#[test]
fn one_byte_chunks_give_identical_output_on_every_capture() {
    for name in ALL {
        let Some(bytes) = capture(name) else { return };
        let (whole, s1) = run(&bytes, bytes.len());
        for chunk in [1, 3, 64] {
            let (split, s2) = run(&bytes, chunk);
            assert_eq!(split, whole, "{name}: chunk {chunk}");
            assert_eq!(s2, s1, "{name}: chunk {chunk}");
        }
    }
}

/// Deterministic noise (an LCG), so a failure reproduces.
fn noise(seed: u64, n: usize) -> Vec<u8> {
    let mut x = seed;
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) as u8
        })
        .collect()
}

#[test]
fn garbage_between_frames_loses_nothing() {
    for name in [
        "gpsd_zed-f9p_hpg113_ubx_rtcm3.ubx",
        "pyubx2_mixed_nmea_ubx_epoch.ubx",
        "gpsd_zed-f9p_hpg111_hp.ubx",
    ] {
        let Some(bytes) = capture(name) else { return };
        let (clean, _) = run(&bytes, 4096);
        let spans: Vec<(u64, u64)> = frames(&clean)
            .windows(2)
            .map(|w| (offset(w[0]), offset(w[1])))
            .collect();
        // Rebuild the stream with noise made of sync bytes and random bytes after each
        // frame; a frame must survive any noise in front of it.
        let mut dirty = Vec::new();
        let mut injected = 0u64;
        let first = offset(frames(&clean)[0]) as usize;
        dirty.extend_from_slice(&bytes[..first]);
        for (i, (a, b)) in spans.iter().enumerate() {
            dirty.extend_from_slice(&bytes[*a as usize..*b as usize]);
            let mut junk = noise(i as u64, 1 + i % 40);
            // Sync-like prefixes that cannot complete: a UBX header, a '$', an RTCM byte.
            junk.extend_from_slice(match i % 4 {
                0 => &[0xB5, 0x62, 0x01][..],
                1 => &b"$GP"[..],
                2 => &[0xD3, 0xFF][..],
                _ => &[0xB5][..],
            });
            injected += junk.len() as u64;
            dirty.extend_from_slice(&junk);
        }
        let last = offset(frames(&clean).last().copied().unwrap()) as usize;
        dirty.extend_from_slice(&bytes[last..]);

        let (recs, _) = run(&dirty, 5);
        let strip = |v: &[Rec]| -> Vec<Rec> {
            v.iter()
                .filter(|r| r.is_frame())
                .map(without_offset)
                .collect()
        };
        assert_eq!(strip(&recs), strip(&clean), "{name}");
        let garbage = |v: &[Rec]| -> u64 {
            errors(v)
                .iter()
                .filter(|e| e.kind == FrameErrorKind::Garbage)
                .map(|e| u64::from(e.len))
                .sum()
        };
        // Random noise can hold a real-looking checksum failure; it must still never eat
        // a frame, and every injected byte is reported as garbage.
        assert_eq!(garbage(&recs), garbage(&clean) + injected, "{name}");
    }
}

#[test]
fn log_starting_mid_frame_resynchronises() {
    let Some(bytes) = capture("gpsd_zed-f9p_hpg111_hp.ubx") else {
        return;
    };
    let (clean, _) = run(&bytes, 4096);
    for cut in [1usize, 7, 50, 99] {
        let (recs, stats) = run(&bytes[cut..], 1);
        let fr = frames(&recs);
        // The first NAV-PVT (100 bytes) is lost, every later frame is found. (Epoch
        // times of that first epoch's other messages wait for its NAV-TIMEGPS week.)
        let bare = |r: &Rec| match without_offset(r) {
            Rec::Ubx {
                class, id, message, ..
            } => Rec::Ubx {
                offset: 0,
                class,
                id,
                message,
                epoch: None,
            },
            other => other,
        };
        assert_eq!(fr.len(), frames(&clean).len() - 1, "cut {cut}");
        assert_eq!(
            fr.iter().map(|r| bare(r)).collect::<Vec<_>>(),
            frames(&clean)[1..]
                .iter()
                .map(|r| bare(r))
                .collect::<Vec<_>>()
        );
        let e = errors(&recs);
        assert_eq!(
            e[0],
            FrameError {
                kind: FrameErrorKind::Garbage,
                protocol: None,
                offset: 0,
                len: (100 - cut) as u32
            }
        );
        assert_eq!(stats.demux.checksum_errors(), 0);
    }
}

#[test]
fn random_input_never_panics_and_every_byte_is_accounted() {
    for seed in 0..20u64 {
        let bytes = noise(seed, 20_000);
        let (_, stats) = run(&bytes, 1 + seed as usize * 37);
        let d = stats.demux;
        assert_eq!(
            d.ubx_bytes + d.nmea_bytes + d.rtcm3_bytes + d.garbage_bytes + d.truncated_bytes,
            bytes.len() as u64
        );
    }
}

fn offset(r: &Rec) -> u64 {
    match r {
        Rec::Ubx { offset, .. } | Rec::Nmea { offset, .. } | Rec::Rtcm3 { offset, .. } => *offset,
        Rec::FrameError(e) => e.offset,
        Rec::DecodeError(_) => u64::MAX,
    }
}

fn without_offset(r: &Rec) -> Rec {
    let mut r = r.clone();
    match &mut r {
        Rec::Ubx { offset, .. } | Rec::Nmea { offset, .. } | Rec::Rtcm3 { offset, .. } => {
            *offset = 0
        }
        _ => {}
    }
    r
}

/// Flips one bit at `at` and returns the decoded records.
fn corrupt(bytes: &[u8], at: usize) -> (Vec<Rec>, twinfuse_ubx::StreamStats) {
    let mut b = bytes.to_vec();
    b[at] ^= 0x04;
    run(&b, 13)
}

#[test]
fn corrupted_nmea_and_rtcm3_frames_are_counted_at_their_offset() {
    if let Some(bytes) = capture("gpsd_zed-f9p_hpg111_nmea_only.nmea") {
        let (clean, _) = run(&bytes, 4096);
        let Rec::Nmea { offset, text } = &clean[10] else {
            panic!()
        };
        let (recs, stats) = corrupt(&bytes, *offset as usize + text.len() / 2);
        assert_eq!(stats.demux.nmea_bad_checksum, 1);
        assert_eq!(stats.demux.nmea_sentences, 1014);
        assert_eq!(errors(&recs)[0].kind, FrameErrorKind::BadChecksum);
        assert_eq!(errors(&recs)[0].protocol, Some(Protocol::Nmea));
        assert_eq!(errors(&recs)[0].offset, *offset);
    }
    if let Some(bytes) = capture("gpsd_zed-f9p_hpg113_ubx_rtcm3.ubx") {
        let (clean, _) = run(&bytes, 4096);
        let Some(Rec::Rtcm3 { offset, len, .. }) = clean
            .iter()
            .find(|r| matches!(r, Rec::Rtcm3 { len, .. } if *len > 100))
        else {
            panic!()
        };
        let (recs, stats) = corrupt(&bytes, *offset as usize + 3 + len / 2);
        assert_eq!(stats.demux.rtcm3_bad_crc, 1);
        assert_eq!(stats.demux.rtcm3_frames, 14);
        assert_eq!(stats.demux.ubx_frames, 16);
        let e = errors(&recs)
            .into_iter()
            .find(|e| e.kind == FrameErrorKind::BadChecksum)
            .unwrap();
        assert_eq!(
            (e.protocol, e.offset, e.len as usize),
            (Some(Protocol::Rtcm3), *offset, len + 6)
        );
    }
}

#[test]
fn wrong_payload_length_is_a_decode_error_naming_message_and_offset() {
    use twinfuse_ubx::{DecodeError, write_ubx_frame};
    // An M8P-style NAV-RELPOSNED version 0 (40 bytes), then a NAV-EOE.
    let mut s = Vec::new();
    write_ubx_frame(0x01, 0x3C, &[0u8; 40], &mut s).unwrap();
    write_ubx_frame(0x01, 0x61, &[1, 0, 0, 0], &mut s).unwrap();
    let (recs, stats) = run(&s, 1);
    assert_eq!(
        recs[0],
        Rec::DecodeError(DecodeError::PayloadLength {
            name: "NAV-RELPOSNED",
            class: 0x01,
            id: 0x3C,
            offset: 0,
            expected: 64,
            got: 40,
        })
    );
    assert!(matches!(recs[1], Rec::Ubx { offset: 48, .. }));
    assert_eq!((stats.decode_errors, stats.ubx_count(0x01, 0x3C)), (1, 1));
}

#[test]
fn longer_payload_of_a_typed_message_decodes_its_known_prefix() {
    use twinfuse_ubx::{Message, write_ubx_frame};
    // A NAV-EOE with 4 bytes appended by a hypothetical newer firmware.
    let mut s = Vec::new();
    write_ubx_frame(0x01, 0x61, &[0x10, 0x27, 0, 0, 9, 9, 9, 9], &mut s).unwrap();
    let (recs, stats) = run(&s, 4096);
    assert!(
        matches!(&recs[0], Rec::Ubx { message: Message::NavEoe(e), .. } if e.itow_ms == 10_000)
    );
    assert_eq!(stats.decode_errors, 0);
}
