//! The default demo world: a ~120 m straight street (x along the street, y to the left,
//! z up, origin on the road centre line) with facades, doorways, parked cars and traffic.

use super::{BoxShape, Cylinder, MovingBox, ObjectClass, Path, Scene, Waypoint};

/// Lane centre of the ego vehicle (left-hand traffic: it drives +x in the left lane).
pub const EGO_LANE_Y: f64 = 1.75;
/// Half width of the carriageway (two 3.5 m lanes); parking strips follow, then pavements.
const ROAD_HALF: f64 = 3.5;
const PARKING: f64 = 2.0;
const PAVEMENT: f64 = 3.0;
/// Distance from the centre line to the building line (a facade with zero set-back).
pub const BUILDING_LINE: f64 = ROAD_HALF + PARKING + PAVEMENT;
const KERB_H: f64 = 0.15;
const STREET_X: [f64; 2] = [-30.0, 140.0];

/// One building along one side: its front is `setback` behind the building line.
struct Building {
    x: [f64; 2],
    setback: f64,
    height: f64,
    /// Doorway centres along x (1.2 m wide, 2.2 m high, 0.8 m deep recess).
    doors: &'static [f64],
}

const LEFT: &[Building] = &[
    Building {
        x: [-30.0, 10.0],
        setback: 0.0,
        height: 9.0,
        doors: &[2.0],
    },
    Building {
        x: [10.0, 28.0],
        setback: 2.5,
        height: 12.0,
        doors: &[19.0],
    },
    Building {
        x: [28.0, 50.0],
        setback: 0.0,
        height: 7.0,
        doors: &[36.0, 44.0],
    },
    // x 50..56 is an alley: the facade gap shows a wall far behind.
    Building {
        x: [56.0, 80.0],
        setback: 1.0,
        height: 15.0,
        doors: &[66.0],
    },
    Building {
        x: [80.0, 140.0],
        setback: 0.0,
        height: 10.0,
        doors: &[95.0, 120.0],
    },
];

const RIGHT: &[Building] = &[
    Building {
        x: [-30.0, 15.0],
        setback: 1.5,
        height: 11.0,
        doors: &[5.0],
    },
    Building {
        x: [15.0, 42.0],
        setback: 0.0,
        height: 8.0,
        doors: &[24.0, 33.0],
    },
    Building {
        x: [42.0, 61.0],
        setback: 3.0,
        height: 6.0,
        doors: &[52.0],
    },
    Building {
        x: [61.0, 100.0],
        setback: 0.0,
        height: 13.0,
        doors: &[72.0, 88.0],
    },
    Building {
        x: [100.0, 140.0],
        setback: 2.0,
        height: 9.0,
        doors: &[115.0],
    },
];

const FACADE_REFL: u8 = 150;
const DOOR_REFL: u8 = 40;
const DOOR_HALF_W: f64 = 0.6;
const DOOR_H: f64 = 2.2;
const DOOR_DEPTH: f64 = 0.8;
const BUILDING_DEPTH: f64 = 12.0;

/// Adds a building on side `side` (+1 left, -1 right) as boxes: facade pieces between the
/// doorways, a lintel over each doorway and the recessed door leaf behind it.
fn add_building(scene: &mut Scene, b: &Building, side: f64) {
    let front = BUILDING_LINE + b.setback;
    let y = |near: f64, far: f64| {
        let (a, c) = (side * near, side * far);
        [a.min(c), a.max(c)]
    };
    let body_y = y(front, front + BUILDING_DEPTH);
    let mut x0 = b.x[0];
    for &d in b.doors {
        let (d0, d1) = (d - DOOR_HALF_W, d + DOOR_HALF_W);
        scene.add_box(
            ObjectClass::Building,
            FACADE_REFL,
            BoxShape::aabb([x0, d0], body_y, [0.0, b.height]),
        );
        scene.add_box(
            ObjectClass::Building,
            FACADE_REFL,
            BoxShape::aabb([d0, d1], body_y, [DOOR_H, b.height]),
        );
        let leaf_y = y(front + DOOR_DEPTH, front + BUILDING_DEPTH);
        scene.add_box(
            ObjectClass::Building,
            DOOR_REFL,
            BoxShape::aabb([d0, d1], leaf_y, [0.0, DOOR_H]),
        );
        x0 = d1;
    }
    scene.add_box(
        ObjectClass::Building,
        FACADE_REFL,
        BoxShape::aabb([x0, b.x[1]], body_y, [0.0, b.height]),
    );
}

