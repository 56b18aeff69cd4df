//! The NaN fill of one row with AVX-512 and full-width stores, for widths that are a multiple
//! of 16: neighbour validity from per-row bitmaps of the mask, left/right neighbours by lane
//! rotation of the row's own vectors (the column wrap included), and per channel one blend of
//! the means into the centre vector, stored whole. Same bits as the scalar fill (tested).
//!
//! Written by hand because LLVM does not vectorise the scalar fill; it replaces the masked
//! version (`fill_avx512`) wherever it applies, because masked stores cannot be forwarded to
//! the overlapping loads of the next chunk and stalled it.

#![cfg(target_arch = "x86_64")]

use core::arch::x86_64::*;
use std::mem::MaybeUninit;
use std::ops::Range;

use super::fill::{Channels, FillError, FillStats, Rule, check_shape};
use super::fill_avx512::{Agree, INV, RINV_F64, fill_rows_avx512};
use super::frame::{FusedFrame, NO_SOURCE, mask};

const LANES: usize = 16;
/// Widest row of the dense path: its bitmaps and plans live on the stack (an Ouster scan is
/// at most 2048 columns wide). Wider rows go to the masked version.
pub(super) const MAX_WIDTH: usize = 4096;
const CHUNKS: usize = MAX_WIDTH / LANES;

/// Whether rows `w` columns wide take the dense path.
pub(super) fn dense_width(w: usize) -> bool {
    w % LANES == 0 && w > 0 && w <= MAX_WIDTH
}

/// Fills `rows` of `frame` like `fill::fill_rows` (same result and counts) for a frame
/// written by the merge, where a MEASURED pixel's range is finite (`vminps` and `f32::min`
/// differ only on NaN). Widths the dense path does not take go to `fill_rows_avx512`.
///
/// # Safety
/// The CPU must have AVX-512 F, BW and VL and POPCNT.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,popcnt")]
pub(super) unsafe fn fill_rows_dense(
    frame: &mut FusedFrame,
    rows: Range<usize>,
    rule: Rule,
    stats: &mut FillStats,
) -> Result<(), FillError> {
    let n = check_shape(frame)?;
    let (h, w) = (frame.height, frame.width);
    if !dense_width(w) {
        // SAFETY: same features.
        return unsafe { fill_rows_avx512(frame, rows, rule, stats) };
    }
    let mut ch = Channels::of(frame, n);
    for row in rows.start..rows.end.min(h) {
        // SAFETY: the caller guarantees the features; `ch` holds `h * w` pixels per array
        // and `w` is a multiple of 16 up to MAX_WIDTH.
        unsafe { fill_row(&mut ch, row, h, w, rule, stats) };
    }
    Ok(())
}
/// Bit c set where byte `c` of the 64 (or `cols` < 64) from `p` is `value` (`equal`) or is
/// not (`!equal`); bits from `cols` on are zero.
///
/// # Safety
/// `p..p + cols` must be readable; AVX-512 BW.
#[inline(always)]
unsafe fn byte_bits(p: *const u8, cols: usize, value: u8, equal: bool) -> u64 {
    // SAFETY: a full load only where 64 bytes are readable; the tail is masked.
    unsafe {
        let v = _mm512_set1_epi8(value as i8);
        let (bytes, tail) = if cols >= 64 {
            (_mm512_loadu_si512(p.cast()), u64::MAX)
        } else {
            let tail = (1u64 << cols) - 1;
            (_mm512_maskz_loadu_epi8(tail, p.cast()), tail)
        };
        tail & if equal {
            _mm512_cmpeq_epi8_mask(bytes, v)
        } else {
            _mm512_cmpneq_epi8_mask(bytes, v)
        }
    }
}

/// One chunk's neighbour choice: its first pixel, the first pixels of the chunks left and
/// right of it (wrapping), the neighbours used per lane and the lanes filled.
#[derive(Clone, Copy)]
struct Plan {
    i0: usize,
    prev: usize,
    next: usize,
    cl: u16,
    cr: u16,
    cu: u16,
    cd: u16,
    fill: u16,
}

