//! [`CellGrid`]: the points of a cloud sorted into cubic cells, for G-ICP's exact k-nearest
//! search (covariances) and nearest-within search (correspondences), and for the base map's
//! within-radius tests. Rings of cells are searched until the answer is inside the block.
//!
//! Written here rather than using kiddo because of a measurement: on the street pair
//! (`benches/gicp.rs`, one thread) kiddo 5's `nearest_n_within` allocates a heap per query and
//! its recursion and heap were 65 % of the preprocessing; on a voxel-downsampled cloud the
//! neighbours sit in the 3 x 3 x 3 cells around the query, which this finds with 9 column
//! look-ups and one contiguous slice per column (figures in docs/PERFORMANCE.md).

use crate::cloud::Point;

/// Columns (x, y cells) at most this many per point (plus a floor): the cell is widened on
/// sparse, wide clouds so the column table stays within a few bytes per point.
const COLUMNS_PER_POINT: f64 = 4.0;
const MIN_COLUMNS: f64 = 65_536.0;

/// Cell indices stay well inside i32: the cell is widened on a cloud wider than that.
const MAX_CELLS_PER_AXIS: f64 = (1u32 << 30) as f64;

/// A neighbour found in a [`CellGrid`]: the squared distance's bits above its index, so
/// that the integer order is (distance, index) for the non-negative distances.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Neighbour(u64);

impl Neighbour {
    #[inline]
    fn new(index: u32, d2: f32) -> Self {
        Self(u64::from(d2.to_bits()) << 32 | u64::from(index))
    }

    /// Index into [`CellGrid::points`].
    #[inline]
    pub fn index(self) -> u32 {
        self.0 as u32
    }

    /// Squared distance (m^2).
    #[inline]
    pub fn d2(self) -> f32 {
        f32::from_bits((self.0 >> 32) as u32)
    }
}

/// Points sorted by (column, z cell); a column is an x, y cell of a dense table over the
/// bounds (x-major, as the voxel grid's output, which then comes nearly sorted); its cells
/// are the occupied z cells in ascending order.
pub struct CellGrid {
    cell: f32,
    inv_cell: f32,
    lo: Point,
    /// How far a point may sit outside its cell by rounding (m): a part in 10^5 of a cell
    /// plus a few f32 steps of the largest coordinate.
    slack: f32,
    /// Cells per axis.
    dims: [i64; 3],
    points: Vec<Point>,
    /// Per column (x * ny + y), the index of its first cell in `cells`; one more entry at the
    /// end.
    column_first: Vec<u32>,
    /// (z cell, first point) of every occupied cell, in point order; a sentinel at the end
    /// holds the point count.
    cells: Vec<(i32, u32)>,
}

impl CellGrid {
    /// Sorts `points` (finite ones only; the others are dropped) into cells of about `cell`
    /// metres. `None` when `cell` is not positive and finite or when no point is finite.
    pub fn new(mut points: Vec<Point>, cell: f32) -> Option<Self> {
        if !(cell.is_finite() && cell > 0.0) {
            return None;
        }
        points.retain(|p| p.iter().all(|c| c.is_finite()));
        points.truncate(u32::MAX as usize - 1);
        let (lo, hi) = crate::cloud::bounds(&points)?;
        let extent = |a: usize| f64::from(hi[a]) - f64::from(lo[a]);
        let area = extent(0) * extent(1);
        let max_columns = (points.len() as f64 * COLUMNS_PER_POINT).max(MIN_COLUMNS);
        // (ex / c + 1) (ey / c + 1) columns: each of the area and the edge terms within a
        // third of the maximum.
        let cell = f64::from(cell)
            .max((3.0 * area / max_columns).sqrt())
            .max(3.0 * (extent(0) + extent(1)) / max_columns) as f32;
        // Widened too where an axis would need more cells than the indices hold.
        let cell = (0..3).fold(cell, |c, a| c.max((extent(a) / MAX_CELLS_PER_AXIS) as f32));
        let inv_cell = 1.0 / cell;
        let dims: [i64; 3] = std::array::from_fn(|a| {
            ((extent(a) * f64::from(inv_cell)).floor() + 1.0).min(MAX_CELLS_PER_AXIS) as i64
        });
        let grid_of = |p: &Point| -> [i64; 3] {
            std::array::from_fn(|a| floor_i64((p[a] - lo[a]) * inv_cell).clamp(0, dims[a] - 1))
        };
        let mut keyed: Vec<(u64, Point)> = points
            .iter()
            .map(|p| {
                let [x, y, z] = grid_of(p);
                (((x * dims[1] + y) as u64) << 32 | z as u64, *p)
            })
            .collect();
        // Stable: points of one cell keep their input order, so the grid is the same for
        // the same input on any machine.
        keyed.sort_by_key(|&(k, _)| k);
        let columns = (dims[0] * dims[1]) as usize;
        let mut column_first = Vec::with_capacity(columns + 1);
        let mut cells = Vec::new();
        let mut previous = None;
        for (i, &(key, p)) in keyed.iter().enumerate() {
            points[i] = p;
            if previous == Some(key) {
                continue;
            }
            previous = Some(key);
            let column = (key >> 32) as usize;
            while column_first.len() <= column {
                column_first.push(cells.len() as u32);
            }
            cells.push(((key & 0xffff_ffff) as i32, i as u32));
        }
        while column_first.len() <= columns {
            column_first.push(cells.len() as u32);
        }
        cells.push((i32::MAX, points.len() as u32));
        let coordinate_max = lo.iter().chain(&hi).fold(0f32, |m, c| m.max(c.abs()));
        Some(Self {
            cell,
            inv_cell,
            lo,
            slack: 1e-5 * cell + 1e-6 * coordinate_max,
            dims,
            points,
            column_first,
            cells,
        })
    }

