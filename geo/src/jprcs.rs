//! The Japan Plane Rectangular Coordinate System (JGD2011, EPSG:6669-6687): Transverse
//! Mercator on GRS80 with k0 = 0.9999, computed with the Krueger n-series to sixth order,
//! the method the GSI publishes (Kawase 2011). No crate does this without PROJ's C library,
//! and the series is short; it is checked against PROJ's answers for all 19 zones.

mod batch;
mod kernel;

use super::{GeoError, Geodetic, GridPoint, small_arg};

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

/// The coefficients of e atanh(e s) as a series in s (see `JprcsZone::conformal`); the
/// first omitted one, e^16 / 15, is below 3e-19.
fn conformal_coefficients(e: f64) -> [f64; 7] {
    let e2 = e * e;
    let mut c = [0.0; 7];
    let mut power = e2;
    for (k, ck) in c.iter_mut().enumerate() {
        *ck = power / (2 * k + 1) as f64;
        power *= e2;
    }
    c
}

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
    /// e^(2k+2) / (2k+1), k = 0..7 (e the first eccentricity): e atanh(e s) = s P(s^2),
    /// the shift from the isometric latitude of the sphere to the ellipsoid's.
    conformal: [f64; 7],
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
            conformal: conformal_coefficients(2.0 * n.sqrt() / (1.0 + n)),
        };
        let (s0, c0) = z.lat0.sin_cos();
        z.origin_xi = z.xi_eta_near(z.lat0, s0, c0, 0.0).0;
        Ok(z)
    }

    pub fn zone(&self) -> u8 {
        self.zone
    }

    /// EPSG code of the zone's projected CRS.
    pub fn epsg(&self) -> u32 {
        6668 + u32::from(self.zone)
    }

    /// Geodetic JGD2011 to grid (northing X, easting Y); height passes through. For many
    /// points [`forward_many`](Self::forward_many) is about twice as fast.
    pub fn forward(&self, g: Geodetic) -> Result<GridPoint, GeoError> {
        g.check()?;
        Ok(self.forward_checked(g))
    }

    #[inline(always)]
    fn forward_checked(&self, g: Geodetic) -> GridPoint {
        let (lat, dlon) = (g.lat_deg.to_radians(), g.lon_deg.to_radians() - self.lon0);
        let (xi, eta) = if dlon.abs() <= small_arg::SIN_VERS_MAX {
            let (s, c) = lat.sin_cos();
            self.xi_eta_near(lat, s, c, dlon)
        } else {
            self.xi_eta_general(lat, dlon)
        };
        self.grid(xi, eta, g.h_m)
    }

    #[inline(always)]
    fn grid(&self, xi: f64, eta: f64, h_m: f64) -> GridPoint {
        GridPoint {
            north_m: self.k0_a * (xi - self.origin_xi),
            east_m: self.k0_a * eta,
            h_m,
        }
    }

    /// Grid (northing X, easting Y) back to geodetic JGD2011.
    pub fn inverse(&self, p: GridPoint) -> Result<Geodetic, GeoError> {
        if !(p.north_m.is_finite() && p.east_m.is_finite() && p.h_m.is_finite()) {
            return Err(GeoError::NotFinite);
        }
        let xi = p.north_m / self.k0_a + self.origin_xi;
        let eta = p.east_m / self.k0_a;
        // Spherical (xi', eta') = zeta - sum beta_j sin(2 j zeta), one Clenshaw sum.
        let (sin_xi, cos_xi) = xi.sin_cos();
        let (s2, c2) = (2.0 * sin_xi * cos_xi, (cos_xi - sin_xi) * (cos_xi + sin_xi));
        let (sh2, ch2) = sinh_cosh(2.0 * eta);
        let (dxi, deta) = clenshaw_complex(&self.beta, s2, c2, sh2, ch2);
        let eta1 = eta - deta;
        let (sin_xi1, cos_xi1) = turned_back(sin_xi, cos_xi, xi, dxi);
        let (sinh_eta1, cosh_eta1) = sinh_cosh(eta1);
        // Conformal latitude chi: sin(chi) = sin(xi') / cosh(eta'), and
        // cosh^2 - sin^2 = cos^2 + sinh^2 gives cos(chi) without cancellation. (`hypot`'s
        // overflow care is not needed: cosh(eta') itself would overflow first.)
        let h = (cos_xi1 * cos_xi1 + sinh_eta1 * sinh_eta1).sqrt();
        let chi = sin_xi1.atan2(h);
        let d = cosh_eta1 * cosh_eta1;
        let (s2chi, c2chi) = (2.0 * sin_xi1 * h / d, (h * h - sin_xi1 * sin_xi1) / d);
        let lat = chi + clenshaw_real(&self.delta, s2chi, c2chi);
        let lon = self.lon0 + sinh_eta1.atan2(cos_xi1);
        let g = Geodetic {
            lat_deg: lat.to_degrees(),
            lon_deg: lon.to_degrees(),
            h_m: p.h_m,
        };
        g.check()?;
        Ok(g)
    }
}