/// Planned chunks of one row with their `1 / n` and `n` vectors, in the order the channel
/// passes take them: even chunks, then odd ones. A chunk's left and right neighbours are
/// read from the vectors of the chunks beside it; in column order each chunk's load would
/// wait for the previous chunk's store, chaining every chunk of a channel pass on the one
/// before (the lanes read are MEASURED ones, which the fill never changes, but the CPU
/// cannot know that).
struct Plans {
    plans: [MaybeUninit<Plan>; CHUNKS],
    inv: [MaybeUninit<__m512>; CHUNKS],
    count: [MaybeUninit<__m512i>; CHUNKS],
    /// Even chunks from 0 up, odd ones from CHUNKS - 1 down.
    even: usize,
    odd: usize,
}

impl Plans {
    fn new() -> Self {
        // Not zeroed: 40 KB of stores per row, more than the row itself.
        Self {
            plans: [const { MaybeUninit::uninit() }; CHUNKS],
            inv: [const { MaybeUninit::uninit() }; CHUNKS],
            count: [const { MaybeUninit::uninit() }; CHUNKS],
            even: 0,
            odd: CHUNKS,
        }
    }

    #[inline(always)]
    fn push(&mut self, k: usize, plan: Plan, inv: __m512, count: __m512i) {
        let at = if k % 2 == 0 {
            self.even += 1;
            self.even - 1
        } else {
            self.odd -= 1;
            self.odd
        };
        self.plans[at].write(plan);
        self.inv[at].write(inv);
        self.count[at].write(count);
    }

    /// Even chunks in column order, then odd ones in reverse column order.
    fn each(&self) -> impl Iterator<Item = (&Plan, __m512, __m512i)> {
        (0..self.even).chain(self.odd..CHUNKS).map(|at| {
            // SAFETY: entries below `even` and from `odd` on were written by `push`.
            unsafe {
                (
                    self.plans[at].assume_init_ref(),
                    self.inv[at].assume_init_read(),
                    self.count[at].assume_init_read(),
                )
            }
        })
    }
}

