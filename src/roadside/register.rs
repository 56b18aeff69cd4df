//! The position guarantee: G-ICP of the cleaned, levelled mobile cloud against the base map
//! from the initial alignment. Gives the probe LiDAR's pose in the map frame, the covariance
//! of its position (propagated from the registration's), and the verdict with its reason.

use nalgebra::{Isometry3, Matrix3, Matrix3x6, Point3, UnitQuaternion};
use twinfuse_spatial::gicp::{Direction, PositionReason};
use twinfuse_spatial::{GicpCloud, Point, PositionVerdict, Registration};

use super::identify::InitialAlignment;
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
    /// Directions (levelled vehicle frame) taken from the fixed scanner's view of the body
    /// and held while the mobile cloud fixed the rest.
    pub held_from_fixed_view: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum RegisterError {
    #[error("mobile cloud unusable for G-ICP: {0}")]
    Source(#[from] twinfuse_spatial::gicp::GicpError),
}

/// Registers `cleaned` (levelled vehicle frame) onto the base map. When the scene leaves a
/// direction open that the fixed scanner measures on the body itself, the registration is
/// run again with that direction held at the fixed scanner's value: across the track from
/// the body's side (walls along the track leave the probe free to slide), the height from
/// its roof (little floor in the probe's view). The levelled frame's y axis is the
/// vehicle's across-track axis and its z axis is up, so both are axes of the perturbation.
/// The other directions must be constrained by the scene.
pub fn register(
    cleaned: &[Point],
    level: &UnitQuaternion<f64>,
    initial: &InitialAlignment,
    map: &ReadyMap,
    s: &StageSettings,
) -> Result<Registered, RegisterError> {
    let source = GicpCloud::new(cleaned, &s.source_prep)?;
    let mut start = initial.map_t_levelled;
    let mut reg = s.gicp.register(&map.target, &source, &start);
    let mut held: Vec<Direction> = Vec::new();
    // At most one re-run per measurable direction.
    for _ in 0..2 {
        let PositionVerdict::NotGuaranteed(PositionReason::Degenerate { direction, .. }) =
            reg.verdict
        else {
            break;
        };
        match direction {
            Direction::TranslationY if s.body_across_sigma_m > 0.0 => {}
            Direction::TranslationZ if s.body_top_sigma_m > 0.0 => {
                let Some(z) = initial.vehicle_z_from_roof else {
                    break;
                };
                start.translation.vector.z = z;
            }
            _ => break,
        }
        if held.contains(&direction) {
            break;
        }
        held.push(direction);
        reg = s.gicp.register_holding(&map.target, &source, &start, &held);
    }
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
        let mut cov = j * c * j.transpose();
        // A held axis has no variance of its own in the registration's covariance.
        for d in &held {
            let (axis, sigma) = match d {
                Direction::TranslationY => (nalgebra::Vector3::y(), s.body_across_sigma_m),
                _ => (nalgebra::Vector3::z(), s.body_top_sigma_m),
            };
            let a = map_t_levelled.rotation * axis;
            cov += a * a.transpose() * sigma.powi(2);
        }
        cov
    });
    Ok(Registered {
        held_from_fixed_view: held.iter().map(|d| format!("{d:?}")).collect(),
        reg,
        map_t_lidar,
        map_t_levelled,
        position_cov,
    })
}

fn skew(w: &nalgebra::Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}
