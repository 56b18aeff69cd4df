//! Georeferencing: JGD2011 geodetic coordinates to the map frame, either a Japan Plane
//! Rectangular CS zone or a local east-north-up tangent plane. Internally a map point is
//! (east, north, up); the JPRCS's own axis order (X north, Y east) appears only at the edges.

mod enu;
mod jprcs;
mod small_arg;

pub use enu::LocalEnu;
pub use jprcs::JprcsZone;

use nalgebra::Vector3;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeoError {
    #[error("JPRCS zone {0} does not exist (zones are 1..=19, EPSG:6669-6687)")]
    Zone(u8),
    #[error("latitude {0} deg is outside -90..=90")]
    Latitude(f64),
    #[error("longitude {0} deg is outside -180..=360")]
    Longitude(f64),
    #[error("a coordinate is not a finite number")]
    NotFinite,
}

/// Why [`JprcsZone::forward_many`] did not project every point of a batch.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BatchError {
    #[error("{points} points but room for {out} results")]
    Length { points: usize, out: usize },
    #[error(
        "{rejected} point(s) not projected (their results are NaN); the first, index {index}: {error}"
    )]
    Rejected {
        rejected: usize,
        index: usize,
        error: GeoError,
    },
}

/// A JGD2011 (GRS80) geodetic position; `h_m` is ellipsoidal height, not height above MSL.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub h_m: f64,
}

impl Geodetic {
    pub const fn new(lat_deg: f64, lon_deg: f64, h_m: f64) -> Self {
        Self {
            lat_deg,
            lon_deg,
            h_m,
        }
    }

    fn check(&self) -> Result<(), GeoError> {
        if !(self.lat_deg.is_finite() && self.lon_deg.is_finite() && self.h_m.is_finite()) {
            return Err(GeoError::NotFinite);
        }
        if !(-90.0..=90.0).contains(&self.lat_deg) {
            return Err(GeoError::Latitude(self.lat_deg));
        }
        if !(-180.0..=360.0).contains(&self.lon_deg) {
            return Err(GeoError::Longitude(self.lon_deg));
        }
        Ok(())
    }
}

/// A JPRCS grid position in the CRS's own terms: X is northing, Y is easting, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridPoint {
    pub north_m: f64,
    pub east_m: f64,
    pub h_m: f64,
}

/// The frame the 4D map is kept in.
#[derive(Clone, Debug, PartialEq)]
pub enum MapFrame {
    Jprcs(JprcsZone),
    Enu(LocalEnu),
}

impl MapFrame {
    /// (east, north, up) in metres.
    pub fn to_map(&self, g: Geodetic) -> Result<Vector3<f64>, GeoError> {
        match self {
            Self::Jprcs(z) => z
                .forward(g)
                .map(|p| Vector3::new(p.east_m, p.north_m, p.h_m)),
            Self::Enu(e) => e.forward(g),
        }
    }

    pub fn from_map(&self, p: Vector3<f64>) -> Result<Geodetic, GeoError> {
        match self {
            Self::Jprcs(z) => z.inverse(GridPoint {
                north_m: p.y,
                east_m: p.x,
                h_m: p.z,
            }),
            Self::Enu(e) => e.inverse(p),
        }
    }

    /// The map-frame yaw (counter-clockwise from map east, radians) of a direction whose
    /// heading at `g` is `heading_deg` clockwise from true north. The difference from the
    /// naive 90 deg - heading is the meridian convergence: up to about 1 deg at a JPRCS zone
    /// edge, which at 100 m is 1.7 m — too much to ignore for a roadside scanner's pose.
    pub fn yaw_from_heading(&self, g: Geodetic, heading_deg: f64) -> Result<f64, GeoError> {
        // Grid direction of true north at g, from a 1e-6 deg (about 0.1 m) step: the error of
        // the difference quotient is far below a microradian.
        let a = self.to_map(g)?;
        let b = self.to_map(Geodetic {
            lat_deg: g.lat_deg + 1e-6,
            ..g
        })?;
        let north_yaw = (b.y - a.y).atan2(b.x - a.x);
        Ok(north_yaw - heading_deg.to_radians())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn heading_north_on_the_central_meridian_is_map_north() {
        let f = MapFrame::Jprcs(JprcsZone::new(9).unwrap());
        let g = Geodetic::new(35.6, 139.0 + 50.0 / 60.0, 40.0);
        let yaw = f.yaw_from_heading(g, 0.0).unwrap();
        assert!((yaw - FRAC_PI_2).abs() < 1e-9, "{yaw}");
        let east = f.yaw_from_heading(g, 90.0).unwrap();
        assert!(east.abs() < 1e-9, "{east}");
    }

    #[test]
    fn convergence_east_of_the_central_meridian_matches_the_spherical_estimate() {
        let f = MapFrame::Jprcs(JprcsZone::new(9).unwrap());
        let g = Geodetic::new(35.0, 140.5, 0.0);
        let gamma = FRAC_PI_2 - f.yaw_from_heading(g, 0.0).unwrap();
        // True north leans west of grid north east of the meridian: gamma ~ dlon sin(lat).
        let approx = (140.5f64 - (139.0 + 50.0 / 60.0)).to_radians() * 35f64.to_radians().sin();
        assert!((gamma + approx).abs() < 1e-4, "{gamma} vs {approx}");
    }

    #[test]
    fn bad_coordinates_are_errors() {
        let z = JprcsZone::new(9).unwrap();
        assert_eq!(
            z.forward(Geodetic::new(91.0, 139.0, 0.0)),
            Err(GeoError::Latitude(91.0))
        );
        assert_eq!(
            z.forward(Geodetic::new(f64::NAN, 139.0, 0.0)),
            Err(GeoError::NotFinite)
        );
    }
}
