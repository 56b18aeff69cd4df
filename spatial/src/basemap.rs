//! The static base map of a fixed scanner and the difference detection against it: a map
//! point is a voxel seen over enough of the first N frames (so passers-by while it is built
//! do not become background); a frame point with no map point within r is dynamic.

use std::collections::HashMap;
use std::path::Path;

use rayon::prelude::*;

use crate::cellgrid::CellGrid;
use crate::cloud::{IndexedCloud, Point};
use crate::pcd::{self, PcdError};
use crate::voxel::VoxelGrid;

/// Cell edge (m) of the map's [`CellGrid`]: about the radii of the tests that query it
/// (0.2-0.3 m by default), so a query looks at the 3 x 3 x 3 cells around it at most.
const GRID_CELL_M: f32 = 0.25;

/// The static background: voxel centroids in a KD-tree, and in a cell grid for the
/// nearest-within tests that every frame runs on every point.
pub struct BaseMap {
    cloud: IndexedCloud,
    /// `None` for a map without a finite point.
    grid: Option<CellGrid>,
}

impl BaseMap {
    /// A map from points taken as static as they are (e.g. a survey).
    pub fn from_points(points: Vec<Point>) -> Self {
        let cloud = IndexedCloud::new(points);
        let grid = CellGrid::new(cloud.points().to_vec(), GRID_CELL_M);
        Self { cloud, grid }
    }

    /// True when a map point lies within `radius` of `q`: the KD-tree's answer, from the
    /// cell grid, which stops at the first point found. kiddo's bounded search allocates a
    /// heap per query; in the roadside bench it was three quarters of the cleaning step.
    #[inline]
    pub fn has_point_within(&self, q: &Point, radius: f32) -> bool {
        self.grid.as_ref().is_some_and(|g| g.any_within(q, radius))
    }

    /// A map loaded from a PCD file (x, y, z in the map frame).
    pub fn load_pcd(path: &Path) -> Result<Self, PcdError> {
        Ok(Self::from_points(pcd::read(path)?))
    }

    /// Saves the map's points as binary PCD.
    pub fn save_pcd(&self, path: &Path) -> Result<(), PcdError> {
        pcd::write(path, self.cloud.points(), pcd::PcdData::Binary)
    }

    /// The map's points and KD-tree.
    pub fn cloud(&self) -> &IndexedCloud {
        &self.cloud
    }
}

/// Accumulates the fixed scanner's first frames into a [`BaseMap`].
pub struct BaseMapBuilder {
    grid: VoxelGrid,
    voxels: HashMap<u64, VoxelAccumulator>,
    frames: u32,
}

struct VoxelAccumulator {
    sum: [f64; 3],
    points: u64,
    frames: u32,
    first_frame: u32,
    last_frame: u32,
}

impl BaseMapBuilder {
    /// A builder with voxels of `leaf` metres; `None` for a non-positive leaf.
    pub fn new(leaf: f32) -> Option<Self> {
        Some(Self {
            grid: VoxelGrid::new(leaf)?,
            voxels: HashMap::new(),
            frames: 0,
        })
    }

    /// Adds one frame.
    pub fn add_frame(&mut self, points: &[Point]) {
        self.frames += 1;
        let frame = self.frames;
        let voxels = &mut self.voxels;
        // Per-voxel sums come from the raw points, so the map centroid is the mean of every
        // point seen in it, not a mean of per-frame centroids.
        for p in points {
            let Some(k) = self.grid.key(p) else { continue };
            let acc = voxels.entry(k).or_insert(VoxelAccumulator {
                sum: [0.0; 3],
                points: 0,
                frames: 0,
                first_frame: frame,
                last_frame: 0,
            });
            for (sum, c) in acc.sum.iter_mut().zip(p) {
                *sum += f64::from(*c);
            }
            acc.points += 1;
            if acc.last_frame != frame {
                acc.frames += 1;
                acc.last_frame = frame;
            }
        }
    }

    /// Frames added so far.
    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// The map of the voxels seen from first to last sighting over at least `min_fraction`
    /// of the frames (0..=1; 0 keeps every voxel), and in two frames or more when there are
    /// two; ordered by voxel key so the result does not depend on hashing.
    ///
    /// The span, not the count: a non-repetitive scanner (Livox) hits a static voxel in only
    /// some frames but from the first second to the last, while a passer-by or a slow
    /// vehicle fills a voxel in every frame of the short time it is there.
    pub fn build(&self, min_fraction: f32) -> BaseMap {
        let need = (min_fraction.clamp(0.0, 1.0) * self.frames as f32).ceil() as u32;
        let sightings = if need == 0 { 1 } else { self.frames.min(2) };
        let mut kept: Vec<(u64, Point)> = self
            .voxels
            .iter()
            .filter(|(_, v)| {
                v.last_frame - v.first_frame + 1 >= need.max(1) && v.frames >= sightings
            })
            .map(|(k, v)| {
                let n = v.points as f64;
                (
                    *k,
                    [
                        (v.sum[0] / n) as f32,
                        (v.sum[1] / n) as f32,
                        (v.sum[2] / n) as f32,
                    ],
                )
            })
            .collect();
        kept.sort_unstable_by_key(|(k, _)| *k);
        BaseMap::from_points(kept.into_iter().map(|(_, p)| p).collect())
    }
}

