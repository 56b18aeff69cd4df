//! The roadside site as a scene: a rooftop garden about 30 x 30 m (parapet, planters,
//! benches, a pergola, trees, seeded passers-by) or the feature-poor open roof (floor and a
//! far, low parapet only), plus the fixed AVIA's mast and the probe vehicle's body.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng, rngs::StdRng};

use super::vehicle::Probe;
use crate::scene::{BoxShape, Cylinder, MovingBox, ObjectClass, Path, Scene, Waypoint};
use crate::sensor::mix_seed;

/// Half size of the garden inside its parapet.
const GARDEN_HALF_M: f64 = 15.0;
/// The open roof of the feature-poor variant: its parapet is this far out.
const OPEN_ROOF_HALF_M: f64 = 40.0;
/// The fixed AVIA: on a mast in the south-west corner, 4 m up, facing the garden's centre
/// and pitched down so its 77 deg vertical field spans from near the mast to the far wall.
pub const FIXED_POSITION_M: [f64; 3] = [-13.5, -13.5, 4.0];
pub const FIXED_YAW_DEG: f64 = 45.0;
pub const FIXED_PITCH_DEG: f64 = 20.0;
const SALT_WALKERS: u64 = 0x5741_4c4b;

/// world_T_lidar of the fixed scanner.
pub fn fixed_pose() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(Vector3::from(FIXED_POSITION_M)),
        UnitQuaternion::from_euler_angles(
            0.0,
            FIXED_PITCH_DEG.to_radians(),
            FIXED_YAW_DEG.to_radians(),
        ),
    )
}

/// The scene and which of its objects are what.
#[derive(Clone, Debug)]
pub struct Layout {
    pub scene: Scene,
    pub vehicle_id: u32,
    /// Ids of the passers-by.
    pub walker_ids: Vec<u32>,
}

impl Layout {
    /// Whether object `id` moves (passers-by and the vehicle).
    pub fn is_dynamic(&self, id: u32) -> bool {
        id == self.vehicle_id || self.walker_ids.contains(&id)
    }
}

pub fn build(feature_poor: bool, seed: u64, seconds: f64, probe: &Probe) -> Option<Layout> {
    let mut scene = Scene::new(40);
    let mut walker_ids = Vec::new();
    if feature_poor {
        parapet(&mut scene, OPEN_ROOF_HALF_M, 0.3);
    } else {
        garden(&mut scene);
        for body in walkers(seed, seconds) {
            walker_ids.push(scene.add_moving(ObjectClass::Pedestrian, 50, body?));
        }
    }
    let vehicle_id = scene.add_moving(ObjectClass::Vehicle, 120, probe.body(seconds)?);
    Some(Layout {
        scene,
        vehicle_id,
        walker_ids,
    })
}

fn parapet(scene: &mut Scene, half: f64, height: f64) {
    let (a, t) = (half, 0.3);
    for (x, y) in [
        ([-a - t, a + t], [a, a + t]),
        ([-a - t, a + t], [-a - t, -a]),
        ([a, a + t], [-a, a]),
        ([-a - t, -a], [-a, a]),
    ] {
        scene.add_box(
            ObjectClass::Parapet,
            70,
            BoxShape::aabb(x, y, [0.0, height]),
        );
    }
}

/// The furniture stands clear of the vehicle's loop (|x| < 10.2, |y| < 4.8 outside the
/// centre island) and of the mast's corner.
fn garden(scene: &mut Scene) {
    parapet(scene, GARDEN_HALF_M, 1.1);
    // Planters along the north and east walls and round the south-west corner's mast.
    for x in [[-12.0, -6.5], [-3.0, 3.0], [6.5, 12.0]] {
        scene.add_box(
            ObjectClass::Planter,
            30,
            BoxShape::aabb(x, [13.2, 14.6], [0.0, 0.7]),
        );
    }
    for y in [[-12.0, -6.0], [6.0, 11.0]] {
        scene.add_box(
            ObjectClass::Planter,
            30,
            BoxShape::aabb([13.2, 14.6], y, [0.0, 0.7]),
        );
    }
    scene.add_box(
        ObjectClass::Planter,
        30,
        BoxShape::aabb([-6.0, 4.0], [-14.6, -13.4], [0.0, 0.6]),
    );
    // The roof's stair house in the gap of the east wall, and pots round the loop's ends:
    // what the probe looks at down the south straight, in the fixed scanner's field too.
    // The 3 m wall fixes the probe's pitch (the parapet is too low for it), its south face
    // the across-track position (the walls alone leave the probe free to slide along them).
    scene.add_box(
        ObjectClass::Building,
        80,
        BoxShape::aabb([12.8, 14.6], [-2.0, 2.0], [0.0, 3.0]),
    );
    for (x, y, r) in [
        (10.2, -1.8, 0.35),
        (10.2, 1.8, 0.35),
        (5.0, 0.0, 0.5),
        (-5.0, 0.0, 0.5),
        (-10.2, -1.8, 0.35),
        (-10.2, 1.8, 0.35),
    ] {
        scene.add_cylinder(
            ObjectClass::Planter,
            35,
            Cylinder {
                center: [x, y],
                radius: r,
                z: [0.0, 1.0],
            },
        );
    }
    // The centre island: a planter between two trees.
    scene.add_box(
        ObjectClass::Planter,
        30,
        BoxShape::aabb([-1.0, 1.0], [-0.6, 0.6], [0.0, 0.5]),
    );
    for (x, y) in [(-3.2, 0.0), (3.2, 0.0), (7.5, -10.5), (-9.0, 10.5)] {
        tree(scene, x, y);
    }
    // Benches, some turned.
    for (x, y, yaw) in [
        (-12.8, -2.0, 90.0f64),
        (-12.8, 3.0, 90.0),
        (12.6, 1.5, 80.0),
        (4.0, -8.5, 15.0),
    ] {
        scene.add_box(
            ObjectClass::Bench,
            90,
            BoxShape {
                center: [x, y],
                half: [0.8, 0.25],
                yaw_rad: yaw.to_radians(),
                z: [0.0, 0.45],
            },
        );
    }
    // A pergola north of the loop: two rows of columns under beams and cross slats.
    for x in [-4.5, -1.5, 1.5, 4.5] {
        for y in [7.0, 10.0] {
            scene.add_cylinder(
                ObjectClass::Pergola,
                100,
                Cylinder {
                    center: [x, y],
                    radius: 0.12,
                    z: [0.0, 2.5],
                },
            );
        }
    }
    for y in [7.0, 10.0] {
        scene.add_box(
            ObjectClass::Pergola,
            100,
            BoxShape::aabb([-5.0, 5.0], [y - 0.1, y + 0.1], [2.5, 2.75]),
        );
    }
    for x in [-4.0, -2.0, 0.0, 2.0, 4.0] {
        scene.add_box(
            ObjectClass::Pergola,
            100,
            BoxShape::aabb([x - 0.05, x + 0.05], [6.6, 10.4], [2.75, 2.9]),
        );
    }
    // The fixed scanner's mast, just behind the scanner so no ray of it meets the mast.
    let (s, c) = FIXED_YAW_DEG.to_radians().sin_cos();
    scene.add_cylinder(
        ObjectClass::Pole,
        120,
        Cylinder {
            center: [
                FIXED_POSITION_M[0] - 0.15 * c,
                FIXED_POSITION_M[1] - 0.15 * s,
            ],
            radius: 0.08,
            z: [0.0, FIXED_POSITION_M[2] - 0.1],
        },
    );
}

