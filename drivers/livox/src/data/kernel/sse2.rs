//! SSE2 form of the cartesian kernel (x86-64 only; SSE2 is part of its baseline, so no
//! run-time detection): each return is one 16-byte unaligned load, four returns are
//! transposed 4 x 4 so one vector holds x (y, z, the reflectivity|tag word) of four returns,
//! and every column is written with whole-vector stores straight into its spare capacity
//! (no zero fill first); "no return" is counted with vector compares on the way.

use core::arch::x86_64::{
    __m128i, _mm_add_epi32, _mm_and_si128, _mm_cmpeq_epi32, _mm_cvtepi32_ps, _mm_cvtsi128_si32,
    _mm_loadu_si128, _mm_or_si128, _mm_packs_epi32, _mm_packus_epi16, _mm_set1_epi32,
    _mm_setzero_si128, _mm_srli_epi32, _mm_srli_si128, _mm_storeu_ps, _mm_storeu_si128,
    _mm_sub_epi32, _mm_unpackhi_epi32, _mm_unpackhi_epi64, _mm_unpacklo_epi32, _mm_unpacklo_epi64,
};
use core::mem::MaybeUninit;

use crate::data::points::PointBuffer;

/// The spare capacity of the five per-return columns, the first `rows` rows of each.
pub(super) struct Spare<'a> {
    pub(super) x: &'a mut [MaybeUninit<f32>],
    pub(super) y: &'a mut [MaybeUninit<f32>],
    pub(super) z: &'a mut [MaybeUninit<f32>],
    pub(super) refl: &'a mut [MaybeUninit<u8>],
    pub(super) tag: &'a mut [MaybeUninit<u8>],
}

/// Rows the vector kernels write for a payload of `returns` returns: whole groups of four,
/// as far as every column's spare capacity goes (the caller reserved it; this only makes
/// sure).
pub(super) fn vector_rows(out: &mut PointBuffer, returns: usize) -> usize {
    let spare = |cap: usize, len: usize| cap - len;
    let room = spare(out.x_mm.capacity(), out.x_mm.len())
        .min(spare(out.y_mm.capacity(), out.y_mm.len()))
        .min(spare(out.z_mm.capacity(), out.z_mm.len()))
        .min(spare(out.reflectivity.capacity(), out.reflectivity.len()))
        .min(spare(out.tag.capacity(), out.tag.len()));
    let rows = returns.min(room);
    rows - rows % 4
}

impl Spare<'_> {
    pub(super) fn of(out: &mut PointBuffer) -> Spare<'_> {
        Spare {
            x: out.x_mm.spare_capacity_mut(),
            y: out.y_mm.spare_capacity_mut(),
            z: out.z_mm.spare_capacity_mut(),
            refl: out.reflectivity.spare_capacity_mut(),
            tag: out.tag.spare_capacity_mut(),
        }
    }
}

/// Makes the first `rows` spare rows of every column part of it.
///
/// # Safety
/// Every one of those rows was written in every column.
pub(super) unsafe fn commit(out: &mut PointBuffer, rows: usize) {
    // SAFETY: the caller wrote rows len..len + rows of each column, which lie within its
    // capacity (`vector_rows`), so they are initialized values of the element type.
    unsafe {
        out.x_mm.set_len(out.x_mm.len() + rows);
        out.y_mm.set_len(out.y_mm.len() + rows);
        out.z_mm.set_len(out.z_mm.len() + rows);
        out.reflectivity.set_len(out.reflectivity.len() + rows);
        out.tag.set_len(out.tag.len() + rows);
    }
}