    /// The points in cell order: indices of the searches refer to this slice.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// The cell edge actually used (m): the one asked for or wider on a sparse wide cloud.
    pub fn cell(&self) -> f32 {
        self.cell
    }

    /// Columns of the dense table (x cells times y cells).
    pub fn columns(&self) -> usize {
        self.column_first.len() - 1
    }

    /// Up to `k` nearest points to `q` within `radius` (index, squared distance, `d2 <=
    /// radius^2`) into `out` (cleared first), the same set as a KD-tree's: ties broken by the
    /// lower index. Unordered. An infinite `radius` may walk the whole grid.
    pub fn knn_within_into(&self, q: &Point, radius: f32, k: usize, out: &mut Vec<Neighbour>) {
        out.clear();
        if k == 0 {
            return;
        }
        // Candidates farther than this are of no use: the radius, then the k-th distance
        // once k are known.
        let mut limit_d2 = radius * radius;
        let centre = self.cell_of(q);
        for ring in self.rings(centre, radius) {
            self.visit_shell(q, centre, ring, limit_d2, |first, end| {
                for (i, p) in (first..end).zip(&self.points[first as usize..end as usize]) {
                    let d2 = dist2(p, q);
                    if d2 <= limit_d2 {
                        out.push(Neighbour::new(i, d2));
                    }
                }
            });
            if out.len() > k {
                // Integer keys: several times cheaper to select on than (f32, u32) pairs.
                out.select_nth_unstable(k - 1);
                out.truncate(k);
            }
            let covered = self.covered(q, centre, ring);
            if covered >= radius {
                break;
            }
            if let Some(kth) = (out.len() == k).then(|| out.iter().max()).flatten() {
                if kth.d2() <= covered * covered {
                    break;
                }
                limit_d2 = kth.d2();
            }
        }
    }

    /// Nearest point to `q` within `radius`: (index, squared distance), the lower index on a
    /// tie. An infinite `radius` may walk the whole grid.
    pub fn nearest_within(&self, q: &Point, radius: f32) -> Option<(u32, f32)> {
        let mut best: Option<(u32, f32)> = None;
        let max_d2 = radius * radius;
        let centre = self.cell_of(q);
        for ring in self.rings(centre, radius) {
            let limit_d2 = best.map_or(max_d2, |b| b.1);
            self.visit_shell(q, centre, ring, limit_d2, |first, end| {
                for (i, p) in (first..end).zip(&self.points[first as usize..end as usize]) {
                    let d2 = dist2(p, q);
                    let better = match best {
                        None => d2 <= max_d2,
                        Some((j, b)) => d2 < b || (d2 == b && i < j),
                    };
                    if better {
                        best = Some((i, d2));
                    }
                }
            });
            let covered = self.covered(q, centre, ring);
            if covered >= radius || best.is_some_and(|(_, d2)| d2 <= covered * covered) {
                break;
            }
        }
        best
    }

