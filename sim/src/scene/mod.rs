//! The simulated world: an infinite ground plane plus static and moving analytic
//! primitives, each with a reflectivity, cast exactly by rays at a given true time.

mod grid;
mod motion;
mod shapes;
mod street;

pub use motion::{MovingBox, Path, PlanarPose, Waypoint};
pub use shapes::{Bound, BoxShape, Cylinder, Ray};
pub use street::{BUILDING_LINE, EGO_LANE_Y};

use grid::Grid;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use shapes::RayPrep;

/// What an object is, for ground truth and for choosing plausible returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectClass {
    Ground,
    Building,
    Kerb,
    ParkedCar,
    Pole,
    Tree,
    Pedestrian,
    Car,
    /// Rooftop garden furniture (roadside scenario).
    Parapet,
    Planter,
    Bench,
    Pergola,
    /// The probe vehicle's body.
    Vehicle,
}

/// The nearest surface a ray meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance from the ray origin along the unit direction, metres.
    pub range_m: f64,
    /// Calibrated reflectivity 0-255 of the surface.
    pub reflectivity: u8,
    pub object_id: u32,
}

/// A static primitive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    Box(BoxShape),
    Cylinder(Cylinder),
}

impl Shape {
    /// Axis-aligned rectangle `[xmin, ymin, xmax, ymax]` enclosing the footprint.
    pub fn footprint(&self) -> [f64; 4] {
        match self {
            Shape::Box(b) => {
                let (s, c) = b.yaw_rad.sin_cos();
                let ex = (c * b.half[0]).abs() + (s * b.half[1]).abs();
                let ey = (s * b.half[0]).abs() + (c * b.half[1]).abs();
                [
                    b.center[0] - ex,
                    b.center[1] - ey,
                    b.center[0] + ex,
                    b.center[1] + ey,
                ]
            }
            Shape::Cylinder(c) => [
                c.center[0] - c.radius,
                c.center[1] - c.radius,
                c.center[0] + c.radius,
                c.center[1] + c.radius,
            ],
        }
    }

    pub fn bound(&self) -> Bound {
        match self {
            Shape::Box(b) => b.bound(),
            Shape::Cylinder(c) => c.bound(),
        }
    }
}

/// A static object with its identity; ids are unique within a scene, 0 is the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticObject {
    pub id: u32,
    pub class: ObjectClass,
    pub reflectivity: u8,
    pub shape: Shape,
}

/// A moving object (pose a known function of time).
#[derive(Clone, Debug, PartialEq)]
pub struct MovingObject {
    pub id: u32,
    pub class: ObjectClass,
    pub reflectivity: u8,
    pub body: MovingBox,
}

/// Static primitive with the trigonometry and bound it needs at cast time.
#[derive(Clone, Copy, Debug)]
struct Prepared {
    bound: Bound,
    shape: Shape,
    cos: f64,
    sin: f64,
    id: u32,
    reflectivity: u8,
}

impl Prepared {
    fn new(shape: Shape, id: u32, reflectivity: u8) -> Self {
        let (sin, cos) = match shape {
            Shape::Box(b) => b.yaw_rad.sin_cos(),
            Shape::Cylinder(_) => (0.0, 1.0),
        };
        Self {
            bound: shape.bound(),
            shape,
            cos,
            sin,
            id,
            reflectivity,
        }
    }

    #[inline]
    fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        match &self.shape {
            Shape::Box(b) => b.intersect_with_rotation(ray, self.cos, self.sin, t_min, t_max),
            Shape::Cylinder(c) => c.intersect(ray, t_min, t_max),
        }
    }
}

/// The moving objects resolved at one instant; reused between columns to avoid allocation.
#[derive(Clone, Debug, Default)]
pub struct Snapshot {
    t_s: f64,
    movers: Vec<Prepared>,
}

impl Snapshot {
    pub fn time_s(&self) -> f64 {
        self.t_s
    }
}

/// Ground plane z = 0 plus primitives. Deterministic; built once, then only read.
#[derive(Clone, Debug)]
pub struct Scene {
    ground_reflectivity: u8,
    statics: Vec<StaticObject>,
    movers: Vec<MovingObject>,
    prepared: Vec<Prepared>,
    grid: Grid,
}

/// Id of the ground plane in every scene.
pub const GROUND_ID: u32 = 0;

/// Hits closer than this are ignored so a ray starting on a surface does not see it.
const T_MIN: f64 = 1e-9;

impl Scene {
    /// An empty scene with only the ground plane.
    pub fn new(ground_reflectivity: u8) -> Self {
        Self {
            ground_reflectivity,
            statics: Vec::new(),
            movers: Vec::new(),
            prepared: Vec::new(),
            grid: Grid::default(),
        }
    }

    fn next_id(&self) -> u32 {
        1 + (self.statics.len() + self.movers.len()) as u32
    }

    /// Adds a static primitive and returns its object id.
    pub fn add_static(&mut self, class: ObjectClass, reflectivity: u8, shape: Shape) -> u32 {
        let id = self.next_id();
        self.statics.push(StaticObject {
            id,
            class,
            reflectivity,
            shape,
        });
        self.prepared.push(Prepared::new(shape, id, reflectivity));
        // Scenes are small and built once, so rebuilding the grid per insert is cheap.
        let rects: Vec<[f64; 4]> = self.statics.iter().map(|o| o.shape.footprint()).collect();
        let bounds: Vec<Bound> = self.prepared.iter().map(|p| p.bound).collect();
        self.grid = Grid::build(&rects, &bounds);
        id
    }

    pub fn add_box(&mut self, class: ObjectClass, reflectivity: u8, b: BoxShape) -> u32 {
        self.add_static(class, reflectivity, Shape::Box(b))
    }

