//! Point kernels: the returns of one checked packet appended to a [`PointBuffer`], one span
//! per packet. Cartesian returns go through a SIMD kernel (`sse2`, or `avx2` where the CPU
//! has it) with the scalar form here as the fallback and the reference it is tested against.

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod sse2;

use super::Layout;
use super::points::{PointBuffer, Spread};

/// Appends the returns of `payload` (whole samples of `layout`, checked by the caller);
/// returns how many were "no return" (x = y = z = 0, or depth 0).
pub(crate) fn append(
    payload: &[u8],
    layout: &Layout,
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    let echoes = layout.echoes as u8;
    // The returns of a cartesian sample are contiguous, so a cartesian packet is a run of
    // returns of 13 (type 0) or 14 bytes whatever its echo count.
    match (layout.spherical, layout.has_tag) {
        (false, false) => cartesian::<13, false>(payload, echoes, spread, out),
        (false, true) => cartesian::<14, true>(payload, echoes, spread, out),
        (true, false) => spherical_single::<9, false>(payload, spread, out),
        (true, true) => match layout.echoes {
            1 => spherical_single::<10, true>(payload, spread, out),
            2 => spherical_multi::<16, 2>(payload, spread, out),
            _ => spherical_multi::<22, 3>(payload, spread, out),
        },
    }
}

/// Cartesian returns of `P` bytes: x, y, z i32 mm, reflectivity[, tag]. The vector kernel
/// takes every whole group of four returns; the scalar one the rest (0-3).
fn cartesian<const P: usize, const TAG: bool>(
    payload: &[u8],
    echoes: u8,
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    let (returns, _) = payload.as_chunks::<P>();
    out.push_span(
        returns.len(),
        spread.base_ns,
        spread.interval_ps,
        echoes,
        spread.lines,
    );
    out.reserve_returns(returns.len());
    let (done, empty) = vector_cartesian::<P, TAG>(payload, out);
    match returns.get(done..) {
        Some(rest) if !rest.is_empty() => empty + cartesian_scalar::<P, TAG>(rest, out),
        _ => empty,
    }
}

/// The SIMD kernel where the target has one: appends the first returns of `payload` and
/// gives (returns appended, "no return" among them); (0, 0) elsewhere.
#[inline(always)]
fn vector_cartesian<const P: usize, const TAG: bool>(
    payload: &[u8],
    out: &mut PointBuffer,
) -> (usize, u64) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { avx2::cartesian::<P, TAG>(payload, out) };
        }
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { sse2::cartesian::<P, TAG>(payload, out) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (payload, out);
        (0, 0)
    }
}

/// The reference form of the cartesian kernel; each column is one exact-size extend.
fn cartesian_scalar<const P: usize, const TAG: bool>(
    returns: &[[u8; P]],
    out: &mut PointBuffer,
) -> u64 {
    const { assert!(P >= 13 + TAG as usize) };
    let word = |r: &[u8; P], o: usize| i32::from_le_bytes([r[o], r[o + 1], r[o + 2], r[o + 3]]);
    // i32 mm to f32: exact below 2^24 mm, the conversion the reference decode uses.
    out.x_mm.extend(returns.iter().map(|r| word(r, 0) as f32));
    out.y_mm.extend(returns.iter().map(|r| word(r, 4) as f32));
    out.z_mm.extend(returns.iter().map(|r| word(r, 8) as f32));
    out.reflectivity.extend(returns.iter().map(|r| r[12]));
    out.tag
        .extend(returns.iter().map(|r| if TAG { r[P - 1] } else { 0 }));
    let none = |r: &[u8; P]| u64::from(word(r, 0) | word(r, 4) | word(r, 8) == 0);
    returns.iter().map(none).sum()
}

fn to_cartesian(depth_mm: u32, theta_cdeg: u16, phi_cdeg: u16) -> (f32, f32, f32) {
    let r = f64::from(depth_mm);
    let theta = (f64::from(theta_cdeg) / 100.0).to_radians();
    let phi = (f64::from(phi_cdeg) / 100.0).to_radians();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    ((r * st * cp) as f32, (r * st * sp) as f32, (r * ct) as f32)
}

#[inline(always)]
fn u32_at<const S: usize>(b: &[u8; S], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

#[inline(always)]
fn u16_at<const S: usize>(b: &[u8; S], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

/// One converted return onto the end of every column (capacity reserved by the caller;
/// the sin/cos of the conversion dwarf the push).
#[inline(always)]
fn push(out: &mut PointBuffer, xyz: (f32, f32, f32), refl: u8, tag: u8) {
    out.x_mm.push(xyz.0);
    out.y_mm.push(xyz.1);
    out.z_mm.push(xyz.2);
    out.reflectivity.push(refl);
    out.tag.push(tag);
}

/// Types 1 and 3: depth u32, theta u16, phi u16, refl[, tag] per sample.
fn spherical_single<const S: usize, const TAG: bool>(
    payload: &[u8],
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    const { assert!(S >= 9 + TAG as usize) };
    let (samples, _) = payload.as_chunks::<S>();
    out.push_span(
        samples.len(),
        spread.base_ns,
        spread.interval_ps,
        1,
        spread.lines,
    );
    out.reserve_returns(samples.len());
    let mut empty = 0;
    for s in samples {
        let depth = u32_at(s, 0);
        empty += u64::from(depth == 0);
        let xyz = to_cartesian(depth, u16_at(s, 4), u16_at(s, 6));
        push(out, xyz, s[8], if TAG { s[S - 1] } else { 0 });
    }
    empty
}

/// Types 5 and 8: theta, phi shared by `R` (depth u32, refl, tag) returns; `S = 4 + 6 R`.
fn spherical_multi<const S: usize, const R: usize>(
    payload: &[u8],
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    const { assert!(S == 4 + 6 * R) };
    let (samples, _) = payload.as_chunks::<S>();
    out.push_span(
        samples.len() * R,
        spread.base_ns,
        spread.interval_ps,
        R as u8,
        spread.lines,
    );
    out.reserve_returns(samples.len() * R);
    let mut empty = 0;
    for s in samples {
        let (theta, phi) = (u16_at(s, 0), u16_at(s, 2));
        for e in 0..R {
            let o = 4 + 6 * e;
            let depth = u32_at(s, o);
            empty += u64::from(depth == 0);
            let xyz = to_cartesian(depth, theta, phi);
            push(out, xyz, s[o + 4], s[o + 5]);
        }
    }
    empty
}

#[cfg(test)]
mod tests;
