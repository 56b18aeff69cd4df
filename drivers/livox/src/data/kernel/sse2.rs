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

/// The spare capacity of the five per-return columns.
pub(super) struct Spare<'a> {
    x: &'a mut [MaybeUninit<f32>],
    y: &'a mut [MaybeUninit<f32>],
    z: &'a mut [MaybeUninit<f32>],
    refl: &'a mut [MaybeUninit<u8>],
    tag: &'a mut [MaybeUninit<u8>],
}

/// Rows j..j + N of every column.
pub(super) struct Rows<'a, const N: usize> {
    pub(super) x: &'a mut [MaybeUninit<f32>; N],
    pub(super) y: &'a mut [MaybeUninit<f32>; N],
    pub(super) z: &'a mut [MaybeUninit<f32>; N],
    pub(super) refl: &'a mut [MaybeUninit<u8>; N],
    pub(super) tag: &'a mut [MaybeUninit<u8>; N],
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

    /// Whole groups of 16 returns from the start of `payload` with their rows, as far as
    /// both go; one length check for them all.
    #[inline(always)]
    pub(super) fn sixteens<'s, 'p, const P: usize>(
        &'s mut self,
        payload: &'p [u8],
    ) -> impl Iterator<Item = (Block<'p, P, 16>, Rows<'s, 16>)> + use<'s, 'p, P> {
        let runs = payload
            .chunks_exact(16 * P)
            .zip(self.x.as_chunks_mut::<16>().0)
            .zip(self.y.as_chunks_mut::<16>().0)
            .zip(self.z.as_chunks_mut::<16>().0)
            .zip(self.refl.as_chunks_mut::<16>().0)
            .zip(self.tag.as_chunks_mut::<16>().0);
        // Each chunk is exactly 16 P bytes: `Block`'s invariant.
        runs.map(|(((((b, x), y), z), refl), tag)| (Block(b), Rows { x, y, z, refl, tag }))
    }

    /// Rows j..j + N, if every column has room for them.
    #[inline(always)]
    pub(super) fn rows<const N: usize>(&mut self, j: usize) -> Option<Rows<'_, N>> {
        fn run<T, const N: usize>(c: &mut [T], j: usize) -> Option<&mut [T; N]> {
            c.get_mut(j..)?.first_chunk_mut::<N>()
        }
        Some(Rows {
            x: run(self.x, j)?,
            y: run(self.y, j)?,
            z: run(self.z, j)?,
            refl: run(self.refl, j)?,
            tag: run(self.tag, j)?,
        })
    }
}

/// Makes the first `rows` spare rows of every column part of it.
///
/// # Safety
/// Every one of those rows was written in every column.
pub(super) unsafe fn commit(out: &mut PointBuffer, rows: usize) {
    // SAFETY: the caller wrote rows len..len + rows of each column's spare capacity, so
    // they are within the capacity and initialized.
    unsafe {
        out.x_mm.set_len(out.x_mm.len() + rows);
        out.y_mm.set_len(out.y_mm.len() + rows);
        out.z_mm.set_len(out.z_mm.len() + rows);
        out.reflectivity.set_len(out.reflectivity.len() + rows);
        out.tag.set_len(out.tag.len() + rows);
    }
}

/// The bytes of `N` whole returns from return j on (at least N P bytes: the invariant the
/// unchecked loads use). A 16-byte load from the start of each return stays inside them but
/// for the last one, which is read as the block's last 16 bytes shifted down.
#[derive(Clone, Copy)]
pub(super) struct Block<'a, const P: usize, const N: usize>(&'a [u8]);

impl<'a, const P: usize, const N: usize> Block<'a, P, N> {
    #[inline(always)]
    pub(super) fn at(payload: &'a [u8], j: usize) -> Option<Self> {
        let b = payload.get(j * P..)?;
        (b.len() >= N * P).then_some(Block(b))
    }