/// (sin, cos) of xi - dxi from those of xi. Inside a zone dxi is below 0.001 rad, so a
/// rotation by the small-angle series replaces a second sin/cos call.
#[inline(always)]
fn turned_back(sin_xi: f64, cos_xi: f64, xi: f64, dxi: f64) -> (f64, f64) {
    if dxi.abs() <= small_arg::SIN_VERS_MAX {
        let (sin_d, vers_d) = small_arg::sin_vers(dxi);
        let cos_d = 1.0 - vers_d;
        (
            sin_xi * cos_d - cos_xi * sin_d,
            cos_xi * cos_d + sin_xi * sin_d,
        )
    } else {
        (xi - dxi).sin_cos()
    }
}

/// (sinh x, cosh x) from one `exp_m1`, exact in relative terms near zero too.
fn sinh_cosh(x: f64) -> (f64, f64) {
    let m = x.exp_m1();
    let half = 0.5 * m / (m + 1.0);
    (half * (m + 2.0), 1.0 + half * m)
}

/// sum_j k_j sin(j theta) for the complex theta = a + i b, given sin a, cos a, sinh b,
/// cosh b; returns (real, imaginary). Clenshaw's recurrence
/// b_j = k_j + 2 cos(theta) b_(j+1) - b_(j+2), sum = b_1 sin(theta), costs one complex
/// multiply a term instead of a sin/cosh pair.
#[inline(always)]
pub(crate) fn clenshaw_complex(k: &[f64; 6], s2: f64, c2: f64, sh2: f64, ch2: f64) -> (f64, f64) {
    let (ar, ai) = (2.0 * c2 * ch2, -2.0 * s2 * sh2);
    let (mut b1r, mut b1i, mut b2r, mut b2i) = (0.0, 0.0, 0.0, 0.0);
    for &kj in k.iter().rev() {
        let b0r = ar * b1r - ai * b1i - b2r + kj;
        let b0i = ar * b1i + ai * b1r - b2i;
        (b2r, b2i, b1r, b1i) = (b1r, b1i, b0r, b0i);
    }
    let (sr, si) = (s2 * ch2, c2 * sh2);
    (sr * b1r - si * b1i, sr * b1i + si * b1r)
}

/// sum_j k_j sin(j theta) for a real theta given by its sin and cos.
fn clenshaw_real(k: &[f64; 6], s: f64, c: f64) -> f64 {
    let a = 2.0 * c;
    let (mut b1, mut b2) = (0.0, 0.0);
    for &kj in k.iter().rev() {
        (b2, b1) = (b1, a * b1 - b2 + kj);
    }
    b1 * s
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
    fn near_meridian_series_agree_with_the_libm_branch() {
        let z = JprcsZone::new(9).unwrap();
        let mut worst = 0.0f64;
        for i in -180..=180 {
            let lat = (f64::from(i) * 0.5).to_radians();
            let (s, c) = lat.sin_cos();
            for j in -100..=100 {
                let dlon = small_arg::SIN_VERS_MAX * f64::from(j) / 100.0;
                let (xf, ef) = z.xi_eta_near(lat, s, c, dlon);
                let (xl, el) = z.xi_eta_general(lat, dlon);
                worst = worst.max((xf - xl).abs()).max((ef - el).abs());
            }
        }
        // 1e-15 rad of xi or eta is 6 nm on the grid.
        assert!(worst < 1e-15, "{worst:e}");
    }

    #[test]
    fn inverse_undoes_forward_far_from_the_meridian_too() {
        let z = JprcsZone::new(9).unwrap();
        for (lat, lon) in [
            (36.0, 139.8),
            (-45.0, 150.0),
            (89.0, 170.0),
            (0.0, 120.0),
            (30.0, 129.0),
        ] {
            let g = Geodetic::new(lat, lon, 5.0);
            let back = z.inverse(z.forward(g).unwrap()).unwrap();
            assert!(
                (back.lat_deg - lat).abs() < 1e-9 && (back.lon_deg - lon).abs() < 1e-9,
                "{g:?} -> {back:?}"
            );
        }
    }

    #[test]
    fn turning_xi_back_by_rotation_matches_sin_cos_on_both_sides_of_the_limit() {
        for xi in [-1.5, -0.7, 0.0, 0.3, 0.62, 1.2, 1.57] {
            let (s, c) = f64::sin_cos(xi);
            for k in -110..=110 {
                let dxi = small_arg::SIN_VERS_MAX * f64::from(k) / 100.0;
                let (st, ct) = turned_back(s, c, xi, dxi);
                let (sr, cr) = (xi - dxi).sin_cos();
                assert!(
                    (st - sr).abs() < 1e-15 && (ct - cr).abs() < 1e-15,
                    "{xi} {dxi}"
                );
            }
        }
    }

    #[test]
    fn unknown_zone_is_an_error() {
        assert!(matches!(JprcsZone::new(0), Err(GeoError::Zone(0))));
        assert!(matches!(JprcsZone::new(20), Err(GeoError::Zone(20))));
    }
}