fn tree(scene: &mut Scene, x: f64, y: f64) {
    scene.add_cylinder(
        ObjectClass::Tree,
        60,
        Cylinder {
            center: [x, y],
            radius: 0.15,
            z: [0.0, 2.0],
        },
    );
    scene.add_cylinder(
        ObjectClass::Tree,
        45,
        Cylinder {
            center: [x, y],
            radius: 1.0,
            z: [2.0, 3.8],
        },
    );
}

/// Strips of the garden between the vehicle's loop and the walls, `[x range, y range]`:
/// each is convex, so a walk between two of its points never crosses the loop.
const WALKWAYS: [[[f64; 2]; 2]; 4] = [
    [[-12.5, 12.5], [5.8, 12.5]],
    [[-12.5, 12.5], [-12.5, -5.8]],
    [[10.9, 12.5], [-12.5, 12.5]],
    [[-12.5, -10.9], [-12.5, 12.5]],
];

/// 3 to 6 passers-by, each strolling from one random spot of its walkway to the next at
/// its own pace (1.0-1.5 m/s), sometimes pausing; all drawn from `seed`.
fn walkers(seed: u64, seconds: f64) -> Vec<Option<MovingBox>> {
    let mut rng = StdRng::seed_from_u64(mix_seed(seed, SALT_WALKERS, 0));
    let n = rng.random_range(3..=6);
    (0..n)
        .map(|k| {
            let [xr, yr] = WALKWAYS[(k + rng.random_range(0..WALKWAYS.len())) % WALKWAYS.len()];
            let mut spot = || {
                (
                    rng.random_range(xr[0]..xr[1]),
                    rng.random_range(yr[0]..yr[1]),
                )
            };
            let (mut x, mut y) = spot();
            let mut t = -1.0;
            let mut wps = vec![Waypoint { t_s: t, x, y }];
            let speed = rng.random_range(1.0..1.5);
            while t < seconds + 1.0 {
                let (nx, ny) = (
                    rng.random_range(xr[0]..xr[1]),
                    rng.random_range(yr[0]..yr[1]),
                );
                t += (nx - x).hypot(ny - y).max(0.5) / speed;
                (x, y) = (nx, ny);
                wps.push(Waypoint { t_s: t, x, y });
                if rng.random_bool(0.3) {
                    t += rng.random_range(0.5..2.0);
                    wps.push(Waypoint { t_s: t, x, y });
                }
            }
            Some(MovingBox {
                path: Path::new(wps, 0.0)?,
                half: [0.2, 0.28],
                z: [0.0, rng.random_range(1.55..1.85)],
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_to_six_walkers_keep_off_the_vehicles_loop() {
        let probe = Probe::new(20.0);
        for seed in 0..20 {
            let g = build(false, seed, 20.0, &probe).unwrap();
            assert!((3..=6).contains(&g.walker_ids.len()), "seed {seed}");
            for m in g
                .scene
                .movers()
                .iter()
                .filter(|m| g.walker_ids.contains(&m.id))
            {
                for w in m.body.path.waypoints() {
                    // The loop's swept area, with the walker's and the body's half sizes.
                    assert!(w.x.abs() > 10.4 || w.y.abs() > 5.3, "seed {seed}: {w:?}");
                }
            }
        }
    }

    #[test]
    fn the_open_roof_holds_only_its_parapet_and_the_vehicle() {
        let g = build(true, 1, 2.0, &Probe::new(2.0)).unwrap();
        assert!(g.walker_ids.is_empty());
        assert_eq!(g.scene.movers().len(), 1);
        assert!(
            g.scene
                .statics()
                .iter()
                .all(|o| o.class == ObjectClass::Parapet)
        );
        assert!(g.is_dynamic(g.vehicle_id));
    }
}