/// Counts of one difference detection.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DifferenceStats {
    pub input: usize,
    pub dynamic: usize,
    pub non_finite: usize,
}

/// Splits frames into static and dynamic points against a [`BaseMap`].
#[derive(Clone, Copy, Debug)]
pub struct DifferenceDetector {
    radius: f32,
}

impl DifferenceDetector {
    /// A point is dynamic when no map point is within `radius` metres (a few voxel leaves
    /// plus the range noise); `None` for a non-positive radius.
    pub fn new(radius: f32) -> Option<Self> {
        (radius.is_finite() && radius > 0.0).then_some(Self { radius })
    }

    /// Appends the indices into `frame` of its dynamic points to `dynamic` (cleared first).
    pub fn detect(
        &self,
        map: &BaseMap,
        frame: &[Point],
        dynamic: &mut Vec<u32>,
    ) -> DifferenceStats {
        dynamic.clear();
        let mut stats = DifferenceStats {
            input: frame.len(),
            ..DifferenceStats::default()
        };
        // The searches on rayon's pool, the result in frame order.
        let seen: Vec<Option<bool>> = frame
            .par_iter()
            .map(|p| {
                p.iter()
                    .all(|c| c.is_finite())
                    .then(|| map.has_point_within(p, self.radius))
            })
            .collect();
        for (i, s) in seen.iter().enumerate() {
            match s {
                None => stats.non_finite += 1,
                Some(false) => dynamic.push(i as u32),
                Some(true) => {}
            }
        }
        stats.dynamic = dynamic.len();
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ground(n: usize) -> Vec<Point> {
        (0..n * n)
            .map(|i| {
                [
                    (i % n) as f32 * 0.1 + 0.05,
                    (i / n) as f32 * 0.1 + 0.05,
                    0.0,
                ]
            })
            .collect()
    }

    #[test]
    fn passers_by_while_building_do_not_enter_the_map() {
        let mut b = BaseMapBuilder::new(0.1).unwrap();
        for f in 0..10 {
            let mut frame = ground(50);
            // A person at a different place in every frame.
            frame.push([0.5 + f as f32 * 0.4, 2.0, 1.0]);
            b.add_frame(&frame);
        }
        assert_eq!(b.frames(), 10);
        let strict = b.build(0.5);
        assert_eq!(strict.cloud().len(), 2500);
        assert!(strict.cloud().points().iter().all(|p| p[2] == 0.0));
        assert_eq!(b.build(0.0).cloud().len(), 2510);
    }

    /// A non-repetitive scanner hits a wall voxel now and then from the first frame to the
    /// last; a slow vehicle fills its voxel in every frame of the short while it is there.
    #[test]
    fn sporadic_but_lasting_voxels_are_static_brief_ones_are_not() {
        let mut b = BaseMapBuilder::new(0.1).unwrap();
        for f in 0..10 {
            let mut frame = Vec::new();
            if f % 4 == 0 || f == 9 {
                frame.push([5.05, 0.05, 1.05]);
            }
            if (3..=6).contains(&f) {
                frame.push([1.05, 1.05, 0.55]);
            }
            b.add_frame(&frame);
        }
        let map = b.build(0.5);
        assert_eq!(map.cloud().points(), &[[5.05, 0.05, 1.05]]);
    }

    #[test]
    fn points_away_from_the_map_are_dynamic() {
        let map = BaseMap::from_points(ground(50));
        let det = DifferenceDetector::new(0.15).unwrap();
        let mut frame = ground(50);
        frame.extend([
            [2.0, 2.0, 0.1],
            [2.0, 2.0, 0.5],
            [f32::NAN, 0.0, 0.0],
            [9.0, 9.0, 0.0],
        ]);
        let mut dynamic = Vec::new();
        let s = det.detect(&map, &frame, &mut dynamic);
        assert_eq!(dynamic, vec![2501, 2503]);
        assert_eq!(
            s,
            DifferenceStats {
                input: 2504,
                dynamic: 2,
                non_finite: 1
            }
        );
        // Against an empty map everything finite is dynamic.
        let empty = BaseMap::from_points(Vec::new());
        assert_eq!(det.detect(&empty, &frame, &mut dynamic).dynamic, 2503);
        assert!(DifferenceDetector::new(-1.0).is_none());
    }

    #[test]
    fn pcd_save_and_load_give_the_same_map() {
        let dir = std::env::temp_dir().join(format!("twinfuse-spatial-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("map.pcd");
        let map = BaseMap::from_points(ground(20));
        map.save_pcd(&path).unwrap();
        let back = BaseMap::load_pcd(&path).unwrap();
        assert_eq!(back.cloud().points(), map.cloud().points());
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(matches!(
            BaseMap::load_pcd(&dir.join("missing.pcd")),
            Err(PcdError::Io { .. })
        ));
    }
}
