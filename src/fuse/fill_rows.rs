//! Row-at-a-time NaN fill for the fused merge + fill: one row of a frame being merged is
//! filled while it and its neighbour rows are still in cache, in chunks of [`LANES`]
//! columns computed lane by lane with bit selects so that they vectorise. Bit for bit the
//! values and counts of the reference pass in `fill.rs`.

use super::fill::{Channels, DIV, FillStats, RANGE, Rule, fill_pixel, keep, ones_if};
use super::frame::mask;

/// Columns per chunk: one 256-bit register of f32.
const LANES: usize = 8;

type Lanes<T> = [T; LANES];

/// Fills the EMPTY pixels of `row` (a row of a present sensor) from its measured
/// neighbours. Rows above may already be filled: FILLED pixels are never used, so the
/// result is that of the reference pass over the whole frame.
#[inline(always)]
pub(super) fn fill_row(
    ch: &mut Channels<'_>,
    row: usize,
    height: usize,
    width: usize,
    rule: Rule,
    stats: &mut FillStats,
) {
    let base = row * width;
    // Out-of-frame neighbours point at the row itself and are switched off by the mask.
    let (up, up_ok) = if row > 0 {
        (base - width, true)
    } else {
        (base, false)
    };
    let (down, down_ok) = if row + 1 < height {
        (base + width, true)
    } else {
        (base, false)
    };
    let rows = RowAt {
        up,
        down,
        up_ok: ones_if(up_ok),
        down_ok: ones_if(down_ok),
    };
    // Interior chunks read their left and right neighbours as contiguous lanes: chunks
    // 1..end, where the last pixel's right neighbour is still in the row.
    let end = (width - 1) / LANES;
    // Every other chunk per sweep: the next chunk's loads would overlap the stores just
    // made (a store-forwarding stall per channel), the one after next's do not.
    for first in [1, 2] {
        for k in (first..end).step_by(2) {
            let i = base + k * LANES;
            if let Some(cur) = lanes(ch.mask, i) {
                let word = u64::from_le_bytes(*cur);
                if (word | word >> 1) & EMPTY_PROBE != EMPTY_PROBE {
                    fill_chunk(
                        ch,
                        i,
                        i + rows.up - base,
                        i + rows.down - base,
                        &rows,
                        rule,
                        stats,
                    );
                }
            }
        }
    }
    // The first and last columns wrap around: pixel by pixel.
    let tail = (end.max(1) * LANES).min(width);
    for c in (0..LANES.min(width)).chain(tail..width) {
        let i = base + c;
        if ch.mask.get(i) != Some(&mask::EMPTY) {
            continue;
        }
        let left = if c == 0 { i + width - 1 } else { i - 1 };
        let right = if c + 1 == width { base } else { i + 1 };
        let above = if up_ok { i - width } else { i };
        let below = if down_ok { i + width } else { i };
        fill_pixel(ch, i, [left, right, above, below], rule, stats);
    }
}

/// Bit 0 of each byte of a mask word: `word | word >> 1` has it set unless the byte is
/// EMPTY (mask values are 0..=2).
const EMPTY_PROBE: u64 = 0x0101_0101_0101_0101;
const _: () = assert!(mask::EMPTY == 0 && mask::MEASURED < 4 && mask::FILLED < 4);

struct RowAt {
    up: usize,
    down: usize,
    up_ok: u32,
    down_ok: u32,
}

#[inline(always)]
fn lanes<T: Copy>(v: &[T], start: usize) -> Option<&Lanes<T>> {
    v.get(start..)?.first_chunk::<LANES>()
}

#[inline(always)]
fn store<T: Copy>(v: &mut [T], start: usize, value: Lanes<T>) {
    if let Some(dst) = v
        .get_mut(start..)
        .and_then(|s| s.first_chunk_mut::<LANES>())
    {
        *dst = value;
    }
}

/// Lane-wise `c ? a : b` on bits.
#[inline(always)]
fn select(c: u32, a: f32, b: f32) -> f32 {
    f32::from_bits((a.to_bits() & c) | (b.to_bits() & !c))
}

