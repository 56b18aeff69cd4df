//! The position guarantee: G-ICP of the cleaned, levelled mobile cloud against the base map
//! from the initial alignment. Gives the probe LiDAR's pose in the map frame, the covariance
//! of its position (propagated from the registration's), and the verdict with its reason.

use nalgebra::{Isometry3, Matrix3, Matrix3x6, Point3, UnitQuaternion};
use twinfuse_spatial::gicp::{Direction, PositionReason};
use twinfuse_spatial::{BaseMap, GicpCloud, GroundGrid, Point, PositionVerdict, Registration};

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
    /// One-sigma (rad) of the rotation about the levelled vehicle's x, y and z axes, with
    /// `gicp.rotation_sigma_floor_deg` added as the position's sigma gets its floor.
    pub rotation_sigma_rad: Option<[f64; 3]>,
    /// Directions (levelled vehicle frame) taken from the fixed scanner's view of the body
    /// and held while the mobile cloud fixed the rest.
    pub held_from_fixed_view: Vec<String>,
    /// Where a held height came from: the body's `roof`, or the `floor` it stands on.
    pub height_from: Option<&'static str>,
    /// A roll or pitch weaker than the degeneracy check asks that was judged with the
    /// height held (`accept_weak_tilt`), and its relative eigenvalue.
    pub weak_tilt: Option<(Direction, f64)>,
}

#[derive(Debug, thiserror::Error)]
pub enum RegisterError {
    #[error("mobile cloud unusable for G-ICP: {0}")]
    Source(#[from] twinfuse_spatial::gicp::GicpError),
    #[error(
        "only {points} mobile points inside the fixed scanner's view to register \
         (gicp.min_source_points = {required})"
    )]
    TooFewPoints { points: usize, required: usize },
}

/// Registers `cleaned` (levelled vehicle frame) onto the base map. When the scene leaves a
/// direction open that the fixed scanner measures on the body itself, the registration is
/// run again with that direction held at the fixed scanner's value: across the track from
/// the body's side (walls along the track leave the probe free to slide), the height from
/// its roof (little floor in the probe's view), or else from the floor under the body, which
/// the base map surveyed and the wheels stand on. The levelled frame's y axis is the
/// vehicle's across-track axis and its z axis is up, so both are axes of the perturbation.
/// A weak roll or pitch also has the height held, and is then judged by
/// `accept_weak_tilt`. The other directions must be constrained by the scene.
pub fn register(
    cleaned: &[Point],
    level: &UnitQuaternion<f64>,
    initial: &InitialAlignment,
    map: &ReadyMap,
    s: &StageSettings,
) -> Result<Registered, RegisterError> {
    let source = GicpCloud::new(cleaned, &s.source_prep)?;
    if source.points().len() < s.min_source_points {
        return Err(RegisterError::TooFewPoints {
            points: source.points().len(),
            required: s.min_source_points,
        });
    }
    let mut start = initial.map_t_levelled;
    let mut reg = s.gicp.register(&map.target, &source, &start);
    let mut held: Vec<Direction> = Vec::new();
    // Where a held height came from, and its sigma.
    let mut height: Option<(&'static str, f64)> = None;
    // At most one re-run per measurable direction.
    for _ in 0..2 {
        let PositionVerdict::NotGuaranteed(PositionReason::Degenerate { direction, .. }) =
            reg.verdict
        else {
            break;
        };
        // A weak tilt about the inliers' centroid, metres away, drags the LiDAR up or down;
        // with the height held from the fixed view it is judged below.
        let hold = match direction {
            Direction::TranslationY if s.body_across_sigma_m > 0.0 => direction,
            Direction::TranslationZ => direction,
            Direction::RotationX | Direction::RotationY if weak_tilt_judged(s) => {
                Direction::TranslationZ
            }
            _ => break,
        };
        if held.contains(&hold) {
            break;
        }
        if hold == Direction::TranslationZ {
            let roof = initial
                .vehicle_z_from_roof
                .filter(|_| s.body_top_sigma_m > 0.0)
                .map(|z| (z, "roof", s.body_top_sigma_m));
            let floor = || {
                let at = start.translation.vector;
                let ground = map
                    .ground
                    .as_ref()
                    .filter(|_| s.ground_contact_sigma_m > 0.0)?;
                let z = floor_height(&map.map, ground, [at.x, at.y])?;
                Some((z - s.vehicle_bottom_m, "floor", s.ground_contact_sigma_m))
            };
            let Some((z, from, sigma)) = roof.or_else(floor) else {
                break;
            };
            start.translation.vector.z = z;
            height = Some((from, sigma));
        }
        held.push(hold);
        reg = s.gicp.register_holding(&map.target, &source, &start, &held);
    }
    // With the guard at or above the check's threshold no degenerate tilt passes it.
    let weak_tilt = accept_weak_tilt(
        &mut reg,
        &held,
        s.weak_tilt_min_relative_eigenvalue,
        s.gicp.min_relative_eigenvalue,
    );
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
            .copy_from(&(-r * p.coords.cross_matrix()));
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&r);
        let mut cov = j * c * j.transpose();
        // A held axis has no variance of its own in the registration's covariance.
        for d in &held {
            let (axis, sigma) = match d {
                Direction::TranslationY => (nalgebra::Vector3::y(), s.body_across_sigma_m),
                _ => (
                    nalgebra::Vector3::z(),
                    height.map_or(0.0, |(_, sigma)| sigma),
                ),
            };
            let a = map_t_levelled.rotation * axis;
            cov += a * a.transpose() * sigma.powi(2);
        }
        cov + Matrix3::identity() * s.position_sigma_floor_m.powi(2)
    });
    let floor = s.rotation_sigma_floor_deg.to_radians().powi(2);
    let rotation_sigma_rad = reg
        .covariance
        .map(|c| [0, 1, 2].map(|i| (c[(i, i)].max(0.0) + floor).sqrt()));
    Ok(Registered {
        weak_tilt,
        held_from_fixed_view: held.iter().map(|d| format!("{d:?}")).collect(),
        height_from: height.map(|(from, _)| from),
        reg,
        map_t_lidar,
        map_t_levelled,
        position_cov,
        rotation_sigma_rad,
    })
}

