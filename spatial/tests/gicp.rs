//! G-ICP on the shared street pair (against its ground truth and small_gicp's figures) and
//! on synthetic scenes built here: a street that must be guaranteed, a plane and a corridor
//! that must not.

use nalgebra::{Isometry3, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion};
use twinfuse_spatial::gicp::Direction;
use twinfuse_spatial::synthetic::{self, Rng};
use twinfuse_spatial::{Gicp, GicpCloud, GicpPrep, Point, PositionReason, PositionVerdict, pcd};

/// small_gicp's settings of the reference run in the data README.
const PREP: GicpPrep = GicpPrep { voxel: 0.25, k: 20 };

fn error_cm_deg(est: &Isometry3<f64>, gt: &Isometry3<f64>) -> (f64, f64) {
    let d = gt.inverse() * est;
    (
        d.translation.vector.norm() * 100.0,
        d.rotation.angle().to_degrees(),
    )
}

fn gt_transform() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.6, 0.5, 0.1),
        UnitQuaternion::from_euler_angles(
            (-0.2f64).to_radians(),
            0.3f64.to_radians(),
            3.0f64.to_radians(),
        ),
    )
}

fn transformed(points: &[Point], t: &Isometry3<f64>) -> Vec<Point> {
    points
        .iter()
        .map(|p| {
            let q = t * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            [q.x as f32, q.y as f32, q.z as f32]
        })
        .collect()
}

#[test]
fn shared_street_pair_matches_ground_truth_at_least_as_well_as_small_gicp() {
    let Some(dir) = twinfuse_testdata::shared_data("registration/street_pair_a") else {
        return;
    };
    let target = pcd::read(&dir.join("target.pcd")).unwrap();
    let source = pcd::read(&dir.join("source.pcd")).unwrap();
    assert_eq!((target.len(), source.len()), (20_774, 14_563));
    let text = std::fs::read_to_string(dir.join("gt.txt")).unwrap();
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|w| w.parse().unwrap())
        .collect();
    let m = Matrix4::from_row_slice(&v);
    let rot = Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
    let gt = Isometry3::from_parts(
        Translation3::from(m.fixed_view::<3, 1>(0, 3).into_owned()),
        UnitQuaternion::from_rotation_matrix(&rot),
    );
    // The README's stated pose agrees with gt.txt.
    let (dt, dr) = error_cm_deg(&gt_transform(), &gt);
    assert!(dt < 1e-6 && dr < 1e-4, "{dt} {dr}");

    let t = GicpCloud::new(&target, &PREP).unwrap();
    let s = GicpCloud::new(&source, &PREP).unwrap();
    let reg = Gicp::default().register(&t, &s, &Isometry3::identity());
    let (et, er) = error_cm_deg(&reg.t_target_source, &gt);
    eprintln!(
        "street_pair_a: {} source points after downsampling, {} iterations, inliers {:.3}, \
         error {et:.4} cm {er:.5} deg, relative eigenvalues {:?}",
        s.points().len(),
        reg.iterations,
        reg.inlier_ratio,
        reg.degeneracy.relative_eigenvalues
    );
    assert!(reg.converged);
    assert_eq!(reg.verdict, PositionVerdict::Guaranteed);
    // small_gicp: 0.07 cm, 0.002 deg, given to one digit: 0.002 stands for [0.0015, 0.0025).
    // Tighter convergence (1e-5 m, 1e-6 rad) leaves this result unchanged to 1e-4 cm and
    // 1e-5 deg: it is the cost's minimum, not an early stop.
    assert!(et <= 0.07 && er < 0.0025, "{et} cm {er} deg");
    let cov = reg.covariance.unwrap();
    // The stated uncertainty covers the actual error (3 sigma per axis).
    let d = gt.inverse() * reg.t_target_source;
    for a in 0..3 {
        assert!(d.translation.vector[a].abs() <= 3.0 * cov[(3 + a, 3 + a)].sqrt() + 1e-4);
    }
}

fn synthetic_pair(scene: &[synthetic::Patch], gt: &Isometry3<f64>) -> (GicpCloud, GicpCloud) {
    let target = synthetic::sample(scene, 30.0, 0.02, &mut Rng::new(1));
    let in_target = synthetic::sample(scene, 20.0, 0.02, &mut Rng::new(2));
    let source = transformed(&in_target, &gt.inverse());
    (
        GicpCloud::new(&target, &PREP).unwrap(),
        GicpCloud::new(&source, &PREP).unwrap(),
    )
}

#[test]
fn synthetic_street_is_registered_and_guaranteed() {
    let gt = gt_transform();
    let (t, s) = synthetic_pair(&synthetic::street(), &gt);
    let reg = Gicp::default().register(&t, &s, &Isometry3::identity());
    let (et, er) = error_cm_deg(&reg.t_target_source, &gt);
    eprintln!(
        "synthetic street: error {et:.4} cm {er:.5} deg, {} it, {:?}",
        reg.iterations, reg.degeneracy
    );
    assert_eq!(reg.verdict, PositionVerdict::Guaranteed);
    assert!(et < 0.5 && er < 0.02, "{et} cm {er} deg");
    assert!(reg.inlier_ratio > 0.9);
}

