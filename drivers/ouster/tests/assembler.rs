//! Frame assembly on packets this crate emits itself (no shared data): complete frames,
//! missing and late packets, duplicates, reordering, frame_id wrap, sensor restart, column
//! windows that wrap through 0, rejected input, buffer reuse, and XYZ against the formula.

use twinfuse_ouster::assembler::REORDER_DEPTH;
use twinfuse_ouster::{
    ColumnRepr, FrameAssembler, HeaderRepr, LidarFrame, LidarMode, LidarProfile, PacketError,
    PacketFormat, PixelRepr, SensorInfo, XyzLut,
};

const SN: u64 = 992101000280;
const INIT: u32 = 0x5A5A5A;

struct Sensor {
    info: SensorInfo,
    fmt: PacketFormat,
}

impl Sensor {
    fn new(profile: LidarProfile, h: usize, w: u32, window: Option<(u16, u16)>) -> Sensor {
        let mode = LidarMode {
            columns: w,
            fps: 10,
        };
        let mut b = SensorInfo::os1(h, mode, profile).prod_sn(SN).init_id(INIT);
        if let Some((a, z)) = window {
            b = b.column_window(a, z);
        }
        let info = b.build().unwrap();
        let fmt = PacketFormat::new(&info).unwrap();
        Sensor { info, fmt }
    }

    /// Pixel value pattern: a function of (frame, row, column), on each field's grid.
    fn pixel(&self, frame_id: u32, row: usize, col: usize) -> PixelRepr {
        let quant = |f: Option<twinfuse_ouster::Field>, v: u64| {
            f.map_or(0, |f| ((v >> f.upshift) & f.mask) << f.upshift)
        };
        let p = &self.fmt.pixel;
        let seed = (frame_id as u64) * 7 + row as u64 * 131 + col as u64 * 3;
        let range = if (row + col).is_multiple_of(11) {
            0
        } else {
            1000 + seed % 50_000
        };
        PixelRepr {
            range_mm: quant(Some(p.range), range) as u32,
            reflectivity: quant(Some(p.reflectivity), seed % 200) as u16,
            signal: quant(p.signal, seed % 3000) as u16,
            near_ir: quant(Some(p.near_ir), seed % 4000) as u16,
            range2_mm: quant(p.range2, seed % 9000) as u32,
            reflectivity2: quant(p.reflectivity2, seed % 100) as u16,
            signal2: quant(p.signal2, seed % 700) as u16,
        }
    }

    fn packet_with(&self, frame_id: u32, init_id: u32, slot: usize) -> Vec<u8> {
        let (h, cpp) = (self.fmt.pixels_per_column, self.fmt.columns_per_packet);
        let cols: Vec<ColumnRepr> = (0..cpp)
            .map(|c| {
                let mid = slot * cpp + c;
                ColumnRepr {
                    timestamp_ns: 1_000_000_000 * u64::from(frame_id) + mid as u64 * 97_656,
                    measurement_id: mid as u16,
                    valid: true,
                }
            })
            .collect();
        let mut px = Vec::with_capacity(cpp * h);
        for c in &cols {
            px.extend((0..h).map(|r| self.pixel(frame_id, r, usize::from(c.measurement_id))));
        }
        let header = HeaderRepr {
            frame_id,
            init_id,
            prod_sn: SN,
            alert_flags: 0x80,
            ..Default::default()
        };
        let mut out = vec![0u8; self.fmt.lidar_packet_size()];
        self.fmt.emit_lidar(&header, &cols, &px, &mut out).unwrap();
        out
    }

    fn packet(&self, frame_id: u32, slot: usize) -> Vec<u8> {
        self.packet_with(frame_id, INIT, slot)
    }

    fn slots(&self) -> usize {
        self.fmt.columns_per_frame / self.fmt.columns_per_packet
    }