    pub fn add_cylinder(&mut self, class: ObjectClass, reflectivity: u8, c: Cylinder) -> u32 {
        self.add_static(class, reflectivity, Shape::Cylinder(c))
    }

    /// Adds a moving box and returns its object id.
    pub fn add_moving(&mut self, class: ObjectClass, reflectivity: u8, body: MovingBox) -> u32 {
        let id = self.next_id();
        self.movers.push(MovingObject {
            id,
            class,
            reflectivity,
            body,
        });
        id
    }

    pub fn ground_reflectivity(&self) -> u8 {
        self.ground_reflectivity
    }
    pub fn statics(&self) -> &[StaticObject] {
        &self.statics
    }
    pub fn movers(&self) -> &[MovingObject] {
        &self.movers
    }

    /// Class of an object id (`None` for unknown ids).
    pub fn class_of(&self, id: u32) -> Option<ObjectClass> {
        if id == GROUND_ID {
            return Some(ObjectClass::Ground);
        }
        self.statics
            .iter()
            .find(|o| o.id == id)
            .map(|o| o.class)
            .or_else(|| self.movers.iter().find(|o| o.id == id).map(|o| o.class))
    }

    /// Distance from world point `p` to the surface of object `id` at true time `t_s`
    /// (`None` for unknown ids): how tests check that a decoded point lies on what it hit.
    pub fn surface_distance(&self, id: u32, p: &Vector3<f64>, t_s: f64) -> Option<f64> {
        if id == GROUND_ID {
            return Some(p.z.abs());
        }
        if let Some(o) = self.statics.iter().find(|o| o.id == id) {
            return Some(match &o.shape {
                Shape::Box(b) => b.surface_distance(p),
                Shape::Cylinder(c) => c.surface_distance(p),
            });
        }
        self.movers
            .iter()
            .find(|m| m.id == id)
            .map(|m| m.body.at(t_s).surface_distance(p))
    }

    /// Resolves the moving objects at `t_s` into `snap`.
    pub fn snapshot_into(&self, t_s: f64, snap: &mut Snapshot) {
        snap.t_s = t_s;
        snap.movers.clear();
        snap.movers.extend(
            self.movers
                .iter()
                .map(|m| Prepared::new(Shape::Box(m.body.at(t_s)), m.id, m.reflectivity)),
        );
    }

    pub fn snapshot(&self, t_s: f64) -> Snapshot {
        let mut s = Snapshot::default();
        self.snapshot_into(t_s, &mut s);
        s
    }

    /// Nearest hit of the ray (unit `dir`) at true time `t_s`, without range limit.
    pub fn cast(&self, origin: Vector3<f64>, dir: Vector3<f64>, t_s: f64) -> Option<Hit> {
        let snap = self.snapshot(t_s);
        self.cast_in(&snap, &Ray::new(origin, dir), f64::INFINITY)
    }

    /// Nearest hit closer than `t_max` with the moving objects frozen as in `snap`.
    pub fn cast_in(&self, snap: &Snapshot, ray: &Ray, t_max: f64) -> Option<Hit> {
        let mut best_t = t_max;
        let mut best: Option<(u32, u8)> = None;
        // Ground plane z = 0, seen from above only (the sensor never goes below it).
        if ray.dir.z < 0.0 && ray.origin.z > 0.0 {
            let t = -ray.origin.z / ray.dir.z;
            if t < best_t {
                best_t = t;
                best = Some((GROUND_ID, self.ground_reflectivity));
            }
        }
        let prep = RayPrep::new(ray);
        for p in &snap.movers {
            if !p.bound.may_hit(ray, &prep, best_t) {
                continue;
            }
            if let Some(t) = p.intersect(ray, T_MIN, best_t) {
                best_t = t;
                best = Some((p.id, p.reflectivity));
            }
        }
        let prepared = &self.prepared;
        self.grid.walk(ray, best_t, |cell, entry, exit| {
            // Height band the ray spans inside this cell: objects outside it are skipped
            // before the exact test (most are kerbs and cars under a roof-mounted sensor).
            let za = ray.origin.z + ray.dir.z * entry;
            let zb = ray.origin.z + ray.dir.z * exit.min(best_t);
            let (z_lo, z_hi) = if za < zb { (za, zb) } else { (zb, za) };
            for &i in cell {
                let p = &prepared[i as usize];
                if p.bound.z[0] > z_hi || p.bound.z[1] < z_lo {
                    continue;
                }
                if let Some(t) = p.intersect(ray, T_MIN, best_t) {
                    best_t = t;
                    best = Some((p.id, p.reflectivity));
                }
            }
            best_t
        });
        best.map(|(object_id, reflectivity)| Hit {
            range_m: best_t,
            reflectivity,
            object_id,
        })
    }

    /// Same answer as [`Self::cast_in`] by testing every primitive without the broad
    /// phase; the reference the grid is checked against.
    pub fn cast_exhaustive(&self, snap: &Snapshot, ray: &Ray, t_max: f64) -> Option<Hit> {
        let mut best_t = t_max;
        let mut best: Option<(u32, u8)> = None;
        if ray.dir.z < 0.0 && ray.origin.z > 0.0 {
            let t = -ray.origin.z / ray.dir.z;
            if t < best_t {
                best_t = t;
                best = Some((GROUND_ID, self.ground_reflectivity));
            }
        }
        for p in self.prepared.iter().chain(snap.movers.iter()) {
            if let Some(t) = p.intersect(ray, T_MIN, best_t) {
                best_t = t;
                best = Some((p.id, p.reflectivity));
            }
        }
        best.map(|(object_id, reflectivity)| Hit {
            range_m: best_t,
            reflectivity,
            object_id,
        })
    }
}
