//! The forward series' arithmetic: geodetic latitude and longitude difference to the
//! ellipsoidal Transverse Mercator (xi, eta). Near the central meridian it needs no libm call
//! beyond sin/cos of the latitude, which the caller supplies so that a batch can make all its
//! calls first and then run this call-free code over several independent points.

use super::{JprcsZone, clenshaw_complex};
use crate::small_arg;

impl JprcsZone {
    /// (sigma, sinh b, cosh b - 1) for sin/cos of the latitude, where
    /// b = e atanh(e sin(lat)) takes the sphere's isometric latitude to the ellipsoid's and
    /// sigma = cos(lat) tan(chi), chi the conformal latitude: cosh and sinh of b enter
    /// instead of `powf` or `atanh`.
    #[inline(always)]
    fn conformal_sigma(&self, s: f64) -> (f64, f64, f64) {
        let y = s * s;
        let k = &self.conformal;
        // Estrin's scheme: the chain from s to sigma is on the critical path of every point.
        let (y2, y4) = (y * y, y * y * y * y);
        let p = (k[0] + k[1] * y) + y2 * (k[2] + k[3] * y) + y4 * ((k[4] + k[5] * y) + y2 * k[6]);
        let (sinh_b, coshm1_b) = small_arg::sinh_coshm1_tiny(s * p);
        (s * (1.0 + coshm1_b) - sinh_b, sinh_b, coshm1_b)
    }

    /// (xi, eta) for |dlon| <= `small_arg::SIN_VERS_MAX` (5.7 deg, beyond any zone's use):
    /// `s`, `c` are sin and cos of `lat`; radians throughout.
    #[inline(always)]
    pub(super) fn xi_eta_near(&self, lat: f64, s: f64, c: f64, dlon: f64) -> (f64, f64) {
        let (sigma, sinh_b, coshm1_b) = self.conformal_sigma(s);
        let (sin_l, vers_l) = small_arg::sin_vers(dlon);
        let cos_l = 1.0 - vers_l;
        let x = c * cos_l;
        // xi' = atan(sigma / x) written as lat + atan(gamma) by the atan difference formula,
        // with 1 - cos(dlon) and cosh(b) - 1 entering directly so that nothing cancels;
        // |gamma| < 0.007, the series' domain.
        let gamma = c * (s * (coshm1_b + vers_l) - sinh_b) / (c * x + s * sigma);
        let xi1 = lat + small_arg::atan_small(gamma);
        // sin(dlon) cos(chi); |u| <= |sin(dlon)| < 0.1, atanh_small's domain.
        let u = sin_l * c / (c * c + sigma * sigma).sqrt();
        self.krueger(xi1, small_arg::atanh_small(u), x, sigma, u)
    }

    /// (xi, eta) for any longitude difference, by libm.
    pub(super) fn xi_eta_general(&self, lat: f64, dlon: f64) -> (f64, f64) {
        let (s, c) = lat.sin_cos();
        let (sigma, _, _) = self.conformal_sigma(s);
        let (sin_l, cos_l) = dlon.sin_cos();
        let x = c * cos_l;
        let u = sin_l * c / (c * c + sigma * sigma).sqrt();
        self.krueger(sigma.atan2(x), u.atanh(), x, sigma, u)
    }

    /// The spherical (xi', eta') to the ellipsoid's (xi, eta): tan(xi') = sigma / x and
    /// u = tanh(eta') give the double angles by algebra, and the six Krueger terms are
    /// summed by Clenshaw on the complex angle 2(xi' + i eta').
    #[inline(always)]
    fn krueger(&self, xi1: f64, eta1: f64, x: f64, sigma: f64, u: f64) -> (f64, f64) {
        let rho2 = x * x + sigma * sigma;
        let (s2, c2) = (2.0 * x * sigma / rho2, (x * x - sigma * sigma) / rho2);
        let w = 1.0 - u * u;
        let (sh2, ch2) = (2.0 * u / w, (1.0 + u * u) / w);
        let (dxi, deta) = clenshaw_complex(&self.alpha, s2, c2, sh2, ch2);
        (xi1 + dxi, eta1 + deta)
    }
}
