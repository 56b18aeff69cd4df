use super::*;
use crate::data::DataType;

#[test]
fn dual_cartesian_columns() {
    let layout = DataType::DualCartesian.layout().unwrap();
    let mut payload = vec![0u8; 3 * 28];
    for (k, block) in payload.chunks_exact_mut(14).enumerate() {
        block[0..4].copy_from_slice(&(k as i32 * 10).to_le_bytes());
        block[12] = k as u8;
        block[13] = 0x10 << (k % 2);
    }
    let mut out = PointBuffer::new();
    let spread = Spread {
        base_ns: 1000,
        interval_ps: 4_167_000,
        lines: 6,
    };
    append(&payload, &layout, spread, &mut out);
    assert_eq!(out.x_mm, [0.0, 10.0, 20.0, 30.0, 40.0, 50.0]);
    let col = |f: fn(&PointBuffer, usize) -> Option<u64>| -> Vec<u64> {
        (0..out.len()).map(|i| f(&out, i).unwrap()).collect()
    };
    assert_eq!(col(|b, i| b.echo(i).map(u64::from)), [0, 1, 0, 1, 0, 1]);
    assert_eq!(col(|b, i| b.line(i).map(u64::from)), [0, 0, 1, 1, 2, 2]);
    assert_eq!(
        col(PointBuffer::time_ns),
        [1000, 1000, 5167, 5167, 9334, 9334]
    );
    assert_eq!(out.tag, [0x10, 0x20, 0x10, 0x20, 0x10, 0x20]);
}

#[test]
fn spherical_conversion() {
    // theta 90 deg, phi 0: straight along x.
    let (x, y, z) = to_cartesian(10_000, 9000, 0);
    assert!((x - 10_000.0).abs() < 1e-3 && y.abs() < 1e-3 && z.abs() < 1e-3);
    let (x, y, z) = to_cartesian(10_000, 9000, 9000);
    assert!(x.abs() < 1e-3 && (y - 10_000.0).abs() < 1e-3 && z.abs() < 1e-3);
}

/// Deterministic bytes (xorshift64*): every bit pattern of x, y, z, reflectivity and tag.
fn noise(len: usize, mut seed: u64) -> Vec<u8> {
    (0..len)
        .map(|_| {
            seed ^= seed >> 12;
            seed ^= seed << 25;
            seed ^= seed >> 27;
            (seed.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 56) as u8
        })
        .collect()
}

/// `n` returns of `p` bytes: random words (large, negative, beyond 2^24 so the f32 rounding
/// is exercised), every third return "no return" (x = y = z = 0) and a few with only one
/// coordinate 0.
fn returns(p: usize, n: usize, seed: u64) -> Vec<u8> {
    let mut b = noise(p * n, seed);
    for (k, r) in b.chunks_exact_mut(p).enumerate() {
        match k % 7 {
            0 | 3 | 6 => r[..12].fill(0),
            1 => r[4..8].fill(0),
            4 => r[..4].copy_from_slice(&(k as i32 * 1000 - 20_000).to_le_bytes()),
            _ => {}
        }
    }
    b
}

/// The buffer a kernel appended to, as bits (so -0.0, NaN-free f32 compare exactly).
type Bits = (Vec<u32>, Vec<u32>, Vec<u32>, Vec<u8>, Vec<u8>, u64);

fn bits(out: &PointBuffer, none: u64) -> Bits {
    let f = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect();
    (
        f(&out.x_mm),
        f(&out.y_mm),
        f(&out.z_mm),
        out.reflectivity.clone(),
        out.tag.clone(),
        none,
    )
}

/// A buffer already holding a few returns, as the daemon's is after earlier packets.
fn used_buffer() -> PointBuffer {
    let mut out = PointBuffer::with_capacity(4);
    cartesian_scalar::<14, true>(returns(14, 3, 99).as_chunks::<14>().0, &mut out);
    out
}

#[cfg(target_arch = "x86_64")]
fn check_vector_kernels<const P: usize, const TAG: bool>() {
    for n in 0..=130 {
        let payload = returns(P, n, n as u64 + 1);
        let mut want = used_buffer();
        want.reserve_returns(n);
        let none = cartesian_scalar::<P, TAG>(payload.as_chunks::<P>().0, &mut want);
        let want = bits(&want, none);
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        for wide in [false, true].into_iter().filter(|&w| !w || avx2) {
            let mut got = used_buffer();
            got.reserve_returns(n);
            // SAFETY: SSE2 is the x86-64 baseline; AVX2 only where detected.
            let (done, none) = unsafe {
                if wide {
                    avx2::cartesian::<P, TAG>(&payload, &mut got)
                } else {
                    sse2::cartesian::<P, TAG>(&payload, &mut got)
                }
            };
            assert_eq!(done, n - n % 4, "P {P} n {n} avx2 {wide}");
            let rest = payload.as_chunks::<P>().0.get(done..).unwrap();
            let none = none + cartesian_scalar::<P, TAG>(rest, &mut got);
            assert_eq!(bits(&got, none), want, "P {P} n {n} avx2 {wide}");
        }
    }
}

/// The SSE2 and AVX2 kernels give the scalar kernel's bits for both cartesian return
/// sizes (types 0 and 2/4/7), every length from 0 to 130 returns and "no return" points.
#[cfg(target_arch = "x86_64")]
#[test]
fn vector_kernels_match_the_scalar_kernel() {
    check_vector_kernels::<13, false>();
    check_vector_kernels::<14, true>();
}

/// Without reserved room the vector kernels write nothing and the scalar path does it all.
#[cfg(target_arch = "x86_64")]
#[test]
fn vector_kernels_stay_within_the_capacity() {
    let payload = returns(14, 96, 5);
    let mut out = PointBuffer::new();
    // SAFETY: SSE2 is the x86-64 baseline.
    assert_eq!(
        unsafe { sse2::cartesian::<14, true>(&payload, &mut out) },
        (0, 0)
    );
    assert!(out.is_empty());
}

/// Through `append`, every cartesian type (whatever kernel this CPU runs) gives the scalar
/// kernel's bits and one span with the packet's echo count.
#[test]
fn append_matches_the_scalar_kernel() {
    let spread = Spread {
        base_ns: 7,
        interval_ps: 4_167_000,
        lines: 6,
    };
    for dt in [
        DataType::Cartesian,
        DataType::ExtendedCartesian,
        DataType::DualCartesian,
        DataType::TripleCartesian,
    ] {
        let layout = dt.layout().unwrap();
        let p = layout.sample_size / layout.echoes;
        for samples in [1, 2, 5, layout.nominal_samples] {
            let payload = returns(p, samples * layout.echoes, samples as u64);
            let mut got = used_buffer();
            let none = append(&payload, &layout, spread, &mut got);
            let mut want = used_buffer();
            let n = if layout.has_tag {
                cartesian_scalar::<14, true>(payload.as_chunks::<14>().0, &mut want)
            } else {
                cartesian_scalar::<13, false>(payload.as_chunks::<13>().0, &mut want)
            };
            assert_eq!(bits(&got, none), bits(&want, n), "{dt:?} {samples}");
            let span = got.spans().last().copied().unwrap();
            assert_eq!(
                (span.first, span.returns, span.echoes),
                (3, samples * layout.echoes, layout.echoes as u8)
            );
        }
    }
}
