//! Truncated Taylor series for the few functions the projection needs at small arguments only
//! (a zone's longitude span, the conformal-latitude shift): a libm call pays for range
//! reduction and special cases that these arguments never need. No crate offers
//! fixed-domain kernels like these; each states its domain and is tested against libm.

/// Largest |x| for which [`sin_vers`] is accurate to an ulp or so (about 5.7 deg).
pub(crate) const SIN_VERS_MAX: f64 = 0.1;

/// Horner evaluation of `c[0] + c[1] x + c[2] x^2 + ...`.
#[inline(always)]
fn horner<const N: usize>(x: f64, c: &[f64; N]) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * x + k)
}

/// (sin x, 1 - cos x) for |x| <= [`SIN_VERS_MAX`]. The versine is returned instead of the
/// cosine because the projection needs 1 - cos of the longitude difference without the
/// cancellation of computing it from the cosine. The first omitted terms are below 3e-19
/// relative.
#[inline(always)]
pub(crate) fn sin_vers(x: f64) -> (f64, f64) {
    const SIN: [f64; 5] = [1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0];
    // (1 - cos x) / (x^2 / 2).
    const VERS: [f64; 6] = [
        1.0,
        -1.0 / 12.0,
        1.0 / 360.0,
        -1.0 / 20_160.0,
        1.0 / 1_814_400.0,
        -1.0 / 239_500_800.0,
    ];
    let x2 = x * x;
    (x * horner(x2, &SIN), 0.5 * x2 * horner(x2, &VERS))
}

/// atan x for |x| <= 0.02; the first omitted term is below 2e-23.
#[inline(always)]
pub(crate) fn atan_small(x: f64) -> f64 {
    const C: [f64; 5] = [1.0, -1.0 / 3.0, 1.0 / 5.0, -1.0 / 7.0, 1.0 / 9.0];
    x * horner(x * x, &C)
}

/// atanh x for |x| <= 0.1; the first omitted term is below 6e-19 relative. Estrin's
/// scheme, since the projection's eta waits on it.
#[inline(always)]
pub(crate) fn atanh_small(x: f64) -> f64 {
    let y = x * x;
    let (y2, y4) = (y * y, y * y * y * y);
    let lo = (1.0 + y / 3.0) + y2 * (1.0 / 5.0 + y / 7.0);
    let hi = (1.0 / 9.0 + y / 11.0) + y2 * (1.0 / 13.0 + y / 15.0);
    x * (lo + y4 * (hi + y4 / 17.0))
}

/// (sinh x, cosh x - 1) for |x| <= 0.01 (the GRS80 e atanh(e sin(lat)) is below 0.0068);
/// omitted terms below 3e-17 relative.
#[inline(always)]
pub(crate) fn sinh_coshm1_tiny(x: f64) -> (f64, f64) {
    let x2 = x * x;
    let sinh = x * (1.0 + x2 * (1.0 / 6.0 + x2 / 120.0));
    let coshm1 = 0.5 * x2 * (1.0 + x2 * (1.0 / 12.0 + x2 / 360.0));
    (sinh, coshm1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(max: f64) -> impl Iterator<Item = f64> {
        (-1000..=1000).map(move |i| max * f64::from(i) / 1000.0)
    }

    /// Within `rel` (a few ulps: both the series and the reference round).
    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(f64::MIN_POSITIVE)
    }

    #[test]
    fn sin_vers_matches_libm_over_its_domain() {
        for x in grid(SIN_VERS_MAX) {
            let (s, v) = sin_vers(x);
            assert!(close(s, x.sin(), 1e-15), "sin {x}: {s} vs {}", x.sin());
            // libm's 1 - cos loses digits to cancellation; 2 sin^2(x/2) does not.
            let v_ref = 2.0 * (x / 2.0).sin().powi(2);
            assert!(close(v, v_ref, 1e-15), "vers {x}: {v} vs {v_ref}");
        }
    }

    #[test]
    fn atan_and_atanh_match_libm_over_their_domains() {
        for x in grid(0.02) {
            assert!(close(atan_small(x), x.atan(), 1e-15), "atan {x}");
        }
        for x in grid(0.1) {
            assert!(close(atanh_small(x), x.atanh(), 1e-15), "atanh {x}");
        }
    }

    #[test]
    fn sinh_and_cosh_match_libm_over_their_domain() {
        for x in grid(0.01) {
            let (sh, chm1) = sinh_coshm1_tiny(x);
            assert!(close(sh, x.sinh(), 1e-15), "sinh {x}");
            // cosh x - 1 = 2 sinh^2(x/2), free of cancellation.
            let ref_chm1 = 2.0 * (x / 2.0).sinh().powi(2);
            assert!(
                close(chm1, ref_chm1, 1e-15),
                "cosh-1 {x}: {chm1} vs {ref_chm1}"
            );
        }
    }
}
