//! A sensor's mounting on the vehicle (vehicle_T_sensor) as written in config:
//! translation in metres and roll/pitch/yaw in degrees (rotations about x, y, z).

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::Deserialize;

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Extrinsic {
    /// Sensor origin in the vehicle frame, metres.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw in degrees (applied as R = Rz(yaw) Ry(pitch) Rx(roll)).
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

impl Extrinsic {
    pub fn vehicle_t_sensor(&self) -> Isometry3<f64> {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        Isometry3::from_parts(
            Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            UnitQuaternion::from_euler_angles(r, p, y),
        )
    }

    pub fn is_finite(&self) -> bool {
        self.xyz
            .iter()
            .chain(self.rpy_deg.iter())
            .all(|v| v.is_finite())
    }
}
