//! Points and the KD-tree index every stage queries: [`IndexedCloud`] owns a cloud and a
//! kiddo `ImmutableKdTree` over it, built once and shared by difference detection,
//! clustering and the time guarantee (G-ICP searches its own [`crate::cellgrid::CellGrid`]).

use std::num::NonZero;

use kiddo::SquaredEuclidean;
use kiddo::immutable::float::kdtree::ImmutableKdTree;

/// One point, metres, in whatever frame the caller states (site-local east, north, up for
/// the map frame). `f32` as the sensors deliver it: subtract a site origin before building a
/// cloud from projected coordinates, f32 keeps 0.1 mm only within about 1 km.
pub type Point = [f32; 3];

/// Leaf size 32: kiddo's default bucket, the fastest for 10^4-10^5 points in 3D.
type Tree = ImmutableKdTree<f32, u32, 3, 32>;

/// A cloud with its KD-tree. Non-finite points (no return, NaN padding) are dropped at
/// construction, so indices refer to [`IndexedCloud::points`], not to the input.
pub struct IndexedCloud {
    points: Vec<Point>,
    tree: Tree,
    dropped_non_finite: usize,
}

impl IndexedCloud {
    /// Builds the tree over the finite points of `points`.
    pub fn new(mut points: Vec<Point>) -> Self {
        let before = points.len();
        points.retain(|p| p.iter().all(|c| c.is_finite()));
        // u32 items: more than 4 G points would not fit in memory as a tree anyway.
        points.truncate(u32::MAX as usize);
        let tree = Tree::new_from_slice(&points);
        Self {
            dropped_non_finite: before - points.len(),
            points,
            tree,
        }
    }

    /// The indexed points.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when no finite point was given.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Points dropped at construction because a coordinate was NaN or infinite.
    pub fn dropped_non_finite(&self) -> usize {
        self.dropped_non_finite
    }

    /// Nearest point to `q`: (index, squared distance), `None` for an empty cloud.
    #[inline]
    pub fn nearest(&self, q: &Point) -> Option<(u32, f32)> {
        if self.points.is_empty() {
            return None;
        }
        let n = self.tree.nearest_one::<SquaredEuclidean>(q);
        Some((n.item, n.distance))
    }

    /// Nearest point to `q` within `radius`: (index, squared distance). The bound prunes the
    /// search, several times faster than [`Self::nearest`] when most queries have no
    /// neighbour that close (difference detection) or one nearby.
    #[inline]
    pub fn nearest_within(&self, q: &Point, radius: f32) -> Option<(u32, f32)> {
        if self.points.is_empty() {
            return None;
        }
        self.tree
            .nearest_n_within::<SquaredEuclidean>(q, radius * radius, NonZero::<usize>::MIN, false)
            .first()
            .map(|n| (n.item, n.distance))
    }

    /// Up to `k` nearest points to `q` (index, squared distance), in no particular order,
    /// into `out` (cleared first).
    pub fn knn_into(&self, q: &Point, k: NonZero<usize>, out: &mut Vec<(u32, f32)>) {
        self.knn_within_into(q, f32::INFINITY, k, out);
    }

    /// As [`Self::knn_into`] but only points within `radius`: a bound prunes the search long
    /// before k points are found, so callers that usually find k within it try it first.
    pub fn knn_within_into(
        &self,
        q: &Point,
        radius: f32,
        k: NonZero<usize>,
        out: &mut Vec<(u32, f32)>,
    ) {
        out.clear();
        if self.points.is_empty() {
            return;
        }
        out.extend(
            // Unsorted: kiddo keeps a binary heap then, several times faster than its sorted
            // collection for k = 20.
            self.tree
                .nearest_n_within::<SquaredEuclidean>(q, radius * radius, k, false)
                .into_iter()
                .map(|n| (n.item, n.distance)),
        );
    }

    /// Indices of all points within `radius` of `q`, in no particular order, into `out`
    /// (cleared first).
    pub fn within_into(&self, q: &Point, radius: f32, out: &mut Vec<u32>) {
        out.clear();
        if self.points.is_empty() {
            return;
        }
        out.extend(
            self.tree
                .within_unsorted::<SquaredEuclidean>(q, radius * radius)
                .into_iter()
                .map(|n| n.item),
        );
    }
}

/// Axis-aligned bounds of `points` as (min, max); `None` when empty.
pub fn bounds(points: &[Point]) -> Option<(Point, Point)> {
    let first = *points.first()?;
    let mut lo = first;
    let mut hi = first;
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    Some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_knn_and_within_on_a_line() {
        let pts: Vec<Point> = (0..100).map(|i| [i as f32 * 0.1, 0.0, 0.0]).collect();
        let c = IndexedCloud::new(pts);
        let (i, d2) = c.nearest(&[2.52, 0.0, 0.0]).unwrap();
        assert_eq!(i, 25);
        assert!((d2 - 0.02f32 * 0.02).abs() < 1e-6);
        let mut knn = Vec::new();
        c.knn_into(&[5.0, 0.0, 0.0], NonZero::new(3).unwrap(), &mut knn);
        let mut idx: Vec<u32> = knn.iter().map(|n| n.0).collect();
        idx.sort_unstable();
        assert_eq!(idx, vec![49, 50, 51]);
        assert_eq!(
            c.nearest_within(&[2.52, 0.0, 0.0], 0.05).map(|n| n.0),
            Some(25)
        );
        assert_eq!(c.nearest_within(&[2.52, 0.5, 0.0], 0.3), None);
        let mut w = Vec::new();
        c.within_into(&[5.0, 0.0, 0.0], 0.25, &mut w);
        w.sort_unstable();
        assert_eq!(w, vec![48, 49, 50, 51, 52]);
    }

    #[test]
    fn non_finite_points_are_dropped_and_empty_clouds_answer_none() {
        let c = IndexedCloud::new(vec![[f32::NAN, 0.0, 0.0], [1.0, f32::INFINITY, 0.0]]);
        assert!(c.is_empty());
        assert_eq!(c.dropped_non_finite(), 2);
        assert_eq!(c.nearest(&[0.0; 3]), None);
        let mut w = vec![7];
        c.within_into(&[0.0; 3], 1.0, &mut w);
        assert!(w.is_empty());
    }

    #[test]
    fn bounds_of_points() {
        assert_eq!(bounds(&[]), None);
        let b = bounds(&[[1.0, -2.0, 3.0], [-1.0, 2.0, 0.0]]).unwrap();
        assert_eq!(b, ([-1.0, -2.0, 0.0], [1.0, 2.0, 3.0]));
    }
}
