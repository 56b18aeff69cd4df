//! LVX v1.1: the derived file (the real Tele-15 packets repacked by the independent livox-lvx
//! writer) decodes to the pcap's packets and the reference decode. LVX2: no sample exists, so
//! the file is built here byte by byte from the documented layout (LVX2 spec v1.0).

mod common;

use twinfuse_livox::lvx::v1::LvxFile;
use twinfuse_livox::lvx::v2::{Lvx2File, PointType};
use twinfuse_livox::lvx::v2_write::Lvx2Writer;
use twinfuse_livox::lvx::{FRAME_HEADER_LEN, serial_str};
use twinfuse_livox::{
    ClockKind, Decoded, DeviceType, IntervalSource, LvxError, PackageFault, PointBuffer,
    PointDecoder, PointTiming,
};

#[test]
fn derived_lvx_holds_the_capture() {
    let (Some(lvx), Some(pcap), Some(exp)) = (
        common::shared(common::LVX),
        common::shared(common::TELE15_PCAP),
        common::shared(common::TELE15_EXPECTED),
    ) else {
        return;
    };
    let bytes = std::fs::read(&lvx).unwrap();
    let file = LvxFile::parse(&bytes).unwrap();
    assert_eq!(file.header.frame_duration_ms, 50);
    assert_eq!(file.header.data_start, 88);
    let [dev] = file.header.devices[..] else {
        panic!("{:?}", file.header.devices)
    };
    assert_eq!(serial_str(&dev.lidar_sn), "cu-livox-tele15");
    assert_eq!(serial_str(&dev.hub_sn), "");
    assert_eq!((dev.device_index, dev.device_type), (0, DeviceType::Tele15));
    assert!(!dev.extrinsic.enabled);

    let datagrams = common::udp_datagrams(&pcap);
    let expected = common::expected(&exp);
    // Packages are in capture order within and across frames; find each by its bytes.
    let mut dec = PointDecoder::new(dev.device_type, IntervalSource::Nominal);
    let mut points = PointBuffer::new();
    let mut next = 0usize;
    let mut frames = 0u64;
    for frame in file.frames() {
        let (h, packages) = frame.unwrap();
        assert_eq!(h.index, frames);
        frames += 1;
        for p in packages {
            let p = p.unwrap();
            assert_eq!(p.device_index, 0);
            let i = (next..datagrams.len())
                .find(|&i| datagrams[i].payload == p.packet)
                .unwrap_or_else(|| panic!("package at {} not in the pcap", p.offset));
            assert_eq!(i, next, "package order");
            next += 1;
            points.clear();
            let decoded = dec.decode(p.packet, &mut points).unwrap();
            common::check_data(
                &expected[i],
                p.packet,
                &decoded,
                &points,
                &format!("pkg {i}"),
            );
        }
    }
    assert_eq!((frames, next), (5, 600));
    assert_eq!(dec.stats().errors.total(), 0);
}

#[test]
fn lvx_faults_are_named() {
    let Some(lvx) = common::shared(common::LVX) else {
        return;
    };
    let bytes = std::fs::read(&lvx).unwrap();
    assert!(matches!(
        LvxFile::parse(&bytes[..50]),
        Err(LvxError::Incomplete { offset: 29, .. })
    ));
    let mut bad = bytes.clone();
    bad[0] = b'L';
    assert_eq!(LvxFile::parse(&bad).err(), Some(LvxError::Signature));
    // Truncated inside frame 2: frames 0 and 1 still come out whole.
    let cut = &bytes[..400_000];
    let file = LvxFile::parse(cut).unwrap();
    let frames: Vec<_> = file.frames().collect();
    assert_eq!(frames.len(), 3);
    assert!(frames[0].is_ok() && frames[1].is_ok());
    assert!(matches!(frames[2], Err(LvxError::Incomplete { .. })));
    // An unknown data type in the first package of frame 0.
    let mut bad = bytes.clone();
    bad[88 + FRAME_HEADER_LEN + 1 + 9] = 42;
    let file = LvxFile::parse(&bad).unwrap();
    let (_, mut pk) = file.frames().next().unwrap().unwrap();
    assert_eq!(
        pk.next(),
        Some(Err(LvxError::Package {
            offset: 112,
            kind: PackageFault::UnknownDataType(42)
        }))
    );
    assert_eq!(pk.next(), None);
    // Frame 1 still decodes after the broken frame 0.
    assert!(file.frames().nth(1).unwrap().unwrap().1.all(|p| p.is_ok()));
    // A broken chain.
    let mut bad = bytes.clone();
    bad[88..96].copy_from_slice(&7u64.to_le_bytes());
    let file = LvxFile::parse(&bad).unwrap();
    assert!(matches!(
        file.frames().next(),
        Some(Err(LvxError::FrameOffsets {
            offset: 88,
            current: 7,
            ..
        }))
    ));
}

