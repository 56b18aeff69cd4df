//! The ground under the fixed scanner's view as a height grid built from the base map, so
//! newly seen ground can be told from objects. Why it is needed: while the base map is
//! built, a passing vehicle shadows metres of floor behind it from the scanner; once the
//! vehicle moves on, that floor has no base-map neighbour, shows up as "dynamic" and merges
//! with the vehicle's cluster into one many metres wide.

use crate::cloud::Point;

/// Lowest base-map height per square cell; cells the map never saw take the lowest height
/// of the nearest seen cells within a fill radius (the shadows are a few metres long).
#[derive(Clone, Debug)]
pub struct GroundGrid {
    cell: f32,
    min: [f32; 2],
    nx: usize,
    ny: usize,
    /// Row-major (y, x); NaN where unknown even after filling.
    z: Vec<f32>,
}

impl GroundGrid {
    /// From the base map's points; `None` when `cell` is not positive or there are no
    /// finite points. `fill_cells`: how many rings of unseen cells take their height from
    /// seen neighbours.
    pub fn new(points: &[Point], cell: f32, fill_cells: usize) -> Option<Self> {
        if !(cell > 0.0 && cell.is_finite()) {
            return None;
        }
        let finite = || points.iter().filter(|p| p.iter().all(|v| v.is_finite()));
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in finite() {
            lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
        if !lo[0].is_finite() {
            return None;
        }
        // Why a bound: a stray far point must not make a grid of millions of cells.
        let cells = |a: f32, b: f32| (((b - a) / cell).floor() as usize + 1).min(4096);
        let (nx, ny) = (cells(lo[0], hi[0]), cells(lo[1], hi[1]));
        let mut g = Self {
            cell,
            min: lo,
            nx,
            ny,
            z: vec![f32::NAN; nx * ny],
        };
        for p in finite() {
            if let Some(i) = g.index(p[0], p[1]) {
                let z = &mut g.z[i];
                *z = if z.is_nan() { p[2] } else { z.min(p[2]) };
            }
        }
        for _ in 0..fill_cells {
            if !g.fill_ring() {
                break;
            }
        }
        Some(g)
    }

    fn index(&self, x: f32, y: f32) -> Option<usize> {
        let cx = ((x - self.min[0]) / self.cell).floor();
        let cy = ((y - self.min[1]) / self.cell).floor();
        if cx < 0.0 || cy < 0.0 || cx >= self.nx as f32 || cy >= self.ny as f32 {
            return None;
        }
        Some(cy as usize * self.nx + cx as usize)
    }

    /// One ring of dilation: every unknown cell with a known 8-neighbour takes the lowest
    /// of them. Returns whether any cell changed.
    fn fill_ring(&mut self) -> bool {
        let mut next = self.z.clone();
        let mut changed = false;
        for cy in 0..self.ny {
            for cx in 0..self.nx {
                if !self.z[cy * self.nx + cx].is_nan() {
                    continue;
                }
                let mut low = f32::NAN;
                for (dx, dy) in NEIGHBOURS {
                    let (x, y) = (cx as isize + dx, cy as isize + dy);
                    if x < 0 || y < 0 || x >= self.nx as isize || y >= self.ny as isize {
                        continue;
                    }
                    let v = self.z[y as usize * self.nx + x as usize];
                    if !v.is_nan() && (low.is_nan() || v < low) {
                        low = v;
                    }
                }
                if !low.is_nan() {
                    next[cy * self.nx + cx] = low;
                    changed = true;
                }
            }
        }
        self.z = next;
        changed
    }

    /// The ground height under (x, y), if known.
    pub fn height_at(&self, x: f32, y: f32) -> Option<f32> {
        self.index(x, y)
            .and_then(|i| self.z.get(i).copied())
            .filter(|z| !z.is_nan())
    }

    /// Whether `p` lies less than `clearance` above the ground (or below it). Unknown
    /// ground: false, so nothing is dropped where the map knows nothing.
    pub fn is_ground(&self, p: &Point, clearance: f32) -> bool {
        self.height_at(p[0], p[1])
            .is_some_and(|z| p[2] - z < clearance)
    }
}

const NEIGHBOURS: [(isize, isize); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

#[cfg(test)]
mod tests {
    use super::*;

    /// A floor sloping 2 % along x with a 3 x 3 m hole (a shadow) and a 1 m box on it.
    fn floor() -> Vec<Point> {
        let mut v = Vec::new();
        for i in 0..200 {
            for j in 0..200 {
                let (x, y) = (i as f32 * 0.1, j as f32 * 0.1);
                let in_hole = (8.0..11.0).contains(&x) && (8.0..11.0).contains(&y);
                if !in_hole {
                    v.push([x, y, 0.02 * x]);
                }
                if (2.0..3.0).contains(&x) && (2.0..3.0).contains(&y) {
                    v.push([x, y, 1.0 + 0.02 * x]);
                }
            }
        }
        v
    }

    #[test]
    fn the_lowest_point_per_cell_is_the_ground_and_holes_are_filled() {
        let g = GroundGrid::new(&floor(), 1.0, 3).unwrap();
        // On top of the box the ground is still the floor under it.
        let z = g.height_at(2.5, 2.5).unwrap();
        assert!((z - 0.04).abs() < 0.01, "{z}");
        // In the hole, from the neighbours: within one cell's slope.
        let z = g.height_at(9.5, 9.5).unwrap();
        assert!((z - 0.19).abs() < 0.05, "{z}");
        assert!(g.is_ground(&[9.5, 9.5, 0.25], 0.15));
        assert!(!g.is_ground(&[9.5, 9.5, 0.6], 0.15));
        assert!(!g.is_ground(&[2.5, 2.5, 1.05], 0.15));
        // Outside the grid nothing is known, so nothing is ground.
        assert!(!g.is_ground(&[-5.0, 0.0, 0.0], 0.15));
    }

    #[test]
    fn without_fill_a_hole_stays_unknown() {
        let g = GroundGrid::new(&floor(), 1.0, 0).unwrap();
        assert!(g.height_at(9.5, 9.5).is_none());
        assert!(GroundGrid::new(&[], 1.0, 3).is_none());
        assert!(GroundGrid::new(&floor(), 0.0, 3).is_none());
    }
}
