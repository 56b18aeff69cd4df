//! AVX2 form of the SSE2 cartesian kernel (`super::sse2`), chosen at run time: the same
//! 4 x 4 transpose on 256-bit vectors, return j + i in the low half and j + 4 + i in the
//! high half, so one vector holds a word of eight consecutive returns; the tail of fewer
//! than 16 returns goes through the SSE2 groups of four.

use core::arch::x86_64::{
    __m256i, _mm_add_epi32, _mm_setzero_si128, _mm_storeu_si128, _mm256_and_si256,
    _mm256_castsi256_si128, _mm256_cmpeq_epi32, _mm256_cvtepi32_ps, _mm256_extracti128_si256,
    _mm256_or_si256, _mm256_packs_epi32, _mm256_packus_epi16, _mm256_permutevar8x32_epi32,
    _mm256_set_m128i, _mm256_set1_epi32, _mm256_setr_epi32, _mm256_setzero_si256,
    _mm256_srli_epi32, _mm256_storeu_ps, _mm256_sub_epi32, _mm256_unpackhi_epi32,
    _mm256_unpackhi_epi64, _mm256_unpacklo_epi32, _mm256_unpacklo_epi64,
};

use super::sse2::{Spare, commit, groups_of_four, lane_sum, load, vector_rows};
use crate::data::points::PointBuffer;

/// As `super::sse2::cartesian`.
///
/// # Safety
/// The CPU has AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn cartesian<const P: usize, const TAG: bool>(
    payload: &[u8],
    out: &mut PointBuffer,
) -> (usize, u64) {
    let rows = vector_rows(out, payload.len() / P);
    let mut spare = Spare::of(out);
    let mut none = _mm256_setzero_si256();
    let mut j = 0;
    while j + 16 <= rows {
        let lo = octet::<P>(payload, j);
        let hi = octet::<P>(payload, j + 8);
        store_xyz(&mut spare, j, &lo, &hi);
        none = count_none(count_none(none, &lo), &hi);
        store_bytes::<TAG>(&mut spare, j, lo[3], hi[3]);
        j += 16;
    }
    let narrow = groups_of_four::<P, TAG>(payload, &mut spare, j, rows, _mm_setzero_si128());
    // SAFETY: rows 0..rows of every column were written above: the 16-groups up to `j`,
    // then the 4-groups up to `rows` (a multiple of 4), each group every column.
    unsafe { commit(out, rows) };
    let wide = _mm_add_epi32(
        _mm256_castsi256_si128(none),
        _mm256_extracti128_si256::<1>(none),
    );
    (rows, lane_sum(_mm_add_epi32(wide, narrow)))
}

/// Returns j..j + 8 as [x, y, z, word 3], each vector in return order.
#[target_feature(enable = "avx2")]
#[inline]
fn octet<const P: usize>(payload: &[u8], j: usize) -> [__m256i; 4] {
    let pair =
        |i: usize| _mm256_set_m128i(load::<P>(payload, j + 4 + i), load::<P>(payload, j + i));
    let (a, b, c, d) = (pair(0), pair(1), pair(2), pair(3));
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
fn count_none(none: __m256i, w: &[__m256i; 4]) -> __m256i {
    let xyz = _mm256_or_si256(_mm256_or_si256(w[0], w[1]), w[2]);
    _mm256_sub_epi32(none, _mm256_cmpeq_epi32(xyz, _mm256_setzero_si256()))
}

#[target_feature(enable = "avx2")]
#[inline]
fn store_xyz(spare: &mut Spare<'_>, j: usize, lo: &[__m256i; 4], hi: &[__m256i; 4]) {
    for (k, col) in [&mut spare.x, &mut spare.y, &mut spare.z]
        .into_iter()
        .enumerate()
    {
        if let Some(run) = col.get_mut(j..j + 16) {
            // SAFETY: `run` is 16 writable f32; the two stores fill elements 0..8 and
            // 8..16; unaligned stores.
            unsafe {
                _mm256_storeu_ps(run.as_mut_ptr().cast(), _mm256_cvtepi32_ps(lo[k & 3]));
                _mm256_storeu_ps(
                    run.as_mut_ptr().add(8).cast(),
                    _mm256_cvtepi32_ps(hi[k & 3]),
                );
            }
        }
    }
}

/// Reflectivity (low byte of word 3) and tag (the next byte; 0 without tags) of returns
/// j..j + 16 as 16 bytes each.
#[target_feature(enable = "avx2")]
#[inline]
fn store_bytes<const TAG: bool>(spare: &mut Spare<'_>, j: usize, lo: __m256i, hi: __m256i) {
    let mask = _mm256_set1_epi32(0xFF);
    // packs/packus work per 128-bit half; their output is dwords of four returns each in
    // the order r0 r8 t0 t8 | r4 r12 t4 t12, which the permute puts back in return order.
    let refl = _mm256_packs_epi32(_mm256_and_si256(lo, mask), _mm256_and_si256(hi, mask));
    let tag = if TAG {
        _mm256_packs_epi32(
            _mm256_and_si256(_mm256_srli_epi32::<8>(lo), mask),
            _mm256_and_si256(_mm256_srli_epi32::<8>(hi), mask),
        )
    } else {
        _mm256_setzero_si256()
    };
    let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    let both = _mm256_permutevar8x32_epi32(_mm256_packus_epi16(refl, tag), order);
    for (col, v) in [&mut spare.refl, &mut spare.tag].into_iter().zip([
        _mm256_castsi256_si128(both),
        _mm256_extracti128_si256::<1>(both),
    ]) {
        if let Some(run) = col.get_mut(j..j + 16) {
            // SAFETY: `run` is 16 writable bytes; unaligned store.
            unsafe { _mm_storeu_si128(run.as_mut_ptr().cast(), v) };
        }
    }
}