fn weak_tilt_judged(s: &StageSettings) -> bool {
    s.weak_tilt_min_relative_eigenvalue < s.gicp.min_relative_eigenvalue
}

/// Turns a registration refused only for a weak roll or pitch into a guarantee when the
/// height is held from the fixed view. Why that is sound: the check refuses a weak direction
/// because the solver may move along it freely, and a tilt about the inliers' centroid,
/// metres away, moves the LiDAR by that many metres times the tilt. Once the height of the
/// vehicle reference comes from the fixed view, a tilt moves the LiDAR only by its mounting
/// height times the tilt, which the covariance propagates into the stated sigma (and the
/// sigma test bounds). The tilt must still be constrained at all (at least `guard`), the
/// registration must have converged, and the other directions must pass the check
/// (`required`) as if the tilt were known.
fn accept_weak_tilt(
    reg: &mut Registration,
    held: &[Direction],
    guard: f64,
    required: f64,
) -> Option<(Direction, f64)> {
    let PositionVerdict::NotGuaranteed(PositionReason::Degenerate {
        direction: direction @ (Direction::RotationX | Direction::RotationY),
        relative_eigenvalue,
        ..
    }) = reg.verdict
    else {
        return None;
    };
    let tilts = [Direction::RotationX, Direction::RotationY];
    let rest = reg.degeneracy_given(held, &tilts);
    let accepted = held.contains(&Direction::TranslationZ)
        && relative_eigenvalue >= guard
        && reg.converged
        && rest.relative_eigenvalues[0] >= required;
    if !accepted {
        return None;
    }
    reg.verdict = PositionVerdict::Guaranteed;
    Some((direction, relative_eigenvalue))
}

/// Base-map points within this horizontal distance of the vehicle reference (about a body
/// length: far from the fixed scanner the map's floor is sparse) are floor under the body
/// when they lie less than [`FLOOR_BAND_M`] above the ground grid's height.
const FLOOR_RADIUS_M: f32 = 2.0;
const FLOOR_BAND_M: f32 = 0.15;
/// Fewer floor points than this say too little about the floor's height. Why so few: the
/// median of 10 points with the Livox's 2 cm range noise is good to about 1 cm, well inside
/// `ground_contact_sigma_m`, and 20 m from the fixed scanner 10-16 floor points lie within
/// 1.5 m of the body.
const FLOOR_MIN_POINTS: usize = 10;

