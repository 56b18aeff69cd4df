//! Where the scenario happens: the georeferenced world frame (local ENU on a Tokyo roof,
//! JPRCS zone IX), the start instant and frame period, and the conversions between a
//! surveyor's pose (JGD2011 position, heading/pitch/roll) and a world-frame pose.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use twinfuse_geo::{GeoError, Geodetic, LocalEnu, MapFrame};

use super::facts::{GeodeticDeg, Pose};
use crate::SimError;

/// The rooftop floor (world z = 0): a Tokyo building roof about 40 m above the geoid.
pub const WORLD_ORIGIN: GeodeticDeg = GeodeticDeg {
    lat_deg: 35.681_236,
    lon_deg: 139.767_125,
    h_m: 76.7,
};
pub const JPRCS_ZONE: u8 = 9;
/// Geoid height (JGD2011 ellipsoid above mean sea level) taken as constant over the site;
/// only used to fill NAV-PVT's hMSL, which no consumer here reads for positioning.
pub const GEOID_UNDULATION_M: f64 = 36.7;
/// 2026-12-13T03:00:00 UTC on the TAI count (UTC + 37 s), a whole 100 ms.
pub const START_TAI_NS: i64 = 1_797_130_800_000_000_000 + TAI_MINUS_UTC_NS;
pub const TAI_MINUS_UTC_NS: i64 = crate::sensor::TAI_MINUS_UTC_NS;
/// TAI - GPS by definition of GPS time.
pub const TAI_MINUS_GPS_NS: i64 = 19_000_000_000;
/// The GPS epoch 1980-01-06 in Unix seconds.
pub const GPS_EPOCH_UNIX_S: i64 = 315_964_800;
pub const FRAME_PERIOD_NS: i64 = 100_000_000;

fn geo_err(what: &str, e: GeoError) -> SimError {
    SimError::Config {
        key: what.into(),
        reason: e.to_string(),
    }
}

/// The world frame and its georeference.
pub struct Site {
    enu: LocalEnu,
}

impl Site {
    pub fn new() -> Result<Self, SimError> {
        let o = WORLD_ORIGIN;
        let enu = LocalEnu::new(Geodetic::new(o.lat_deg, o.lon_deg, o.h_m))
            .map_err(|e| geo_err("world_origin", e))?;
        Ok(Self { enu })
    }

    fn frame(&self) -> MapFrame {
        MapFrame::Enu(self.enu.clone())
    }

    pub fn to_geodetic(&self, p: &Vector3<f64>) -> Result<GeodeticDeg, SimError> {
        let g = self.enu.inverse(*p).map_err(|e| geo_err("position", e))?;
        Ok(GeodeticDeg {
            lat_deg: g.lat_deg,
            lon_deg: g.lon_deg,
            h_m: g.h_m,
        })
    }

    pub fn to_world(&self, g: &GeodeticDeg) -> Result<Vector3<f64>, SimError> {
        self.enu
            .forward(Geodetic::new(g.lat_deg, g.lon_deg, g.h_m))
            .map_err(|e| geo_err("position", e))
    }

    /// Heading/pitch/roll (degrees) of a world-frame rotation at `g`. Rotations are
    /// R = Rz(yaw) Ry(pitch) Rx(roll) about the world axes (the daemon's `rpy_deg`), so a
    /// positive pitch tips the x axis down; heading is clockwise from true north.
    pub fn heading_pitch_roll(
        &self,
        g: &GeodeticDeg,
        r: &UnitQuaternion<f64>,
    ) -> Result<[f64; 3], SimError> {
        let (roll, pitch, yaw) = r.euler_angles();
        let north = self
            .frame()
            .yaw_from_heading(Geodetic::new(g.lat_deg, g.lon_deg, g.h_m), 0.0)
            .map_err(|e| geo_err("heading", e))?;
        let heading = (north - yaw).to_degrees().rem_euclid(360.0);
        Ok([heading, pitch.to_degrees(), roll.to_degrees()])
    }

    /// The world pose of a surveyed position and heading/pitch/roll (inverse of the above).
    pub fn pose_from_survey(
        &self,
        g: &GeodeticDeg,
        heading_deg: f64,
        pitch_deg: f64,
        roll_deg: f64,
    ) -> Result<Isometry3<f64>, SimError> {
        let p = self.to_world(g)?;
        let yaw = self
            .frame()
            .yaw_from_heading(Geodetic::new(g.lat_deg, g.lon_deg, g.h_m), heading_deg)
            .map_err(|e| geo_err("heading", e))?;
        Ok(Isometry3::from_parts(
            Translation3::from(p),
            UnitQuaternion::from_euler_angles(roll_deg.to_radians(), pitch_deg.to_radians(), yaw),
        ))
    }
}

pub fn pose_of(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation;
    let t = iso.translation.vector;
    Pose {
        position_m: [t.x, t.y, t.z],
        rotation_wxyz: [q.w, q.i, q.j, q.k],
    }
}

pub fn iso_of(p: &Pose) -> Isometry3<f64> {
    let [w, x, y, z] = p.rotation_wxyz;
    Isometry3::from_parts(
        Translation3::from(Vector3::from(p.position_m)),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
    )
}
