//! The Japan Plane Rectangular Coordinate System (JGD2011, EPSG:6669-6687): Transverse
//! Mercator on GRS80 with k0 = 0.9999, computed with the Krueger n-series to sixth order,
//! the method the GSI publishes (Kawase 2011). No crate does this without PROJ's C library,
//! and the series is short; it is checked against PROJ's answers for all 19 zones.

use super::{GeoError, Geodetic, GridPoint};

/// GRS80 semi-major axis, metres.
const A_GRS80: f64 = 6_378_137.0;
/// GRS80 inverse flattening.
const INV_F_GRS80: f64 = 298.257_222_101;
const K0: f64 = 0.9999;

/// Zone origins (latitude, longitude) in degrees, zone I first, as published by the GSI
/// (MLIT notice No. 9 of 2002).
const ORIGINS_DEG: [(f64, f64); 19] = [
    (33.0, 129.0 + 30.0 / 60.0),
    (33.0, 131.0),
    (36.0, 132.0 + 10.0 / 60.0),
    (33.0, 133.0 + 30.0 / 60.0),
    (36.0, 134.0 + 20.0 / 60.0),
    (36.0, 136.0),
    (36.0, 137.0 + 10.0 / 60.0),
    (36.0, 138.0 + 30.0 / 60.0),
    (36.0, 139.0 + 50.0 / 60.0),
    (40.0, 140.0 + 50.0 / 60.0),
    (44.0, 140.0 + 15.0 / 60.0),
    (44.0, 142.0 + 15.0 / 60.0),
    (44.0, 144.0 + 15.0 / 60.0),
    (26.0, 142.0),
    (26.0, 127.0 + 30.0 / 60.0),
    (26.0, 124.0),
    (26.0, 131.0),
    (20.0, 136.0),
    (26.0, 154.0),
];

/// One zone of the JPRCS, with the series coefficients precomputed.
#[derive(Clone, Debug, PartialEq)]
pub struct JprcsZone {
    zone: u8,
    lat0: f64,
    lon0: f64,
    /// k0 times the rectifying radius.
    k0_a: f64,
    /// Grid northing of the zone origin on the central meridian's conformal sphere.
    origin_xi: f64,
    alpha: [f64; 6],
    beta: [f64; 6],
    delta: [f64; 6],
    /// 2 sqrt(n) / (1 + n): the first eccentricity.
    e: f64,
}

