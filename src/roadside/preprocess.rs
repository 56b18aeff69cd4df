//! Preprocessing of both scanners: the fixed frame georeferenced by its surveyed pose into
//! the (site-local) map frame and voxel-downsampled, the base map built from the first
//! frames or loaded; the mobile frame cropped to its range and levelled with AHRS roll/pitch.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use twinfuse_spatial::{
    BaseMap, BaseMapBuilder, GicpCloud, GroundGrid, IndexedCloud, Point, VoxelGrid,
};

use crate::batch::PointBatch;
use crate::time::Timestamp;

use super::buffers::{FixedFrame, batch_points, transform_into};
use super::cpu::ThreadCpu;
use super::settings::StageSettings;

/// Reused buffers of the fixed scanner's preprocessing.
pub struct FixedPreprocessor {
    grid: VoxelGrid,
    raw: Vec<Point>,
    in_map: Vec<Point>,
}

impl FixedPreprocessor {
    pub fn new(voxel_m: f32) -> Option<Self> {
        Some(Self {
            grid: VoxelGrid::new(voxel_m)?,
            raw: Vec::new(),
            in_map: Vec::new(),
        })
    }

    /// Georeferences and downsamples `b`; with a base map its dynamic points are found.
    pub fn process(
        &mut self,
        b: &PointBatch,
        s: &StageSettings,
        base: Option<&BaseMap>,
    ) -> FixedFrame {
        let cpu = ThreadCpu::start();
        batch_points(b, &mut self.raw);
        transform_into(&s.map_t_fixed, &self.raw, &mut self.in_map);
        let mut ds = Vec::new();
        self.grid.downsample(&self.in_map, &mut ds);
        let cloud = IndexedCloud::new(ds);
        let mut dynamic = Vec::new();
        if let Some(map) = base {
            s.detector.detect(map, cloud.points(), &mut dynamic);
            dynamic = clustered(&dynamic, cloud.points(), s);
        }
        FixedFrame {
            seq: b.seq,
            stamp: b.stamp.t,
            cloud,
            dynamic,
            preprocess_cpu_ns: cpu.elapsed_ns(),
        }
    }

    /// The georeferenced (not downsampled) points of the last frame, for the base map.
    pub fn last_in_map(&self) -> &[Point] {
        &self.in_map
    }
}

/// The dynamic points that belong to a cluster of at least the configured size. Why: a few
/// static points fall in sampling gaps of the base map and look dynamic; scattered over the
/// scene they would mark everything as "near a moving object" for cleaning and the time
/// guarantee, while a moving object is always a connected cluster.
fn clustered(dynamic: &[u32], points: &[Point], s: &StageSettings) -> Vec<u32> {
    let pts: Vec<Point> = dynamic
        .iter()
        .filter_map(|&i| points.get(i as usize).copied())
        .collect();
    let (clusters, _) = s.clustering.cluster(&pts);
    let mut kept: Vec<u32> = clusters
        .iter()
        .flat_map(|c| c.indices.iter())
        .filter_map(|&j| dynamic.get(j as usize).copied())
        .collect();
    kept.sort_unstable();
    kept
}

/// The base map and the G-ICP target made from it once.
pub struct ReadyMap {
    pub map: BaseMap,
    /// Why the base map alone is the target: a fixed point is static exactly when a base-map
    /// point lies within the dynamic radius, so the fixed frame's static points add nothing
    /// the map lacks, and the map (N seconds of a non-repetitive scan) is the denser of the
    /// two. Building it once saves the per-frame covariance estimation of the target.
    pub target: GicpCloud,
    /// The ground under the map, for telling newly seen floor from objects.
    pub ground: Option<GroundGrid>,
}

pub enum BaseMapState {
    Building {
        builder: BaseMapBuilder,
        until: Timestamp,
        started: Option<Timestamp>,
        seconds_ns: i64,
    },
    Ready(Box<ReadyMap>),
    /// Could not be made (too few points for G-ICP); nothing can be guaranteed.
    Failed(String),
}

impl BaseMapState {
    pub fn ready(&self) -> Option<&ReadyMap> {
        match self {
            Self::Ready(r) => Some(r),
            _ => None,
        }
    }

    pub fn from_map(map: BaseMap, s: &StageSettings) -> Self {
        // Interpolated where the fixed scanner sampled it sparser than the probe's leaf.
        let mut points = map.cloud().points().to_vec();
        if s.interpolate_target {
            points.extend(super::interpolate::interpolate(
                map.cloud(),
                s.source_prep.voxel,
            ));
        }
        match GicpCloud::new(&points, &s.target_prep) {
            Ok(target) => {
                // 1 m cells, filled 5 cells into what the map never saw: a 1.6 m body seen
                // from a 4 m mast shadows floor up to a few metres behind it.
                let ground = GroundGrid::new(map.cloud().points(), 1.0, 5);
                Self::Ready(Box::new(ReadyMap {
                    map,
                    target,
                    ground,
                }))
            }
            Err(e) => Self::Failed(format!("base map unusable as G-ICP target: {e}")),
        }
    }

