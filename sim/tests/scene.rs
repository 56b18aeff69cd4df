//! Ray-primitive intersections against hand-computed answers, and street-scene sanity.

use nalgebra::Vector3;
use twinfuse_sim::scene::{
    BoxShape, Cylinder, GROUND_ID, MovingBox, ObjectClass, Path, Ray, Scene, Waypoint,
};

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-12, "{a} != {b}");
}

#[test]
fn ground_plane_hit_at_known_range() {
    let s = Scene::new(33);
    // 2 m up, 45 deg down: hits z = 0 after 2*sqrt(2) m.
    let d = v(1.0, 0.0, -1.0).normalize();
    let h = s.cast(v(0.0, 0.0, 2.0), d, 0.0).unwrap();
    close(h.range_m, 2.0 * 2f64.sqrt());
    assert_eq!(h.object_id, GROUND_ID);
    assert_eq!(h.reflectivity, 33);
    assert!(
        s.cast(v(0.0, 0.0, 2.0), v(1.0, 0.0, 0.0), 0.0).is_none(),
        "horizontal ray sees sky"
    );
    assert!(s.cast(v(0.0, 0.0, 2.0), v(0.0, 0.0, 1.0), 0.0).is_none());
}

#[test]
fn axis_aligned_box_faces() {
    let b = BoxShape::aabb([4.0, 6.0], [-1.0, 1.0], [0.0, 3.0]);
    let r = Ray::new(v(0.0, 0.0, 1.0), v(1.0, 0.0, 0.0));
    close(b.intersect(&r, 0.0, f64::INFINITY).unwrap(), 4.0);
    // Limited t_max excludes it.
    assert!(b.intersect(&r, 0.0, 3.9).is_none());
    // From inside: exit face.
    let inside = Ray::new(v(5.0, 0.0, 1.0), v(1.0, 0.0, 0.0));
    close(b.intersect(&inside, 1e-9, f64::INFINITY).unwrap(), 1.0);
    // Over the top: misses; from above, the top face at z = 3.
    assert!(
        b.intersect(
            &Ray::new(v(0.0, 0.0, 3.5), v(1.0, 0.0, 0.0)),
            0.0,
            f64::INFINITY
        )
        .is_none()
    );
    close(
        b.intersect(
            &Ray::new(v(5.0, 0.0, 10.0), v(0.0, 0.0, -1.0)),
            0.0,
            f64::INFINITY,
        )
        .unwrap(),
        7.0,
    );
    // Diagonal into the corner region: enters through x = 4 at y = 0.5.
    let d = v(4.0, 0.5, 0.0).normalize();
    close(
        b.intersect(&Ray::new(v(0.0, 0.0, 1.0), d), 0.0, f64::INFINITY)
            .unwrap(),
        4.0f64.hypot(0.5),
    );
}

#[test]
fn yawed_box_hit_on_rotated_face() {
    // A 2 x 2 box centred at (10, 0) turned 45 deg: its corner points at the origin,
    // at distance 10 - sqrt(2).
    let b = BoxShape {
        center: [10.0, 0.0],
        half: [1.0, 1.0],
        yaw_rad: std::f64::consts::FRAC_PI_4,
        z: [0.0, 2.0],
    };
    let t = b
        .intersect(
            &Ray::new(v(0.0, 0.0, 1.0), v(1.0, 0.0, 0.0)),
            0.0,
            f64::INFINITY,
        )
        .unwrap();
    close(t, 10.0 - 2f64.sqrt());
    // Slightly off-axis the ray meets a 45-degree face: distance 10 - sqrt(2) + 0.1.
    let t = b
        .intersect(
            &Ray::new(v(0.0, 0.1, 1.0), v(1.0, 0.0, 0.0)),
            0.0,
            f64::INFINITY,
        )
        .unwrap();
    close(t, 10.0 - 2f64.sqrt() + 0.1);
    assert!(b.surface_distance(&v(t, 0.1, 1.0)) < 1e-12);
}