/// A parked or driving car: a body box plus a shorter cabin box on top.
fn car_boxes(center: [f64; 2], yaw: f64) -> [BoxShape; 2] {
    [
        BoxShape {
            center,
            half: [2.2, 0.9],
            yaw_rad: yaw,
            z: [0.25, 0.95],
        },
        BoxShape {
            center,
            half: [1.2, 0.8],
            yaw_rad: yaw,
            z: [0.95, 1.45],
        },
    ]
}

impl Scene {
    /// The default street (deterministic: same objects and ids on every call).
    pub fn street() -> Scene {
        let mut s = Scene::new(20); // asphalt is dark
        for side in [1.0, -1.0] {
            // Kerb and raised pavement in one slab: its road-side face is the kerb.
            let y0 = side * (ROAD_HALF + PARKING);
            let y1 = side * BUILDING_LINE;
            s.add_box(
                ObjectClass::Kerb,
                60,
                BoxShape::aabb(STREET_X, [y0.min(y1), y0.max(y1)], [0.0, KERB_H]),
            );
        }
        for b in LEFT {
            add_building(&mut s, b, 1.0);
        }
        for b in RIGHT {
            add_building(&mut s, b, -1.0);
        }
        // Back wall of the alley on the left, far behind the building line.
        s.add_box(
            ObjectClass::Building,
            FACADE_REFL,
            BoxShape::aabb(
                [48.0, 58.0],
                [BUILDING_LINE + 25.0, BUILDING_LINE + 27.0],
                [0.0, 9.0],
            ),
        );

        // Street furniture on the pavements: lamp poles and trees alternate every 10 m.
        let furniture_y = ROAD_HALF + PARKING + 0.6;
        for i in 0..14 {
            let x = -20.0 + 10.0 * i as f64;
            for side in [1.0, -1.0] {
                let y = side * furniture_y;
                if (i + (side > 0.0) as usize).is_multiple_of(2) {
                    s.add_cylinder(
                        ObjectClass::Pole,
                        120,
                        Cylinder {
                            center: [x, y],
                            radius: 0.12,
                            z: [KERB_H, 6.5],
                        },
                    );
                } else {
                    s.add_cylinder(
                        ObjectClass::Tree,
                        45,
                        Cylinder {
                            center: [x + 3.0, y],
                            radius: 0.2,
                            z: [KERB_H, 3.0],
                        },
                    );
                    s.add_cylinder(
                        ObjectClass::Tree,
                        30,
                        Cylinder {
                            center: [x + 3.0, y],
                            radius: 1.4,
                            z: [3.0, 5.5],
                        },
                    );
                }
            }
        }

        // Parked cars in the parking strips, some slightly skewed.
        let park_y = ROAD_HALF + PARKING * 0.5;
        let parked: &[(f64, f64, f64)] = &[
            (8.0, 1.0, 0.0),
            (14.0, 1.0, 0.03),
            (31.0, 1.0, -0.02),
            (62.0, 1.0, 0.0),
            (68.0, 1.0, 0.05),
            (90.0, 1.0, 0.0),
            (12.0, -1.0, 0.0),
            (27.0, -1.0, -0.04),
            (46.0, -1.0, 0.0),
            (77.0, -1.0, 0.02),
            (83.0, -1.0, 0.0),
            (104.0, -1.0, 0.0),
        ];
        for &(x, side, yaw) in parked {
            for b in car_boxes([x, side * park_y], yaw) {
                s.add_box(ObjectClass::ParkedCar, 90, b);
            }
        }

        // A pedestrian crossing the street at x = 45 and one walking on the right pavement.
        let walker = |wp: Vec<Waypoint>| {
            Path::new(wp, 0.0).map(|path| MovingBox {
                path,
                half: [0.15, 0.25],
                z: [0.0, 1.75],
            })
        };
        let wp = |t_s, x, y| Waypoint { t_s, x, y };
        let crossing = walker(vec![wp(2.0, 45.0, -7.0), wp(12.0, 45.0, 7.0)]);
        let stroller = walker(vec![wp(0.0, 70.0, -7.0), wp(40.0, 20.0, -7.0)]);
        let oncoming = Path::new(
            vec![wp(0.0, 125.0, -EGO_LANE_Y), wp(18.75, -25.0, -EGO_LANE_Y)],
            std::f64::consts::PI,
        )
        .map(|path| MovingBox {
            path,
            half: [2.2, 0.9],
            z: [0.25, 1.45],
        });
        for m in [crossing, stroller].into_iter().flatten() {
            s.add_moving(ObjectClass::Pedestrian, 80, m);
        }
        if let Some(m) = oncoming {
            s.add_moving(ObjectClass::Car, 110, m);
        }
        s
    }
}
