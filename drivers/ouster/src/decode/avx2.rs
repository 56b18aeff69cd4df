//! AVX2 form of the SSE2 row kernel (`super::sse2`), chosen at run time: the same 4 x 4
//! transpose on 256-bit vectors, column c in the low half and c + 4 in the high half, so one
//! vector holds a word of eight consecutive columns.

use core::arch::x86_64::{
    __m256i, _MM_HINT_T1, _mm_cvtsi32_si128, _mm_prefetch, _mm256_and_si256, _mm256_loadu2_m128i,
    _mm256_packs_epi32, _mm256_permute4x64_epi64, _mm256_set1_epi32, _mm256_setzero_si256,
    _mm256_sll_epi32, _mm256_slli_epi32, _mm256_srai_epi32, _mm256_srl_epi32, _mm256_storeu_si256,
    _mm256_unpackhi_epi32, _mm256_unpackhi_epi64, _mm256_unpacklo_epi32, _mm256_unpacklo_epi64,
};

use super::sse2::{AHEAD, LOAD, Lane};
use super::{BLOCK, NIR, Out, RANGE, RANGE2, REFL, REFL2, SIGNAL, SIGNAL2};
use crate::format::PacketFormat;

/// As `super::sse2::rows`.
///
/// # Safety
/// The CPU has AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn rows<const DUAL: bool, const COL: usize>(
    pkt: &[u8],
    fmt: &PacketFormat,
    lanes: &[Lane; 7],
    out: Out<'_>,
) -> bool {
    let (h, ps, w) = (fmt.pixels_per_column, fmt.pixel_size, fmt.columns_per_frame);
    let col = if COL == 0 { fmt.column_size } else { COL };
    if fmt.columns_per_packet != BLOCK
        || col != fmt.column_size
        || h == 0
        || fmt.pixel_offset(BLOCK - 1, h - 1) + LOAD > pkt.len()
    {
        return false;
    }
    let Out {
        m0,
        has_signal2,
        frame: f,
    } = out;
    let first = fmt.pixel_offset(0, 0);
    for row in 0..h {
        let base = first + row * ps;
        let mut px = [_mm256_setzero_si256(); 8];
        for (i, v) in px.iter_mut().enumerate() {
            // Vector i: column (i / 4) * 8 + i % 4 low, that + 4 high.
            let c = (i / 4) * 8 + i % 4;
            // SAFETY: pixels (c, row) and (c + 4, row), c + 4 < 16, start at most at
            // `pixel_offset(15, h - 1)` and 16 bytes from there are within `pkt` (checked
            // above); unaligned loads.
            *v = unsafe {
                let p = pkt.as_ptr().add(base + c * col);
                _mm256_loadu2_m128i(p.add(4 * col).cast(), p.cast())
            };
        }
        let mut words = [[_mm256_setzero_si256(); 4]; 2];
        for (g, wv) in words.iter_mut().enumerate() {
            *wv = transpose(px[4 * g], px[4 * g + 1], px[4 * g + 2], px[4 * g + 3]);
        }
        let at = row * w + m0;
        if m0 + AHEAD + BLOCK <= w {
            prefetch(f.range_mm.as_ptr().wrapping_add(at + AHEAD));
            prefetch(f.signal.as_ptr().wrapping_add(at + AHEAD));
            prefetch(f.reflectivity.as_ptr().wrapping_add(at + AHEAD));
            prefetch(f.near_ir.as_ptr().wrapping_add(at + AHEAD));
            if DUAL {
                prefetch(f.range2_mm.as_ptr().wrapping_add(at + AHEAD));
                prefetch(f.reflectivity2.as_ptr().wrapping_add(at + AHEAD));
                prefetch(f.signal2.as_ptr().wrapping_add(at + AHEAD));
            }
        }
        store32(&mut f.range_mm, at, &words, lanes[RANGE]);
        store16(&mut f.reflectivity, at, &words, lanes[REFL]);
        store16(&mut f.near_ir, at, &words, lanes[NIR]);
        store16(&mut f.signal, at, &words, lanes[SIGNAL]);
        if DUAL {
            store32(&mut f.range2_mm, at, &words, lanes[RANGE2]);
            store16(&mut f.reflectivity2, at, &words, lanes[REFL2]);
            if has_signal2 {
                store16(&mut f.signal2, at, &words, lanes[SIGNAL2]);
            }
        }
    }
    true
}

#[target_feature(enable = "avx2")]
#[inline]
fn prefetch<T>(p: *const T) {
    _mm_prefetch::<_MM_HINT_T1>(p.cast());
}

#[target_feature(enable = "avx2")]
#[inline]
fn transpose(a: __m256i, b: __m256i, c: __m256i, d: __m256i) -> [__m256i; 4] {
    let (ab_lo, cd_lo) = (_mm256_unpacklo_epi32(a, b), _mm256_unpacklo_epi32(c, d));
    let (ab_hi, cd_hi) = (_mm256_unpackhi_epi32(a, b), _mm256_unpackhi_epi32(c, d));
    [
        _mm256_unpacklo_epi64(ab_lo, cd_lo),
        _mm256_unpackhi_epi64(ab_lo, cd_lo),
        _mm256_unpacklo_epi64(ab_hi, cd_hi),
        _mm256_unpackhi_epi64(ab_hi, cd_hi),
    ]
}

#[target_feature(enable = "avx2")]
#[inline]
fn field(words: &[__m256i; 4], l: Lane) -> __m256i {
    if l.mask == 0 {
        return _mm256_setzero_si256();
    }
    let v = _mm256_srl_epi32(words[l.word & 3], _mm_cvtsi32_si128(l.shift));
    let v = _mm256_and_si256(v, _mm256_set1_epi32(l.mask));
    _mm256_sll_epi32(v, _mm_cvtsi32_si128(l.up))
}

#[target_feature(enable = "avx2")]
#[inline]
fn store32(dst: &mut [u32], at: usize, words: &[[__m256i; 4]; 2], l: Lane) {
    let Some(run) = dst.get_mut(at..at + BLOCK) else {
        return;
    };
    for (g, w) in words.iter().enumerate() {
        // SAFETY: `run` has 16 elements; group g stores elements 8g..8g + 8; unaligned store.
        unsafe { _mm256_storeu_si256(run.as_mut_ptr().add(8 * g).cast(), field(w, l)) };
    }
}

#[target_feature(enable = "avx2")]
#[inline]
fn store16(dst: &mut [u16], at: usize, words: &[[__m256i; 4]; 2], l: Lane) {
    let Some(run) = dst.get_mut(at..at + BLOCK) else {
        return;
    };
    let lo = _mm256_srai_epi32::<16>(_mm256_slli_epi32::<16>(field(&words[0], l)));
    let hi = _mm256_srai_epi32::<16>(_mm256_slli_epi32::<16>(field(&words[1], l)));
    // The pack works per 128-bit half: columns 0-3, 8-11 | 4-7, 12-15; put them in order.
    let packed = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packs_epi32(lo, hi));
    // SAFETY: `run` has 16 elements, 32 bytes; unaligned store.
    unsafe { _mm256_storeu_si256(run.as_mut_ptr().cast(), packed) };
}
