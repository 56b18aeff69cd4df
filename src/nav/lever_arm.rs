//! The GNSS antenna lever arm: a fix locates the antenna, fusion wants the vehicle
//! reference point. The vehicle-frame arm is rotated into ENU with the vehicle attitude
//! and subtracted; without an attitude recent enough the fix says so instead.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::geo::{Geodetic, LocalEnu};
use crate::time::Timestamp;

use super::{Attitude, GnssFix};

/// What happened to a fix's lever arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LeverArmStatus {
    /// The position is the vehicle reference point.
    Applied,
    /// A lever arm is configured but no attitude within the allowed age existed: the
    /// position is still the antenna's.
    NoAttitude,
    /// The position is invalid (out of range), so it was left as it is.
    InvalidPosition,
    /// No lever arm in the config: the position is the antenna's.
    NotConfigured,
}

/// The antenna position in the vehicle frame and how old an attitude may be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeverArm {
    /// Antenna phase centre in the vehicle frame, metres.
    pub vehicle_arm_m: Vector3<f64>,
    /// Largest |fix time - attitude time| for the attitude to be used.
    pub max_age_ns: i64,
}

impl LeverArm {
    /// Moves `fix` (taken at `t`) from the antenna to the vehicle reference using the
    /// newest attitude, if it is within `max_age_ns` of the fix.
    pub fn apply(&self, fix: &mut GnssFix, t: Timestamp, attitude: Option<(Timestamp, &Attitude)>) {
        let recent = attitude.filter(|(ta, _)| t.diff_ns(*ta).abs() <= self.max_age_ns);
        let Some((_, att)) = recent else {
            fix.lever_arm = LeverArmStatus::NoAttitude;
            return;
        };
        let antenna = Geodetic::new(fix.lat_deg, fix.lon_deg, fix.height_m);
        let Ok(enu) = LocalEnu::new(antenna) else {
            fix.lever_arm = LeverArmStatus::InvalidPosition;
            return;
        };
        let offset = enu_offset(att, &self.vehicle_arm_m);
        let Ok(reference) = enu.inverse(-offset) else {
            fix.lever_arm = LeverArmStatus::InvalidPosition;
            return;
        };
        fix.antenna = Some([fix.lat_deg, fix.lon_deg, fix.height_m]);
        fix.lat_deg = reference.lat_deg;
        fix.lon_deg = reference.lon_deg;
        fix.height_m = reference.h_m;
        fix.lever_arm = LeverArmStatus::Applied;
    }
}

/// The antenna minus the reference point in ENU metres: `R_enu_vehicle * arm`.
pub fn enu_offset(att: &Attitude, arm: &Vector3<f64>) -> Vector3<f64> {
    let [w, x, y, z] = att.q_enu_vehicle;
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)) * arm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::RtkSolution;

    fn fix() -> GnssFix {
        GnssFix {
            lat_deg: 35.0,
            lon_deg: 139.0,
            height_m: 50.0,
            h_msl_m: Some(10.0),
            fix_type: 3,
            usable: true,
            rtk: RtkSolution::Fixed,
            h_acc_m: 0.01,
            v_acc_m: 0.02,
            num_sv: 20,
            itow_ms: 0,
            lever_arm: LeverArmStatus::NotConfigured,
            antenna: None,
        }
    }

    fn attitude_yaw(yaw_deg: f64) -> Attitude {
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_deg.to_radians());
        Attitude {
            q_enu_vehicle: [q.w, q.i, q.j, q.k],
            rpy_deg: [0.0, 0.0, yaw_deg],
        }
    }

    /// A vehicle heading north (yaw 90 deg in ENU) with the antenna 1 m ahead and 0.29 m
    /// up: the reference point is 1 m south of and 0.29 m below the antenna.
    #[test]
    fn known_attitude_known_answer() {
        let arm = LeverArm {
            vehicle_arm_m: Vector3::new(1.0, 0.0, 0.29),
            max_age_ns: 50_000_000,
        };
        let mut f = fix();
        let att = attitude_yaw(90.0);
        let t = Timestamp::from_ns(1_000_000_000);
        arm.apply(&mut f, t, Some((Timestamp::from_ns(990_000_000), &att)));
        assert_eq!(f.lever_arm, LeverArmStatus::Applied);
        assert_eq!(f.antenna, Some([35.0, 139.0, 50.0]));
        let back = LocalEnu::new(Geodetic::new(35.0, 139.0, 50.0))
            .unwrap()
            .forward(Geodetic::new(f.lat_deg, f.lon_deg, f.height_m))
            .unwrap();
        assert!(
            (back - Vector3::new(0.0, -1.0, -0.29)).norm() < 1e-6,
            "{back}"
        );
        // One metre of latitude at 35 deg is about 1/110 950 deg.
        assert!((35.0 - f.lat_deg - 1.0 / 110_950.0).abs() < 1e-7);
        assert!((f.height_m - 49.71).abs() < 1e-6);
    }

    #[test]
    fn rolled_vehicle_moves_the_arm_sideways() {
        // Antenna 1 m up on a vehicle heading east and rolled 90 deg about its x axis.
        let arm = LeverArm {
            vehicle_arm_m: Vector3::new(0.0, 0.0, 1.0),
            max_age_ns: 0,
        };
        let q = UnitQuaternion::from_euler_angles(90f64.to_radians(), 0.0, 0.0);
        let att = Attitude {
            q_enu_vehicle: [q.w, q.i, q.j, q.k],
            rpy_deg: [90.0, 0.0, 0.0],
        };
        // Rx(90) takes +z to -y: the antenna is 1 m south of the reference.
        let d = enu_offset(&att, &arm.vehicle_arm_m);
        assert!((d - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        let mut f = fix();
        let t = Timestamp::from_ns(5);
        arm.apply(&mut f, t, Some((t, &att)));
        assert!(f.lat_deg > 35.0, "reference is north of the antenna");
    }

    #[test]
    fn stale_or_missing_attitude_is_flagged_not_applied() {
        let arm = LeverArm {
            vehicle_arm_m: Vector3::new(1.0, 0.0, 0.0),
            max_age_ns: 50_000_000,
        };
        let att = attitude_yaw(0.0);
        let mut f = fix();
        arm.apply(
            &mut f,
            Timestamp::from_ns(1_000_000_000),
            Some((Timestamp::from_ns(900_000_000), &att)),
        );
        assert_eq!(f.lever_arm, LeverArmStatus::NoAttitude);
        assert_eq!((f.lat_deg, f.lon_deg, f.antenna), (35.0, 139.0, None));
        let mut f = fix();
        arm.apply(&mut f, Timestamp::from_ns(0), None);
        assert_eq!(f.lever_arm, LeverArmStatus::NoAttitude);
    }
}
