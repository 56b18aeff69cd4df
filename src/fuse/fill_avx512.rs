//! The NaN fill of one row with AVX-512, 16 columns at a time: neighbour validity as bit
//! masks, masked loads (an invalid neighbour reads as +0.0, as `keep` gives the scalar
//! fill) and masked stores into the holes only. Same IEEE operations in the same order as
//! the scalar fill, so the same bits (tested against it); columns 0 and W-1 (wrap) go scalar.
//!
//! Written by hand because LLVM does not vectorise the scalar fill: its loads depend on
//! per-pixel neighbour choices, which only masked loads and stores express.

#![cfg(target_arch = "x86_64")]

use core::arch::x86_64::*;
use std::mem::MaybeUninit;
use std::ops::Range;

use super::fill::{Channels, FillError, FillStats, Rule, check_shape, fill_pixel};
use super::frame::{FusedFrame, NO_SOURCE, mask};

const LANES: usize = 16;

/// `1 / n` for n neighbours, as the scalar fill's `INV` (lane n of a permute table).
const INV: [f32; 16] = [
    0.0,
    1.0,
    0.5,
    1.0 / 3.0,
    0.25,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
];
/// `1 / n` rounded up, in f64: for a sum `t < 2^34` of four u32 times, `trunc(t * R[n])`
/// is `t / n` exactly. (For n = 3 the product lies within 2^-19 above `t / 3`, whose
/// fractional part is 0, 1/3 or 2/3; rounding to nearest cannot pass an integer.)
const RINV_F64: [f64; 8] = [
    0.0,
    1.0,
    0.5,
    f64::from_bits(0x3FD5_5555_5555_5556),
    0.25,
    0.0,
    0.0,
    0.0,
];

/// Fills `rows` of `frame` like `fill::fill_rows` (same result and counts) for a frame
/// written by the merge, where a MEASURED pixel's range is finite (`vminps` and `f32::min`
/// differ only on NaN).
///
/// # Safety
/// The CPU must have AVX-512 F, BW and VL.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,popcnt")]
pub(super) unsafe fn fill_rows_avx512(
    frame: &mut FusedFrame,
    rows: Range<usize>,
    rule: Rule,
    stats: &mut FillStats,
) -> Result<(), FillError> {
    let n = check_shape(frame)?;
    let (h, w) = (frame.height, frame.width);
    if w == 0 {
        return Ok(());
    }
    let mut ch = Channels::of(frame, n);
    for row in rows.start..rows.end.min(h) {
        // SAFETY: the caller guarantees the features; `ch` holds `h * w` pixels per array.
        unsafe { fill_inner_columns(&mut ch, row, h, w, rule, stats) };
        // Columns 0 and W-1 have their left / right neighbour across the wrap.
        let base = row * w;
        let edges = [0, w - 1];
        for &c in &edges[..if w > 1 { 2 } else { 1 }] {
            let i = base + c;
            if ch.mask[i] == mask::EMPTY && ch.source[i] != NO_SOURCE {
                let left = if c == 0 { i + w - 1 } else { i - 1 };
                let right = if c + 1 == w { base } else { i + 1 };
                let up = if row > 0 { i - w } else { i };
                let down = if row + 1 < h { i + w } else { i };
                fill_pixel(&mut ch, i, [left, right, up, down], rule, stats);
            }
        }
    }
    Ok(())
}

/// Bits of the 16 lanes from column `c0` that lie in columns `1..w-1`.
#[inline(always)]
fn inner_lanes(c0: usize, w: usize) -> u16 {
    let end = (w - 1).saturating_sub(c0).min(LANES); // lanes below column w - 1
    let start = usize::from(c0 == 0); // column 0 is not inner
    let upto = if end >= LANES {
        u16::MAX
    } else {
        (1u16 << end).wrapping_sub(1)
    };
    upto & !((1u16 << start) - 1)
}

