//! SSE2 form of the row kernel (x86-64 only; SSE2 is part of its baseline, so no run-time
//! detection): four pixels of one row, from four columns, are loaded as 16 bytes each and
//! transposed 4 x 4, so one vector holds the same 32-bit word of four columns; every field is
//! then shifted and masked out for four columns at once and each run is 16-byte stores. The
//! frame lines the next packet will write are prefetched, as no hardware prefetcher does.

use core::arch::x86_64::{
    __m128i, _MM_HINT_T1, _mm_and_si128, _mm_cvtsi32_si128, _mm_loadu_si128, _mm_packs_epi32,
    _mm_prefetch, _mm_set1_epi32, _mm_setzero_si128, _mm_sll_epi32, _mm_slli_epi32, _mm_srai_epi32,
    _mm_srl_epi32, _mm_storeu_si128, _mm_unpackhi_epi32, _mm_unpackhi_epi64, _mm_unpacklo_epi32,
    _mm_unpacklo_epi64,
};

use super::{BLOCK, NIR, Out, RANGE, RANGE2, REFL, REFL2, SIGNAL, SIGNAL2};
use crate::format::PacketFormat;

/// Bytes loaded per pixel: a field may sit anywhere in the first 16.
pub(super) const LOAD: usize = 16;

/// Into L2: a packet's prefetches are 32 KB, most of L1.
const HINT: i32 = _MM_HINT_T1;
/// How far ahead in the row the frame lines are prefetched: the next packet's run.
pub(super) const AHEAD: usize = BLOCK;

/// A field as the vector kernel extracts it from its pixel's 32-bit words:
/// `((word >> shift) & mask) << up`. An absent field has mask 0 and reads as 0.
#[derive(Clone, Copy)]
pub(super) struct Lane {
    pub(super) word: usize,
    pub(super) shift: i32,
    pub(super) mask: i32,
    pub(super) up: i32,
}

/// The lanes of a table packed by `super::pack`, or `None` when a field crosses a 32-bit
/// word boundary or lies beyond the 16 loaded bytes (no known profile does).
pub(super) const fn lanes(d: [u32; 7]) -> Option<[Lane; 7]> {
    let mut out = [Lane {
        word: 0,
        shift: 0,
        mask: 0,
        up: 0,
    }; 7];
    let mut i = 0;
    while i < 7 {
        let f = d[i];
        if f == u32::MAX {
            return None;
        }
        if f != 0 {
            let off = (f & 0xFF) as usize;
            let width = ((f >> 8) & 0xF) as usize;
            let up = (f >> 12) & 0xF;
            let bits = (f >> 16) & 0x3F;
            if off / 4 != (off + width - 1) / 4 || off + width > LOAD || bits > 32 {
                return None;
            }
            let mask = if bits >= 32 {
                u32::MAX
            } else {
                (1 << bits) - 1
            };
            out[i] = Lane {
                word: off / 4,
                shift: 8 * (off % 4) as i32,
                mask: mask as i32,
                up: up as i32,
            };
        }
        i += 1;
    }
    Some(out)
}

