//! Voxel-grid downsampling: one centroid per occupied voxel of a cubic grid (2, 5, 10 cm or
//! any leaf). Points are sorted by a packed voxel key, so the output order is deterministic
//! (by voxel) and the buffers are reused: no allocation per point or per call once warm.

use crate::cloud::Point;

/// Voxel indices are packed in 21 bits per axis: +-2^20 voxels, +-21 km at 2 cm.
const AXIS_BITS: u32 = 21;
const AXIS_HALF: i64 = 1 << (AXIS_BITS - 1);
const AXIS_MASK: u64 = (1 << AXIS_BITS) - 1;

/// What one call of [`VoxelGrid::downsample`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct VoxelStats {
    pub input: usize,
    pub output: usize,
    /// NaN or infinite coordinates.
    pub non_finite: usize,
    /// Farther from the origin than the packed key can index (see `AXIS_BITS`).
    pub out_of_range: usize,
}

/// A reusable downsampler with a fixed leaf size.
pub struct VoxelGrid {
    leaf: f32,
    inv_leaf: f64,
    keyed: Vec<(u64, u32)>,
}

impl VoxelGrid {
    /// A grid of cubes of `leaf` metres. `None` unless `leaf` is finite and positive.
    pub fn new(leaf: f32) -> Option<Self> {
        (leaf.is_finite() && leaf > 0.0).then(|| Self {
            leaf,
            inv_leaf: 1.0 / f64::from(leaf),
            keyed: Vec::new(),
        })
    }

    /// The leaf size in metres.
    pub fn leaf(&self) -> f32 {
        self.leaf
    }

    /// The packed key of the voxel holding `p`, `None` when non-finite or out of range.
    #[inline]
    pub fn key(&self, p: &Point) -> Option<u64> {
        let mut key = 0u64;
        for c in p {
            let i = (f64::from(*c) * self.inv_leaf).floor();
            // NaN fails both comparisons, so it is rejected here too.
            if !(i >= -(AXIS_HALF as f64) && i < AXIS_HALF as f64) {
                return None;
            }
            key = (key << AXIS_BITS) | ((i as i64 + AXIS_HALF) as u64 & AXIS_MASK);
        }
        Some(key)
    }

    /// The integer voxel coordinates of a packed key.
    pub fn unpack(key: u64) -> [i64; 3] {
        let axis = |shift: u32| ((key >> shift) & AXIS_MASK) as i64 - AXIS_HALF;
        [axis(2 * AXIS_BITS), axis(AXIS_BITS), axis(0)]
    }

    /// Packs integer voxel coordinates (the inverse of [`Self::unpack`]); `None` out of range.
    pub fn pack(v: [i64; 3]) -> Option<u64> {
        let mut key = 0u64;
        for i in v {
            if !(-AXIS_HALF..AXIS_HALF).contains(&i) {
                return None;
            }
            key = (key << AXIS_BITS) | ((i + AXIS_HALF) as u64 & AXIS_MASK);
        }
        Some(key)
    }

    /// Writes the centroid of every occupied voxel to `out` (cleared first), ordered by
    /// voxel key.
    pub fn downsample(&mut self, points: &[Point], out: &mut Vec<Point>) -> VoxelStats {
        self.downsample_with(points, out, |_, _| {})
    }