    /// Every pixel of a received column equals what was emitted.
    fn check(&self, f: &LidarFrame, received: impl Fn(usize) -> bool) {
        let (h, w) = (f.height, f.width);
        for col in 0..w {
            let got = received(col);
            assert_eq!(f.column_valid[col], got, "column {col}");
            for row in 0..h {
                let i = row * w + col;
                let want = if got {
                    self.pixel(f.frame_id, row, col)
                } else {
                    PixelRepr::default()
                };
                assert_eq!(f.range_mm[i], want.range_mm, "({row},{col})");
                assert_eq!(f.reflectivity[i], want.reflectivity, "({row},{col})");
                assert_eq!(f.near_ir[i], want.near_ir);
                assert_eq!(f.signal[i], want.signal);
                if self.fmt.pixel.range2.is_some() {
                    assert_eq!(f.range2_mm[i], want.range2_mm);
                    assert_eq!(f.reflectivity2[i], want.reflectivity2);
                } else {
                    assert!(f.range2_mm.is_empty());
                }
                if self.fmt.pixel.signal2.is_some() {
                    assert_eq!(f.signal2[i], want.signal2);
                }
            }
            if got {
                let ts = 1_000_000_000 * u64::from(f.frame_id) + col as u64 * 97_656;
                assert_eq!(f.column_timestamp[col], ts);
            } else {
                assert_eq!(f.column_timestamp[col], 0);
            }
        }
    }
}

#[test]
fn complete_frames_for_every_profile_are_released_early() {
    for profile in LidarProfile::ALL {
        let s = Sensor::new(profile, 16, 512, None);
        let mut asm = FrameAssembler::new(&s.info).unwrap();
        for slot in 0..s.slots() {
            assert!(
                asm.pop_frame().is_none(),
                "{profile:?}: released before complete"
            );
            asm.push(&s.packet(7, slot)).unwrap();
        }
        let f = asm.pop_frame().expect("released as soon as complete");
        assert_eq!(
            (f.frame_id, f.packets_received, f.expected_packets),
            (7, 32, 32)
        );
        assert!(f.is_complete());
        s.check(&f, |_| true);
        if profile != LidarProfile::Legacy {
            assert_eq!((f.init_id, f.prod_sn, f.alert_flags), (INIT, SN, 0x80));
        }
        let st = asm.stats();
        assert_eq!((st.packets, st.frames, st.missing_packets), (32, 1, 0));
    }
}

#[test]
fn missing_packet_leaves_invalid_zero_columns_and_is_counted() {
    let s = Sensor::new(LidarProfile::Rng19Rfl8Sig16Nir16, 32, 1024, None);
    let mut asm = FrameAssembler::new(&s.info).unwrap();
    // Frame 3 with slot 10 lost, after a frame 2 whose data must not leak into frame 3.
    for slot in 0..64 {
        asm.push(&s.packet(2, slot)).unwrap();
    }
    let f2 = asm.pop_frame().unwrap();
    asm.recycle(f2);
    for slot in (0..64).filter(|&k| k != 10) {
        asm.push(&s.packet(3, slot)).unwrap();
    }
    assert!(
        asm.pop_frame().is_none(),
        "incomplete frame waits for a later frame_id"
    );
    // The first REORDER_DEPTH packets of frame 4 are held back in case slot 10 is late.
    for slot in 0..REORDER_DEPTH {
        asm.push(&s.packet(4, slot)).unwrap();
        assert!(asm.pop_frame().is_none());
    }
    asm.push(&s.packet(4, REORDER_DEPTH)).unwrap();
    let f = asm.pop_frame().unwrap();
    assert_eq!(f.frame_id, 3);
    assert_eq!((f.packets_received, f.missing_packets), (63, 1));
    assert!(!f.is_complete());
    assert_eq!(f.valid_columns(), 1024 - 16);
    s.check(&f, |col| !(160..176).contains(&col));
    assert_eq!(asm.stats().missing_packets, 1);
    let last = asm.flush().unwrap();
    let held = REORDER_DEPTH + 1;
    assert_eq!(
        (last.frame_id, last.packets_received, last.missing_packets),
        (4, held, 64 - held)
    );
    assert_eq!(asm.stats().missing_packets, (1 + 64 - held) as u64);
}