/// # Safety
/// As for [`fill_rows_dense`], with `w` a multiple of 16 up to MAX_WIDTH and `row < h`.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,popcnt")]
unsafe fn fill_row(
    ch: &mut Channels<'_>,
    row: usize,
    h: usize,
    w: usize,
    rule: Rule,
    stats: &mut FillStats,
) {
    let chunks = w / LANES;
    let words = w.div_ceil(64);
    let base = row * w;
    let wi = w as isize;
    let one32 = _mm512_set1_epi32(1);
    let filled8 = _mm_set1_epi8(mask::FILLED as i8);
    // SAFETY: INV has 16 f32.
    let inv_table = unsafe { _mm512_loadu_ps(INV.as_ptr()) };
    let mut plans = Plans::new();
    let mask_p = ch.mask.as_mut_ptr();
    let source_p = ch.source.as_ptr();
    let f_p = ch.f.each_mut().map(|c| c.as_mut_ptr());
    let cols = |j: usize| (w - 64 * j).min(64);
    // SAFETY (bitmaps): bytes of rows row - 1 (if row > 0), row, row + 1 (if row + 1 < h),
    // 64-column word j: columns 64 j .. 64 j + cols(j).
    let measured = |r: usize, j: usize| unsafe {
        byte_bits(mask_p.add(r * w + 64 * j), cols(j), mask::MEASURED, true)
    };
    // MEASURED bits of this row's words j - 1 (its top bit), j, j + 1 (wrapping).
    let first = measured(row, 0);
    let last_col = w - 1;
    let mut before = (measured(row, words - 1) >> (last_col % 64)) & 1;
    let mut own = first;
    for j in 0..words {
        let after = if j + 1 < words {
            measured(row, j + 1)
        } else {
            first
        };
        let left = (own << 1) | before;
        let right = (own >> 1) | ((after & 1) << (cols(j) - 1));
        before = own >> 63;
        own = after;
        let i_word = base + 64 * j;
        // SAFETY: as for the bitmaps above.
        let cand = unsafe {
            byte_bits(mask_p.add(i_word), cols(j), mask::EMPTY, true)
                & byte_bits(source_p.add(i_word), cols(j), NO_SOURCE, false)
        };
        if cand == 0 {
            continue;
        }
        let up = if row > 0 { measured(row - 1, j) } else { 0 };
        let down = if row + 1 < h { measured(row + 1, j) } else { 0 };
        for q in 0..cols(j) / LANES {
            let lane16 = |word: u64| (word >> (16 * q)) as u16;
            let cand = lane16(cand);
            if cand == 0 {
                continue;
            }
            let k = 4 * j + q;
            let kl = cand & lane16(left);
            let kr = cand & lane16(right);
            let ku = cand & lane16(up);
            let kd = cand & lane16(down);
            let any = kl | kr | ku | kd;
            let i0 = base + k * LANES;
            let prev = base + ((k + chunks - 1) % chunks) * LANES;
            let next = base + ((k + 1) % chunks) * LANES;
            let (cl, cr, cu, cd) = match rule {
                Rule::Paper => (kl, kr, ku, kd),
                Rule::EdgeAware { abs, rel } => {
                    let masks = [kl, kr, ku, kd];
                    // SAFETY: as in `Neighbours::load`.
                    let [rl, rr, ru, rd] = unsafe {
                        Neighbours::load(f_p[super::fill::RANGE], i0, prev, next, wi, masks)
                    };
                    let agree = Agree::new(abs, rel);
                    let mut lo = _mm512_set1_ps(f32::INFINITY);
                    let mut hi = _mm512_set1_ps(f32::NEG_INFINITY);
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
            let plan = Plan {
                i0,
                prev,
                next,
                cl,
                cr,
                cu,
                cd,
                fill,
            };
            plans.push(k, plan, _mm512_permutexvar_ps(count, inv_table), count);
            // SAFETY: 16 mask bytes of this row from i0.
            unsafe {
                let own = _mm_loadu_si128(mask_p.add(i0).cast());
                _mm_storeu_si128(mask_p.add(i0).cast(), _mm_mask_mov_epi8(own, fill, filled8));
            }
        }
    }
    // One channel at a time over the row's planned chunks: the channel arrays lie at the same
    // offset in their pages, so a store to one channel would 4K-alias loads of the next.
    for p in f_p {
        for (c, inv, _) in plans.each() {
            // SAFETY: as in `Neighbours::load`; the store covers the chunk's 16 pixels.
            unsafe {
                let cur = _mm512_loadu_ps(p.add(c.i0));
                let [l, r, u, d] = Neighbours::load(p, c.i0, c.prev, c.next, wi, c.masks());
                let sum = _mm512_add_ps(_mm512_add_ps(l, r), _mm512_add_ps(u, d));
                _mm512_storeu_ps(p.add(c.i0), _mm512_mask_mul_ps(cur, c.fill, sum, inv));
            }
        }
    }
    // SAFETY: as above.
    unsafe { fill_times(ch.t.as_mut_ptr(), &plans, wi) };
}

impl Plan {
    #[inline(always)]
    fn masks(&self) -> [u16; 4] {
        [self.cl, self.cr, self.cu, self.cd]
    }
}

struct Neighbours;

impl Neighbours {
    /// The left, right, up and down neighbours of the 16 pixels from `i0` in the array at
    /// `p`, +0.0 in lanes whose bit is clear in the corresponding mask. Left and right come
    /// from the chunk's own vector and its neighbour chunks' (`prev`, `next`, which wrap), so
    /// every load is a whole aligned-to-chunk vector: one a previous store can forward to.
    ///
    /// # Safety
    /// `p` holds the frame; `i0`, `prev`, `next` are chunk starts of one row; the up (down)
    /// mask is zero unless a row above (below) exists. AVX-512 F.
    #[inline(always)]
    unsafe fn load(
        p: *mut f32,
        i0: usize,
        prev: usize,
        next: usize,
        wi: isize,
        [kl, kr, ku, kd]: [u16; 4],
    ) -> [__m512; 4] {
        // SAFETY: as the function's; masked-off lanes of the up / down loads are not read,
        // and their pointers are formed with `wrapping_offset` as they may lie outside.
        unsafe {
            let at = |d: isize| p.wrapping_add(i0).wrapping_offset(d);
            let (l, r) = if prev + LANES == i0 && i0 + LANES == next {
                (
                    _mm512_maskz_loadu_ps(kl, at(-1)),
                    _mm512_maskz_loadu_ps(kr, at(1)),
                )
            } else {
                let cur = _mm512_castps_si512(_mm512_loadu_ps(p.add(i0)));
                let before = _mm512_castps_si512(_mm512_loadu_ps(p.add(prev)));
                let after = _mm512_castps_si512(_mm512_loadu_ps(p.add(next)));
                (
                    _mm512_castsi512_ps(_mm512_maskz_alignr_epi32::<15>(kl, cur, before)),
                    _mm512_castsi512_ps(_mm512_maskz_alignr_epi32::<1>(kr, after, cur)),
                )
            };
            [
                l,
                r,
                _mm512_maskz_loadu_ps(ku, at(-wi)),
                _mm512_maskz_loadu_ps(kd, at(wi)),
            ]
        }
    }
}

/// The time channel of the planned chunks: `trunc(sum * RINV_F64[n])` with the sum exact in
/// f64 is the integer mean (`fill_avx512` has the proof test). The sum of four u32 needs 34
/// bits; where all four are below 2^30 it is summed in u32 (the same value, in fewer
/// instructions), else in f64.
///
/// # Safety
/// As for [`Neighbours::load`], for every plan.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,popcnt")]
unsafe fn fill_times(t_p: *mut u32, plans: &Plans, wi: isize) {
    // SAFETY: RINV_F64 has 8 f64.
    let rinv = unsafe { _mm512_loadu_pd(RINV_F64.as_ptr()) };
    let high = _mm512_set1_epi32(0xC000_0000_u32 as i32);
    let p = t_p.cast::<f32>();
    for (c, _, count) in plans.each() {
        // SAFETY: as the function's.
        let (cur, [l, r, u, d]) = unsafe {
            (
                _mm512_loadu_si512(t_p.add(c.i0).cast()),
                Neighbours::load(p, c.i0, c.prev, c.next, wi, c.masks()),
            )
        };
        let [l, r, u, d] = [
            _mm512_castps_si512(l),
            _mm512_castps_si512(r),
            _mm512_castps_si512(u),
            _mm512_castps_si512(d),
        ];
        let lo = |v: __m512i| _mm512_castsi512_si256(v);
        let hi = |v: __m512i| _mm512_extracti64x4_epi64::<1>(v);
        let reciprocal = |n: __m256i| _mm512_permutexvar_pd(_mm512_cvtepu32_epi64(n), rinv);
        let any = _mm512_or_si512(_mm512_or_si512(l, r), _mm512_or_si512(u, d));
        let t = if _mm512_test_epi32_mask(any, high) == 0 {
            let sum = _mm512_add_epi32(_mm512_add_epi32(l, r), _mm512_add_epi32(u, d));
            let mean = |half: fn(__m512i) -> __m256i| {
                let s = _mm512_cvtepu32_pd(half(sum));
                _mm512_cvttpd_epu32(_mm512_mul_pd(s, reciprocal(half(count))))
            };
            _mm512_inserti64x4::<1>(_mm512_castsi256_si512(mean(lo)), mean(hi))
        } else {
            let mean = |half: fn(__m512i) -> __m256i| {
                let f = |v: __m512i| _mm512_cvtepu32_pd(half(v));
                let s = _mm512_add_pd(_mm512_add_pd(f(l), f(r)), _mm512_add_pd(f(u), f(d)));
                _mm512_cvttpd_epu32(_mm512_mul_pd(s, reciprocal(half(count))))
            };
            _mm512_inserti64x4::<1>(_mm512_castsi256_si512(mean(lo)), mean(hi))
        };
        // SAFETY: the chunk's 16 pixels.
        unsafe { _mm512_storeu_si512(t_p.add(c.i0).cast(), _mm512_mask_mov_epi32(cur, c.fill, t)) };
    }
}

#[cfg(test)]
#[path = "fill_dense_tests.rs"]
mod tests;
