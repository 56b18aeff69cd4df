//! The position guarantee: G-ICP of the cleaned, levelled mobile cloud against the base map
//! from the initial alignment. Gives the probe LiDAR's pose in the map frame, the covariance
//! of its position (propagated from the registration's), and the verdict with its reason.

use nalgebra::{Isometry3, Matrix3, Matrix3x6, Point3, UnitQuaternion};
use twinfuse_spatial::{GicpCloud, Point, Registration};

use super::preprocess::ReadyMap;
use super::settings::StageSettings;

/// A registration and the probe LiDAR pose it gives.
pub struct Registered {
    pub reg: Registration,
    /// map <- probe LiDAR (site-local).
    pub map_t_lidar: Isometry3<f64>,
    /// map <- levelled vehicle.
    pub map_t_levelled: Isometry3<f64>,
    /// Covariance (m^2, map axes) of the LiDAR origin's position.
    pub position_cov: Option<Matrix3<f64>>,
}

#[derive(Debug, thiserror::Error)]
pub enum RegisterError {
    #[error("mobile cloud unusable for G-ICP: {0}")]
    Source(#[from] twinfuse_spatial::gicp::GicpError),
}

/// Registers `cleaned` (levelled vehicle frame) onto the base map.
pub fn register(
    cleaned: &[Point],
    level: &UnitQuaternion<f64>,
    initial: &Isometry3<f64>,
    map: &ReadyMap,
    s: &StageSettings,
) -> Result<Registered, RegisterError> {
    let source = GicpCloud::new(cleaned, &s.source_prep)?;
    let reg = s.gicp.register(&map.target, &source, initial);
    let map_t_levelled = reg.t_target_source;
    let levelled_t_vehicle = Isometry3::from_parts(nalgebra::Translation3::identity(), *level);
    let map_t_lidar = map_t_levelled * levelled_t_vehicle * s.vehicle_t_lidar;
    // The LiDAR origin in the source frame moves by R (dt + dw x p) under the right
    // perturbation exp([dw; dt]): J = R [-[p]x, I].
    let p = (levelled_t_vehicle * s.vehicle_t_lidar) * Point3::origin();
    let position_cov = reg.covariance.map(|c| {
        let r = map_t_levelled.rotation.to_rotation_matrix().into_inner();
        let mut j = Matrix3x6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-r * skew(&p.coords)));
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&r);
        j * c * j.transpose()
    });
    Ok(Registered {
        reg,
        map_t_lidar,
        map_t_levelled,
        position_cov,
    })
}

fn skew(w: &nalgebra::Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}
