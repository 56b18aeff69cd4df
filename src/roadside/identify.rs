//! Probe identification and initial alignment: the fixed frame's dynamic points are
//! clustered and the cluster consistent with the GNSS hint and the vehicle's size is the
//! probe; its centroid and the AHRS yaw place the levelled mobile cloud in the map. Data
//! cleaning then drops the mobile points that lie on other moving objects.

use nalgebra::{Isometry3, Vector3};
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
    // Horizontal position from the identification; height from the GNSS hint, because the
    // fixed scanner sees the body's upper sides and its centroid says little about where
    // the vehicle reference is vertically. G-ICP refines both.
    let position = Vector3::new(
        identified.x - centre.x,
        identified.y - centre.y,
        hint_local.z,
    );
    Ok(InitialAlignment {
        identified,
        distance_to_hint_m: id.distance_to_hint,
        cluster_size_m: id.size,
        clusters: clusters.len(),
        map_t_levelled: map_t_levelled(position, map_yaw),
        map_yaw,
    })
}

/// What data cleaning did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CleanStats {
    pub input: usize,
    pub on_moving_objects: usize,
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
    let mut dropped = 0;
    for (p, q) in levelled.iter().zip(&in_map) {
        let moving = dynamic.nearest_within(q, s.clean_radius_m).is_some()
            && map.cloud().nearest_within(q, s.dynamic_radius_m).is_none();
        if moving {
            dropped += 1;
        } else {
            out.push(*p);
        }
    }
    CleanStats {
        input: levelled.len(),
        on_moving_objects: dropped,
    }
}
