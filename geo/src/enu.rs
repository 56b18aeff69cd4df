//! A local east-north-up tangent plane on GRS80, through ECEF: for sites outside Japan or
//! users who want metres from a surveyed origin without a map projection's scale factor.

use nalgebra::{Matrix3, Vector3};

use super::{GeoError, Geodetic};

const A: f64 = 6_378_137.0;
const F: f64 = 1.0 / 298.257_222_101;

/// The tangent plane at `origin`.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalEnu {
    origin: Geodetic,
    origin_ecef: Vector3<f64>,
    /// Rows are the east, north and up unit vectors in ECEF.
    ecef_to_enu: Matrix3<f64>,
}

fn e2() -> f64 {
    F * (2.0 - F)
}

fn to_ecef(g: Geodetic) -> Vector3<f64> {
    let (lat, lon) = (g.lat_deg.to_radians(), g.lon_deg.to_radians());
    let n = A / (1.0 - e2() * lat.sin().powi(2)).sqrt();
    Vector3::new(
        (n + g.h_m) * lat.cos() * lon.cos(),
        (n + g.h_m) * lat.cos() * lon.sin(),
        (n * (1.0 - e2()) + g.h_m) * lat.sin(),
    )
}

/// ECEF to geodetic by fixed-point iteration on latitude; it converges to well below a
/// micrometre in a few steps anywhere near the ellipsoid's surface.
fn from_ecef(p: Vector3<f64>) -> Geodetic {
    let lon = p.y.atan2(p.x);
    let r = p.x.hypot(p.y);
    let mut lat = p.z.atan2(r * (1.0 - e2()));
    let mut h = 0.0;
    for _ in 0..8 {
        let n = A / (1.0 - e2() * lat.sin().powi(2)).sqrt();
        h = r / lat.cos() - n;
        lat = p.z.atan2(r * (1.0 - e2() * n / (n + h)));
    }
    Geodetic::new(lat.to_degrees(), lon.to_degrees(), h)
}

impl LocalEnu {
    pub fn new(origin: Geodetic) -> Result<Self, GeoError> {
        origin.check()?;
        let (lat, lon) = (origin.lat_deg.to_radians(), origin.lon_deg.to_radians());
        let (sl, cl, so, co) = (lat.sin(), lat.cos(), lon.sin(), lon.cos());
        let ecef_to_enu = Matrix3::new(-so, co, 0.0, -sl * co, -sl * so, cl, cl * co, cl * so, sl);
        Ok(Self {
            origin,
            origin_ecef: to_ecef(origin),
            ecef_to_enu,
        })
    }

    pub fn origin(&self) -> Geodetic {
        self.origin
    }

    /// (east, north, up) metres from the origin.
    pub fn forward(&self, g: Geodetic) -> Result<Vector3<f64>, GeoError> {
        g.check()?;
        Ok(self.ecef_to_enu * (to_ecef(g) - self.origin_ecef))
    }

    pub fn inverse(&self, p: Vector3<f64>) -> Result<Geodetic, GeoError> {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(GeoError::NotFinite);
        }
        Ok(from_ecef(
            self.origin_ecef + self.ecef_to_enu.transpose() * p,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tokyo() -> LocalEnu {
        LocalEnu::new(Geodetic::new(35.681236, 139.767125, 40.0)).unwrap()
    }

    #[test]
    fn origin_is_zero_and_up_is_up() {
        let enu = tokyo();
        let o = enu.forward(enu.origin()).unwrap();
        assert!(o.norm() < 1e-6, "{o}");
        let above = enu
            .forward(Geodetic::new(35.681236, 139.767125, 140.0))
            .unwrap();
        assert!(
            (above - Vector3::new(0.0, 0.0, 100.0)).norm() < 1e-6,
            "{above}"
        );
    }

    #[test]
    fn north_and_east_steps_have_the_ellipsoids_radii() {
        let enu = tokyo();
        let lat = 35.681236f64.to_radians();
        // Meridian and prime-vertical radii of curvature at the origin's latitude.
        let w = (1.0 - e2() * lat.sin().powi(2)).sqrt();
        let m = A * (1.0 - e2()) / w.powi(3);
        let n = A / w;
        let d = 1e-4f64;
        let north = enu
            .forward(Geodetic::new(35.681236 + d, 139.767125, 40.0))
            .unwrap();
        let east = enu
            .forward(Geodetic::new(35.681236, 139.767125 + d, 40.0))
            .unwrap();
        assert!(
            (north.y - (m + 40.0) * d.to_radians()).abs() < 1e-3,
            "{north}"
        );
        assert!(
            (east.x - (n + 40.0) * lat.cos() * d.to_radians()).abs() < 1e-3,
            "{east}"
        );
    }

    #[test]
    fn inverse_round_trips_to_a_micrometre() {
        let enu = tokyo();
        for p in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1234.5, -876.25, 12.0),
            Vector3::new(-25_000.0, 40_000.0, -30.0),
        ] {
            let back = enu.forward(enu.inverse(p).unwrap()).unwrap();
            assert!((back - p).norm() < 1e-6, "{p} -> {back}");
        }
    }
}