#[test]
fn frame_id_wraps_modulo_16_bits_and_32_bits_for_fusa() {
    for (profile, last) in [
        (LidarProfile::Rng15Rfl8Nir8, 65535u32),
        (LidarProfile::Legacy, 65535),
        (LidarProfile::FusaRng15Rfl8Nir8Dual, u32::MAX),
    ] {
        let s = Sensor::new(profile, 16, 512, None);
        let mut asm = FrameAssembler::new(&s.info).unwrap();
        let ids = [last - 1, last, 0, 1];
        for id in ids {
            for slot in 0..s.slots() {
                asm.push(&s.packet(id, slot)).unwrap();
            }
        }
        let got: Vec<u32> = std::iter::from_fn(|| asm.pop_frame())
            .map(|f| f.frame_id)
            .collect();
        assert_eq!(got, ids, "{profile:?}");
        assert_eq!(asm.stats().frame_id_wraps, 1, "{profile:?}");
        assert_eq!(asm.stats().late_dropped, 0);
        // A packet of a frame before the wrap is late, not a new frame.
        asm.push(&s.packet(last, 3)).unwrap();
        assert_eq!(asm.stats().late_dropped, 1, "{profile:?}");
        assert!(asm.flush().is_none());
    }
}

#[test]
fn init_id_change_is_a_restart() {
    let s = Sensor::new(LidarProfile::Rng19Rfl8Sig16Nir16Dual, 16, 512, None);
    let mut asm = FrameAssembler::new(&s.info).unwrap();
    for slot in 0..20 {
        asm.push(&s.packet(500, slot)).unwrap();
    }
    // Rebooted sensor: new init_id, frame ids start again (lower than before).
    asm.push(&s.packet_with(3, INIT + 1, 0)).unwrap();
    let f = asm
        .pop_frame()
        .expect("restart releases the frame in progress");
    assert_eq!((f.frame_id, f.init_id, f.packets_received), (500, INIT, 20));
    let st = asm.stats();
    assert_eq!(st.restarts, 1);
    assert_eq!(
        st.late_dropped, 0,
        "frame 3 after 500 is not late across a restart"
    );
    assert_eq!(st.id_mismatch, 1, "init_id differs from the metadata");
    let g = asm.flush().unwrap();
    assert_eq!((g.frame_id, g.init_id), (3, INIT + 1));
}

#[test]
fn late_duplicate_and_reordered_packets() {
    let s = Sensor::new(LidarProfile::Rng15Rfl8Nir8, 16, 512, None);
    let mut asm = FrameAssembler::new(&s.info).unwrap();
    // Frame 10 with slot 31 arriving after three packets of frame 11 (reorder cache).
    for slot in 0..31 {
        asm.push(&s.packet(10, slot)).unwrap();
    }
    asm.push(&s.packet(10, 5)).unwrap(); // duplicate
    for slot in 0..3 {
        asm.push(&s.packet(11, slot)).unwrap();
    }
    asm.push(&s.packet(10, 31)).unwrap();
    let f = asm.pop_frame().unwrap();
    assert_eq!(f.frame_id, 10);
    assert!(f.is_complete(), "the late packet was still in time");
    s.check(&f, |_| true);
    asm.push(&s.packet(10, 7)).unwrap(); // frame 10 already released
    for slot in 3..32 {
        asm.push(&s.packet(11, slot)).unwrap();
    }
    let g = asm.pop_frame().unwrap();
    assert_eq!(g.frame_id, 11);
    assert!(g.is_complete());
    s.check(&g, |_| true);
    let st = asm.stats();
    assert_eq!((st.duplicates_dropped, st.late_dropped), (1, 1));

    // More than REORDER_DEPTH packets of the next frame: the current one is given up.
    for slot in 0..30 {
        asm.push(&s.packet(12, slot)).unwrap();
    }
    for slot in 0..5 {
        asm.push(&s.packet(13, slot)).unwrap();
    }
    let f12 = asm.pop_frame().unwrap();
    assert_eq!((f12.frame_id, f12.missing_packets), (12, 2));
    asm.push(&s.packet(12, 30)).unwrap();
    assert_eq!(asm.stats().late_dropped, 2);
    let f13 = asm.flush().unwrap();
    assert_eq!((f13.frame_id, f13.packets_received), (13, 5));
}

