//! NaN fill of a fused organized frame: empty pixels of present sensors take the mean of
//! their measured 4-neighbours, either as in the seed paper or only where the neighbours'
//! ranges agree, so no point is invented between two surfaces.

use std::ops::Range;

use super::frame::{FusedFrame, NO_SOURCE, mask};

#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FillError {
    #[error("fused frame field {field} has {len} elements, expected {expected} (height x width)")]
    Shape {
        field: &'static str,
        len: usize,
        expected: usize,
    },
    #[error("fused frame of {height} x {width} pixels does not fit in memory")]
    TooLarge { height: usize, width: usize },
}

/// What a fill pass did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FillStats {
    /// Empty pixels in rows of present sensors.
    pub candidates: usize,
    pub filled: usize,
    /// Candidates without any measured 4-neighbour.
    pub no_neighbour: usize,
    /// Candidates left empty because their neighbours lie on different surfaces, or only
    /// one neighbour was measured (edge-aware fill only).
    pub rejected: usize,
}

/// The seed paper's fill: mean of the measured left, right, upper and lower neighbours
/// (columns wrap around, rows do not). Kept as the reference method.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PaperFill;

/// Fill only from neighbours on one surface: all measured neighbours agree in range
/// (within `max(max_range_diff_m, relative * range)`, at least two of them), or else one
/// opposite pair (left+right or up+down) agrees and the other does not; otherwise the pixel
/// stays empty. A pixel between two agreeing neighbours is interpolated, never extrapolated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct EdgeAwareFill {
    pub max_range_diff_m: f32,
    pub relative: f32,
}

impl Default for EdgeAwareFill {
    /// 0.3 m absolute covers OS1 range noise (a few cm) and a 30 cm baseline between the
    /// sensors of interleaved rows; 3 % relative admits a plane seen at up to ~73 deg
    /// incidence across 0.53 deg between interleaved rows (~78 deg across 0.35 deg between
    /// columns), and rejects the steps at object borders. Conservative on purpose: a hole
    /// left open is harmless, a phantom point is not (docs/FUSION.md).
    fn default() -> Self {
        Self {
            max_range_diff_m: 0.3,
            relative: 0.03,
        }
    }
}

/// Fill method as chosen in the configuration (`fill = "paper" | "edge_aware" | "none"`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FillMethod {
    None,
    Paper,
    /// Default: it never creates points floating between a near and a far surface
    /// (docs/FUSION.md has the comparison).
    #[default]
    EdgeAware,
}

/// Configuration of the fill stage: the method and the edge-aware thresholds.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct FillConfig {
    pub method: FillMethod,
    #[serde(flatten)]
    pub edge_aware: EdgeAwareFill,
}

impl FillConfig {
    pub fn apply(&self, frame: &mut FusedFrame) -> Result<FillStats, FillError> {
        match self.rule() {
            None => Ok(FillStats::default()),
            Some(rule) => fill_frame(frame, rule),
        }
    }

    /// `None` for [`FillMethod::None`].
    pub(super) fn rule(&self) -> Option<Rule> {
        match self.method {
            FillMethod::None => None,
            FillMethod::Paper => Some(Rule::Paper),
            FillMethod::EdgeAware => Some(self.edge_aware.rule()),
        }
    }
}

impl PaperFill {
    pub fn fill(&self, frame: &mut FusedFrame) -> Result<FillStats, FillError> {
        fill_frame(frame, Rule::Paper)
    }
}

impl EdgeAwareFill {
    pub fn fill(&self, frame: &mut FusedFrame) -> Result<FillStats, FillError> {
        fill_frame(frame, self.rule())
    }

    fn rule(&self) -> Rule {
        Rule::EdgeAware {
            abs: self.max_range_diff_m,
            rel: self.relative,
        }
    }
}

// Neighbour bits.
const LEFT: u8 = 1;
const RIGHT: u8 = 2;
const UP: u8 = 4;
const DOWN: u8 = 8;

enum Choice {
    Use(u8),
    NoNeighbour,
    Rejected,
}

/// Which measured neighbours a method averages.
#[derive(Clone, Copy, Debug)]
pub(super) enum Rule {
    Paper,
    EdgeAware { abs: f32, rel: f32 },
}

impl Rule {
    #[inline(always)]
    fn choose(self, valid: u8, r: &[f32; 4]) -> Choice {
        if valid == 0 {
            return Choice::NoNeighbour;
        }
        let Rule::EdgeAware { abs, rel } = self else {
            return Choice::Use(valid);
        };
        let agree = |a: f32, b: f32| (a - b).abs() <= abs.max(rel * a.min(b));
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for (k, &rk) in r.iter().enumerate() {
            if valid & (1 << k) != 0 {
                lo = lo.min(rk);
                hi = hi.max(rk);
            }
        }
        // More than one bit set (no popcnt on baseline x86-64).
        if valid & (valid - 1) != 0 && agree(lo, hi) {
            return Choice::Use(valid);
        }
        let pair = |bits: u8, a: usize, b: usize| valid & bits == bits && agree(r[a], r[b]);
        match (pair(LEFT | RIGHT, 0, 1), pair(UP | DOWN, 2, 3)) {
            (true, false) => Choice::Use(LEFT | RIGHT),
            (false, true) => Choice::Use(UP | DOWN),
            _ => Choice::Rejected,
        }
    }
}