/// Appends the first returns of `payload` (`P`-byte cartesian returns) in groups of 16,
/// then 4; gives (returns appended, "no return" among them). The caller appends the rest.
///
/// # Safety
/// The CPU has SSE2 (always so on x86-64: it is part of the baseline).
#[target_feature(enable = "sse2")]
pub(super) unsafe fn cartesian<const P: usize, const TAG: bool>(
    payload: &[u8],
    out: &mut PointBuffer,
) -> (usize, u64) {
    let rows = vector_rows(out, payload.len() / P);
    let mut spare = Spare::of(out);
    let mut none = _mm_setzero_si128();
    let mut j = 0;
    while j + 16 <= rows {
        let q = [0, 4, 8, 12].map(|o| quad::<P>(payload, j + o));
        for (o, w) in q.iter().enumerate() {
            store_xyz(&mut spare, j + 4 * o, w);
            none = count_none(none, w);
        }
        let (refl, tag) = bytes16::<TAG>(&q);
        store_bytes16(&mut spare, j, refl, tag);
        j += 16;
    }
    none = groups_of_four::<P, TAG>(payload, &mut spare, j, rows, none);
    // SAFETY: rows 0..rows of every column were written above: the 16-groups up to `j`,
    // then the 4-groups up to `rows` (a multiple of 4), each group every column.
    unsafe { commit(out, rows) };
    (rows, lane_sum(none))
}

/// Returns `j..rows` (a multiple of 4 apart) in groups of four; used by both kernels.
#[target_feature(enable = "sse2")]
#[inline]
pub(super) fn groups_of_four<const P: usize, const TAG: bool>(
    payload: &[u8],
    spare: &mut Spare<'_>,
    mut j: usize,
    rows: usize,
    mut none: __m128i,
) -> __m128i {
    let mask = _mm_set1_epi32(0xFF);
    while j + 4 <= rows {
        let w = quad::<P>(payload, j);
        store_xyz(spare, j, &w);
        none = count_none(none, &w);
        let refl = _mm_and_si128(w[3], mask);
        let tag = if TAG {
            _mm_and_si128(_mm_srli_epi32::<8>(w[3]), mask)
        } else {
            _mm_setzero_si128()
        };
        put4(spare.refl.get_mut(j..j + 4), low_bytes(refl));
        put4(spare.tag.get_mut(j..j + 4), low_bytes(tag));
        j += 4;
    }
    none
}

/// The 16 bytes from the start of return `j`. The last return of a payload has fewer than
/// 16 bytes behind it; that one is read through a zero-padded copy.
#[target_feature(enable = "sse2")]
#[inline]
pub(super) fn load<const P: usize>(payload: &[u8], j: usize) -> __m128i {
    match payload.get(j * P..).and_then(|s| s.first_chunk::<16>()) {
        // SAFETY: `b` is 16 readable bytes; `_mm_loadu_si128` has no alignment need.
        Some(b) => unsafe { _mm_loadu_si128(b.as_ptr().cast()) },
        None => load_padded(payload.get(j * P..).unwrap_or_default()),
    }
}

#[cold]
#[target_feature(enable = "sse2")]
#[inline(never)]
fn load_padded(rest: &[u8]) -> __m128i {
    let mut b = [0u8; 16];
    b.iter_mut().zip(rest).for_each(|(d, s)| *d = *s);
    // SAFETY: `b` is 16 readable bytes; unaligned load.
    unsafe { _mm_loadu_si128(b.as_ptr().cast()) }
}

/// Returns j..j + 4 as [x, y, z, word 3] of the four (word 3: reflectivity in its low
/// byte, then the tag or the next return's first bytes).
#[target_feature(enable = "sse2")]
#[inline]
pub(super) fn quad<const P: usize>(payload: &[u8], j: usize) -> [__m128i; 4] {
    let (a, b, c, d) = (
        load::<P>(payload, j),
        load::<P>(payload, j + 1),
        load::<P>(payload, j + 2),
        load::<P>(payload, j + 3),
    );
    let (ab_lo, cd_lo) = (_mm_unpacklo_epi32(a, b), _mm_unpacklo_epi32(c, d));
    let (ab_hi, cd_hi) = (_mm_unpackhi_epi32(a, b), _mm_unpackhi_epi32(c, d));
    [
        _mm_unpacklo_epi64(ab_lo, cd_lo),
        _mm_unpackhi_epi64(ab_lo, cd_lo),
        _mm_unpacklo_epi64(ab_hi, cd_hi),
        _mm_unpackhi_epi64(ab_hi, cd_hi),
    ]
}