#[test]
fn wrapping_column_window_expects_only_its_packets() {
    // [370, 85] at 512 columns: slots 23..=31 and 0..=5, 15 packets (windowed_frame2).
    let s = Sensor::new(LidarProfile::Rng15Rfl8Nir8, 16, 512, Some((370, 85)));
    let mut asm = FrameAssembler::new(&s.info).unwrap();
    assert_eq!(asm.expected_packets(), 15);
    let slots: Vec<usize> = (23..32).chain(0..6).collect();
    for &slot in &slots {
        asm.push(&s.packet(40, slot)).unwrap();
    }
    let f = asm.pop_frame().expect("complete for its window");
    assert!(f.is_complete());
    assert_eq!((f.packets_received, f.expected_packets), (15, 15));
    s.check(&f, |col| slots.contains(&(col / 16)));

    let s = Sensor::new(LidarProfile::Rng15Rfl8Nir8, 16, 512, Some((1, 256)));
    assert_eq!(FrameAssembler::new(&s.info).unwrap().expected_packets(), 17);
}

#[test]
fn bad_packets_are_errors_and_counted_without_losing_data() {
    let s = Sensor::new(LidarProfile::Rng19Rfl8Sig16Nir16, 16, 512, None);
    let mut asm = FrameAssembler::new(&s.info).unwrap();
    for slot in 0..16 {
        asm.push(&s.packet(1, slot)).unwrap();
    }
    let good = s.packet(1, 16);
    assert!(matches!(
        asm.push(&good[..100]),
        Err(PacketError::Size { actual: 100, .. })
    ));
    assert!(matches!(asm.push(&[]), Err(PacketError::Size { .. })));
    let mut crc = good.clone();
    crc[500] ^= 1;
    assert!(matches!(asm.push(&crc), Err(PacketError::Crc { .. })));
    let other = Sensor::new(LidarProfile::Rng19Rfl8Sig16Nir16, 16, 512, None);
    let mut foreign = other.packet(1, 16);
    other
        .fmt
        .header
        .unwrap()
        .prod_sn
        .write(&mut foreign, 0, 1234);
    // Re-seal so only the serial is wrong.
    let n = foreign.len();
    let sum = crc::Crc::<u64>::new(&crc::CRC_64_XZ).checksum(&foreign[..n - 8]);
    foreign[n - 8..].copy_from_slice(&sum.to_le_bytes());
    assert!(matches!(
        asm.push(&foreign),
        Err(PacketError::SerialMismatch {
            offset: 7,
            found: 1234,
            ..
        })
    ));
    let mut bad_col = good.clone();
    let at = s.fmt.column_offset(3) + s.fmt.column.measurement_id.offset;
    bad_col[at..at + 2].copy_from_slice(&600u16.to_le_bytes());
    let n = bad_col.len();
    let sum = crc::Crc::<u64>::new(&crc::CRC_64_XZ).checksum(&bad_col[..n - 8]);
    bad_col[n - 8..].copy_from_slice(&sum.to_le_bytes());
    assert_eq!(
        asm.push(&bad_col),
        Err(PacketError::MeasurementId {
            offset: at,
            found: 600,
            columns: 512
        })
    );
    let mut wrong_type = good.clone();
    wrong_type[0] = 3;
    assert!(matches!(
        asm.push(&wrong_type),
        Err(PacketError::PacketType { found: 3, .. })
    ));
    for slot in 16..32 {
        asm.push(&s.packet(1, slot)).unwrap();
    }
    let f = asm.pop_frame().unwrap();
    assert!(f.is_complete(), "nothing accepted was lost");
    s.check(&f, |_| true);
    let st = asm.stats();
    assert_eq!(
        (
            st.size_errors,
            st.crc_errors,
            st.id_mismatch,
            st.column_errors,
            st.type_errors
        ),
        (2, 1, 1, 1, 1)
    );
    assert_eq!(st.packets, 32 + 6);
}

