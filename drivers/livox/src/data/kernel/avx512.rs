//! AVX-512 form of the SSE2 cartesian kernel (`super::sse2`), chosen at run time: the same
//! 4 x 4 transpose on 512-bit vectors, the 128-bit lane L of vector i holding return 4 L + i,
//! so one vector holds a word of all 16 returns of a group; reflectivity and tag are
//! truncated to bytes (`vpmovdb`) and "no return" is a mask count.

use core::arch::x86_64::{
    __m512i, _mm_setzero_si128, _mm_storeu_si128, _mm512_castsi128_si512, _mm512_cvtepi32_epi8,
    _mm512_cvtepi32_ps, _mm512_inserti32x4, _mm512_or_si512, _mm512_srli_epi32, _mm512_storeu_ps,
    _mm512_testn_epi32_mask, _mm512_unpackhi_epi32, _mm512_unpackhi_epi64, _mm512_unpacklo_epi32,
    _mm512_unpacklo_epi64,
};

use super::sse2::{Block, Rows, Spare, commit, groups_of_four, lane_sum};
use crate::data::points::PointBuffer;

/// As `super::sse2::cartesian`.
///
/// # Safety
/// The CPU has AVX-512F.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn cartesian<const P: usize, const TAG: bool>(
    payload: &[u8],
    out: &mut PointBuffer,
) -> (usize, u64) {
    let mut spare = Spare::of(out);
    let mut none = 0;
    let mut j = 0;
    for (block, rows) in spare.sixteens::<P>(payload) {
        none += sixteen::<P, TAG>(block, rows);
        j += 16;
    }
    let (j, narrow) = groups_of_four::<P, TAG>(payload, &mut spare, j, _mm_setzero_si128());
    // SAFETY: every row below `j` was written in every column: by `sixteen` for each group
    // of 16 taken above, then by `groups_of_four`, which returns where it stopped.
    unsafe { commit(out, j) };
    (j, none + lane_sum(narrow))
}

/// Returns j..j + 16 of the block, stored whole; gives how many are "no return".
#[target_feature(enable = "avx512f")]
#[inline]
fn sixteen<const P: usize, const TAG: bool>(b: Block<'_, P, 16>, rows: Rows<'_, 16>) -> u64 {
    let lanes = |i: usize| {
        let v = _mm512_castsi128_si512(b.load(i));
        let v = _mm512_inserti32x4::<1>(v, b.load(4 + i));
        let v = _mm512_inserti32x4::<2>(v, b.load(8 + i));
        _mm512_inserti32x4::<3>(v, b.load(12 + i))
    };
    let (a, bb, c, d) = (lanes(0), lanes(1), lanes(2), lanes(3));
    let (ab_lo, cd_lo) = (_mm512_unpacklo_epi32(a, bb), _mm512_unpacklo_epi32(c, d));
    let (ab_hi, cd_hi) = (_mm512_unpackhi_epi32(a, bb), _mm512_unpackhi_epi32(c, d));
    let w: [__m512i; 4] = [
        _mm512_unpacklo_epi64(ab_lo, cd_lo),
        _mm512_unpackhi_epi64(ab_lo, cd_lo),
        _mm512_unpacklo_epi64(ab_hi, cd_hi),
        _mm512_unpackhi_epi64(ab_hi, cd_hi),
    ];
    for (col, v) in [&mut *rows.x, &mut *rows.y, &mut *rows.z]
        .into_iter()
        .zip(w)
    {
        // SAFETY: a 16-element run of f32; unaligned store.
        unsafe { _mm512_storeu_ps(col.as_mut_ptr().cast(), _mm512_cvtepi32_ps(v)) };
    }
    // Truncation to the low byte of each lane: the reflectivity, and after the shift the tag.
    let refl = _mm512_cvtepi32_epi8(w[3]);
    let tag = if TAG {
        _mm512_cvtepi32_epi8(_mm512_srli_epi32::<8>(w[3]))
    } else {
        _mm_setzero_si128()
    };
    // SAFETY: 16-byte runs; unaligned stores.
    unsafe {
        _mm_storeu_si128(rows.refl.as_mut_ptr().cast(), refl);
        _mm_storeu_si128(rows.tag.as_mut_ptr().cast(), tag);
    }
    let xyz = _mm512_or_si512(_mm512_or_si512(w[0], w[1]), w[2]);
    u64::from(_mm512_testn_epi32_mask(xyz, xyz).count_ones())
}