/// Adds one per lane whose x, y and z are all 0 (the i32 words: 0 converts to 0.0 and
/// nothing else does, so this is the f32 test too).
#[target_feature(enable = "sse2")]
#[inline]
pub(super) fn count_none(none: __m128i, w: &[__m128i; 4]) -> __m128i {
    let xyz = _mm_or_si128(_mm_or_si128(w[0], w[1]), w[2]);
    _mm_sub_epi32(none, _mm_cmpeq_epi32(xyz, _mm_setzero_si128()))
}

#[target_feature(enable = "sse2")]
#[inline]
pub(super) fn lane_sum(v: __m128i) -> u64 {
    let s = _mm_add_epi32(v, _mm_srli_si128::<8>(v));
    let s = _mm_add_epi32(s, _mm_srli_si128::<4>(s));
    // Each lane counts at most a quarter of one packet's returns: never negative.
    u64::from(_mm_cvtsi128_si32(s).unsigned_abs())
}

/// x, y, z of returns j..j + 4, converted i32 -> f32 (round to nearest, as `as f32`).
#[target_feature(enable = "sse2")]
#[inline]
fn store_xyz(spare: &mut Spare<'_>, j: usize, w: &[__m128i; 4]) {
    for (col, v) in [&mut spare.x, &mut spare.y, &mut spare.z]
        .into_iter()
        .zip(w)
    {
        if let Some(run) = col.get_mut(j..j + 4) {
            // SAFETY: `run` is 4 writable f32; `_mm_storeu_ps` has no alignment need.
            unsafe { _mm_storeu_ps(run.as_mut_ptr().cast(), _mm_cvtepi32_ps(*v)) };
        }
    }
}

/// The low byte of each 32-bit lane of four 16-return quads' word 3 (reflectivity), and of
/// that word shifted by 8 (tag; 0 without tags), as 16 bytes each.
#[target_feature(enable = "sse2")]
#[inline]
fn bytes16<const TAG: bool>(q: &[[__m128i; 4]; 4]) -> (__m128i, __m128i) {
    let mask = _mm_set1_epi32(0xFF);
    let pack = |s: [__m128i; 4]| {
        let lo = _mm_packs_epi32(_mm_and_si128(s[0], mask), _mm_and_si128(s[1], mask));
        let hi = _mm_packs_epi32(_mm_and_si128(s[2], mask), _mm_and_si128(s[3], mask));
        _mm_packus_epi16(lo, hi)
    };
    let refl = pack([q[0][3], q[1][3], q[2][3], q[3][3]]);
    let tag = if TAG {
        pack([q[0][3], q[1][3], q[2][3], q[3][3]].map(|w| _mm_srli_epi32::<8>(w)))
    } else {
        _mm_setzero_si128()
    };
    (refl, tag)
}

#[target_feature(enable = "sse2")]
#[inline]
fn store_bytes16(spare: &mut Spare<'_>, j: usize, refl: __m128i, tag: __m128i) {
    for (col, v) in [&mut spare.refl, &mut spare.tag]
        .into_iter()
        .zip([refl, tag])
    {
        if let Some(run) = col.get_mut(j..j + 16) {
            // SAFETY: `run` is 16 writable bytes; unaligned store.
            unsafe { _mm_storeu_si128(run.as_mut_ptr().cast(), v) };
        }
    }
}

/// The low bytes of four 32-bit lanes holding values 0..=255.
#[target_feature(enable = "sse2")]
#[inline]
fn low_bytes(v: __m128i) -> [u8; 4] {
    let z = _mm_setzero_si128();
    _mm_cvtsi128_si32(_mm_packus_epi16(_mm_packs_epi32(v, z), z)).to_le_bytes()
}

#[target_feature(enable = "sse2")]
#[inline]
fn put4(run: Option<&mut [MaybeUninit<u8>]>, b: [u8; 4]) {
    if let Some(run) = run {
        run.iter_mut().zip(b).for_each(|(d, s)| {
            d.write(s);
        });
    }
}