#[test]
fn non_consecutive_columns_take_the_reference_path() {
    let s = Sensor::new(LidarProfile::Rng19Rfl8Sig16Nir16Dual, 8, 512, None);
    let h = 8;
    // One packet whose 16 columns are spread over the frame.
    let cols: Vec<ColumnRepr> = (0..16)
        .map(|c| ColumnRepr {
            timestamp_ns: 5 + c,
            measurement_id: (c * 31) as u16,
            valid: true,
        })
        .collect();
    let mut px = Vec::new();
    for c in &cols {
        px.extend((0..h).map(|r| s.pixel(9, r, usize::from(c.measurement_id))));
    }
    let header = HeaderRepr {
        frame_id: 9,
        init_id: INIT,
        prod_sn: SN,
        ..Default::default()
    };
    let mut buf = vec![0u8; s.fmt.lidar_packet_size()];
    s.fmt.emit_lidar(&header, &cols, &px, &mut buf).unwrap();
    let mut asm = FrameAssembler::new(&s.info).unwrap();
    asm.push(&buf).unwrap();
    let f = asm.flush().unwrap();
    for c in &cols {
        let col = usize::from(c.measurement_id);
        assert!(f.column_valid[col]);
        assert_eq!(f.column_timestamp[col], c.timestamp_ns);
        for r in 0..h {
            let want = s.pixel(9, r, col);
            assert_eq!(f.range_mm[r * 512 + col], want.range_mm);
            assert_eq!(f.range2_mm[r * 512 + col], want.range2_mm);
            assert_eq!(f.signal2[r * 512 + col], want.signal2);
        }
    }
    assert_eq!(f.valid_columns(), 16);
}

#[test]
fn recycled_frames_reuse_their_buffers() {
    let s = Sensor::new(LidarProfile::Rng19Rfl8Sig16Nir16, 16, 512, None);
    let mut asm = FrameAssembler::new(&s.info).unwrap();
    let mut ptrs = Vec::new();
    for id in 0..5 {
        for slot in 0..32 {
            asm.push(&s.packet(id, slot)).unwrap();
        }
        let f = asm.pop_frame().unwrap();
        s.check(&f, |_| true);
        ptrs.push(f.range_mm.as_ptr());
        asm.recycle(f);
    }
    assert!(
        ptrs.windows(2).all(|p| p[0] == p[1]),
        "the same buffer every frame"
    );
}

/// ouster.md 6.1 in f64, straight from the metadata.
fn reference_xyz(info: &SensorInfo, row: usize, col: usize, r: f64) -> [f64; 3] {
    use std::f64::consts::TAU;
    let w = info.format.columns_per_frame as f64;
    let te = TAU * (1.0 - col as f64 / w);
    let ta = -TAU * info.beam_azimuth_angles[row] / 360.0;
    let phi = TAU * info.beam_altitude_angles[row] / 360.0;
    let bx = info.beam_to_lidar_transform[3];
    let bz = info.beam_to_lidar_transform[11];
    let n = if bz != 0.0 { bx.hypot(bz) } else { bx };
    let d = [
        (te + ta).cos() * phi.cos(),
        (te + ta).sin() * phi.cos(),
        phi.sin(),
    ];
    let o = [
        bx * te.cos() - n * d[0],
        bx * te.sin() - n * d[1],
        bz - n * d[2],
    ];
    let p: Vec<f64> = (0..3).map(|k| r * d[k] + o[k]).collect();
    let m = &info.lidar_to_sensor_transform;
    std::array::from_fn(|k| {
        (m[4 * k] * p[0] + m[4 * k + 1] * p[1] + m[4 * k + 2] * p[2] + m[4 * k + 3]) * 0.001
    })
}

