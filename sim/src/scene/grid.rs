//! Broad phase for static primitives: a uniform 2D grid over the ground plane walked
//! along the ray's footprint (Amanatides-Woo), stopping at the first cell that closes the hit.

use super::shapes::{Bound, Ray};

/// Cell edge in metres: fastest of 2-8 m on the street scene (examples/throughput): finer
/// cells cost more walking steps than they save in exact tests.
const CELL_M: f64 = 5.0;

#[derive(Clone, Debug, Default)]
pub(crate) struct Grid {
    min: [f64; 2],
    n: [usize; 2],
    /// CSR layout: items of cell c are `items[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    items: Vec<u32>,
    /// Highest top of any primitive: rays climbing above it cannot hit anything.
    z_max: f64,
}

impl Grid {
    /// Grid over the xy bounding rectangles `rects[i] = [xmin, ymin, xmax, ymax]` with
    /// bounds `bounds[i]`.
    pub fn build(rects: &[[f64; 4]], bounds: &[Bound]) -> Self {
        if rects.is_empty() {
            return Self::default();
        }
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for r in rects {
            lo = [lo[0].min(r[0]), lo[1].min(r[1])];
            hi = [hi[0].max(r[2]), hi[1].max(r[3])];
        }
        let n = [0, 1].map(|a| (((hi[a] - lo[a]) / CELL_M).ceil() as usize).max(1));
        let cell_of =
            |v: f64, a: usize| (((v - lo[a]) / CELL_M).floor().max(0.0) as usize).min(n[a] - 1);
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); n[0] * n[1]];
        for (i, r) in rects.iter().enumerate() {
            for cy in cell_of(r[1], 1)..=cell_of(r[3], 1) {
                for cx in cell_of(r[0], 0)..=cell_of(r[2], 0) {
                    lists[cy * n[0] + cx].push(i as u32);
                }
            }
        }
        let mut starts = Vec::with_capacity(lists.len() + 1);
        let mut items = Vec::new();
        starts.push(0);
        for l in &lists {
            items.extend_from_slice(l);
            starts.push(items.len() as u32);
        }
        let z_max = bounds
            .iter()
            .map(|b| b.z[1])
            .fold(f64::NEG_INFINITY, f64::max);
        Self {
            min: lo,
            n,
            starts,
            items,
            z_max,
        }
    }

    /// Calls `visit(items, t_cell_entry, t_cell_exit)` for every cell the ray's footprint
    /// crosses, in order, while `t < t_max`; `visit` returns the current best hit
    /// parameter, and the walk stops once that is no further than the cell's exit.
    #[inline]
    pub fn walk(&self, ray: &Ray, mut t_max: f64, mut visit: impl FnMut(&[u32], f64, f64) -> f64) {
        if self.items.is_empty() {
            return;
        }
        let (o, d) = (ray.origin, ray.dir);
        // Above every roof and climbing: nothing beyond that height.
        if d.z > 0.0 {
            if o.z >= self.z_max {
                return;
            }
            t_max = t_max.min((self.z_max - o.z) / d.z);
        }
        let size = [self.n[0] as f64 * CELL_M, self.n[1] as f64 * CELL_M];
        // Clip the footprint to the grid rectangle.
        let mut t0 = 0.0f64;
        let mut t1 = t_max;
        for (a, extent) in size.iter().enumerate() {
            let (oa, da) = if a == 0 { (o.x, d.x) } else { (o.y, d.y) };
            let lo = self.min[a];
            let hi = lo + extent;
            if da.abs() < 1e-300 {
                if oa < lo || oa > hi {
                    return;
                }
            } else {
                let (mut ta, mut tb) = ((lo - oa) / da, (hi - oa) / da);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
            }
        }
        if t0 > t1 {
            return;
        }
        let px = o.x + d.x * t0;
        let py = o.y + d.y * t0;
        let mut cx = (((px - self.min[0]) / CELL_M).floor().max(0.0) as usize).min(self.n[0] - 1);
        let mut cy = (((py - self.min[1]) / CELL_M).floor().max(0.0) as usize).min(self.n[1] - 1);
        let axis = |da: f64, c: usize, lo: f64| -> (isize, f64, f64) {
            if da > 1e-300 {
                let next = lo + (c + 1) as f64 * CELL_M;
                (1, next, CELL_M / da)
            } else if da < -1e-300 {
                let next = lo + c as f64 * CELL_M;
                (-1, next, -CELL_M / da)
            } else {
                (0, f64::INFINITY, f64::INFINITY)
            }
        };
        let (sx, bx, dtx) = axis(d.x, cx, self.min[0]);
        let (sy, by, dty) = axis(d.y, cy, self.min[1]);
        let mut tx = if sx == 0 {
            f64::INFINITY
        } else {
            (bx - o.x) / d.x
        };
        let mut ty = if sy == 0 {
            f64::INFINITY
        } else {
            (by - o.y) / d.y
        };
        let mut entry = t0;
        loop {
            let c = cy * self.n[0] + cx;
            let exit = tx.min(ty).min(t1);
            let cell = &self.items[self.starts[c] as usize..self.starts[c + 1] as usize];
            let best = if cell.is_empty() {
                t1
            } else {
                visit(cell, entry, exit)
            };
            entry = exit;
            if best <= exit || exit >= t1 {
                return;
            }
            if tx < ty {
                if (sx < 0 && cx == 0) || (sx > 0 && cx + 1 >= self.n[0]) {
                    return;
                }
                cx = cx.wrapping_add_signed(sx);
                tx += dtx;
            } else {
                if (sy < 0 && cy == 0) || (sy > 0 && cy + 1 >= self.n[1]) {
                    return;
                }
                cy = cy.wrapping_add_signed(sy);
                ty += dty;
            }
        }
    }
}