#[target_feature(enable = "avx512f,avx512bw,avx512vl,popcnt")]
unsafe fn fill_inner_columns(
    ch: &mut Channels<'_>,
    row: usize,
    h: usize,
    w: usize,
    rule: Rule,
    stats: &mut FillStats,
) {
    let mask_p = ch.mask.as_mut_ptr();
    let source_p = ch.source.as_ptr();
    let t_p = ch.t.as_mut_ptr();
    let f_p = ch.f.each_mut().map(|c| c.as_mut_ptr());
    let has_up = row > 0;
    let has_down = row + 1 < h;
    let base = row * w;
    let zero8 = _mm_setzero_si128();
    let measured8 = _mm_set1_epi8(mask::MEASURED as i8);
    let no_source8 = _mm_set1_epi8(NO_SOURCE as i8);
    let filled8 = _mm_set1_epi8(mask::FILLED as i8);
    let one32 = _mm512_set1_epi32(1);
    let high2 = _mm512_set1_epi32(0xC000_0000_u32 as i32);
    // SAFETY: RINV_F64 has 8 f64.
    let rinv = unsafe { _mm512_loadu_pd(RINV_F64.as_ptr()) };
    // SAFETY (for the whole loop): every load and store below is masked to lanes of columns
    // 1..w-1 of this row (`inner`), so lane pointers at -1, +1 (same row), -w (only if a row
    // above exists) and +w (only if a row below exists) are inside the `h * w` arrays;
    // masked-off lanes are not accessed (AVX-512 masked loads do not fault on them).
    // Pointers are formed with `wrapping_*` because a masked-off lane may lie outside.
    // Even chunks first, then odd ones: a chunk's left and right neighbour loads overlap
    // the neighbouring chunks' masked stores, which the CPU cannot forward to a load, so in
    // column order a chunk's loads would wait for the previous chunk's stores to reach the
    // cache (perf put a quarter of the fill's samples on the first such load).
    // Not zeroed: 6.6 KB of stores per row otherwise (a tenth of what the fill stores).
    let mut plans = [const { MaybeUninit::<Plan>::uninit() }; BATCH];
    let mut invs = [const { MaybeUninit::<__m512>::uninit() }; BATCH];
    let mut planned = 0;
    let chunks = w.div_ceil(LANES);
    for k in (0..chunks).step_by(2).chain((1..chunks).step_by(2)) {
        let c0 = k * LANES;
        let inner = inner_lanes(c0, w);
        let i0 = base + c0;
        if inner == 0 {
            continue;
        }
        let own = unsafe { _mm_maskz_loadu_epi8(inner, mask_p.add(i0).cast()) };
        let empty = _mm_mask_cmpeq_epi8_mask(inner, own, zero8);
        if empty == 0 {
            continue;
        }
        let src = unsafe { _mm_maskz_loadu_epi8(empty, source_p.add(i0).cast()) };
        let cand = _mm_mask_cmpneq_epi8_mask(empty, src, no_source8);
        if cand == 0 {
            continue;
        }
        let at = |d: isize| mask_p.wrapping_add(i0).wrapping_offset(d).cast::<i8>();
        let wi = w as isize;
        let measured = |k: u16, p: *const i8| {
            let m = unsafe { _mm_maskz_loadu_epi8(k, p) };
            _mm_mask_cmpeq_epi8_mask(k, m, measured8)
        };
        let kl = measured(cand, at(-1));
        let kr = measured(cand, at(1));
        let ku = if has_up { measured(cand, at(-wi)) } else { 0 };
        let kd = if has_down { measured(cand, at(wi)) } else { 0 };
        let any = kl | kr | ku | kd;
        let (cl, cr, cu, cd) = match rule {
            Rule::Paper => (kl, kr, ku, kd),
            Rule::EdgeAware { abs, rel } => {
                let r = f_p[super::fill::RANGE];
                let ld = |k: u16, d: isize| unsafe {
                    _mm512_maskz_loadu_ps(k, r.wrapping_add(i0).wrapping_offset(d))
                };
                let (rl, rr, ru, rd) = (ld(kl, -1), ld(kr, 1), ld(ku, -wi), ld(kd, wi));
                let agree = Agree::new(abs, rel);
                let inf = _mm512_set1_ps(f32::INFINITY);
                let ninf = _mm512_set1_ps(f32::NEG_INFINITY);
                let mut lo = inf;
                let mut hi = ninf;
                for (k, v) in [(kl, rl), (kr, rr), (ku, ru), (kd, rd)] {
                    lo = _mm512_mask_min_ps(lo, k, lo, v);
                    hi = _mm512_mask_max_ps(hi, k, hi, v);
                }
                let two_or_more = (kl & (kr | ku | kd)) | (kr & (ku | kd)) | (ku & kd);
                let all = two_or_more & agree.mask(lo, hi);
                let lr = kl & kr & agree.mask(rl, rr);
                let ud = ku & kd & agree.mask(ru, rd);
                let rest = any & !all;
                let use_lr = rest & lr & !ud;
                let use_ud = rest & ud & !lr;
                stats.rejected += (rest & !(use_lr | use_ud)).count_ones() as usize;
                (
                    (all & kl) | use_lr,
                    (all & kr) | use_lr,
                    (all & ku) | use_ud,
                    (all & kd) | use_ud,
                )
            }
        };
        let fill = cl | cr | cu | cd;
        stats.candidates += cand.count_ones() as usize;
        stats.no_neighbour += (cand & !any).count_ones() as usize;
        stats.filled += fill.count_ones() as usize;
        if fill == 0 {
            continue;
        }
        let count = _mm512_add_epi32(
            _mm512_add_epi32(
                _mm512_maskz_mov_epi32(cl, one32),
                _mm512_maskz_mov_epi32(cr, one32),
            ),
            _mm512_add_epi32(
                _mm512_maskz_mov_epi32(cu, one32),
                _mm512_maskz_mov_epi32(cd, one32),
            ),
        );
        let inv = _mm512_permutexvar_ps(count, unsafe { _mm512_loadu_ps(INV.as_ptr()) });
        // Times: `trunc(sum * RINV_F64[n])` with the sum exact in f64 is the integer mean.
        // The sum of four u32 needs 34 bits; where all four are below 2^30 it is summed in
        // u32 (the same value, a third of the instructions), else in f64.
        let ldt = |k: u16, d: isize| unsafe {
            _mm512_maskz_loadu_epi32(k, t_p.wrapping_add(i0).wrapping_offset(d).cast())
        };
        let (tl, tr, tu, td) = (ldt(cl, -1), ldt(cr, 1), ldt(cu, -wi), ldt(cd, wi));
        let lo = |v: __m512i| _mm512_castsi512_si256(v);
        let hi = |v: __m512i| _mm512_extracti64x4_epi64::<1>(v);
        let reciprocal = |n: __m256i| _mm512_permutexvar_pd(_mm512_cvtepu32_epi64(n), rinv);
        let any = _mm512_or_si512(_mm512_or_si512(tl, tr), _mm512_or_si512(tu, td));
        let t = if _mm512_test_epi32_mask(any, high2) == 0 {
            let sum = _mm512_add_epi32(_mm512_add_epi32(tl, tr), _mm512_add_epi32(tu, td));
            let mean = |half: fn(__m512i) -> __m256i| {
                let s = _mm512_cvtepu32_pd(half(sum));
                _mm512_cvttpd_epu32(_mm512_mul_pd(s, reciprocal(half(count))))
            };
            _mm512_inserti64x4::<1>(_mm512_castsi256_si512(mean(lo)), mean(hi))
        } else {
            let mean = |half: fn(__m512i) -> __m256i| {
                let f = |v: __m512i| _mm512_cvtepu32_pd(half(v));
                let s = _mm512_add_pd(_mm512_add_pd(f(tl), f(tr)), _mm512_add_pd(f(tu), f(td)));
                _mm512_cvttpd_epu32(_mm512_mul_pd(s, reciprocal(half(count))))
            };
            _mm512_inserti64x4::<1>(_mm512_castsi256_si512(mean(lo)), mean(hi))
        };
        unsafe {
            _mm512_mask_storeu_epi32(t_p.add(i0).cast(), fill, t);
            _mm_mask_storeu_epi8(mask_p.add(i0).cast(), fill, filled8);
        }
        plans[planned].write(Plan {
            i0,
            cl,
            cr,
            cu,
            cd,
            fill,
        });
        invs[planned].write(inv);
        planned += 1;
        if planned == BATCH {
            // SAFETY: as for the loop; the plans hold that loop's masks.
            unsafe { fill_channels(&f_p, written(&plans, planned), written(&invs, planned), wi) };
            planned = 0;
        }
    }
    // SAFETY: as above.
    unsafe {
        fill_channels(
            &f_p,
            written(&plans, planned),
            written(&invs, planned),
            w as isize,
        );
    }
}