pub(super) fn check_shape(frame: &FusedFrame) -> Result<usize, FillError> {
    let (height, width) = (frame.height, frame.width);
    let expected = height
        .checked_mul(width)
        .ok_or(FillError::TooLarge { height, width })?;
    let lens = [
        ("x", frame.x.len()),
        ("y", frame.y.len()),
        ("z", frame.z.len()),
        ("range_m", frame.range_m.len()),
        ("signal", frame.signal.len()),
        ("reflectivity", frame.reflectivity.len()),
        ("near_ir", frame.near_ir.len()),
        ("t_rel_ns", frame.t_rel_ns.len()),
        ("source", frame.source.len()),
        ("mask", frame.mask.len()),
    ];
    for (field, len) in lens {
        if len != expected {
            return Err(FillError::Shape {
                field,
                len,
                expected,
            });
        }
    }
    Ok(expected)
}

/// The frame's per-pixel arrays as separate slices, so their pointers and lengths stay in
/// registers (through `&mut FusedFrame` the compiler reloads them from the struct after
/// every store into a channel).
pub(super) struct Channels<'a> {
    /// x, y, z, range_m, signal, reflectivity, near_ir.
    pub(super) f: [&'a mut [f32]; 7],
    pub(super) t: &'a mut [u32],
    pub(super) mask: &'a mut [u8],
    pub(super) source: &'a [u8],
}

impl<'a> Channels<'a> {
    /// `n` from [`check_shape`].
    pub(super) fn of(frame: &'a mut FusedFrame, n: usize) -> Self {
        let FusedFrame {
            x,
            y,
            z,
            range_m,
            signal,
            reflectivity,
            near_ir,
            t_rel_ns,
            source,
            mask,
            ..
        } = frame;
        // Every slice cut to the same `n`: one bounds check on a neighbour index then covers
        // all channels (with their own lengths, LLVM checked every load of a pixel separately).
        Self {
            f: [
                &mut x[..n],
                &mut y[..n],
                &mut z[..n],
                &mut range_m[..n],
                &mut signal[..n],
                &mut reflectivity[..n],
                &mut near_ir[..n],
            ],
            t: &mut t_rel_ns[..n],
            mask: &mut mask[..n],
            source: &source[..n],
        }
    }
}

pub(super) const RANGE: usize = 3;

/// The single pass. Only MEASURED pixels are read as neighbours and only EMPTY ones
/// written, so the result does not depend on the order pixels are visited in (no cascade).
fn fill_frame(frame: &mut FusedFrame, rule: Rule) -> Result<FillStats, FillError> {
    let mut stats = FillStats::default();
    fill_rows(frame, 0..frame.height, rule, &mut stats)?;
    Ok(stats)
}

/// Fills the candidates of `rows` (reading the rows above and below them), adding to
/// `stats`. Because a fill never reads what it writes, calling this on any split of the rows,
/// in any order, gives the result of one pass: the merge fills each row as soon as the row
/// below it is merged, while all three are still in cache.
#[inline(always)]
pub(super) fn fill_rows(
    frame: &mut FusedFrame,
    rows: Range<usize>,
    rule: Rule,
    stats: &mut FillStats,
) -> Result<(), FillError> {
    const LOW: u128 = 0x0101_0101_0101_0101_0101_0101_0101_0101;
    const HIGH7: u128 = 0x7F7F_7F7F_7F7F_7F7F_7F7F_7F7F_7F7F_7F7F;
    let n = check_shape(frame)?;
    let (h, w) = (frame.height, frame.width);
    let mut ch = Channels::of(frame, n);
    for row in rows.start..rows.end.min(h) {
        let base = row * w;
        // Out-of-frame neighbours point at the pixel itself, which is EMPTY (never used).
        let up = if row > 0 { w } else { 0 };
        let down = if row + 1 < h { w } else { 0 };
        let mut col = 0;
        while col < w {
            // Most pixels are measured: test 16 mask bytes at once. For values 0..=3 a byte
            // has bit 0 or 1 set unless it is EMPTY; every hit is re-checked below.
            let step = (w - col).min(16);
            let mut hits = match ch.mask[base + col..].first_chunk::<16>() {
                Some(bytes) if step == 16 => {
                    let word = u128::from_le_bytes(*bytes);
                    !(word | ((word >> 1) & HIGH7)) & LOW
                }
                _ => (1u128 << (8 * step)).wrapping_sub(1) & LOW,
            };
            while hits != 0 {
                let c = col + (hits.trailing_zeros() / 8) as usize;
                hits &= hits - 1;
                let i = base + c;
                if ch.mask[i] != mask::EMPTY || ch.source[i] == NO_SOURCE {
                    continue;
                }
                // Column index wraps: the image is a 360 degree panorama.
                let left = if c == 0 { i + w - 1 } else { i - 1 };
                let right = if c + 1 == w { base } else { i + 1 };
                fill_pixel(&mut ch, i, [left, right, i - up, i + down], rule, stats);
            }
            col += step;
        }
    }
    Ok(())
}