/// Preparation and registration run on rayon's pool in fixed blocks: one thread and two
/// give the same bits (replays must not depend on the machine's core count).
#[test]
fn one_thread_and_two_give_the_same_bits() {
    let gt = gt_transform();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let (t, s) = synthetic_pair(&synthetic::street(), &gt);
            let reg = Gicp::default().register(&t, &s, &Isometry3::identity());
            let covs: Vec<u64> = s
                .covariances()
                .iter()
                .flat_map(|c| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
                .collect();
            let m = reg.t_target_source.to_homogeneous();
            let pose: Vec<u64> = m.iter().map(|v| v.to_bits()).collect();
            (covs, pose, reg.error.to_bits(), reg.inliers, reg.iterations)
        })
    };
    let (one, two) = (run(1), run(2));
    assert!(!one.0.is_empty());
    assert_eq!(one, two);
}

#[test]
fn a_corridor_is_degenerate_along_its_axis() {
    let gt = Isometry3::from_parts(
        Translation3::new(0.3, 0.1, 0.05),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.02),
    );
    let (t, s) = synthetic_pair(&synthetic::corridor(), &gt);
    let reg = Gicp::default().register(&t, &s, &Isometry3::identity());
    eprintln!("corridor: {:?} {:?}", reg.verdict, reg.degeneracy);
    match reg.verdict {
        PositionVerdict::NotGuaranteed(PositionReason::Degenerate { direction, .. }) => {
            assert_eq!(direction, Direction::TranslationX)
        }
        other => panic!("corridor verdict {other:?}"),
    }
}

#[test]
fn holding_the_open_axis_of_a_corridor_keeps_it_and_guarantees_the_rest() {
    // The truth moves 0.3 m along the corridor; the initial pose knows that (as the fixed
    // scanner's view of the probe would) and is off in the other five directions.
    let gt = Isometry3::from_parts(
        Translation3::new(0.3, 0.1, 0.05),
        UnitQuaternion::from_euler_angles(0.01, -0.01, 0.02),
    );
    let (t, s) = synthetic_pair(&synthetic::corridor(), &gt);
    let initial =
        Isometry3::from_parts(Translation3::new(0.3, 0.0, 0.0), UnitQuaternion::identity());
    let free = Gicp::default().register(&t, &s, &initial);
    assert!(matches!(
        free.verdict,
        PositionVerdict::NotGuaranteed(PositionReason::Degenerate {
            direction: Direction::TranslationX,
            ..
        })
    ));
    let held = Gicp::default().register_holding(&t, &s, &initial, &[Direction::TranslationX]);
    let (et, er) = error_cm_deg(&held.t_target_source, &gt);
    eprintln!("corridor held: {et:.3} cm {er:.4} deg {:?}", held.verdict);
    assert_eq!(held.verdict, PositionVerdict::Guaranteed);
    // Along the axis the source origin stayed where it started: the step there is zero.
    let moved = (held.t_target_source.translation.vector - initial.translation.vector).x;
    assert!(moved.abs() < 0.01, "{moved}");
    assert!(et < 1.5 && er < 0.05, "{et} cm {er} deg");
}

#[test]
fn a_single_plane_is_degenerate() {
    let gt = Isometry3::from_parts(
        Translation3::new(0.2, -0.3, 0.1),
        UnitQuaternion::from_euler_angles(0.01, 0.0, 0.03),
    );
    let (t, s) = synthetic_pair(&synthetic::plane(), &gt);
    let reg = Gicp::default().register(&t, &s, &Isometry3::identity());
    eprintln!("plane: {:?} {:?}", reg.verdict, reg.degeneracy);
    match reg.verdict {
        PositionVerdict::NotGuaranteed(PositionReason::Degenerate { direction, .. }) => assert!(
            matches!(
                direction,
                Direction::TranslationX | Direction::TranslationY | Direction::RotationZ
            ),
            "{direction:?}"
        ),
        other => panic!("plane verdict {other:?}"),
    }
    // All three in-plane motions are weak, not just the weakest.
    assert!(reg.degeneracy.relative_eigenvalues[2] < 0.01);
}

#[test]
fn no_overlap_is_too_few_inliers() {
    let gt = gt_transform();
    let (t, s) = synthetic_pair(&synthetic::street(), &gt);
    let far = Isometry3::translation(500.0, 0.0, 0.0);
    let reg = Gicp::default().register(&t, &s, &far);
    assert!(matches!(
        reg.verdict,
        PositionVerdict::NotGuaranteed(PositionReason::TooFewInliers { .. })
    ));
    assert_eq!(reg.inliers, 0);
}