/// The first `n` entries of `a`.
///
/// # Safety
/// They must have been written.
#[inline(always)]
unsafe fn written<T>(a: &[MaybeUninit<T>], n: usize) -> &[T] {
    // SAFETY: as the function's; `MaybeUninit<T>` has `T`'s layout.
    unsafe { std::slice::from_raw_parts(a.as_ptr().cast::<T>(), n.min(a.len())) }
}

/// Chunks planned per batch of channel passes.
const BATCH: usize = 64;

/// One chunk's neighbour choice: first pixel, neighbours used per lane, lanes filled.
#[derive(Clone, Copy)]
struct Plan {
    i0: usize,
    cl: u16,
    cr: u16,
    cu: u16,
    cd: u16,
    fill: u16,
}

/// The float channels of the planned chunks, one channel at a time: the channel arrays
/// lie at the same offset in their pages, so a pixel's 8 channels x 3 rows all fall in one
/// L1 set (12 ways), and a store to one channel 4K-aliases loads of the others.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,popcnt")]
unsafe fn fill_channels(f_p: &[*mut f32; 7], plans: &[Plan], invs: &[__m512], wi: isize) {
    for &p in f_p {
        for (c, &inv) in plans.iter().zip(invs) {
            let ld = |k: u16, d: isize| unsafe {
                _mm512_maskz_loadu_ps(k, p.wrapping_add(c.i0).wrapping_offset(d))
            };
            let sum = _mm512_add_ps(
                _mm512_add_ps(ld(c.cl, -1), ld(c.cr, 1)),
                _mm512_add_ps(ld(c.cu, -wi), ld(c.cd, wi)),
            );
            unsafe { _mm512_mask_storeu_ps(p.add(c.i0), c.fill, _mm512_mul_ps(sum, inv)) };
        }
    }
}

