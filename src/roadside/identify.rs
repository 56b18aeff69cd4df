//! Probe identification and initial alignment: the fixed frame's dynamic points are
//! clustered and the cluster consistent with the GNSS hint and the vehicle's size is the
//! probe; its body, placed from the faces the fixed scanner saw, and the AHRS yaw put the
//! levelled mobile cloud in the map. Data cleaning then drops the mobile points that lie on
//! other moving objects.

use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;
use twinfuse_geo::Geodetic;
use twinfuse_spatial::{BaseMap, IndexedCloud, NotIdentified, Point};

use super::buffers::transform_into;
use super::preprocess::map_t_levelled;
use super::settings::StageSettings;

/// The identified probe and the initial pose derived from it.
#[derive(Clone, Debug)]
pub struct InitialAlignment {
    /// Centroid of the probe's cluster (site-local map frame).
    pub identified: Vector3<f64>,
    pub distance_to_hint_m: f64,
    pub cluster_size_m: [f32; 3],
    pub clusters: usize,
    /// map <- levelled vehicle.
    pub map_t_levelled: Isometry3<f64>,
    pub map_yaw: f64,
    /// Height (map z) of the vehicle reference from the roof the fixed scanner saw from its
    /// mast, when it saw enough of it (see [`roof_height`]).
    pub vehicle_z_from_roof: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AlignError {
    #[error("probe not identified: {0}")]
    NotIdentified(#[from] NotIdentified),
    #[error("GNSS hint or heading outside the map frame: {0}")]
    Geo(String),
}

/// Clusters `dynamic` (site-local map points of the fixed frame nearest the mobile stamp),
/// picks the probe with `hint` and builds the initial pose from the AHRS yaw.
pub fn identify_and_align(
    dynamic: &[Point],
    hint: Geodetic,
    enu_yaw: f64,
    s: &StageSettings,
) -> Result<InitialAlignment, AlignError> {
    let geo = |e: twinfuse_geo::GeoError| AlignError::Geo(e.to_string());
    let hint_local = s.site.local(hint).map_err(geo)?;
    let (clusters, _) = s.clustering.cluster(dynamic);
    let id = s
        .identifier
        .identify(&clusters, dynamic, hint_local.into())?;
    let identified = Vector3::from(id.position);
    let map_yaw = s.site.map_yaw_from_enu_yaw(hint, enu_yaw).map_err(geo)?;
    let yaw_only = map_t_levelled(Vector3::zeros(), map_yaw);
    let centre = yaw_only * nalgebra::Point3::from(s.body_centre);
    let scanner = s.map_t_fixed.translation.vector;
    let body = body_from_faces(
        &id.body,
        dynamic,
        map_yaw,
        [scanner.x, scanner.y],
        [s.vehicle_size_m[0], s.vehicle_size_m[1]],
    );
    // Horizontal position from the identification; height from the GNSS hint, because the
    // fixed scanner sees the body's upper sides and its centroid says little about where
    // the vehicle reference is vertically. G-ICP refines both.
    let position = Vector3::new(body[0] - centre.x, body[1] - centre.y, hint_local.z);
    let vehicle_z_from_roof = roof_height(&id.body, dynamic).map(|roof| roof - s.vehicle_top_m);
    Ok(InitialAlignment {
        vehicle_z_from_roof,
        identified,
        distance_to_hint_m: id.distance_to_hint,
        cluster_size_m: id.size,
        clusters: clusters.len(),
        map_t_levelled: map_t_levelled(position, map_yaw),
        map_yaw,
    })
}

/// The body's horizontal centre from the faces the fixed scanner saw. The cluster's
/// centroid lies on the sides facing the scanner, up to half a body length off; along each
/// body axis (from the AHRS heading) a face is seen at the cluster's extreme nearer the
/// scanner, so the centre lies half the body's size beyond it. Where the scanner looks at
/// the body side-on along an axis (between the extremes), or the cluster spans the whole
/// size, the middle of the extent is the centre.
pub fn body_from_faces(
    c: &twinfuse_spatial::Cluster,
    points: &[Point],
    map_yaw: f64,
    scanner: [f64; 2],
    footprint: [f64; 2],
) -> [f64; 2] {
    let (sin, cos) = map_yaw.sin_cos();
    let axes = [[cos, sin], [-sin, cos]];
    let along = |p: [f64; 2], a: [f64; 2]| p[0] * a[0] + p[1] * a[1];
    let mut centre = [0.0; 2];
    for (k, a) in axes.iter().enumerate() {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in c.indices.iter().filter_map(|&i| points.get(i as usize)) {
            let u = along([f64::from(p[0]), f64::from(p[1])], *a);
            lo = lo.min(u);
            hi = hi.max(u);
        }
        if !lo.is_finite() {
            return [c.centroid[0], c.centroid[1]];
        }
        let half = footprint[k] / 2.0;
        let su = along(scanner, *a);
        centre[k] = if hi - lo >= 2.0 * half {
            (lo + hi) / 2.0
        } else if su < lo {
            lo + half
        } else if su > hi {
            hi - half
        } else {
            (lo + hi) / 2.0
        };
    }
    [
        centre[0] * axes[0][0] + centre[1] * axes[1][0],
        centre[0] * axes[0][1] + centre[1] * axes[1][1],
    ]
}

/// The roof's height: the median of the cluster's points within 4 cm of its highest. Why
/// the median of a band and not the maximum: the maximum of a few hundred points with
/// centimetres of range noise sits above the surface; why a thin band: from a mast the roof
/// is seen at a grazing angle and the band also holds the top of the sides, which would
/// pull a wider band's median down. `None` with fewer than 5 points in the band: then the top
/// may be the highest row of side points centimetres to decimetres below the roof (seen on
/// the scenario beyond 20 m, where 3 points still gave a roof 6 cm low), not the roof.
pub fn roof_height(c: &twinfuse_spatial::Cluster, points: &[Point]) -> Option<f64> {
    let top = f64::from(c.max[2]);
    let mut band: Vec<f64> = c
        .indices
        .iter()
        .filter_map(|&i| points.get(i as usize))
        .map(|p| f64::from(p[2]))
        .filter(|&z| z > top - 0.04)
        .collect();
    if band.len() < 5 {
        return None;
    }
    band.sort_by(f64::total_cmp);
    band.get(band.len() / 2).copied()
}

/// What data cleaning did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CleanStats {
    pub input: usize,
    pub on_moving_objects: usize,
    /// Points with no base-map point within `coverage_m`: what the fixed scanner never saw.
    pub outside_fixed_view: usize,
}

/// Keeps the levelled mobile points that, placed by `initial`, are not on another moving
/// object: near a dynamic point of the fixed frames around the stamp and not near the base
/// map. Writes the kept points (levelled vehicle frame) to `out`.
pub fn clean(
    levelled: &[Point],
    initial: &Isometry3<f64>,
    dynamic: &IndexedCloud,
    map: &BaseMap,
    s: &StageSettings,
    out: &mut Vec<Point>,
) -> CleanStats {
    let mut in_map = Vec::with_capacity(levelled.len());
    transform_into(initial, levelled, &mut in_map);
    out.clear();
    let (mut dropped, mut unseen) = (0, 0);
    // The searches on rayon's pool, the result in point order. Both tests only ask whether
    // the map is within their radius, and a map point within the smaller radius is within
    // the larger.
    let class: Vec<(bool, bool)> = in_map
        .par_iter()
        .map(|q| {
            let near = map.has_point_within(q, s.dynamic_radius_m);
            let moving = !near && dynamic.nearest_within(q, s.clean_radius_m).is_some();
            // Why: a mobile point beyond the fixed scanner's view (outside its field, in a
            // shadow) can only pair with the edge of what it saw, and the in-plane part of
            // those pairs drags the registration along the floor towards that edge.
            let outside = s.coverage_m > 0.0
                && !(near && s.coverage_m >= s.dynamic_radius_m)
                && !map.has_point_within(q, s.coverage_m);
            (moving, outside)
        })
        .collect();
    for (p, &(moving, outside)) in levelled.iter().zip(&class) {
        if moving {
            dropped += 1;
        } else if outside {
            unseen += 1;
        } else {
            out.push(*p);
        }
    }
    CleanStats {
        input: levelled.len(),
        on_moving_objects: dropped,
        outside_fixed_view: unseen,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinfuse_spatial::Cluster;

    /// Points on the two faces of a 2.0 x 1.2 box (centre (10, 5), heading 30 deg) that a
    /// scanner at the origin sees: the rear face and the right side.
    fn seen_faces() -> (Vec<Point>, Cluster) {
        let yaw = 30f64.to_radians();
        let (s, c) = yaw.sin_cos();
        let to_map = |u: f64, v: f64| [10.0 + u * c - v * s, 5.0 + u * s + v * c];
        let mut pts = Vec::new();
        for i in 0..=20 {
            let t = f64::from(i) / 20.0;
            for z in [0.4f32, 0.8, 1.2] {
                let [x, y] = to_map(-1.0, -0.6 + 1.2 * t);
                pts.push([x as f32, y as f32, z]);
                let [x, y] = to_map(-1.0 + 2.0 * t, -0.6);
                pts.push([x as f32, y as f32, z]);
            }
        }
        let n = pts.len() as f64;
        let centroid = [
            pts.iter().map(|p| f64::from(p[0])).sum::<f64>() / n,
            pts.iter().map(|p| f64::from(p[1])).sum::<f64>() / n,
            0.8,
        ];
        let cluster = Cluster {
            indices: (0..pts.len() as u32).collect(),
            centroid,
            min: [0.0; 3],
            max: [0.0; 3],
        };
        (pts, cluster)
    }

    #[test]
    fn the_roof_is_the_median_of_the_top_band_and_needs_five_points() {
        // Side points up to 1.55 m, roof points at 1.60 +- 5 mm.
        let mut pts: Vec<Point> = (0..40).map(|k| [0.0, 0.0, k as f32 * 0.04]).collect();
        pts.extend([1.595f32, 1.6, 1.605, 1.6, 1.6].map(|z| [0.5, 0.0, z]));
        let c = Cluster {
            indices: (0..pts.len() as u32).collect(),
            centroid: [0.0; 3],
            min: [0.0; 3],
            max: [0.5, 0.0, 1.605],
        };
        let roof = roof_height(&c, &pts).unwrap();
        assert!((roof - 1.6).abs() < 0.003, "{roof}");
        // With only the top row of the sides in the band, no roof is claimed; nor with a
        // roof of four points.
        let sides = Cluster {
            indices: (0..40).collect(),
            max: [0.0, 0.0, 1.56],
            ..c
        };
        assert_eq!(roof_height(&sides, &pts), None);
        let thin = Cluster {
            indices: (36..43).collect(),
            ..c
        };
        assert_eq!(roof_height(&thin, &pts), None);
    }

    #[test]
    fn the_body_centre_lies_half_a_size_beyond_the_faces_seen() {
        let (pts, c) = seen_faces();
        let centroid_error = (c.centroid[0] - 10.0).hypot(c.centroid[1] - 5.0);
        assert!(centroid_error > 0.4, "{centroid_error}");
        let b = body_from_faces(&c, &pts, 30f64.to_radians(), [0.0, 0.0], [2.0, 1.2]);
        assert!(
            (b[0] - 10.0).abs() < 1e-5 && (b[1] - 5.0).abs() < 1e-5,
            "{b:?}"
        );
        // Seen side-on along its length from abeam, the length's middle is kept.
        let side_on = body_from_faces(&c, &pts, 30f64.to_radians(), [10.0, 5.0], [2.0, 1.2]);
        assert!((side_on[0] - 10.0).abs() < 1e-5, "{side_on:?}");
    }
}
