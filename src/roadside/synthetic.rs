//! A reproducible roadside scene for the stage's tests and benches: a static scene of
//! `twinfuse_spatial::synthetic` patches, a probe vehicle and passers-by moving at constant
//! velocity, fixed and mobile frames sampled at known times, and the probe's nav records.
//! The mobile clock is off by a known offset, so every guarantee has a known answer.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use twinfuse_spatial::Point;
use twinfuse_spatial::synthetic::{self, Patch, Rng};

use crate::batch::PointBatch;
use crate::nav::{Attitude, GnssFix, LeverArmStatus, NavData, NavRecord, RtkSolution};
use crate::scan::SensorId;
use crate::time::{ClockSource, Stamp, Timestamp};

use super::settings::Site;

/// A box moving at constant velocity on the ground: centre (x, y) at time 0 of the scene.
#[derive(Clone, Copy, Debug)]
pub struct Mover {
    pub start: [f64; 2],
    pub velocity: [f64; 2],
    pub size: [f64; 3],
}

impl Mover {
    pub fn centre(&self, t_s: f64) -> [f64; 2] {
        [
            self.start[0] + self.velocity[0] * t_s,
            self.start[1] + self.velocity[1] * t_s,
        ]
    }

    pub fn yaw(&self) -> f64 {
        self.velocity[1].atan2(self.velocity[0])
    }

    fn patches(&self, t_s: f64) -> Vec<Patch> {
        synthetic::boxed(self.centre(t_s), self.size, self.yaw(), 0.0)
    }
}

/// The scene and how it is seen. Coordinates are site-local map metres (east, north, up).
#[derive(Clone, Debug)]
pub struct RoadsideScene {
    pub static_scene: Vec<Patch>,
    /// The probe vehicle; its reference point is the centre of its footprint on the ground.
    pub probe: Mover,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    /// Passers-by.
    pub movers: Vec<Mover>,
    pub fixed_density: f64,
    pub mobile_density: f64,
    pub noise_m: f64,
    pub period_ns: i64,
    /// TAI of the scene's time 0.
    pub start_ns: i64,
    /// Mobile stamps are true time plus this.
    pub clock_offset_ns: i64,
    /// map <- fixed scanner and vehicle <- probe LiDAR.
    pub map_t_fixed: Isometry3<f64>,
    pub vehicle_t_lidar: Isometry3<f64>,
    pub fixed_id: SensorId,
    pub probe_id: SensorId,
}

impl RoadsideScene {
    /// The street of `twinfuse_spatial::synthetic` with the probe driving along it at 2 m/s
    /// and two passers-by (a pedestrian and a cyclist), mobile clock 30 ms fast.
    pub fn street(map_t_fixed: Isometry3<f64>) -> Self {
        Self {
            static_scene: synthetic::street(),
            probe: Mover {
                start: [-8.0, -2.0],
                velocity: [2.0, 0.0],
                size: [4.4, 1.8, 1.5],
            },
            roll_rad: 1.5f64.to_radians(),
            pitch_rad: -1.0f64.to_radians(),
            movers: vec![
                Mover {
                    start: [-10.0, 2.5],
                    velocity: [1.5, 0.0],
                    size: [0.6, 0.6, 1.7],
                },
                Mover {
                    start: [12.0, 1.0],
                    velocity: [-4.0, 0.0],
                    size: [1.8, 0.6, 1.7],
                },
            ],
            fixed_density: 20.0,
            mobile_density: 12.0,
            noise_m: 0.01,
            period_ns: 100_000_000,
            start_ns: 1_800_000_000_000_000_000,
            clock_offset_ns: 30_000_000,
            map_t_fixed,
            vehicle_t_lidar: Isometry3::from_parts(
                Translation3::new(0.8, 0.0, 1.9),
                UnitQuaternion::identity(),
            ),
            fixed_id: 0,
            probe_id: 1,
        }
    }

    fn t_s(&self, tai_ns: i64) -> f64 {
        (tai_ns - self.start_ns) as f64 * 1e-9
    }

    /// Stamp of frame `i` (fixed: true; mobile: claimed).
    pub fn stamp(&self, i: u64) -> i64 {
        self.start_ns + i as i64 * self.period_ns
    }

    /// map <- vehicle at TAI `t_ns`.
    pub fn vehicle_pose(&self, t_ns: i64) -> Isometry3<f64> {
        let c = self.probe.centre(self.t_s(t_ns));
        Isometry3::from_parts(
            Translation3::new(c[0], c[1], 0.0),
            UnitQuaternion::from_euler_angles(self.roll_rad, self.pitch_rad, self.probe.yaw()),
        )
    }

    /// The true map <- probe LiDAR pose of mobile frame `i`, at mid-frame (what the
    /// registration of a deskewed frame gives).
    pub fn lidar_pose(&self, i: u64) -> Isometry3<f64> {
        self.vehicle_pose(self.mid(self.true_time(i))) * self.vehicle_t_lidar
    }

    /// Frames are snapshots of the world at mid-frame, every point stamped there, as a
    /// real scanner's points spread over the frame are on average.
    fn mid(&self, frame_start_ns: i64) -> i64 {
        frame_start_ns + self.period_ns / 2
    }

