//! Euclidean clustering of the dynamic points: points closer than a tolerance are linked and
//! each connected set between a minimum and maximum size is a [`Cluster`] with centroid,
//! bounds and extent. Region growing over the KD-tree, so the result is exact in distance.

use crate::cloud::{IndexedCloud, Point};

/// One cluster: indices into the clustered points and its summary.
#[derive(Clone, Debug, PartialEq)]
pub struct Cluster {
    /// Indices into the points given to [`EuclideanClustering::cluster`], ascending.
    pub indices: Vec<u32>,
    pub centroid: [f64; 3],
    pub min: Point,
    pub max: Point,
}

impl Cluster {
    /// Axis-aligned size (max - min) in metres.
    pub fn extent(&self) -> [f32; 3] {
        [
            self.max[0] - self.min[0],
            self.max[1] - self.min[1],
            self.max[2] - self.min[2],
        ]
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// Never true for a cluster returned by [`EuclideanClustering::cluster`].
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }
}

/// Counts of one clustering.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClusterStats {
    pub points: usize,
    pub clusters: usize,
    /// Connected sets dropped for having fewer than `min_size` points (noise).
    pub too_small: usize,
    /// Connected sets dropped for having more than `max_size` points.
    pub too_large: usize,
}

/// Euclidean clustering settings.
#[derive(Clone, Copy, Debug)]
pub struct EuclideanClustering {
    /// Points closer than this (metres) belong to one cluster.
    pub tolerance: f32,
    pub min_size: usize,
    pub max_size: usize,
}

impl EuclideanClustering {
    /// Clusters `points` (non-finite ones are never part of a cluster).
    pub fn cluster(&self, points: &[Point]) -> (Vec<Cluster>, ClusterStats) {
        // The tree drops non-finite points, so map its indices back to the caller's.
        let finite: Vec<u32> = (0..points.len() as u32)
            .filter(|&i| {
                points
                    .get(i as usize)
                    .is_some_and(|p| p.iter().all(|c| c.is_finite()))
            })
            .collect();
        let cloud = IndexedCloud::new(points.to_vec());
        let mut stats = ClusterStats {
            points: points.len(),
            ..ClusterStats::default()
        };
        let mut visited = vec![false; cloud.len()];
        let mut clusters = Vec::new();
        let mut queue: Vec<u32> = Vec::new();
        let mut near: Vec<u32> = Vec::new();
        for seed in 0..cloud.len() {
            if visited[seed] {
                continue;
            }
            visited[seed] = true;
            queue.clear();
            queue.push(seed as u32);
            let mut head = 0;
            while let Some(&i) = queue.get(head) {
                head += 1;
                let Some(p) = cloud.points().get(i as usize) else {
                    continue;
                };
                cloud.within_into(p, self.tolerance, &mut near);
                for &j in &near {
                    if let Some(v) = visited.get_mut(j as usize)
                        && !*v
                    {
                        *v = true;
                        queue.push(j);
                    }
                }
            }
            if queue.len() < self.min_size {
                stats.too_small += 1;
                continue;
            }
            if queue.len() > self.max_size {
                stats.too_large += 1;
                continue;
            }
            let mut indices: Vec<u32> = queue
                .iter()
                .filter_map(|&i| finite.get(i as usize).copied())
                .collect();
            indices.sort_unstable();
            if let Some(c) = summarise(points, indices) {
                clusters.push(c);
            }
        }
        // Largest first, ties by first index: stable across runs.
        clusters.sort_by(|a, b| b.len().cmp(&a.len()).then(a.indices.cmp(&b.indices)));
        stats.clusters = clusters.len();
        (clusters, stats)
    }
}

/// The cluster of `indices` (into `points`): centroid and bounds. `None` when empty or an
/// index lies outside `points`.
pub(crate) fn summarise(points: &[Point], indices: Vec<u32>) -> Option<Cluster> {
    let first = *points.get(*indices.first()? as usize)?;
    let (mut min, mut max) = (first, first);
    let mut sum = [0f64; 3];
    for &i in &indices {
        let p = points.get(i as usize)?;
        for a in 0..3 {
            min[a] = min[a].min(p[a]);
            max[a] = max[a].max(p[a]);
            sum[a] += f64::from(p[a]);
        }
    }
    let n = indices.len() as f64;
    Some(Cluster {
        centroid: [sum[0] / n, sum[1] / n, sum[2] / n],
        min,
        max,
        indices,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `nx x ny x nz` block of points spaced `step`, starting at `at`.
    pub(crate) fn block(at: Point, n: [usize; 3], step: f32) -> Vec<Point> {
        let mut v = Vec::new();
        for i in 0..n[0] {
            for j in 0..n[1] {
                for k in 0..n[2] {
                    v.push([
                        at[0] + i as f32 * step,
                        at[1] + j as f32 * step,
                        at[2] + k as f32 * step,
                    ]);
                }
            }
        }
        v
    }

    #[test]
    fn separated_blocks_become_clusters_with_their_sizes() {
        let mut pts = block([0.0, 0.0, 0.0], [10, 5, 4], 0.1); // 200 points
        pts.extend(block([5.0, 0.0, 0.0], [3, 3, 3], 0.1)); // 27 points
        pts.push([20.0, 20.0, 20.0]); // lone noise
        pts.push([f32::NAN, 0.0, 0.0]);
        pts.extend(block([-10.0, 0.0, 0.0], [30, 30, 2], 0.1)); // 1800 points: too large
        let c = EuclideanClustering {
            tolerance: 0.15,
            min_size: 5,
            max_size: 1000,
        };
        let (clusters, stats) = c.cluster(&pts);
        assert_eq!(
            stats,
            ClusterStats {
                points: pts.len(),
                clusters: 2,
                too_small: 1,
                too_large: 1
            }
        );
        assert_eq!(clusters[0].len(), 200);
        assert_eq!(clusters[0].indices, (0..200).collect::<Vec<u32>>());
        let e = clusters[0].extent();
        assert!(
            (e[0] - 0.9).abs() < 1e-5 && (e[1] - 0.4).abs() < 1e-5 && (e[2] - 0.3).abs() < 1e-5
        );
        assert!((clusters[0].centroid[0] - 0.45).abs() < 1e-6);
        assert_eq!(clusters[1].len(), 27);
        assert_eq!(clusters[1].indices[0], 200);
        assert!((clusters[1].centroid[0] - 5.1).abs() < 1e-6);
    }

    #[test]
    fn blocks_just_beyond_the_tolerance_stay_apart() {
        let mut pts = block([0.0, 0.0, 0.0], [3, 3, 3], 0.1);
        pts.extend(block([0.41, 0.0, 0.0], [3, 3, 3], 0.1)); // gap 0.21
        let mut c = EuclideanClustering {
            tolerance: 0.2,
            min_size: 1,
            max_size: 100,
        };
        assert_eq!(c.cluster(&pts).0.len(), 2);
        c.tolerance = 0.22;
        assert_eq!(c.cluster(&pts).0.len(), 1);
        assert!(c.cluster(&[]).0.is_empty());
    }
}