#[test]
fn xyz_matches_the_formula_and_is_nan_without_return() {
    let mode = LidarMode {
        columns: 1024,
        fps: 10,
    };
    // A tilted, offset mounting and a beam origin with a z component exercise every term.
    let mut info = SensorInfo::os1(32, mode, LidarProfile::Rng19Rfl8Sig16Nir16)
        .build()
        .unwrap();
    let (c, s) = (0.3f64.cos(), 0.3f64.sin());
    info.lidar_to_sensor_transform = [
        c, -s, 0.0, 12.0, s, c, 0.0, -7.0, 0.0, 0.0, 1.0, 38.195, 0.0, 0.0, 0.0, 1.0,
    ];
    info.beam_to_lidar_transform[11] = 4.5;
    let lut = XyzLut::new(&info);
    let n = 32 * 1024;
    let range: Vec<u32> = (0..n as u32)
        .map(|i| {
            if i % 7 == 0 {
                0
            } else {
                300 + i * 37 % 120_000
            }
        })
        .collect();
    let (mut x, mut y, mut z) = (vec![0f32; n], vec![0f32; n], vec![0f32; n]);
    lut.compute(&range, &mut x, &mut y, &mut z);
    for i in 0..n {
        let (row, col) = (i / 1024, i % 1024);
        if range[i] == 0 {
            assert!(x[i].is_nan() && y[i].is_nan() && z[i].is_nan());
            continue;
        }
        let want = reference_xyz(&info, row, col, f64::from(range[i]));
        for (got, want) in [x[i], y[i], z[i]].into_iter().zip(want) {
            // f32: a few ulp of a ~100 m coordinate.
            let tol = 5e-5 + 4e-7 * want.abs();
            assert!(
                (f64::from(got) - want).abs() < tol,
                "({row},{col}): {got} vs {want}"
            );
        }
        let d = lut.direction(row, col).unwrap();
        let o = lut.offset(row, col).unwrap();
        let r = range[i] as f32 * 0.001;
        assert!((r * d[0] + o[0] - x[i]).abs() < 1e-4);
    }
    // Short outputs: only whole rows that fit are written, nothing panics.
    let mut short = vec![0f32; 1500];
    lut.compute(&range, &mut short.clone(), &mut short.clone(), &mut short);
}

/// Garbage of the right size (and every truncation of a real packet) never panics: each
/// push is either accepted or a counted error, for every profile.
#[test]
fn garbage_never_panics() {
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for profile in LidarProfile::ALL {
        let s = Sensor::new(profile, 16, 512, None);
        let mut asm = FrameAssembler::new(&s.info).unwrap();
        let good = s.packet(1, 0);
        for len in (0..good.len()).step_by(97) {
            assert!(asm.push(&good[..len]).is_err());
        }
        let mut errors = 0;
        for _ in 0..200 {
            let mut p: Vec<u8> = (0..good.len()).map(|_| next() as u8).collect();
            if next() % 2 == 0 {
                // Plausible header so the packet reaches the column checks and the copy.
                p[..32].copy_from_slice(&good[..32.min(good.len())]);
            }
            errors += usize::from(asm.push(&p).is_err());
            while let Some(f) = asm.pop_frame() {
                asm.recycle(f);
            }
        }
        let st = asm.stats();
        let counted =
            st.size_errors + st.type_errors + st.crc_errors + st.id_mismatch + st.column_errors;
        assert!(
            counted >= errors as u64,
            "{profile:?}: every error is counted"
        );
        let _ = asm.flush();
    }
}