    /// As [`Self::nearest_within`], given a point `hint` (an index) that is likely near `q`:
    /// only the cells within its distance from `q` are searched. The registration passes the
    /// previous iteration's correspondence, which after the first step is a few centimetres
    /// off and narrows the search to a cell or two. Same answer as without the hint.
    pub fn nearest_within_hinted(&self, q: &Point, radius: f32, hint: u32) -> Option<(u32, f32)> {
        let Some(h) = self.points.get(hint as usize) else {
            return self.nearest_within(q, radius);
        };
        let hint_d2 = dist2(h, q);
        // NaN distances (a NaN query) fall through to the plain search too.
        if hint_d2
            .partial_cmp(&(radius * radius))
            .is_none_or(|o| o.is_gt())
        {
            return self.nearest_within(q, radius);
        }
        let q_max = q.iter().fold(0f32, |m, c| m.max(c.abs()));
        let reach = hint_d2.sqrt() * (1.0 + 1e-5) + self.slack + 1e-6 * q_max;
        let span: [(i64, i64); 3] = std::array::from_fn(|a| {
            let cell = |c: f32| floor_i64((c - self.lo[a]) * self.inv_cell);
            (
                cell(q[a] - reach).max(0),
                cell(q[a] + reach).min(self.dims[a] - 1),
            )
        });
        let mut best = (hint, hint_d2);
        for x in span[0].0..=span[0].1 {
            for y in span[1].0..=span[1].1 {
                let column = (x * self.dims[1] + y) as usize;
                self.visit_column(column, span[2].0, span[2].1, &mut |first, end| {
                    for (i, p) in (first..end).zip(&self.points[first as usize..end as usize]) {
                        let d2 = dist2(p, q);
                        if d2 < best.1 || (d2 == best.1 && i < best.0) {
                            best = (i, d2);
                        }
                    }
                });
            }
        }
        Some(best)
    }

    /// True when some point lies within `radius` of `q`. Stops at the first one found, so a
    /// query on a surface usually ends in its own cell, where [`Self::nearest_within`] must
    /// also search the ring around it for a nearer point.
    pub fn any_within(&self, q: &Point, radius: f32) -> bool {
        let max_d2 = radius * radius;
        let centre = self.cell_of(q);
        let mut found = false;
        for ring in self.rings(centre, radius) {
            self.visit_shell(q, centre, ring, max_d2, |first, end| {
                found = found
                    || self.points[first as usize..end as usize]
                        .iter()
                        .any(|p| dist2(p, q) <= max_d2);
            });
            if found || self.covered(q, centre, ring) >= radius {
                break;
            }
        }
        found
    }

    /// The rings around `centre` worth visiting for points within `radius`: from the first
    /// that reaches the grid to the one that holds the whole radius or the whole grid.
    fn rings(&self, centre: [i64; 3], radius: f32) -> std::ops::RangeInclusive<i64> {
        let mut first = 0;
        let mut reach = 0;
        for (c, n) in centre.into_iter().zip(self.dims) {
            first = first.max(-c).max(c - (n - 1));
            reach = reach.max(c).max(n - 1 - c);
        }
        let for_radius = ((f64::from(radius) * f64::from(self.inv_cell)).ceil() + 1.0)
            .min(MAX_CELLS_PER_AXIS * 4.0) as i64;
        first..=for_radius.min(reach)
    }

    /// The cell of `q`, possibly outside the grid.
    fn cell_of(&self, q: &Point) -> [i64; 3] {
        // Clamped far outside the grid (2^40 cells), where every cell is empty alike, so the
        // ring arithmetic cannot overflow.
        const FAR: i64 = 1 << 40;
        std::array::from_fn(|a| floor_i64((q[a] - self.lo[a]) * self.inv_cell).clamp(-FAR, FAR))
    }

    /// The distance from `q` within which every point has been visited once rings 0..=ring
    /// around `centre` are: the nearest face of the block, a face at or beyond the grid's edge
    /// counting as infinitely far. Shrunk by `slack` and a few f32 steps of `q` for points
    /// rounded into a neighbouring cell.
    fn covered(&self, q: &Point, centre: [i64; 3], ring: i64) -> f32 {
        let mut d = f32::INFINITY;
        for a in 0..3 {
            let low = centre[a] - ring;
            if low > 0 {
                d = d.min(q[a] - (self.lo[a] + low as f32 * self.cell));
            }
            let high = centre[a] + ring;
            if high < self.dims[a] - 1 {
                d = d.min(self.lo[a] + (high + 1) as f32 * self.cell - q[a]);
            }
        }
        let q_max = q.iter().fold(0f32, |m, c| m.max(c.abs()));
        (d - self.slack - 1e-6 * q_max).max(0.0)
    }