    /// True time of mobile frame `i`.
    pub fn true_time(&self, i: u64) -> i64 {
        self.stamp(i) - self.clock_offset_ns
    }

    fn world(&self, t_s: f64, with_probe: bool) -> Vec<Patch> {
        let mut s = self.static_scene.clone();
        for m in &self.movers {
            s.extend(m.patches(t_s));
        }
        if with_probe {
            s.extend(self.probe.patches(t_s));
        }
        s
    }

    /// The static scene sampled densely, as a base map.
    pub fn base_map_points(&self, seed: u64) -> Vec<Point> {
        synthetic::sample(
            &self.static_scene,
            2.0 * self.fixed_density,
            self.noise_m,
            &mut Rng::new(seed),
        )
    }

    fn batch(&self, sensor: SensorId, seq: u64, stamp: i64, points: &[Point]) -> PointBatch {
        let mut b = PointBatch::new(
            sensor,
            seq,
            Stamp::new(Timestamp::from_ns(stamp), 1_000, ClockSource::Host),
            self.period_ns,
        );
        for p in points {
            b.x.push(p[0]);
            b.y.push(p[1]);
            b.z.push(p[2]);
        }
        let n = points.len();
        b.reflectivity = vec![0; n];
        b.tag = vec![0; n];
        b.echo = vec![0; n];
        b.line = vec![0; n];
        b.t_rel_ns = vec![(self.period_ns / 2) as u32; n];
        b
    }

    /// Fixed frame `i`: the world at its mid-frame, in the fixed scanner's frame.
    pub fn fixed_batch(&self, i: u64) -> PointBatch {
        let t = self.stamp(i);
        let pts = synthetic::sample(
            &self.world(self.t_s(self.mid(t)), true),
            self.fixed_density,
            self.noise_m,
            &mut Rng::new(1000 + i),
        );
        let inv = self.map_t_fixed.inverse();
        let local: Vec<Point> = pts.iter().map(|p| apply(&inv, p)).collect();
        self.batch(self.fixed_id, i, t, &local)
    }

    /// Mobile frame `i`: the world (without the probe itself) at its true mid-frame, in the
    /// vehicle frame, stamped with the mobile clock.
    pub fn mobile_batch(&self, i: u64) -> PointBatch {
        let t = self.mid(self.true_time(i));
        let pts = synthetic::sample(
            &self.world(self.t_s(t), false),
            self.mobile_density,
            self.noise_m,
            &mut Rng::new(5000 + i),
        );
        let inv = self.vehicle_pose(t).inverse();
        let local: Vec<Point> = pts.iter().map(|p| apply(&inv, p)).collect();
        self.batch(self.probe_id, i, self.stamp(i), &local)
    }

    /// GNSS fixes (10 Hz, vehicle reference, `hint_error_m` added east) and attitudes
    /// (50 Hz) of the probe at true times from `t0_ns` to `t1_ns`.
    pub fn nav_records(
        &self,
        site: &Site,
        t0_ns: i64,
        t1_ns: i64,
        hint_error_m: f64,
    ) -> Vec<NavRecord> {
        let mut out = Vec::new();
        let gnss: Arc<str> = Arc::from("gnss");
        let ahrs: Arc<str> = Arc::from("ahrs");
        let mut t = t0_ns - t0_ns.rem_euclid(20_000_000);
        while t <= t1_ns {
            let pose = self.vehicle_pose(t);
            let stamp = Stamp::new(Timestamp::from_ns(t), 1_000, ClockSource::Gnss);
            let q = pose.rotation;
            let (r, p, y) = q.euler_angles();
            out.push(NavRecord {
                device: ahrs.clone(),
                stamp,
                data: NavData::Attitude(Attitude {
                    q_enu_vehicle: [q.w, q.i, q.j, q.k],
                    rpy_deg: [r.to_degrees(), p.to_degrees(), y.to_degrees()],
                }),
            });
            if t.rem_euclid(100_000_000) == 0 {
                let at = pose * Point3::origin();
                let local = at.coords + Vector3::new(hint_error_m, 0.0, 0.0);
                if let Ok(g) = site.geodetic(&local) {
                    out.push(NavRecord {
                        device: gnss.clone(),
                        stamp,
                        data: NavData::GnssFix(GnssFix {
                            lat_deg: g.lat_deg,
                            lon_deg: g.lon_deg,
                            height_m: g.h_m,
                            h_msl_m: None,
                            fix_type: 3,
                            usable: true,
                            rtk: RtkSolution::Fixed,
                            h_acc_m: 0.02,
                            v_acc_m: 0.03,
                            num_sv: 20,
                            itow_ms: 0,
                            lever_arm: LeverArmStatus::Applied,
                            antenna: None,
                        }),
                    });
                }
            }
            t += 20_000_000;
        }
        out
    }
}

fn apply(t: &Isometry3<f64>, p: &Point) -> Point {
    let q = t * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
    [q.x as f32, q.y as f32, q.z as f32]
}