    /// Feeds a fixed frame stamped `t` while building; returns true when the map was made.
    pub fn add(&mut self, t: Timestamp, in_map: &[Point], s: &StageSettings) -> bool {
        let Self::Building {
            builder,
            until,
            started,
            seconds_ns,
        } = self
        else {
            return false;
        };
        let start = *started.get_or_insert(t);
        *until = start.saturating_add_ns(*seconds_ns);
        if t < *until {
            builder.add_frame(in_map);
            return false;
        }
        let map = builder.build(s.base_map_min_fraction);
        *self = Self::from_map(map, s);
        true
    }
}

/// The mobile cloud after preprocessing, in the levelled vehicle frame (origin at the
/// vehicle reference, z up, x along the heading's horizontal projection).
pub struct LevelledMobile {
    pub points: Vec<Point>,
    /// Vehicle -> ENU attitude split as yaw (ENU, rad) and the levelling rotation.
    pub enu_yaw: f64,
    pub level: UnitQuaternion<f64>,
    pub input: usize,
    pub far: usize,
}

/// The probe's planar motion over a frame, for deskewing: forward speed along the vehicle's
/// x axis and yaw rate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    pub speed_mps: f64,
    pub yaw_rate: f64,
}

/// Crops `b` (vehicle frame) to `max_range_m` around the LiDAR, moves every point to where
/// the vehicle was at mid-frame with `motion`, and levels it with the roll and pitch of
/// `q_enu_vehicle`. Why deskew: the probe covers 15 cm in one 100 ms frame at 1.5 m/s, and
/// the non-repetitive pattern scans the floor and the walls at different moments, so the
/// raw frame is bent enough to tilt the registration by tenths of a degree.
pub fn level_mobile(
    b: &PointBatch,
    q_enu_vehicle: &UnitQuaternion<f64>,
    motion: Motion,
    s: &StageSettings,
) -> LevelledMobile {
    let (roll, pitch, yaw) = q_enu_vehicle.euler_angles();
    let level = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
    let lidar = s.vehicle_t_lidar.translation.vector;
    let max2 = f64::from(s.max_range_m).powi(2);
    let r = level.to_rotation_matrix().into_inner();
    let mut points = Vec::with_capacity(b.len());
    let mut far = 0;
    let mid_s = b.period_ns as f64 * 0.5e-9;
    let times = b.t_rel_ns.iter().map(Some).chain(std::iter::repeat(None));
    for (((&x, &y), &z), t_rel) in b.x.iter().zip(&b.y).zip(&b.z).zip(times) {
        let p = Vector3::new(f64::from(x), f64::from(y), f64::from(z));
        if !p.iter().all(|v| v.is_finite()) {
            continue;
        }
        if (p - lidar).norm_squared() > max2 {
            far += 1;
            continue;
        }
        let dt = t_rel.map_or(0.0, |&t| f64::from(t) * 1e-9 - mid_s);
        let q = r * deskew(&p, dt, motion);
        points.push([q.x as f32, q.y as f32, q.z as f32]);
    }
    LevelledMobile {
        points,
        enu_yaw: yaw,
        level,
        input: b.len(),
        far,
    }
}

/// A point seen `dt` seconds after mid-frame, in the mid-frame vehicle frame: the vehicle
/// has turned by yaw_rate dt and moved along the chord of its arc.
fn deskew(p: &Vector3<f64>, dt: f64, m: Motion) -> Vector3<f64> {
    let turn = m.yaw_rate * dt;
    let (s, c) = turn.sin_cos();
    let (hs, hc) = (0.5 * turn).sin_cos();
    let d = m.speed_mps * dt;
    Vector3::new(c * p.x - s * p.y + d * hc, s * p.x + c * p.y + d * hs, p.z)
}

/// map <- levelled vehicle for a vehicle at `position` heading `map_yaw`.
pub fn map_t_levelled(position: Vector3<f64>, map_yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        position.into(),
        UnitQuaternion::from_euler_angles(0.0, 0.0, map_yaw),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_seen_after_mid_frame_is_moved_to_where_it_was_seen_from_at_mid_frame() {
        // A wall point 10 m ahead, seen 50 ms after mid-frame from a probe at 1.5 m/s: at
        // mid-frame the probe was 7.5 cm further back, so the point was 7.5 cm further.
        let straight = Motion {
            speed_mps: 1.5,
            yaw_rate: 0.0,
        };
        let p = deskew(&Vector3::new(10.0, 0.0, 1.0), 0.05, straight);
        assert!((p - Vector3::new(10.075, 0.0, 1.0)).norm() < 1e-12, "{p}");
        // Turning left at 0.5 rad/s: the probe has since turned 25 mrad to the left, so a
        // point straight ahead was to the left of the mid-frame heading.
        let turning = Motion {
            speed_mps: 0.0,
            yaw_rate: 0.5,
        };
        let p = deskew(&Vector3::new(10.0, 0.0, 1.0), 0.05, turning);
        assert!((p.y - 10.0 * 0.025f64.sin()).abs() < 1e-9, "{p}");
        assert_eq!(deskew(&p, 0.0, straight), p);
    }
}