#[test]
fn cylinder_side_caps_and_miss() {
    let c = Cylinder {
        center: [5.0, 0.0],
        radius: 0.5,
        z: [0.0, 4.0],
    };
    close(
        c.intersect(
            &Ray::new(v(0.0, 0.0, 1.0), v(1.0, 0.0, 0.0)),
            0.0,
            f64::INFINITY,
        )
        .unwrap(),
        4.5,
    );
    // Offset 0.3: chord half-length 0.4.
    close(
        c.intersect(
            &Ray::new(v(0.0, 0.3, 1.0), v(1.0, 0.0, 0.0)),
            0.0,
            f64::INFINITY,
        )
        .unwrap(),
        4.6,
    );
    // Tangent-plus: miss.
    assert!(
        c.intersect(
            &Ray::new(v(0.0, 0.51, 1.0), v(1.0, 0.0, 0.0)),
            0.0,
            f64::INFINITY
        )
        .is_none()
    );
    // Straight down onto the top cap.
    close(
        c.intersect(
            &Ray::new(v(5.1, 0.0, 9.0), v(0.0, 0.0, -1.0)),
            0.0,
            f64::INFINITY,
        )
        .unwrap(),
        5.0,
    );
    // Down at 45 deg from above towards the cap edge: top cap at z = 4 reached at x = 4.6.
    let d = v(1.0, 0.0, -1.0).normalize();
    let t = c
        .intersect(&Ray::new(v(0.0, 0.0, 8.6), d), 0.0, f64::INFINITY)
        .unwrap();
    close(t, 4.6 * 2f64.sqrt());
    assert!(c.surface_distance(&(v(0.0, 0.0, 8.6) + d * t)) < 1e-12);
}

#[test]
fn nearest_of_several_and_ids() {
    let mut s = Scene::new(10);
    let far = s.add_box(
        ObjectClass::Building,
        150,
        BoxShape::aabb([20.0, 21.0], [-5.0, 5.0], [0.0, 10.0]),
    );
    let pole = s.add_cylinder(
        ObjectClass::Pole,
        120,
        Cylinder {
            center: [8.0, 0.0],
            radius: 0.2,
            z: [0.0, 6.0],
        },
    );
    let h = s.cast(v(0.0, 0.0, 1.5), v(1.0, 0.0, 0.0), 0.0).unwrap();
    assert_eq!((h.object_id, h.reflectivity), (pole, 120));
    close(h.range_m, 7.8);
    let h = s.cast(v(0.0, 1.0, 1.5), v(1.0, 0.0, 0.0), 0.0).unwrap();
    assert_eq!(h.object_id, far);
    close(h.range_m, 20.0);
    // A shallow downward ray hits the ground before the wall.
    let d = v(1.0, 0.0, -0.1).normalize();
    let h = s.cast(v(0.0, 1.0, 1.5), d, 0.0).unwrap();
    assert_eq!(h.object_id, GROUND_ID);
    close(h.range_m, 15.0 * (1.0f64 + 0.01).sqrt());
    assert_eq!(s.class_of(pole), Some(ObjectClass::Pole));
}