/// Fills the EMPTY pixels among `i..i + LANES` (interior columns, so `i - 1` and
/// `i + LANES` are in the same row); `up` and `down` are the first pixels of the chunk's
/// columns in the rows above and below.
#[inline(always)]
fn fill_chunk(
    ch: &mut Channels<'_>,
    i: usize,
    up: usize,
    down: usize,
    rows: &RowAt,
    rule: Rule,
    stats: &mut FillStats,
) {
    let (Some(&mc), Some(&ml), Some(&mr), Some(&mu), Some(&md)) = (
        lanes(ch.mask, i),
        lanes(ch.mask, i - 1),
        lanes(ch.mask, i + 1),
        lanes(ch.mask, up),
        lanes(ch.mask, down),
    ) else {
        return;
    };
    let measured = |m: u8| ones_if(m == mask::MEASURED);
    let mut cand: Lanes<u32> = [0; LANES];
    // Neighbours used per lane: left, right, up, down.
    let mut used: [Lanes<u32>; 4] = [[0; LANES]; 4];
    let mut any: Lanes<u32> = [0; LANES];
    for k in 0..LANES {
        cand[k] = ones_if(mc[k] == mask::EMPTY);
        let v = [
            measured(ml[k]),
            measured(mr[k]),
            measured(mu[k]) & rows.up_ok,
            measured(md[k]) & rows.down_ok,
        ];
        any[k] = (v[0] | v[1] | v[2] | v[3]) & cand[k];
        for (u, v) in used.iter_mut().zip(v) {
            u[k] = v & cand[k];
        }
    }
    if let Rule::EdgeAware { abs, rel } = rule {
        let r = &ch.f[RANGE];
        let (Some(&rl), Some(&rr), Some(&ru), Some(&rd)) = (
            lanes(r, i - 1),
            lanes(r, i + 1),
            lanes(r, up),
            lanes(r, down),
        ) else {
            return;
        };
        for k in 0..LANES {
            let [vl, vr, vu, vd] = [used[0][k], used[1][k], used[2][k], used[3][k]];
            let [l, r, u, d] = [
                keep(rl[k], vl),
                keep(rr[k], vr),
                keep(ru[k], vu),
                keep(rd[k], vd),
            ];
            let agree = |a: f32, b: f32| ones_if((a - b).abs() <= abs.max(rel * a.min(b)));
            let lo = select(vl, l, f32::INFINITY)
                .min(select(vr, r, f32::INFINITY))
                .min(select(vu, u, f32::INFINITY))
                .min(select(vd, d, f32::INFINITY));
            let hi = select(vl, l, f32::NEG_INFINITY)
                .max(select(vr, r, f32::NEG_INFINITY))
                .max(select(vu, u, f32::NEG_INFINITY))
                .max(select(vd, d, f32::NEG_INFINITY));
            let count = (vl & 1) + (vr & 1) + (vu & 1) + (vd & 1);
            let all = ones_if(count >= 2) & agree(lo, hi);
            let lr = vl & vr & agree(l, r);
            let ud = vu & vd & agree(u, d);
            let only_lr = !all & lr & !ud;
            let only_ud = !all & ud & !lr;
            used[0][k] = (all & vl) | only_lr;
            used[1][k] = (all & vr) | only_lr;
            used[2][k] = (all & vu) | only_ud;
            used[3][k] = (all & vd) | only_ud;
        }
    }
    let mut fill: Lanes<u32> = [0; LANES];
    let mut count: Lanes<u32> = [0; LANES];
    let mut inv: Lanes<f32> = [0.0; LANES];
    for k in 0..LANES {
        fill[k] = used[0][k] | used[1][k] | used[2][k] | used[3][k];
        count[k] = (used[0][k] & 1) + (used[1][k] & 1) + (used[2][k] & 1) + (used[3][k] & 1);
        // Correctly rounded like the reference's constants (1, 0.5, 1/3, 0.25); lanes with
        // no neighbour are never stored.
        inv[k] = 1.0 / count[k] as f32;
    }
    for v in ch.f.iter_mut() {
        let (Some(&l), Some(&r), Some(&u), Some(&d), Some(&c)) = (
            lanes(v, i - 1),
            lanes(v, i + 1),
            lanes(v, up),
            lanes(v, down),
            lanes(v, i),
        ) else {
            return;
        };
        let mut out = c;
        for k in 0..LANES {
            let mean = ((keep(l[k], used[0][k]) + keep(r[k], used[1][k]))
                + (keep(u[k], used[2][k]) + keep(d[k], used[3][k])))
                * inv[k];
            out[k] = select(fill[k], mean, c[k]);
        }
        store(v, i, out);
    }
    let mut filled_bits = 0u32;
    let mut stats_lanes = (0u32, 0u32, 0u32);
    let mut new_mask = mc;
    for k in 0..LANES {
        filled_bits |= (fill[k] & 1) << k;
        stats_lanes.0 += cand[k] & 1;
        stats_lanes.1 += fill[k] & 1;
        stats_lanes.2 += any[k] & 1;
        new_mask[k] = if fill[k] != 0 { mask::FILLED } else { mc[k] };
    }
    // Times: the reference's exact integer mean, for the filled lanes only.
    let t = &mut *ch.t;
    let (Some(&tl), Some(&tr), Some(&tu), Some(&td)) = (
        lanes(t, i - 1),
        lanes(t, i + 1),
        lanes(t, up),
        lanes(t, down),
    ) else {
        return;
    };
    while filled_bits != 0 {
        let k = filled_bits.trailing_zeros() as usize;
        filled_bits &= filled_bits - 1;
        let (Some(&n), Some(dst)) = (count.get(k), t.get_mut(i + k)) else {
            continue;
        };
        let sum = u64::from(tl[k] & used[0][k])
            + u64::from(tr[k] & used[1][k])
            + u64::from(tu[k] & used[2][k])
            + u64::from(td[k] & used[3][k]);
        let div = DIV.get(n as usize).copied().unwrap_or(0);
        *dst = ((u128::from(sum) * u128::from(div)) >> 63) as u32;
    }
    store(ch.mask, i, new_mask);
    let (candidates, filled, with_neighbour) = stats_lanes;
    stats.candidates += candidates as usize;
    stats.filled += filled as usize;
    stats.no_neighbour += (candidates - with_neighbour) as usize;
    stats.rejected += (with_neighbour - filled) as usize;
}