    /// Calls `f(first, end)` for the point ranges of the cells at Chebyshev distance `ring`
    /// from `centre` (the whole block's outer shell; ring 0 is the centre cell) that come
    /// within `sqrt(limit_d2)` of `q`: once k candidates are known, the far side of the next
    /// ring is skipped (two thirds of the queries on the street pair need a second ring).
    fn visit_shell(
        &self,
        q: &Point,
        centre: [i64; 3],
        ring: i64,
        limit_d2: f32,
        mut f: impl FnMut(u32, u32),
    ) {
        let [nx, ny, nz] = self.dims;
        let [cx, cy, cz] = centre;
        let (z0, z1) = (cz - ring, cz + ring);
        if z1 < 0 || z0 >= nz {
            return;
        }
        let q_max = q.iter().fold(0f32, |m, c| m.max(c.abs()));
        let slack = self.slack + 1e-6 * q_max;
        // Distance from q to a cell's interval along an axis, less the rounding slack.
        let gap = |a: usize, i: i64| {
            let low = self.lo[a] + i as f32 * self.cell;
            ((low - q[a]).max(q[a] - (low + self.cell)) - slack).max(0.0)
        };
        let z_reach = |d2: f32| {
            let dz = (limit_d2 - d2).sqrt() + slack;
            (
                floor_i64((q[2] - dz - self.lo[2]) * self.inv_cell),
                floor_i64((q[2] + dz - self.lo[2]) * self.inv_cell),
            )
        };
        for x in (cx - ring).max(0)..=(cx + ring).min(nx - 1) {
            let x_face = (x - cx).abs() == ring;
            let gx = gap(0, x);
            let gx2 = gx * gx;
            if gx2 > limit_d2 {
                continue;
            }
            for y in (cy - ring).max(0)..=(cy + ring).min(ny - 1) {
                let gy = gap(1, y);
                let gxy2 = gx2 + gy * gy;
                if gxy2 > limit_d2 {
                    continue;
                }
                let (zlo, zhi) = z_reach(gxy2);
                let column = (x * ny + y) as usize;
                if x_face || (y - cy).abs() == ring {
                    self.visit_column(column, z0.max(zlo), z1.min(zhi), &mut f);
                } else {
                    if zlo <= z0 {
                        self.visit_column(column, z0, z0, &mut f);
                    }
                    if ring > 0 && zhi >= z1 {
                        self.visit_column(column, z1, z1, &mut f);
                    }
                }
            }
        }
    }

    /// The points of the cells of `column` with z cell in z0..=z1: one contiguous range.
    #[inline]
    fn visit_column(&self, column: usize, z0: i64, z1: i64, f: &mut impl FnMut(u32, u32)) {
        let (Some(&a), Some(&b)) = (
            self.column_first.get(column),
            self.column_first.get(column + 1),
        ) else {
            return;
        };
        let Some(cells) = self.cells.get(a as usize..=b as usize) else {
            return;
        };
        // The last entry is the next column's first cell (or the sentinel): it ends the
        // column's points. Columns hold a few cells: a linear scan.
        let (column_cells, next) = cells.split_at(cells.len() - 1);
        let start = column_cells.iter().position(|c| i64::from(c.0) >= z0);
        let Some(start) = start else { return };
        let end = column_cells[start..]
            .iter()
            .position(|c| i64::from(c.0) > z1)
            .map_or(next[0].1, |e| column_cells[start + e].1);
        let first = column_cells[start].1;
        if first < end {
            f(first, end);
        }
    }
}

/// `x.floor()` as an integer, saturating, NaN to 0. `f32::floor` is a libm call on baseline
/// x86-64 (no SSE4.1): 2 % of the searches' time in perf.
#[inline]
fn floor_i64(x: f32) -> i64 {
    let i = x as i64;
    i.saturating_sub(i64::from((i as f32) > x))
}