/// An LVX2 file written field by field from the LVX2 spec: one Mid-360 device, two frames,
/// packages of 14-byte and 8-byte points.
fn lvx2_bytes() -> Vec<u8> {
    let mut f = Vec::new();
    f.extend_from_slice(b"livox_tech\0\0\0\0\0\0");
    f.extend_from_slice(&[2, 0, 0, 0]);
    f.extend_from_slice(&0xAC0E_A767u32.to_le_bytes());
    f.extend_from_slice(&50u32.to_le_bytes());
    f.push(1);
    // Device info, 63 bytes.
    let mut sn = [0u8; 16];
    sn[..14].copy_from_slice(b"47MDL9T0020193");
    f.extend_from_slice(&sn);
    f.extend_from_slice(&[0u8; 16]);
    f.extend_from_slice(&0xC0A8_01B4u32.to_le_bytes());
    f.push(0);
    f.push(9);
    f.push(1);
    for v in [0.5f32, -1.0, 90.0, 0.1, 0.2, 1.5] {
        f.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(f.len(), 24 + 5 + 63);
    let package = |f: &mut Vec<u8>, data_type: u8, stamp: u64, points: &[u8]| {
        f.push(0);
        f.extend_from_slice(&0xC0A8_01B4u32.to_le_bytes());
        f.push(0);
        f.push(1);
        f.extend_from_slice(&stamp.to_le_bytes());
        f.extend_from_slice(&7u16.to_le_bytes());
        f.push(data_type);
        f.extend_from_slice(&(points.len() as u32).to_le_bytes());
        f.push(3);
        f.extend_from_slice(&[0u8; 4]);
        f.extend_from_slice(points);
    };
    let mut high = Vec::new();
    for (x, y, z, r, t) in [
        (1000i32, -2000i32, 300i32, 10u8, 0u8),
        (-5, 6, -7, 200, 0x10),
    ] {
        for v in [x, y, z] {
            high.extend_from_slice(&v.to_le_bytes());
        }
        high.extend_from_slice(&[r, t]);
    }
    let mut low = Vec::new();
    for (x, y, z, r, t) in [(100i16, -200i16, 30i16, 1u8, 2u8)] {
        for v in [x, y, z] {
            low.extend_from_slice(&v.to_le_bytes());
        }
        low.extend_from_slice(&[r, t]);
    }
    for (index, (dt, pts)) in [(1u8, &high), (2u8, &low)].into_iter().enumerate() {
        let start = f.len() as u64;
        let next = start + 24 + 27 + pts.len() as u64;
        f.extend_from_slice(&start.to_le_bytes());
        f.extend_from_slice(&next.to_le_bytes());
        f.extend_from_slice(&(index as u64).to_le_bytes());
        package(&mut f, dt, 1_000_000 + index as u64 * 50_000_000, pts);
    }
    f
}

#[test]
fn lvx2_built_from_the_spec() {
    let bytes = lvx2_bytes();
    let file = Lvx2File::parse(&bytes).unwrap();
    let [dev] = file.header.devices[..] else {
        panic!()
    };
    assert_eq!(serial_str(&dev.lidar_sn), "47MDL9T0020193");
    assert_eq!((dev.lidar_id, dev.device_type), (0xC0A8_01B4, 9));
    assert!(dev.extrinsic.enabled);
    assert_eq!((dev.extrinsic.yaw_deg, dev.extrinsic.z_m), (90.0, 1.5));
    let timing = PointTiming {
        interval_ps: 10_000_000,
        lines: 4,
    };
    let mut points = PointBuffer::new();
    let mut packages = Vec::new();
    for frame in file.frames() {
        let (_, pk) = frame.unwrap();
        for p in pk {
            let p = p.unwrap();
            p.append_points(timing, &mut points);
            packages.push(p);
        }
    }
    assert_eq!(packages.len(), 2);
    assert_eq!(packages[0].point_type, PointType::CartesianHigh);
    assert_eq!(packages[0].point_count(), 2);
    assert_eq!((packages[0].udp_counter, packages[0].frame_counter), (7, 3));
    assert_eq!(packages[0].time().clock, ClockKind::Ptp);
    assert_eq!(packages[1].point_type, PointType::CartesianLow);
    assert_eq!(points.x_mm, [1000.0, -5.0, 1000.0]);
    assert_eq!(points.y_mm, [-2000.0, 6.0, -2000.0]);
    assert_eq!(points.z_mm, [300.0, -7.0, 300.0]);
    assert_eq!(points.reflectivity, [10, 200, 1]);
    assert_eq!(points.tag, [0, 0x10, 2]);
    let lines: Vec<u8> = (0..3).map(|i| points.line(i).unwrap()).collect();
    assert_eq!(lines, [0, 1, 0]);
    let times: Vec<u64> = (0..3).map(|i| points.time_ns(i).unwrap()).collect();
    assert_eq!(times, [1_000_000, 1_010_000, 51_000_000]);
}

#[test]
fn lvx2_faults_are_named() {
    let bytes = lvx2_bytes();
    let mut v1 = bytes.clone();
    v1[16] = 1;
    assert!(matches!(
        Lvx2File::parse(&v1),
        Err(LvxError::Version {
            found: [1, 0, 0, 0],
            ..
        })
    ));
    let pkg = 24 + 5 + 63 + 24;
    let mut bad = bytes.clone();
    bad[pkg + 17] = 9;
    let file = Lvx2File::parse(&bad).unwrap();
    let (_, mut pk) = file.frames().next().unwrap().unwrap();
    assert_eq!(
        pk.next(),
        Some(Err(LvxError::Package {
            offset: pkg as u64,
            kind: PackageFault::UnknownDataType(9)
        }))
    );
    let mut bad = bytes.clone();
    bad[pkg + 18..pkg + 22].copy_from_slice(&27u32.to_le_bytes());
    let file = Lvx2File::parse(&bad).unwrap();
    let (_, mut pk) = file.frames().next().unwrap().unwrap();
    assert!(matches!(
        pk.next(),
        Some(Err(LvxError::Package {
            kind: PackageFault::PointLength { length: 27, .. },
            ..
        }))
    ));
    for n in 0..bytes.len() {
        // Any truncation: an error or fewer frames, never a panic.
        if let Ok(file) = Lvx2File::parse(&bytes[..n]) {
            for frame in file.frames().flatten() {
                for p in frame.1 {
                    let _ = p;
                }
            }
        }
    }
}

/// Parse -> write reproduces the spec-built LVX2 file byte for byte.
#[test]
fn lvx2_writer_round_trip() {
    let bytes = lvx2_bytes();
    let file = Lvx2File::parse(&bytes).unwrap();
    let mut w = Lvx2Writer::new(file.header.frame_duration_ms, &file.header.devices).unwrap();
    for frame in file.frames() {
        let (_, pk) = frame.unwrap();
        w.begin_frame();
        for p in pk {
            w.push_package(&p.unwrap()).unwrap();
        }
    }
    assert_eq!(w.finish(), bytes);
}

/// An LVX2 package as an SDK 1 type-2 packet decodes to the package's own points, for both
/// point types; GPS stamps keep their microseconds.
#[test]
fn lvx2_package_as_sdk1_packet() {
    let bytes = lvx2_bytes();
    let file = Lvx2File::parse(&bytes).unwrap();
    let timing = PointTiming {
        interval_ps: 10_000_000,
        lines: 4,
    };
    let mut dec = PointDecoder::with_timing(timing, IntervalSource::Nominal);
    let (mut direct, mut via_sdk1) = (PointBuffer::new(), PointBuffer::new());
    let mut buf = [0u8; 1500];
    for frame in file.frames() {
        for p in frame.unwrap().1 {
            let p = p.unwrap();
            p.append_points(timing, &mut direct);
            let n = p.to_sdk1_packet(&mut buf).unwrap();
            assert_eq!(n, p.sdk1_packet_len());
            let Decoded::Points(pk) = dec.decode(&buf[..n], &mut via_sdk1).unwrap() else {
                panic!("not a point packet");
            };
            assert_eq!(pk.time.clock, ClockKind::Ptp);
            assert_eq!(pk.time.ns, p.timestamp_ns);
        }
    }
    assert_eq!(via_sdk1.x_mm, direct.x_mm);
    assert_eq!(via_sdk1.y_mm, direct.y_mm);
    assert_eq!(via_sdk1.z_mm, direct.z_mm);
    assert_eq!(via_sdk1.reflectivity, direct.reflectivity);
    assert_eq!(via_sdk1.tag, direct.tag);
    let times = |b: &PointBuffer| (0..b.len()).map(|i| b.time_ns(i)).collect::<Vec<_>>();
    assert_eq!(times(&via_sdk1), times(&direct));
    // GPS: packed UTC, microsecond resolution.
    let (_, mut pk) = file.frames().next().unwrap().unwrap();
    let mut gps = pk.next().unwrap().unwrap();
    gps.timestamp_type = 2;
    gps.timestamp_ns = 1_704_067_199_999_800_123;
    let n = gps.to_sdk1_packet(&mut buf).unwrap();
    let Decoded::Points(pk) = dec.decode(&buf[..n], &mut via_sdk1).unwrap() else {
        panic!("not a point packet");
    };
    assert_eq!(pk.time.clock, ClockKind::GpsUtc);
    assert_eq!(pk.time.ns, 1_704_067_199_999_800_000);
    assert!(matches!(
        gps.to_sdk1_packet(&mut buf[..20]),
        Err(twinfuse_livox::EmitError::BufferSize { .. })
    ));
}
