//! The batch forward projection for the per-frame path: invalid points are counted and
//! skipped without stopping the batch, and the series run over several points at once so
//! that their independent dependency chains overlap.

use super::JprcsZone;
use crate::{BatchError, GeoError, Geodetic, GridPoint, small_arg};

impl JprcsZone {
    /// [`forward`](Self::forward) over a batch, for the per-frame path: `out[i]` is the grid
    /// position of `points[i]`. An invalid point does not stop the batch: its slot is set
    /// to NaN, every valid point is still projected, and the error counts the rejects and
    /// names the first.
    pub fn forward_many(
        &self,
        points: &[Geodetic],
        out: &mut [GridPoint],
    ) -> Result<(), BatchError> {
        if points.len() != out.len() {
            return Err(BatchError::Length {
                points: points.len(),
                out: out.len(),
            });
        }
        let mut rejects = Rejects::default();
        let mut pc = points.chunks_exact(LANES);
        let mut oc = out.chunks_exact_mut(LANES);
        for (chunk, (p, o)) in (&mut pc).zip(&mut oc).enumerate() {
            // The libm calls first, then the series for all lanes in one call-free loop: the
            // lanes' dependency chains are independent, so they overlap (or vectorise)
            // instead of each point waiting for the previous one's long chain.
            let (mut lat, mut dlon) = ([0.0; LANES], [0.0; LANES]);
            let (mut s, mut c) = ([0.0; LANES], [0.0; LANES]);
            let mut near = true;
            for (k, g) in p.iter().enumerate().take(LANES) {
                lat[k] = g.lat_deg.to_radians();
                dlon[k] = g.lon_deg.to_radians() - self.lon0;
                near &= g.check().is_ok() && dlon[k].abs() <= small_arg::SIN_VERS_MAX;
                (s[k], c[k]) = lat[k].sin_cos();
            }
            if near {
                for (k, (g, o)) in p.iter().zip(o.iter_mut()).enumerate().take(LANES) {
                    let (xi, eta) = self.xi_eta_near(lat[k], s[k], c[k], dlon[k]);
                    *o = self.grid(xi, eta, g.h_m);
                }
            } else {
                for (k, (g, o)) in p.iter().zip(o.iter_mut()).enumerate() {
                    *o = rejects.project(self, chunk * LANES + k, g);
                }
            }
        }
        let done = points.len() - pc.remainder().len();
        for (k, (g, o)) in pc.remainder().iter().zip(oc.into_remainder()).enumerate() {
            *o = rejects.project(self, done + k, g);
        }
        match rejects.first {
            None => Ok(()),
            Some((index, error)) => Err(BatchError::Rejected {
                rejected: rejects.count,
                index,
                error,
            }),
        }
    }
}

/// Points a batch step handles together; 8 keeps the lanes' arrays in registers and L1.
const LANES: usize = 8;

/// The rejected points of a batch: how many, and the first with its error.
#[derive(Default)]
struct Rejects {
    count: usize,
    first: Option<(usize, GeoError)>,
}

impl Rejects {
    /// One point by the single-point path; an invalid one is counted and gives NaN.
    fn project(&mut self, zone: &JprcsZone, index: usize, g: &Geodetic) -> GridPoint {
        match g.check() {
            Ok(()) => zone.forward_checked(*g),
            Err(e) => {
                self.count += 1;
                self.first.get_or_insert((index, e));
                GridPoint {
                    north_m: f64::NAN,
                    east_m: f64::NAN,
                    h_m: f64::NAN,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_lanes_and_single_points_agree_near_and_far_from_the_meridian() {
        let z = JprcsZone::new(9).unwrap();
        // 8-point chunks entirely near the meridian, chunks with far points, and a remainder.
        let pts: Vec<Geodetic> = (0..53)
            .map(|i| {
                let far = if (16..24).contains(&i) || i == 35 {
                    20.0
                } else {
                    0.0
                };
                Geodetic::new(
                    30.0 + 0.3 * f64::from(i),
                    139.0 + 0.05 * f64::from(i) + far,
                    1.0,
                )
            })
            .collect();
        let mut out = vec![
            GridPoint {
                north_m: 0.0,
                east_m: 0.0,
                h_m: 0.0
            };
            pts.len()
        ];
        z.forward_many(&pts, &mut out).unwrap();
        for (g, o) in pts.iter().zip(&out) {
            assert_eq!(*o, z.forward(*g).unwrap(), "{g:?}");
        }
    }

    #[test]
    fn forward_many_matches_forward_and_keeps_the_good_points() {
        let z = JprcsZone::new(9).unwrap();
        let pts = [
            Geodetic::new(35.7, 139.8, 1.0),
            Geodetic::new(f64::NAN, 139.8, 1.0),
            Geodetic::new(36.1, 140.2, 2.0),
            Geodetic::new(95.0, 139.8, 1.0),
        ];
        let mut out = [GridPoint {
            north_m: 0.0,
            east_m: 0.0,
            h_m: 0.0,
        }; 4];
        assert_eq!(
            z.forward_many(&pts, &mut out),
            Err(BatchError::Rejected {
                rejected: 2,
                index: 1,
                error: GeoError::NotFinite
            })
        );
        assert_eq!(out[0], z.forward(pts[0]).unwrap());
        assert_eq!(out[2], z.forward(pts[2]).unwrap());
        assert!(out[1].north_m.is_nan() && out[3].east_m.is_nan());
        assert_eq!(
            z.forward_many(&pts[..1], &mut out),
            Err(BatchError::Length { points: 1, out: 4 })
        );
        assert_eq!(z.forward_many(&pts[..1], &mut out[..1]), Ok(()));
    }
}