#[inline(always)]
pub(super) fn fill_pixel(
    ch: &mut Channels<'_>,
    i: usize,
    nb: [usize; 4],
    rule: Rule,
    stats: &mut FillStats,
) {
    stats.candidates += 1;
    // Written out: `[T; 4]::map` here stayed an out-of-line call per pixel.
    let measured = [
        ch.mask[nb[0]] == mask::MEASURED,
        ch.mask[nb[1]] == mask::MEASURED,
        ch.mask[nb[2]] == mask::MEASURED,
        ch.mask[nb[3]] == mask::MEASURED,
    ];
    let valid = u8::from(measured[0])
        | (u8::from(measured[1]) << 1)
        | (u8::from(measured[2]) << 2)
        | (u8::from(measured[3]) << 3);
    // The paper's rule does not look at ranges: skip their loads.
    let ranges = match rule {
        Rule::Paper => [0.0; 4],
        Rule::EdgeAware { .. } => {
            let r = &ch.f[RANGE];
            [
                keep(r[nb[0]], ones_if(measured[0])),
                keep(r[nb[1]], ones_if(measured[1])),
                keep(r[nb[2]], ones_if(measured[2])),
                keep(r[nb[3]], ones_if(measured[3])),
            ]
        }
    };
    match rule.choose(valid, &ranges) {
        Choice::Use(bits) => {
            write_mean(ch, i, &nb, bits);
            stats.filled += 1;
        }
        Choice::NoNeighbour => stats.no_neighbour += 1,
        Choice::Rejected => stats.rejected += 1,
    }
}

/// All ones if `c`, else zero. Selections below are bit masks, not `if`s: LLVM turns an
/// `if` around a load into a data-dependent branch, which mispredicts on hole patterns.
#[inline(always)]
fn ones_if(c: bool) -> u32 {
    0u32.wrapping_sub(u32::from(c))
}

/// `v` where `mask` is all ones, +0.0 where it is zero (never multiplied: `v` may be NaN).
#[inline(always)]
fn keep(v: f32, mask: u32) -> f32 {
    f32::from_bits(v.to_bits() & mask)
}

/// Neighbour count by bit pattern (baseline x86-64 has no popcnt), and inverse counts.
const COUNT: [u8; 16] = [0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4];
const INV: [f32; 5] = [0.0, 1.0, 0.5, 1.0 / 3.0, 0.25];
/// `ceil(2^63 / n)`: `(t * DIV[n]) >> 63 == t / n` for every `t < 2^34` (a sum of four
/// `u32`), as the rounding error `t / (n 2^63)` stays below the gap `1 / n` to the next
/// integer. (`n = 0` never reaches a write: a choice to fill has a neighbour.)
const DIV: [u64; 5] = [0, 1 << 63, 1 << 62, (1 << 63) / 3 + 1, 1 << 61];

/// Mean over the neighbours in `bits`, all channels, every load before the first store.
/// (Measured alternatives: channel-major batches were 20 % slower; filling each row right
/// after the merge wrote the row below it, while the rows are in cache, gained nothing.)
#[inline(always)]
fn write_mean(ch: &mut Channels<'_>, i: usize, nb: &[usize; 4], bits: u8) {
    let m = [
        ones_if(bits & LEFT != 0),
        ones_if(bits & RIGHT != 0),
        ones_if(bits & UP != 0),
        ones_if(bits & DOWN != 0),
    ];
    let n = usize::from(COUNT[usize::from(bits & 15)]);
    let inv = INV[n];
    let mean = |c: &[f32]| {
        ((keep(c[nb[0]], m[0]) + keep(c[nb[1]], m[1]))
            + (keep(c[nb[2]], m[2]) + keep(c[nb[3]], m[3])))
            * inv
    };
    let [x, y, z, r, sig, refl, nir] = &mut ch.f;
    let v = [
        mean(x),
        mean(y),
        mean(z),
        mean(r),
        mean(sig),
        mean(refl),
        mean(nir),
    ];
    let t = |k: usize| u64::from(ch.t[nb[k]] & m[k]);
    let t = t(0) + t(1) + t(2) + t(3);
    x[i] = v[0];
    y[i] = v[1];
    z[i] = v[2];
    r[i] = v[3];
    sig[i] = v[4];
    refl[i] = v[5];
    nir[i] = v[6];
    // A 64-bit `div` costs more than the rest of the pixel, and a branch between divisions
    // by constants mispredicts on hole patterns: one multiply by a reciprocal instead.
    ch.t[i] = ((u128::from(t) * u128::from(DIV[n])) >> 63) as u32;
    ch.mask[i] = mask::FILLED;
}

#[cfg(test)]
#[path = "fill_tests.rs"]
mod tests;