/// Height of the floor around `xy`: the median height of the base map's floor points
/// there. Why the median of the points and not the ground grid's cell: the grid keeps the
/// lowest point of a 1 m cell, centimetres of range noise below the floor. `None` where the
/// map has too little floor.
pub fn floor_height(map: &BaseMap, ground: &GroundGrid, xy: [f64; 2]) -> Option<f64> {
    let (x, y) = (xy[0] as f32, xy[1] as f32);
    let lowest = ground.height_at(x, y)?;
    let cloud = map.cloud();
    let mut near = Vec::new();
    cloud.within_into(&[x, y, lowest], FLOOR_RADIUS_M, &mut near);
    let points = cloud.points();
    let mut heights: Vec<f32> = near
        .iter()
        .filter_map(|&i| points.get(i as usize))
        .filter(|p| p[2] - lowest < FLOOR_BAND_M)
        .filter(|p| (p[0] - x).hypot(p[1] - y) <= FLOOR_RADIUS_M)
        .map(|p| p[2])
        .collect();
    if heights.len() < FLOOR_MIN_POINTS {
        return None;
    }
    let mid = heights.len() / 2;
    let (_, median, _) = heights.select_nth_unstable_by(mid, f32::total_cmp);
    Some(f64::from(*median))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A floor at 0.4 m with +-2 cm of noise on a 10 cm lattice, one point 6 cm low (the
    /// grid's lowest), and a 0.5 m planter at (1, 0).
    fn site(spacing: f32) -> (BaseMap, GroundGrid) {
        let mut points = Vec::new();
        let n = (6.0 / spacing) as i32;
        for i in -n..=n {
            for j in -n..=n {
                let (x, y) = (i as f32 * spacing, j as f32 * spacing);
                let noise = 0.02 * ((i * 7 + j * 13).rem_euclid(5) as f32 - 2.0) / 2.0;
                points.push([x, y, 0.4 + noise]);
            }
        }
        points.push([0.05, 0.05, 0.34]);
        for k in 0..50 {
            points.push([1.0 + 0.01 * k as f32, 0.0, 0.5 + 0.01 * k as f32]);
        }
        let ground = GroundGrid::new(&points, 1.0, 5).unwrap();
        (BaseMap::from_points(points), ground)
    }

    #[test]
    fn the_floor_is_the_median_of_the_floor_points_not_the_lowest_or_the_objects() {
        let (map, ground) = site(0.1);
        let z = floor_height(&map, &ground, [0.0, 0.0]).unwrap();
        assert!(ground.height_at(0.0, 0.0).is_some_and(|g| g < 0.35));
        assert!((z - 0.4).abs() < 0.005, "{z}");
        // Beyond the map's ground grid there is no floor to stand on.
        assert_eq!(floor_height(&map, &ground, [40.0, 0.0]), None);
    }

    /// A registration whose normalised information is `diag` (about the origin, unit
    /// levers), judged as G-ICP judges it at 0.02 with `held` held.
    fn registration(diag: [f64; 6], held: &[Direction], converged: bool) -> Registration {
        use twinfuse_spatial::degeneracy::analyse_holding;
        let h = nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::from(diag));
        let mut axes = [false; 6];
        for d in held {
            axes[d.axis()] = true;
        }
        let degeneracy = analyse_holding(&h, &nalgebra::Vector3::zeros(), [1.0; 3], &axes);
        let rel = degeneracy.relative_eigenvalues[0];
        let verdict = if rel < 0.02 {
            PositionVerdict::NotGuaranteed(PositionReason::Degenerate {
                direction: degeneracy.weakest,
                relative_eigenvalue: rel,
                required: 0.02,
            })
        } else {
            PositionVerdict::Guaranteed
        };
        Registration {
            t_target_source: Isometry3::identity(),
            information: h,
            covariance: h.try_inverse(),
            inliers: 1000,
            source_points: 1000,
            inlier_ratio: 1.0,
            iterations: 4,
            converged,
            error: 1.0,
            degeneracy,
            verdict,
            information_free: h,
            centroid: nalgebra::Vector3::zeros(),
        }
    }

    #[test]
    fn a_weak_tilt_is_judged_only_with_the_height_held_and_the_rest_constrained() {
        let z = [Direction::TranslationZ];
        let accept = |diag, held: &[Direction], converged| {
            let mut reg = registration(diag, held, converged);
            let before = reg.verdict;
            let got = accept_weak_tilt(&mut reg, held, 0.002, 0.02);
            let expected = if got.is_some() {
                PositionVerdict::Guaranteed
            } else {
                before
            };
            assert_eq!(reg.verdict, expected);
            got
        };
        // Roll at 0.005 of the strongest direction, the rest well constrained.
        let roll = [0.005, 1.0, 1.0, 1.0, 1.0, 1.0];
        let got = accept(roll, &z, true).unwrap();
        assert_eq!(got.0, Direction::RotationX);
        assert!((got.1 - 0.005).abs() < 1e-12, "{got:?}");
        let pitch = [1.0, 0.01, 1.0, 1.0, 1.0, 1.0];
        assert_eq!(accept(pitch, &z, true).unwrap().0, Direction::RotationY);
        // Without the height from the fixed view, the tilt drags the LiDAR: refused.
        assert_eq!(accept(roll, &[], true), None);
        // Not constrained at all (below the guard), or not converged: refused.
        assert_eq!(accept([0.001, 1.0, 1.0, 1.0, 1.0, 1.0], &z, true), None);
        assert_eq!(accept(roll, &z, false), None);
        // A weak tilt does not excuse a weak translation beside it.
        assert_eq!(accept([0.005, 1.0, 1.0, 1.0, 0.01, 1.0], &z, true), None);
        // Yaw is not a tilt: it moves the body along the track.
        assert_eq!(accept([1.0, 1.0, 0.005, 1.0, 1.0, 1.0], &z, true), None);
        // A guaranteed registration is left as it is.
        assert_eq!(accept([1.0; 6], &z, true), None);
    }

    #[test]
    fn too_little_floor_gives_no_height() {
        // 2 m spacing: at most 9 lattice points within 2 m of the centre.
        let (map, ground) = site(2.0);
        assert_eq!(floor_height(&map, &ground, [0.0, 0.0]), None);
    }
}