#[test]
fn moving_box_follows_waypoints_with_yaw() {
    let path = Path::new(
        vec![
            Waypoint {
                t_s: 1.0,
                x: 0.0,
                y: 0.0,
            },
            Waypoint {
                t_s: 3.0,
                x: 0.0,
                y: 4.0,
            },
            Waypoint {
                t_s: 5.0,
                x: 4.0,
                y: 4.0,
            },
        ],
        0.0,
    )
    .unwrap();
    let p = path.pose(2.0);
    close(p.x, 0.0);
    close(p.y, 2.0);
    close(p.yaw_rad, std::f64::consts::FRAC_PI_2);
    let p = path.pose(4.5);
    close(p.x, 3.0);
    close(p.yaw_rad, 0.0);
    // Waits at the ends, already facing the direction of travel.
    close(path.pose(-1.0).yaw_rad, std::f64::consts::FRAC_PI_2);
    close(path.pose(9.0).x, 4.0);
    assert!(Path::new(vec![], 0.0).is_none());
    assert!(
        Path::new(
            vec![
                Waypoint {
                    t_s: 1.0,
                    x: 0.0,
                    y: 0.0
                },
                Waypoint {
                    t_s: 1.0,
                    x: 1.0,
                    y: 0.0
                }
            ],
            0.0
        )
        .is_none()
    );

    let mut s = Scene::new(10);
    let id = s.add_moving(
        ObjectClass::Pedestrian,
        80,
        MovingBox {
            path,
            half: [0.25, 0.25],
            z: [0.0, 1.8],
        },
    );
    // At t = 2 the walker is at (0, 2): a ray along +y from the origin at 1 m height
    // meets its near face at y = 1.75; at t = 0 it stands at the origin (ray starts inside).
    let h = s.cast(v(0.0, -5.0, 1.0), v(0.0, 1.0, 0.0), 2.0).unwrap();
    assert_eq!(h.object_id, id);
    close(h.range_m, 6.75);
    let h = s.cast(v(0.0, -5.0, 1.0), v(0.0, 1.0, 0.0), 0.0).unwrap();
    close(h.range_m, 4.75);
}

#[test]
fn street_is_deterministic_and_enclosed() {
    let a = Scene::street();
    let b = Scene::street();
    assert_eq!(a.statics(), b.statics());
    assert_eq!(a.movers(), b.movers());
    assert!(a.statics().len() > 40, "{} objects", a.statics().len());
    // Looking sideways from the ego lane at 1.9 m the facades are 6-12 m away.
    for y in [1.0, -1.0] {
        let h = a.cast(v(30.0, 1.75, 1.9), v(0.0, y, 0.0), 0.0).unwrap();
        assert!(h.range_m > 3.0 && h.range_m < 20.0, "{y}: {h:?}");
    }
    // Straight along the street at roof height: open for a long way (sky at the end).
    let h = a.cast(v(0.0, 1.75, 1.9), v(1.0, 0.0, 0.0), 0.0);
    assert!(h.is_none_or(|h| h.range_m > 30.0), "{h:?}");
}

#[test]
fn grid_broad_phase_agrees_with_exhaustive_cast() {
    use rand::{Rng, SeedableRng, rngs::StdRng};
    let s = Scene::street();
    let mut rng = StdRng::seed_from_u64(7);
    let mut hits = 0;
    for i in 0..200_000 {
        let t = rng.random_range(0.0..15.0);
        let snap = s.snapshot(t);
        // Origins along the street (some outside the grid, some high up), all directions.
        let o = v(
            rng.random_range(-60.0..170.0),
            rng.random_range(-12.0..12.0),
            rng.random_range(0.2..25.0),
        );
        let d = v(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if d.norm() < 1e-3 {
            continue;
        }
        // Every 10th ray exactly axis-parallel in xy or vertical, to hit the special cases.
        let d = match i % 30 {
            0 => v(d.x, 0.0, d.z),
            10 => v(0.0, d.y, d.z),
            20 => v(0.0, 0.0, d.z),
            _ => d,
        };
        if d.norm() < 1e-3 {
            continue;
        }
        let ray = Ray::new(o, d.normalize());
        let t_max = if i % 2 == 0 { f64::INFINITY } else { 120.0 };
        let a = s.cast_in(&snap, &ray, t_max);
        let b = s.cast_exhaustive(&snap, &ray, t_max);
        match (a, b) {
            (Some(a), Some(b)) => {
                hits += 1;
                assert!(
                    (a.range_m - b.range_m).abs() < 1e-9,
                    "ray {i} {ray:?}: {a:?} vs {b:?}"
                );
            }
            (None, None) => {}
            _ => panic!("ray {i} {ray:?}: {a:?} vs {b:?}"),
        }
    }
    assert!(hits > 100_000, "{hits}");
}
