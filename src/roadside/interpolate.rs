//! Interpolation of the G-ICP target where the fixed scanner sampled it sparser than the
//! probe's registration leaf (far floor and walls seen at grazing angles): points are added
//! on the local plane between neighbours that share it, so where the clouds overlap both
//! have about one point per leaf, as the seed paper interpolates before registering.

use std::collections::HashSet;
use std::num::NonZero;

use nalgebra::Vector3;
use rayon::prelude::*;
use twinfuse_spatial::covariance::local_shape;
use twinfuse_spatial::{IndexedCloud, Point};

/// Gaps up to this many leaves are bridged: wider ones are holes of the scene (doors,
/// shadows of the mast) or the far edge of the view, not sparse sampling.
const MAX_GAP_LEAVES: f32 = 3.0;
/// A neighbour is on a point's plane when its offset leaves the plane by at most this
/// share of the distance (about 6 degrees).
const PLANE_TOLERANCE: f32 = 0.1;
/// The two points' planes may differ by at most about 15 degrees.
const MIN_NORMAL_COSINE: f32 = 0.966;

/// Normals come from this many neighbours in the fine cloud.
const NORMAL_NEIGHBOURS: NonZero<usize> = NonZero::new(20).unwrap();

/// Points to add to `target` (sampled finer than `leaf` where it is dense): one
/// representative per leaf voxel (its first point); on every segment between two
/// representatives 1.5 to 3 leaves apart whose neighbourhoods are planes containing the
/// segment, points at leaf spacing, one in each leaf voxel that holds no target point yet.
/// In point order, so the result does not depend on threads or hashing.
pub fn interpolate(target: &IndexedCloud, leaf: f32) -> Vec<Point> {
    let points = target.points();
    let k = NORMAL_NEIGHBOURS;
    if !(leaf.is_finite() && leaf > 0.0) {
        return Vec::new();
    }
    let key = |p: &Point| p.map(|c| (c / leaf).floor() as i64);
    // Gaps are gaps at the leaf; the finer target would multiply the pairs to test by its
    // density squared.
    let mut occupied: HashSet<[i64; 3]> = HashSet::with_capacity(points.len());
    let reps: Vec<Point> = points
        .iter()
        .filter(|p| occupied.insert(key(p)))
        .copied()
        .collect();
    let normals: Vec<Option<Vector3<f32>>> = reps
        .par_iter()
        .map_init(
            || Vec::with_capacity(k.get()),
            |scratch, p| {
                // No planarity threshold: the segment tests below already leave out what
                // is not a plane, and one (0.2, 0.5) cost guarantees on the scenario.
                local_shape(target, p, k, MAX_GAP_LEAVES * leaf, scratch)
                    .map(|s| s.normal.map(|c| c as f32))
            },
        )
        .collect();
    let coarse = IndexedCloud::new(reps);
    let reps = coarse.points();
    let (min_gap, max_gap) = (1.5 * leaf, MAX_GAP_LEAVES * leaf);
    let mut added = Vec::new();
    let mut near = Vec::new();
    for (i, p) in reps.iter().enumerate() {
        let Some(np) = normals[i] else { continue };
        let pv = Vector3::from(*p);
        coarse.within_into(p, max_gap, &mut near);
        near.sort_unstable();
        for &j in near.iter().filter(|&&j| j as usize > i) {
            let (Some(q), Some(Some(nq))) = (reps.get(j as usize), normals.get(j as usize)) else {
                continue;
            };
            let d = Vector3::from(*q) - pv;
            let len = d.norm();
            let on_planes = np.dot(&d).abs() <= PLANE_TOLERANCE * len
                && nq.dot(&d).abs() <= PLANE_TOLERANCE * len
                && np.dot(nq).abs() >= MIN_NORMAL_COSINE;
            if len <= min_gap || !on_planes {
                continue;
            }
            let steps = (len / leaf).floor().max(1.0) as usize;
            for s in 1..steps {
                let m = pv + d * (s as f32 / steps as f32);
                let m: Point = [m.x, m.y, m.z];
                if occupied.insert(key(&m)) {
                    added.push(m);
                }
            }
        }
    }
    added
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A floor sampled every 0.25 m is filled in at 0.1 m leaves; a floor sampled every 5 cm
    /// gets nothing.
    #[test]
    fn sparse_floor_is_filled_and_dense_floor_left_alone() {
        let grid = |step: f32, n: i32| -> Vec<Point> {
            (0..n)
                .flat_map(|i| (0..n).map(move |j| [i as f32 * step, j as f32 * step, 0.0]))
                .collect()
        };
        let sparse = IndexedCloud::new(grid(0.25, 12));
        let added = interpolate(&sparse, 0.1);
        assert!(added.len() > 144, "{}", added.len());
        assert!(added.iter().all(|p| p[2].abs() < 1e-6));
        // One point per leaf at most, and none where a target point is.
        let key = |p: &Point| p.map(|c| (c / 0.1).floor() as i64);
        let mut seen: HashSet<[i64; 3]> = grid(0.25, 12).iter().map(key).collect();
        assert!(added.iter().all(|p| seen.insert(key(p))));

        let dense = IndexedCloud::new(grid(0.05, 30));
        assert!(interpolate(&dense, 0.1).is_empty());
    }

    /// Two parallel floors 0.25 m apart in height are not bridged: the segment between them
    /// leaves both planes.
    #[test]
    fn points_off_each_other_s_plane_are_not_bridged() {
        let mut pts = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                pts.push([i as f32 * 0.05, j as f32 * 0.05, 0.0]);
                pts.push([i as f32 * 0.05 + 2.0, j as f32 * 0.05, 0.25]);
            }
        }
        let c = IndexedCloud::new(pts);
        assert!(interpolate(&c, 0.1).is_empty());
        // A wall meeting a floor: the corner's segments leave one plane or the other.
        let mut corner = Vec::new();
        for i in 0..8 {
            for j in 0..8 {
                corner.push([i as f32 * 0.25, j as f32 * 0.25, 0.0]);
                corner.push([-0.3, j as f32 * 0.25, 0.25 + i as f32 * 0.25]);
            }
        }
        let c = IndexedCloud::new(corner);
        let added = interpolate(&c, 0.1);
        assert!(!added.is_empty());
        assert!(
            added
                .iter()
                .all(|p| p[2].abs() < 1e-4 || (p[0] + 0.3).abs() < 1e-4),
            "a point between the floor and the wall"
        );
    }
}