#[inline]
fn dist2(p: &Point, q: &Point) -> f32 {
    let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
    dx * dx + dy * dy + dz * dz
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Rng;

    /// The k nearest by brute force, ties by the lower index, as sorted (d2, index).
    fn brute(points: &[Point], q: &Point, radius: f32, k: usize) -> Vec<(f32, u32)> {
        let mut all: Vec<(f32, u32)> = (0u32..)
            .zip(points)
            .map(|(i, p)| (dist2(p, q), i))
            .filter(|n| n.0 <= radius * radius)
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(k);
        all
    }

    fn sorted(found: &[Neighbour]) -> Vec<(f32, u32)> {
        let mut v: Vec<(f32, u32)> = found.iter().map(|n| (n.d2(), n.index())).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        v
    }

    fn check(points: Vec<Point>, cell: f32, queries: &[Point]) {
        let grid = CellGrid::new(points, cell).unwrap();
        let pts = grid.points().to_vec();
        let mut out = Vec::new();
        for q in queries {
            for (radius, k) in [(0.3f32, 1usize), (1.0, 5), (2.0, 20), (50.0, 40), (0.0, 3)] {
                grid.knn_within_into(q, radius, k, &mut out);
                assert_eq!(
                    sorted(&out),
                    brute(&pts, q, radius, k),
                    "{q:?} r {radius} k {k}"
                );
                let nearest = grid.nearest_within(q, radius).map(|(i, d)| (d, i));
                assert_eq!(nearest, brute(&pts, q, radius, 1).first().copied(), "{q:?}");
                assert_eq!(
                    grid.any_within(q, radius),
                    nearest.is_some(),
                    "{q:?} r {radius}"
                );
                for hint in [0, 17, pts.len() as u32 / 2, u32::MAX] {
                    let hinted = grid.nearest_within_hinted(q, radius, hint);
                    assert_eq!(hinted.map(|(i, d)| (d, i)), nearest, "{q:?} hint {hint}");
                }
            }
        }
    }

    #[test]
    fn random_cloud_matches_brute_force_inside_and_outside() {
        let mut rng = Rng::new(7);
        let pts: Vec<Point> = (0..3000)
            .map(|_| {
                let mut u = || rng.uniform() as f32;
                [u() * 20.0 - 5.0, u() * 8.0, u() * 3.0]
            })
            .collect();
        let mut queries: Vec<Point> = pts.iter().step_by(37).copied().collect();
        queries.extend([[-7.0, 4.0, 1.0], [30.0, -3.0, 9.0], [2.0, 4.0, -0.5]]);
        for cell in [0.2f32, 0.5, 1.3] {
            check(pts.clone(), cell, &queries);
        }
    }

    #[test]
    fn lattice_ties_go_to_the_lower_index() {
        // Points on cell faces and equidistant from the queries.
        let pts: Vec<Point> = (0..1000)
            .map(|i| {
                [
                    (i % 10) as f32 * 0.5,
                    ((i / 10) % 10) as f32 * 0.5,
                    (i / 100) as f32 * 0.5,
                ]
            })
            .collect();
        let queries = [
            [1.25, 1.25, 1.25],
            [1.0, 1.0, 1.0],
            [0.0, 0.0, 0.0],
            [4.75, 2.5, 6.0],
        ];
        check(pts, 0.5, &queries);
    }

    #[test]
    fn floor_of_negative_huge_and_nan() {
        for x in [-2.5f32, -1.0, -0.0, 0.0, 0.3, 7.0, 1e10, -1e10] {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
        assert_eq!(floor_i64(f32::NAN), 0);
        assert_eq!(floor_i64(f32::NEG_INFINITY), i64::MIN);
        assert_eq!(floor_i64(f32::INFINITY), i64::MAX);
    }

    #[test]
    fn bad_cells_empty_clouds_and_wide_sparse_clouds() {
        assert!(CellGrid::new(vec![[0.0; 3]], 0.0).is_none());
        assert!(CellGrid::new(vec![[0.0; 3]], f32::NAN).is_none());
        assert!(CellGrid::new(vec![[f32::NAN, 0.0, 0.0]], 1.0).is_none());
        // 2 km wide at 1 cm cells would be 4e10 columns: the cell is widened.
        let wide = vec![[0.0, 0.0, 0.0], [2000.0, 2000.0, 1.0], [1000.0, 3.0, 0.5]];
        let grid = CellGrid::new(wide.clone(), 0.01).unwrap();
        assert!(grid.cell() > 1.0);
        assert!(grid.columns() <= 65_536, "{}", grid.columns());
        // A 1000 km line at 1 mm cells: the column table stays bounded too.
        let line = vec![[0.0, 0.0, 0.0], [1e6, 0.0, 0.0], [5e5, 0.0, 0.0]];
        let grid = CellGrid::new(line.clone(), 0.001).unwrap();
        assert!(grid.columns() <= 65_536, "{}", grid.columns());
        check(line, 0.001, &[[4e5, 1.0, 0.0]]);
        check(wide, 0.01, &[[999.0, 2.0, 0.0], [f32::MAX, 0.0, 0.0]]);
        let g = CellGrid::new(vec![[1.0, 2.0, 3.0]], 1.0).unwrap();
        assert_eq!(g.nearest_within(&[f32::NAN, 0.0, 0.0], 10.0), None);
        assert_eq!(g.nearest_within(&[f32::INFINITY, 0.0, 0.0], 10.0), None);
        assert!(!g.any_within(&[f32::NAN, 0.0, 0.0], 10.0));
        assert!(!g.any_within(&[1.0, 2.0, 3.0], f32::NAN));
        assert!(g.any_within(&[1.0, 2.0, 3.0], 0.0));
    }
}
