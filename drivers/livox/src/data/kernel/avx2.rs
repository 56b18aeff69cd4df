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

use super::sse2::{Block, Rows, Spare, commit, groups_of_four, lane_sum};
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
    let mut spare = Spare::of(out);
    let mut none = _mm256_setzero_si256();
    let mut j = 0;
    for (block, rows) in spare.sixteens::<P>(payload) {
        none = sixteen::<P, TAG>(block, rows, none);
        j += 16;
    }
    let (j, narrow) = groups_of_four::<P, TAG>(payload, &mut spare, j, _mm_setzero_si128());
    // SAFETY: every row below `j` was written in every column: by `sixteen` for each group
    // of 16 taken above, then by `groups_of_four`, which returns where it stopped.
    unsafe { commit(out, j) };
    let wide = _mm_add_epi32(
        _mm256_castsi256_si128(none),
        _mm256_extracti128_si256::<1>(none),
    );
    (j, lane_sum(_mm_add_epi32(wide, narrow)))
}

/// Returns j..j + 16 of the block: two octets transposed, x, y, z converted and stored,
/// reflectivity and tag packed to 16 bytes each.
#[target_feature(enable = "avx2")]
#[inline]
fn sixteen<const P: usize, const TAG: bool>(
    b: Block<'_, P, 16>,
    rows: Rows<'_, 16>,
    none: __m256i,
) -> __m256i {
    let lo = octet(b, 0);
    let hi = octet(b, 8);
    for (col, k) in [&mut *rows.x, &mut *rows.y, &mut *rows.z]
        .into_iter()
        .zip(0..3)
    {
        // SAFETY: elements 0..8 and 8..16 of a 16-element run; unaligned stores.
        unsafe {
            _mm256_storeu_ps(col.as_mut_ptr().cast(), _mm256_cvtepi32_ps(lo[k]));
            _mm256_storeu_ps(col.as_mut_ptr().add(8).cast(), _mm256_cvtepi32_ps(hi[k]));
        }
    }
    let mask = _mm256_set1_epi32(0xFF);
    // packs/packus work per 128-bit half; their output is dwords of four returns each in
    // the order r0 r8 t0 t8 | r4 r12 t4 t12, which the permute puts back in return order.
    let refl = _mm256_packs_epi32(_mm256_and_si256(lo[3], mask), _mm256_and_si256(hi[3], mask));
    let tag = if TAG {
        _mm256_packs_epi32(
            _mm256_and_si256(_mm256_srli_epi32::<8>(lo[3]), mask),
            _mm256_and_si256(_mm256_srli_epi32::<8>(hi[3]), mask),
        )
    } else {
        _mm256_setzero_si256()
    };
    let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    let both = _mm256_permutevar8x32_epi32(_mm256_packus_epi16(refl, tag), order);
    // SAFETY: 16-byte runs; unaligned stores.
    unsafe {
        _mm_storeu_si128(rows.refl.as_mut_ptr().cast(), _mm256_castsi256_si128(both));
        _mm_storeu_si128(
            rows.tag.as_mut_ptr().cast(),
            _mm256_extracti128_si256::<1>(both),
        );
    }
    count_none(count_none(none, &lo), &hi)
}

/// Returns i..i + 8 of the block (i is 0 or 8) as [x, y, z, word 3], each vector in return
/// order: return i + k in the low half, i + 4 + k in the high half before the transpose.
#[target_feature(enable = "avx2")]
#[inline]
fn octet<const P: usize>(b: Block<'_, P, 16>, i: usize) -> [__m256i; 4] {
    let pair = |k: usize| _mm256_set_m128i(b.load(i + 4 + k), b.load(i + k));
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