impl JprcsZone {
    /// Zone `1..=19` (I..XIX).
    pub fn new(zone: u8) -> Result<Self, GeoError> {
        let &(lat0, lon0) = ORIGINS_DEG
            .get(usize::from(zone).wrapping_sub(1))
            .ok_or(GeoError::Zone(zone))?;
        let f = 1.0 / INV_F_GRS80;
        let n = f / (2.0 - f);
        let (n2, n3) = (n * n, n * n * n);
        let (n4, n5, n6) = (n3 * n, n3 * n2, n3 * n3);
        let rect = A_GRS80 / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0 + n6 / 256.0);
        let alpha = [
            n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0 - 127.0 * n5 / 288.0
                + 7891.0 * n6 / 37800.0,
            13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0 + 281.0 * n5 / 630.0
                - 1_983_433.0 * n6 / 1_935_360.0,
            61.0 * n3 / 240.0 - 103.0 * n4 / 140.0
                + 15061.0 * n5 / 26880.0
                + 167_603.0 * n6 / 181_440.0,
            49561.0 * n4 / 161_280.0 - 179.0 * n5 / 168.0 + 6_601_661.0 * n6 / 7_257_600.0,
            34729.0 * n5 / 80640.0 - 3_418_889.0 * n6 / 1_995_840.0,
            212_378_941.0 * n6 / 319_334_400.0,
        ];
        let beta = [
            n / 2.0 - 2.0 * n2 / 3.0 + 37.0 * n3 / 96.0 - n4 / 360.0 - 81.0 * n5 / 512.0
                + 96199.0 * n6 / 604_800.0,
            n2 / 48.0 + n3 / 15.0 - 437.0 * n4 / 1440.0 + 46.0 * n5 / 105.0
                - 1_118_711.0 * n6 / 3_870_720.0,
            17.0 * n3 / 480.0 - 37.0 * n4 / 840.0 - 209.0 * n5 / 4480.0 + 5569.0 * n6 / 90720.0,
            4397.0 * n4 / 161_280.0 - 11.0 * n5 / 504.0 - 830_251.0 * n6 / 7_257_600.0,
            4583.0 * n5 / 161_280.0 - 108_847.0 * n6 / 3_991_680.0,
            20_648_693.0 * n6 / 638_668_800.0,
        ];
        let delta = [
            2.0 * n - 2.0 * n2 / 3.0 - 2.0 * n3 + 116.0 * n4 / 45.0 + 26.0 * n5 / 45.0
                - 2854.0 * n6 / 675.0,
            7.0 * n2 / 3.0 - 8.0 * n3 / 5.0 - 227.0 * n4 / 45.0
                + 2704.0 * n5 / 315.0
                + 2323.0 * n6 / 945.0,
            56.0 * n3 / 15.0 - 136.0 * n4 / 35.0 - 1262.0 * n5 / 105.0 + 73814.0 * n6 / 2835.0,
            4279.0 * n4 / 630.0 - 332.0 * n5 / 35.0 - 399_572.0 * n6 / 14175.0,
            4174.0 * n5 / 315.0 - 144_838.0 * n6 / 6237.0,
            601_676.0 * n6 / 22275.0,
        ];
        let mut z = Self {
            zone,
            lat0: lat0.to_radians(),
            lon0: lon0.to_radians(),
            k0_a: K0 * rect,
            origin_xi: 0.0,
            alpha,
            beta,
            delta,
            e: 2.0 * n.sqrt() / (1.0 + n),
        };
        z.origin_xi = z.forward_xi_eta(z.lat0, 0.0).0;
        Ok(z)
    }

    pub fn zone(&self) -> u8 {
        self.zone
    }

    /// EPSG code of the zone's projected CRS.
    pub fn epsg(&self) -> u32 {
        6668 + u32::from(self.zone)
    }

    /// Ellipsoidal (xi, eta) on the Transverse Mercator of the series, for a latitude and a
    /// longitude difference from the central meridian, both in radians.
    ///
    /// Written for speed (the map projects every point of every frame): the conformal
    /// latitude takes one `powf` instead of two `atanh` and a `sinh`, the double-angle
    /// functions of xi' and eta' come from algebra instead of `sin`/`cosh` calls, and the six
    /// series terms are summed by Clenshaw's recurrence on the complex angle 2(xi' + i eta').
    fn forward_xi_eta(&self, lat: f64, dlon: f64) -> (f64, f64) {
        let e = self.e;
        let s = lat.sin();
        let (sin_l, cos_l) = dlon.sin_cos();
        // q = exp(atanh(s) - e atanh(e s)); t = sinh(ln q) is tan of the conformal latitude.
        let q = ((1.0 + s) / (1.0 - s)).sqrt() * ((1.0 - e * s) / (1.0 + e * s)).powf(e / 2.0);
        let t = 0.5 * (q - 1.0 / q);
        let xi1 = t.atan2(cos_l);
        let u = sin_l / (1.0 + t * t).sqrt();
        // r = exp(2 eta'), since eta' = atanh(u).
        let r = (1.0 + u) / (1.0 - u);
        let eta1 = 0.5 * r.ln();
        let rho2 = t * t + cos_l * cos_l;
        let (s2, c2) = (2.0 * t * cos_l / rho2, (cos_l * cos_l - t * t) / rho2);
        let (sh2, ch2) = (0.5 * (r - 1.0 / r), 0.5 * (r + 1.0 / r));
        // Clenshaw: sum_j alpha_j sin(j theta) = b1 sin(theta), theta = 2 zeta' (complex).
        let (ar, ai) = (2.0 * c2 * ch2, -2.0 * s2 * sh2);
        let (mut b1r, mut b1i, mut b2r, mut b2i) = (0.0, 0.0, 0.0, 0.0);
        for a in self.alpha.iter().rev() {
            let b0r = ar * b1r - ai * b1i - b2r + a;
            let b0i = ar * b1i + ai * b1r - b2i;
            (b2r, b2i, b1r, b1i) = (b1r, b1i, b0r, b0i);
        }
        let (sr, si) = (s2 * ch2, c2 * sh2);
        (xi1 + sr * b1r - si * b1i, eta1 + sr * b1i + si * b1r)
    }

    /// Geodetic JGD2011 to grid (northing X, easting Y); height passes through.
    pub fn forward(&self, g: Geodetic) -> Result<GridPoint, GeoError> {
        g.check()?;
        let (xi, eta) =
            self.forward_xi_eta(g.lat_deg.to_radians(), g.lon_deg.to_radians() - self.lon0);
        Ok(GridPoint {
            north_m: self.k0_a * (xi - self.origin_xi),
            east_m: self.k0_a * eta,
            h_m: g.h_m,
        })
    }

    /// Grid (northing X, easting Y) back to geodetic JGD2011.
    pub fn inverse(&self, p: GridPoint) -> Result<Geodetic, GeoError> {
        if !(p.north_m.is_finite() && p.east_m.is_finite() && p.h_m.is_finite()) {
            return Err(GeoError::NotFinite);
        }
        let xi = p.north_m / self.k0_a + self.origin_xi;
        let eta = p.east_m / self.k0_a;
        let (mut xi1, mut eta1) = (xi, eta);
        for (j, b) in self.beta.iter().enumerate() {
            let k = 2.0 * (j as f64 + 1.0);
            xi1 -= b * (k * xi).sin() * (k * eta).cosh();
            eta1 -= b * (k * xi).cos() * (k * eta).sinh();
        }
        let chi = (xi1.sin() / eta1.cosh()).asin();
        let mut lat = chi;
        for (j, d) in self.delta.iter().enumerate() {
            lat += d * (2.0 * (j as f64 + 1.0) * chi).sin();
        }
        let lon = self.lon0 + eta1.sinh().atan2(xi1.cos());
        let g = Geodetic {
            lat_deg: lat.to_degrees(),
            lon_deg: lon.to_degrees(),
            h_m: p.h_m,
        };
        g.check()?;
        Ok(g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zone_origins_map_to_zero() {
        for zone in 1..=19 {
            let z = JprcsZone::new(zone).unwrap();
            let (lat, lon) = ORIGINS_DEG[usize::from(zone) - 1];
            let p = z.forward(Geodetic::new(lat, lon, 12.5)).unwrap();
            assert!(
                p.north_m.abs() < 1e-9 && p.east_m.abs() < 1e-9,
                "zone {zone}: {p:?}"
            );
            assert_eq!(p.h_m, 12.5);
        }
    }

    #[test]
    fn unknown_zone_is_an_error() {
        assert!(matches!(JprcsZone::new(0), Err(GeoError::Zone(0))));
        assert!(matches!(JprcsZone::new(20), Err(GeoError::Zone(20))));
    }
}