/// The kernel of `super::fused` for 16-column packets with SSE2. `COL` is the column size
/// in bytes when known at compile time (0 = read from `fmt`; a constant that differs from
/// `fmt` declines the packet). Returns false, writing nothing, when a check fails.
///
/// # Safety
/// The CPU has SSE2 (always so on x86-64: it is part of the baseline).
#[target_feature(enable = "sse2")]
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
        let mut px = [_mm_setzero_si128(); BLOCK];
        for (c, v) in px.iter_mut().enumerate() {
            // SAFETY: pixel (c, row) for c < 16 starts at `base + c * col`, at most
            // `pixel_offset(15, h - 1)`, and 16 bytes from there are within `pkt` (checked
            // above); `_mm_loadu_si128` has no alignment need.
            *v = unsafe { _mm_loadu_si128(pkt.as_ptr().add(base + c * col).cast()) };
        }
        let mut words = [[_mm_setzero_si128(); 4]; 4];
        for (g, w) in words.iter_mut().enumerate() {
            *w = transpose(px[4 * g], px[4 * g + 1], px[4 * g + 2], px[4 * g + 3]);
        }
        let at = row * w + m0;
        if m0 + AHEAD + BLOCK <= w {
            // The next packet's runs of this row: the next line of range, the other half (or
            // the next line) of the 16-bit channels. Nothing prefetches them otherwise (the
            // hardware prefetchers do not follow 512 streams a page apart), so each would be
            // a demand miss to L3 by the time that packet comes.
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

/// A hint to bring the line at `p` into the caches; never faults, whatever `p` is.
#[target_feature(enable = "sse2")]
#[inline]
fn prefetch<T>(p: *const T) {
    _mm_prefetch::<HINT>(p.cast());
}

/// Rows of 32-bit words of pixels a, b, c, d -> word k of the four pixels, for each k.
#[target_feature(enable = "sse2")]
#[inline]
fn transpose(a: __m128i, b: __m128i, c: __m128i, d: __m128i) -> [__m128i; 4] {
    let (ab_lo, cd_lo) = (_mm_unpacklo_epi32(a, b), _mm_unpacklo_epi32(c, d));
    let (ab_hi, cd_hi) = (_mm_unpackhi_epi32(a, b), _mm_unpackhi_epi32(c, d));
    [
        _mm_unpacklo_epi64(ab_lo, cd_lo),
        _mm_unpackhi_epi64(ab_lo, cd_lo),
        _mm_unpacklo_epi64(ab_hi, cd_hi),
        _mm_unpackhi_epi64(ab_hi, cd_hi),
    ]
}

/// One field of four columns, as 32-bit values.
#[target_feature(enable = "sse2")]
#[inline]
fn field(words: &[__m128i; 4], l: Lane) -> __m128i {
    if l.mask == 0 {
        return _mm_setzero_si128();
    }
    let v = _mm_srl_epi32(words[l.word & 3], _mm_cvtsi32_si128(l.shift));
    let v = _mm_and_si128(v, _mm_set1_epi32(l.mask));
    _mm_sll_epi32(v, _mm_cvtsi32_si128(l.up))
}

/// Field `l` of the row's 16 columns into `dst[at..at + 16]` (nothing if it does not fit,
/// which the caller's size checks rule out).
#[target_feature(enable = "sse2")]
#[inline]
fn store32(dst: &mut [u32], at: usize, words: &[[__m128i; 4]; 4], l: Lane) {
    let Some(run) = dst.get_mut(at..at + BLOCK) else {
        return;
    };
    for (g, w) in words.iter().enumerate() {
        // SAFETY: `run` has 16 elements; group g stores elements 4g..4g + 4; unaligned store.
        unsafe { _mm_storeu_si128(run.as_mut_ptr().add(4 * g).cast(), field(w, l)) };
    }
}

/// As `store32` for a 16-bit channel: the low 16 bits of each value, as `v as u16` keeps.
#[target_feature(enable = "sse2")]
#[inline]
fn store16(dst: &mut [u16], at: usize, words: &[[__m128i; 4]; 4], l: Lane) {
    let Some(run) = dst.get_mut(at..at + BLOCK) else {
        return;
    };
    // Sign-extending the low half first makes the saturating pack exact for every value.
    for (half, pair) in words.chunks_exact(2).enumerate() {
        let lo = _mm_srai_epi32::<16>(_mm_slli_epi32::<16>(field(&pair[0], l)));
        let hi = _mm_srai_epi32::<16>(_mm_slli_epi32::<16>(field(&pair[1], l)));
        let packed = _mm_packs_epi32(lo, hi);
        // SAFETY: `run` has 16 elements; half h stores elements 8h..8h + 8; unaligned store.
        unsafe { _mm_storeu_si128(run.as_mut_ptr().add(8 * half).cast(), packed) };
    }
}
