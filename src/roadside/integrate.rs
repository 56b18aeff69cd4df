//! Integration of a guaranteed mobile frame into the 4D map: each registered point near the
//! base map goes to the static layer, every other one to the dynamic layer at the frame's
//! guaranteed time. Input order is the voxel-downsampled order, so the map is deterministic.

use nalgebra::Vector3;
use rayon::prelude::*;
use twinfuse_spatial::{BaseMap, Point};

use crate::map4d::{Layer, Map4d};
use crate::time::Timestamp;

/// Points integrated into each layer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Integrated {
    pub static_points: usize,
    pub dynamic_points: usize,
}

/// Adds `registered` (site-local map frame) seen at `t` to `map`; `origin` turns site-local
/// into map coordinates, `static_radius` is the base-map distance of a static point.
pub fn integrate(
    map: &mut Map4d,
    base: &BaseMap,
    registered: &[Point],
    origin: &Vector3<f64>,
    static_radius: f32,
    t: Timestamp,
) -> Integrated {
    let mut stat = Vec::with_capacity(registered.len());
    let mut dynamic = Vec::new();
    let on_base: Vec<bool> = registered
        .par_iter()
        .map(|p| base.has_point_within(p, static_radius))
        .collect();
    for (p, &on_base) in registered.iter().zip(&on_base) {
        let v = Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) + origin;
        if on_base {
            stat.push(v);
        } else {
            dynamic.push(v);
        }
    }
    map.integrate(Layer::Static, &stat, t);
    map.integrate(Layer::Dynamic, &dynamic, t);
    Integrated {
        static_points: stat.len(),
        dynamic_points: dynamic.len(),
    }
}
