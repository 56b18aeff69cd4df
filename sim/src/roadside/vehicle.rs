//! The probe vehicle: a box body driving a stadium-shaped loop around the garden's centre
//! island at walking-plus speed, and where its HORIZON, GNSS antenna and AHRS sit on it.
//! Motion is the simulator's exact constant-curvature [`Trajectory`].

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::scene::{MovingBox, Path, Waypoint};
use crate::trajectory::{Segment, Trajectory};

/// Outer size of the body (length, width, height), metres; the vehicle frame's origin is
/// the centre of its footprint on the floor.
pub const VEHICLE_SIZE_M: [f64; 3] = [2.0, 1.2, 1.6];
pub const SPEED_MPS: f64 = 1.5;
/// Straight length and turn radius of the loop (centred on the world origin).
const STRAIGHT_M: f64 = 10.0;
const TURN_RADIUS_M: f64 = 4.0;
/// The HORIZON sits on the roof's front edge, 5 cm above it, looking forward: from there
/// no ray of its 25.1 deg vertical field can reach its own roof or sides.
pub const LIDAR_IN_VEHICLE_M: [f64; 3] = [0.9, 0.0, 1.65];
/// The ZED-F9P antenna 29 cm behind the LiDAR on the roof line.
pub const ANTENNA_IN_VEHICLE_M: [f64; 3] = [0.61, 0.0, 1.65];
/// The MTi-G-710 inside the body, axes aligned with the vehicle's.
pub const AHRS_IN_VEHICLE_M: [f64; 3] = [0.0, 0.0, 0.8];
/// Waypoint spacing of the body's path in the scene: 3 cm chords on the 4 m turns keep
/// the box within a few millimetres of the exact pose.
const BODY_STEP_S: f64 = 0.02;

#[derive(Clone, Debug)]
pub struct Probe {
    pub trajectory: Trajectory,
    pub lidar_to_vehicle: Isometry3<f64>,
    pub ahrs_to_vehicle: Isometry3<f64>,
    pub antenna_in_vehicle: Vector3<f64>,
}

impl Probe {
    /// The loop, repeated long enough for `seconds` of driving.
    pub fn new(seconds: f64) -> Self {
        let straight = Segment {
            duration_s: STRAIGHT_M / SPEED_MPS,
            curvature_per_m: 0.0,
        };
        let turn = Segment {
            duration_s: std::f64::consts::PI * TURN_RADIUS_M / SPEED_MPS,
            curvature_per_m: 1.0 / TURN_RADIUS_M,
        };
        let lap_s = 2.0 * (straight.duration_s + turn.duration_s);
        let laps = ((seconds.max(0.0) + 1.0) / lap_s).ceil() as usize;
        let segments = (0..laps)
            .flat_map(|_| [straight, turn, straight, turn])
            .collect();
        Self {
            trajectory: Trajectory {
                start_x: -STRAIGHT_M / 2.0,
                start_y: -TURN_RADIUS_M,
                start_yaw_rad: 0.0,
                z_m: 0.0,
                speed_mps: SPEED_MPS,
                segments,
            },
            lidar_to_vehicle: Isometry3::from_parts(
                Translation3::from(Vector3::from(LIDAR_IN_VEHICLE_M)),
                UnitQuaternion::identity(),
            ),
            ahrs_to_vehicle: Isometry3::from_parts(
                Translation3::from(Vector3::from(AHRS_IN_VEHICLE_M)),
                UnitQuaternion::identity(),
            ),
            antenna_in_vehicle: Vector3::from(ANTENNA_IN_VEHICLE_M),
        }
    }

    /// world_T_vehicle at true time `t_s` (seconds since the start).
    pub fn vehicle_pose(&self, t_s: f64) -> Isometry3<f64> {
        self.trajectory.pose(t_s).isometry()
    }

    pub fn lidar_pose(&self, t_s: f64) -> Isometry3<f64> {
        self.vehicle_pose(t_s) * self.lidar_to_vehicle
    }

    pub fn antenna_world(&self, t_s: f64) -> Vector3<f64> {
        (self.vehicle_pose(t_s) * Point3::from(self.antenna_in_vehicle)).coords
    }

    pub fn speed_mps(&self) -> f64 {
        self.trajectory.speed_mps
    }

    /// World velocity of a point fixed at `arm` in the vehicle frame.
    pub fn velocity(&self, t_s: f64, arm: &Vector3<f64>) -> Vector3<f64> {
        let p = self.trajectory.pose(t_s);
        let (s, c) = p.yaw_rad.sin_cos();
        let w = self.yaw_rate(t_s);
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p.yaw_rad) * arm;
        Vector3::new(c, s, 0.0) * self.trajectory.speed_mps + Vector3::new(-w * r.y, w * r.x, 0.0)
    }

    /// Yaw rate, rad/s: speed x curvature, by a central difference of the exact yaw so
    /// segment joins get the mean of both sides.
    pub fn yaw_rate(&self, t_s: f64) -> f64 {
        let h = 1e-3;
        (self.trajectory.pose(t_s + h).yaw_rad - self.trajectory.pose(t_s - h).yaw_rad) / (2.0 * h)
    }

    /// World acceleration of a point fixed at `arm` in the vehicle frame.
    pub fn acceleration(&self, t_s: f64, arm: &Vector3<f64>) -> Vector3<f64> {
        let h = 1e-3;
        (self.velocity(t_s + h, arm) - self.velocity(t_s - h, arm)) / (2.0 * h)
    }

    /// The body as a moving box of the scene, over `[-1 s, seconds + 1 s]`.
    pub fn body(&self, seconds: f64) -> Option<MovingBox> {
        let n = ((seconds.max(0.0) + 2.0) / BODY_STEP_S).ceil() as usize;
        let waypoints = (0..=n)
            .map(|i| {
                let t_s = -1.0 + i as f64 * BODY_STEP_S;
                let p = self.trajectory.pose(t_s);
                Waypoint {
                    t_s,
                    x: p.x,
                    y: p.y,
                }
            })
            .collect();
        let [l, w, h] = VEHICLE_SIZE_M;
        Some(MovingBox {
            path: Path::new(waypoints, self.trajectory.start_yaw_rad)?,
            half: [l / 2.0, w / 2.0],
            z: [0.0, h],
        })
    }
}