/// The edge-aware range agreement `|a - b| <= max(abs, rel * min(a, b))` on 16 lanes,
/// with `f32::max`'s NaN rule (a NaN side yields the other).
struct Agree {
    abs: __m512,
    rel: __m512,
}

impl Agree {
    #[inline(always)]
    fn new(abs: f32, rel: f32) -> Self {
        // `vmaxps(x, abs)` returns `abs` when either is NaN: right for a NaN `x`; a NaN
        // `abs` must yield `x`, which -inf does (and NaN vs NaN compares false either way).
        let abs = if abs.is_nan() { f32::NEG_INFINITY } else { abs };
        // SAFETY: only called from functions with AVX-512 F enabled.
        unsafe {
            Self {
                abs: _mm512_set1_ps(abs),
                rel: _mm512_set1_ps(rel),
            }
        }
    }

    #[inline(always)]
    fn mask(&self, a: __m512, b: __m512) -> u16 {
        // SAFETY: as in `new`.
        unsafe {
            let tol = _mm512_max_ps(_mm512_mul_ps(self.rel, _mm512_min_ps(a, b)), self.abs);
            _mm512_cmp_ps_mask::<_CMP_LE_OQ>(_mm512_abs_ps(_mm512_sub_ps(a, b)), tol)
        }
    }
}

#[cfg(test)]
#[path = "fill_avx512_tests.rs"]
mod random_tests;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f64_reciprocals_divide_time_sums_exactly() {
        // The vector fill's `trunc(t * RINV_F64[n])`, in scalar f64 (the same IEEE
        // operations), against integer division, for every sum of four u32.
        let max = 4 * u64::from(u32::MAX);
        let edges = (0..200_000).chain(max - 200_000..=max);
        let spread = (0..200_000u64).map(|k| k.wrapping_mul(0x9E37_79B9_7F4A_7C15) % (max + 1));
        for t in edges.chain(spread) {
            for (n, &r) in RINV_F64.iter().enumerate().take(5).skip(1) {
                let q = (t as f64 * r).trunc() as u64;
                assert_eq!(q, t / n as u64, "{t} / {n}");
            }
        }
    }

    #[test]
    fn inner_lanes_leave_out_the_wrap_columns() {
        assert_eq!(inner_lanes(0, 1), 0);
        assert_eq!(inner_lanes(0, 2), 0);
        assert_eq!(inner_lanes(0, 3), 0b10);
        assert_eq!(inner_lanes(0, 16), 0x7FFE);
        assert_eq!(inner_lanes(0, 17), 0xFFFE);
        assert_eq!(inner_lanes(16, 17), 0);
        assert_eq!(inner_lanes(16, 18), 0b1);
        assert_eq!(inner_lanes(1008, 1024), 0x7FFF);
    }
}