    /// As [`Self::downsample`], calling `each(key, count)` for every output voxel in output
    /// order (the base-map builder counts frames per voxel with it).
    pub fn downsample_with(
        &mut self,
        points: &[Point],
        out: &mut Vec<Point>,
        mut each: impl FnMut(u64, u32),
    ) -> VoxelStats {
        out.clear();
        self.keyed.clear();
        let mut stats = VoxelStats {
            input: points.len(),
            ..VoxelStats::default()
        };
        for (i, p) in points.iter().enumerate() {
            if !p.iter().all(|c| c.is_finite()) {
                stats.non_finite += 1;
                continue;
            }
            match self.key(p) {
                Some(k) => self.keyed.push((k, i as u32)),
                None => stats.out_of_range += 1,
            }
        }
        self.keyed.sort_unstable_by_key(|&(k, _)| k);
        let mut run = 0usize;
        while run < self.keyed.len() {
            let key = self.keyed[run].0;
            let mut sum = [0f64; 3];
            let mut end = run;
            while end < self.keyed.len() && self.keyed[end].0 == key {
                if let Some(p) = points.get(self.keyed[end].1 as usize) {
                    for (s, c) in sum.iter_mut().zip(p) {
                        *s += f64::from(*c);
                    }
                }
                end += 1;
            }
            let n = (end - run) as f64;
            out.push([
                (sum[0] / n) as f32,
                (sum[1] / n) as f32,
                (sum[2] / n) as f32,
            ]);
            each(key, (end - run) as u32);
            run = end;
        }
        stats.output = out.len();
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centroids_of_known_voxels() {
        let mut g = VoxelGrid::new(0.1).unwrap();
        let pts = [
            [0.01, 0.01, 0.01],
            [0.09, 0.05, 0.03],
            [0.15, 0.0, 0.0],
            [-0.01, 0.0, 0.0],
            [-0.03, 0.02, 0.0],
            [f32::NAN, 0.0, 0.0],
            [1e9, 0.0, 0.0],
        ];
        let mut out = Vec::new();
        let s = g.downsample(&pts, &mut out);
        assert_eq!(
            s,
            VoxelStats {
                input: 7,
                output: 3,
                non_finite: 1,
                out_of_range: 1
            }
        );
        let close = |a: Point, b: Point| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
        // Ordered by key: x = -1 voxel first.
        assert!(close(out[0], [-0.02, 0.01, 0.0]));
        assert!(close(out[1], [0.05, 0.03, 0.02]));
        assert!(close(out[2], [0.15, 0.0, 0.0]));
    }

    #[test]
    fn a_regular_grid_keeps_one_point_per_voxel_at_each_leaf() {
        // 4 x 4 x 4 points per 10 cm cube over 10 x 10 x 10 cubes.
        let pts: Vec<Point> = (0..40 * 40 * 40)
            .map(|i| {
                let (x, y, z) = (i % 40, (i / 40) % 40, i / 1600);
                [
                    0.0125 + 0.025 * x as f32,
                    0.0125 + 0.025 * y as f32,
                    0.0125 + 0.025 * z as f32,
                ]
            })
            .collect();
        let mut out = Vec::new();
        for (leaf, voxels) in [(0.1f32, 1000usize), (0.05, 8000), (0.025, 64000)] {
            let mut g = VoxelGrid::new(leaf).unwrap();
            assert_eq!(g.downsample(&pts, &mut out).output, voxels, "leaf {leaf}");
        }
        let mut g = VoxelGrid::new(0.1).unwrap();
        g.downsample(&pts, &mut out);
        // Each 10 cm voxel's centroid is its centre.
        for p in &out {
            for c in p {
                let frac = (c / 0.1).fract();
                assert!((frac - 0.5).abs() < 1e-3, "{p:?}");
            }
        }
    }

    #[test]
    fn pack_unpack_round_trip_and_bad_leaf() {
        for v in [[0, 0, 0], [-1, 2, -3], [AXIS_HALF - 1, -AXIS_HALF, 5]] {
            assert_eq!(VoxelGrid::unpack(VoxelGrid::pack(v).unwrap()), v);
        }
        assert_eq!(VoxelGrid::pack([AXIS_HALF, 0, 0]), None);
        assert!(VoxelGrid::new(0.0).is_none());
        assert!(VoxelGrid::new(f32::NAN).is_none());
        let g = VoxelGrid::new(0.05).unwrap();
        let k = g.key(&[-0.01, 0.12, 0.05]).unwrap();
        assert_eq!(VoxelGrid::unpack(k), [-1, 2, 1]);
    }
}
