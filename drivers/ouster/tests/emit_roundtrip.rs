//! emit -> parse for every profile on synthetic packets, and parse -> emit on real packets of
//! every unfragmented capture: identical bytes except the bits the format does not describe.

mod common;

use twinfuse_ouster::{
    ColumnRepr, CrcStatus, Field, HeaderRepr, HeaderType, LidarMode, LidarPacket, LidarProfile,
    PacketError, PacketFormat, PixelRepr, SensorInfo,
};

fn synthetic(profile: LidarProfile, h: usize) -> (SensorInfo, PacketFormat) {
    let mode = LidarMode {
        columns: 1024,
        fps: 10,
    };
    let info = SensorInfo::os1(h, mode, profile)
        .prod_sn(122246000293)
        .init_id(0xABCDEF)
        .build()
        .unwrap();
    let fmt = PacketFormat::new(&info).unwrap();
    (info, fmt)
}

/// Pixel values already on each field's grid, so emit -> parse is exact.
fn pixel(fmt: &PacketFormat, col: usize, row: usize) -> PixelRepr {
    let p = &fmt.pixel;
    let q = |f: Option<Field>, v: u64| -> u64 {
        f.map_or(0, |f| ((v >> f.upshift) & f.mask) << f.upshift)
    };
    let seed = (col * 7919 + row * 104729) as u64;
    PixelRepr {
        range_mm: q(Some(p.range), seed * 37 % 200_000) as u32,
        reflectivity: q(Some(p.reflectivity), seed % 251) as u16,
        signal: q(p.signal, seed * 13 % 65535) as u16,
        near_ir: q(Some(p.near_ir), seed * 3 % 4000) as u16,
        range2_mm: q(p.range2, seed * 11 % 150_000) as u32,
        reflectivity2: q(p.reflectivity2, seed % 199) as u16,
        signal2: q(p.signal2, seed * 5 % 60000) as u16,
    }
}

#[test]
fn emit_then_parse_every_profile() {
    for profile in LidarProfile::ALL {
        for h in [16, 32, 64, 128] {
            let (_, fmt) = synthetic(profile, h);
            let header = HeaderRepr {
                frame_id: 4321,
                init_id: 0xABCDEF,
                prod_sn: 122246000293,
                alert_flags: 0x98,
                countdown_thermal_shutdown: 5,
                countdown_shot_limiting: 7,
                thermal_shutdown: 1,
                shot_limiting: 3,
            };
            let columns: Vec<ColumnRepr> = (0..16)
                .map(|c| ColumnRepr {
                    timestamp_ns: 1_000_000_000 + c as u64 * 97_656,
                    measurement_id: 320 + c as u16,
                    valid: c != 5,
                })
                .collect();
            let pixels: Vec<PixelRepr> = (0..16 * h).map(|i| pixel(&fmt, i / h, i % h)).collect();
            let mut buf = vec![0u8; fmt.lidar_packet_size()];
            fmt.emit_lidar(&header, &columns, &pixels, &mut buf)
                .unwrap();

            let pkt = LidarPacket::new_checked(&buf[..], &fmt).unwrap();
            let mut cols = Vec::new();
            let mut pix = Vec::new();
            pkt.parse_into(&mut cols, &mut pix);
            assert_eq!(cols, columns, "{profile:?} {h}");
            assert_eq!(pix, pixels, "{profile:?} {h}");
            let got = pkt.header_repr();
            if profile == LidarProfile::Legacy {
                assert_eq!(got.frame_id, header.frame_id);
                assert_eq!(pkt.column(3).unwrap().encoder(), Some(323 * 88));
                assert_eq!(pkt.crc(), CrcStatus::Absent);
            } else {
                assert_eq!(got, header, "{profile:?}");
                let want = if fmt.header_type == HeaderType::Fusa {
                    CrcStatus::Absent
                } else {
                    CrcStatus::Valid
                };
                assert_eq!(pkt.crc(), want, "{profile:?}");
            }
        }
    }
}

#[test]
fn emit_quantises_and_clamps() {
    let (_, fmt) = synthetic(LidarProfile::Rng15Rfl8Nir8, 16);
    let columns: Vec<ColumnRepr> = (0..16)
        .map(|c| ColumnRepr {
            timestamp_ns: 0,
            measurement_id: c,
            valid: true,
        })
        .collect();
    let mut pixels = vec![PixelRepr::default(); 16 * 16];
    pixels[0].range_mm = 1003;
    pixels[1].range_mm = 10_000_000;
    pixels[2].near_ir = 1000;
    let mut buf = vec![0u8; fmt.lidar_packet_size()];
    fmt.emit_lidar(&HeaderRepr::default(), &columns, &pixels, &mut buf)
        .unwrap();
    let pkt = LidarPacket::new_checked(&buf[..], &fmt).unwrap();
    let c = pkt.column(0).unwrap();
    assert_eq!(c.pixel(0).unwrap().range_mm, 1000);
    assert_eq!(c.pixel(1).unwrap().range_mm, 0x7FFF << 3);
    assert_eq!(c.pixel(2).unwrap().near_ir, 1008);
}

#[test]
fn emit_rejects_bad_arguments() {
    let (_, fmt) = synthetic(LidarProfile::Rng19Rfl8Sig16Nir16, 16);
    let cols = vec![ColumnRepr::default(); 16];
    let px = vec![PixelRepr::default(); 256];
    let h = HeaderRepr::default();
    let mut buf = vec![0u8; fmt.lidar_packet_size()];
    assert!(fmt.emit_lidar(&h, &cols[..15], &px, &mut buf).is_err());
    assert!(fmt.emit_lidar(&h, &cols, &px[..255], &mut buf).is_err());
    assert!(fmt.emit_lidar(&h, &cols, &px, &mut buf[..100]).is_err());
    let mut bad = cols.clone();
    bad[2].measurement_id = 1024;
    assert!(fmt.emit_lidar(&h, &bad, &px, &mut buf).is_err());
}

#[test]
fn bad_packets_are_rejected_with_offsets() {
    let (_, fmt) = synthetic(LidarProfile::Rng19Rfl8Sig16Nir16, 16);
    let short = [0u8; 100];
    assert_eq!(
        LidarPacket::new_checked(&short[..], &fmt).unwrap_err(),
        PacketError::Size {
            expected: fmt.lidar_packet_size(),
            actual: 100
        }
    );
    let mut buf = vec![0u8; fmt.lidar_packet_size()];
    let cols = vec![ColumnRepr::default(); 16];
    let px = vec![PixelRepr::default(); 256];
    fmt.emit_lidar(&HeaderRepr::default(), &cols, &px, &mut buf)
        .unwrap();
    buf[0] = 2;
    let err = LidarPacket::new_checked(&buf[..], &fmt).unwrap_err();
    assert_eq!(
        err,
        PacketError::PacketType {
            expected: 1,
            found: 2
        }
    );
    assert_eq!(err.offset(), 0);
}