    /// The 16 bytes from the start of return `i` of the block (`i < N`); for the last
    /// return the bytes past it read as 0.
    #[target_feature(enable = "sse2")]
    #[inline]
    pub(super) fn load(self, i: usize) -> __m128i {
        // The return sizes of the cartesian types, and blocks of at least 16 bytes.
        const { assert!((P == 13 || P == 14) && N >= 2 && N * P >= 16) };
        if i + 1 < N {
            // SAFETY: i <= N - 2 and P >= 8, so i P + 16 <= (N - 2) P + 16 <= N P <= the
            // block's length (`Block::at`); `_mm_loadu_si128` has no alignment need.
            unsafe { _mm_loadu_si128(self.0.as_ptr().add(i * P).cast()) }
        } else {
            // SAFETY: bytes N P - 16 .. N P are inside the block (N P >= 16, `Block::at`);
            // unaligned load. Return N - 1 is their last P bytes.
            let v = unsafe { _mm_loadu_si128(self.0.as_ptr().add(N * P - 16).cast()) };
            if P == 13 {
                _mm_srli_si128::<3>(v)
            } else {
                _mm_srli_si128::<2>(v)
            }
        }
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
    let mut spare = Spare::of(out);
    let mut none = _mm_setzero_si128();
    let mut j = 0;
    for (block, rows) in spare.sixteens::<P>(payload) {
        none = sixteen::<P, TAG>(block, rows, none);
        j += 16;
    }
    let (j, none) = groups_of_four::<P, TAG>(payload, &mut spare, j, none);
    // SAFETY: every row below `j` was written in every column: by `sixteen` for each group
    // of 16 taken above, then by `groups_of_four`, which returns where it stopped.
    unsafe { commit(out, j) };
    (j, lane_sum(none))
}

/// Returns j..j + 16: four quads transposed, x, y, z converted and stored, reflectivity and
/// tag packed to 16 bytes each.
#[target_feature(enable = "sse2")]
#[inline]
fn sixteen<const P: usize, const TAG: bool>(
    b: Block<'_, P, 16>,
    rows: Rows<'_, 16>,
    mut none: __m128i,
) -> __m128i {
    let quad = |i| transpose(b.load(i), b.load(i + 1), b.load(i + 2), b.load(i + 3));
    let q = [quad(0), quad(4), quad(8), quad(12)];
    for (k, w) in q.iter().enumerate() {
        let at = 4 * k;
        for (col, v) in [&mut *rows.x, &mut *rows.y, &mut *rows.z]
            .into_iter()
            .zip(w)
        {
            // SAFETY: elements at..at + 4 of a 16-element run (k < 4); unaligned store.
            unsafe { _mm_storeu_ps(col.as_mut_ptr().add(at).cast(), _mm_cvtepi32_ps(*v)) };
        }
        none = count_none(none, w);
    }
    let mask = _mm_set1_epi32(0xFF);
    let pack = |s: [__m128i; 4]| {
        let lo = _mm_packs_epi32(_mm_and_si128(s[0], mask), _mm_and_si128(s[1], mask));
        let hi = _mm_packs_epi32(_mm_and_si128(s[2], mask), _mm_and_si128(s[3], mask));
        _mm_packus_epi16(lo, hi)
    };
    let word3 = [q[0][3], q[1][3], q[2][3], q[3][3]];
    let refl = pack(word3);
    let tag = if TAG {
        pack(word3.map(|w| _mm_srli_epi32::<8>(w)))
    } else {
        _mm_setzero_si128()
    };
    // SAFETY: 16-byte runs; unaligned stores.
    unsafe {
        _mm_storeu_si128(rows.refl.as_mut_ptr().cast(), refl);
        _mm_storeu_si128(rows.tag.as_mut_ptr().cast(), tag);
    }
    none
}

/// Returns from `j` on in groups of four (used by both kernels for what is left after the
/// groups of 16); gives the row it stopped at (a whole group is written or none of it).
#[target_feature(enable = "sse2")]
#[inline]
pub(super) fn groups_of_four<const P: usize, const TAG: bool>(
    payload: &[u8],
    spare: &mut Spare<'_>,
    mut j: usize,
    mut none: __m128i,
) -> (usize, __m128i) {
    let mask = _mm_set1_epi32(0xFF);
    while let (Some(b), Some(rows)) = (Block::<P, 4>::at(payload, j), spare.rows::<4>(j)) {
        let w = transpose(b.load(0), b.load(1), b.load(2), b.load(3));
        for (col, v) in [rows.x, rows.y, rows.z].into_iter().zip(&w) {
            // SAFETY: a 4-element run; unaligned store.
            unsafe { _mm_storeu_ps(col.as_mut_ptr().cast(), _mm_cvtepi32_ps(*v)) };
        }
        none = count_none(none, &w);
        let refl = _mm_and_si128(w[3], mask);
        let tag = if TAG {
            _mm_and_si128(_mm_srli_epi32::<8>(w[3]), mask)
        } else {
            _mm_setzero_si128()
        };
        put4(rows.refl, low_bytes(refl));
        put4(rows.tag, low_bytes(tag));
        j += 4;
    }
    (j, none)
}

/// Four returns' 16 bytes each -> [x, y, z, word 3] of the four (word 3: reflectivity in
/// its low byte, then the tag or the next return's first bytes).
#[target_feature(enable = "sse2")]
#[inline]
pub(super) fn transpose(a: __m128i, b: __m128i, c: __m128i, d: __m128i) -> [__m128i; 4] {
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
fn count_none(none: __m128i, w: &[__m128i; 4]) -> __m128i {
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

/// The low bytes of four 32-bit lanes holding values 0..=255.
#[target_feature(enable = "sse2")]
#[inline]
fn low_bytes(v: __m128i) -> [u8; 4] {
    let z = _mm_setzero_si128();
    _mm_cvtsi128_si32(_mm_packus_epi16(_mm_packs_epi32(v, z), z)).to_le_bytes()
}

fn put4(run: &mut [MaybeUninit<u8>; 4], b: [u8; 4]) {
    run.iter_mut().zip(b).for_each(|(d, s)| {
        d.write(s);
    });
}
