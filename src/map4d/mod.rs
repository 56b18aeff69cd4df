//! The 4D map: guaranteed points integrated into a static layer (voxel occupancy with first
//! and last seen) and a dynamic layer (voxels indexed by time bin that expire), queried by
//! region and time and exported as PCD. Integration is deterministic: ordered maps and sums
//! in input order, so the same inputs give the same map bit for bit.

mod pcd;

use std::collections::BTreeMap;
use std::ops::RangeInclusive;

use nalgebra::Vector3;

use crate::time::Timestamp;

pub use pcd::encode_pcd;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapError {
    #[error("map.{key}: {message}")]
    Config { key: &'static str, message: String },
}

/// How the map is cut: voxel size, the dynamic layer's time bins and their lifetime.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapConfig {
    pub voxel_m: f64,
    /// Width of a dynamic time bin, ns (for example one frame period).
    pub dynamic_bin_ns: i64,
    /// A dynamic bin is dropped this long after its end, ns.
    pub dynamic_ttl_ns: i64,
}

impl MapConfig {
    pub fn validate(&self) -> Result<(), MapError> {
        let bad = |key, message: &str| {
            Err(MapError::Config {
                key,
                message: message.into(),
            })
        };
        if !(self.voxel_m.is_finite() && self.voxel_m > 0.0) {
            return bad("voxel_m", "must be a positive number of metres");
        }
        if self.dynamic_bin_ns <= 0 {
            return bad("dynamic_bin_ms", "must be positive");
        }
        if self.dynamic_ttl_ns < 0 {
            return bad("dynamic_ttl_s", "must not be negative");
        }
        Ok(())
    }
}

/// Integer voxel coordinates: floor(p / voxel) per axis, in the map frame (east, north, up).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct VoxelKey(pub [i64; 3]);

#[derive(Clone, Copy, Debug, PartialEq)]
struct Cell {
    sum: [f64; 3],
    hits: u32,
    first_seen: Timestamp,
    last_seen: Timestamp,
}

impl Cell {
    fn new(t: Timestamp) -> Self {
        Self {
            sum: [0.0; 3],
            hits: 0,
            first_seen: t,
            last_seen: t,
        }
    }

    fn add(&mut self, p: &Vector3<f64>, t: Timestamp) {
        for (s, v) in self.sum.iter_mut().zip(p.iter()) {
            *s += v;
        }
        self.hits += 1;
        self.first_seen = self.first_seen.min(t);
        self.last_seen = self.last_seen.max(t);
    }

    fn point(&self, layer: Layer, key: VoxelKey) -> MapPoint {
        let n = f64::from(self.hits);
        MapPoint {
            position: Vector3::new(self.sum[0] / n, self.sum[1] / n, self.sum[2] / n),
            voxel: key,
            layer,
            hits: self.hits,
            first_seen: self.first_seen,
            last_seen: self.last_seen,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Layer {
    Static,
    Dynamic,
}

/// One occupied voxel as a query returns it: the centroid of the points that fell in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapPoint {
    pub position: Vector3<f64>,
    pub voxel: VoxelKey,
    pub layer: Layer,
    pub hits: u32,
    pub first_seen: Timestamp,
    pub last_seen: Timestamp,
}

/// An axis-aligned box in the map frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl Region {
    pub fn everywhere() -> Self {
        Self {
            min: Vector3::repeat(f64::NEG_INFINITY),
            max: Vector3::repeat(f64::INFINITY),
        }
    }

    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| self.min[i] <= p[i] && p[i] <= self.max[i])
    }
}

/// Counters for the run summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MapStats {
    pub static_points: u64,
    pub dynamic_points: u64,
    /// Points with a NaN or infinite coordinate, skipped.
    pub rejected_points: u64,
    pub expired_voxels: u64,
}

#[derive(Clone, Debug)]
pub struct Map4d {
    cfg: MapConfig,
    static_layer: BTreeMap<VoxelKey, Cell>,
    /// Keyed by (time bin, voxel) so expiry removes a prefix.
    dynamic_layer: BTreeMap<(i64, VoxelKey), Cell>,
    stats: MapStats,
}

impl Map4d {
    pub fn new(cfg: MapConfig) -> Result<Self, MapError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            static_layer: BTreeMap::new(),
            dynamic_layer: BTreeMap::new(),
            stats: MapStats::default(),
        })
    }

    pub fn stats(&self) -> MapStats {
        self.stats
    }

    pub fn voxel_key(&self, p: &Vector3<f64>) -> VoxelKey {
        VoxelKey(p.map(|v| (v / self.cfg.voxel_m).floor() as i64).into())
    }

    fn bin(&self, t: Timestamp) -> i64 {
        t.ns().div_euclid(self.cfg.dynamic_bin_ns)
    }

    /// Adds points seen at `t` (already in the map frame and guaranteed) to one layer.
    pub fn integrate(&mut self, layer: Layer, points: &[Vector3<f64>], t: Timestamp) {
        let bin = self.bin(t);
        for p in points {
            if !p.iter().all(|v| v.is_finite()) {
                self.stats.rejected_points += 1;
                continue;
            }
            let key = self.voxel_key(p);
            let cell = match layer {
                Layer::Static => {
                    self.stats.static_points += 1;
                    self.static_layer.entry(key).or_insert_with(|| Cell::new(t))
                }
                Layer::Dynamic => {
                    self.stats.dynamic_points += 1;
                    self.dynamic_layer
                        .entry((bin, key))
                        .or_insert_with(|| Cell::new(t))
                }
            };
            cell.add(p, t);
        }
    }

    /// Drops the dynamic bins that ended more than the lifetime before `now`.
    pub fn expire(&mut self, now: Timestamp) {
        let first_kept = (now.ns() - self.cfg.dynamic_ttl_ns).div_euclid(self.cfg.dynamic_bin_ns);
        let kept = self
            .dynamic_layer
            .split_off(&(first_kept, VoxelKey([i64::MIN; 3])));
        self.stats.expired_voxels += self.dynamic_layer.len() as u64;
        self.dynamic_layer = kept;
    }

    /// Occupied voxels in `region` seen during `time`: static voxels whose first..last seen
    /// span overlaps it, dynamic voxels of the bins inside it. Static first, each layer in
    /// key order.
    pub fn query(&self, region: &Region, time: RangeInclusive<Timestamp>) -> Vec<MapPoint> {
        let overlaps = |c: &Cell| c.first_seen <= *time.end() && c.last_seen >= *time.start();
        let mut out: Vec<MapPoint> = self
            .static_layer
            .iter()
            .filter(|(_, c)| overlaps(c))
            .map(|(k, c)| c.point(Layer::Static, *k))
            .filter(|p| region.contains(&p.position))
            .collect();
        let bins = (self.bin(*time.start()), VoxelKey([i64::MIN; 3]))
            ..=(self.bin(*time.end()), VoxelKey([i64::MAX; 3]));
        out.extend(
            self.dynamic_layer
                .range(bins)
                .filter(|(_, c)| overlaps(c))
                .map(|((_, k), c)| c.point(Layer::Dynamic, *k))
                .filter(|p| region.contains(&p.position)),
        );
        out
    }

    pub fn static_voxels(&self) -> usize {
        self.static_layer.len()
    }

    pub fn dynamic_voxels(&self) -> usize {
        self.dynamic_layer.len()
    }
}

#[cfg(test)]
mod tests;
