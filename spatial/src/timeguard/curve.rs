//! The curve analysis shared by every source of the time guarantee: per fixed frame, the mean
//! of clamped squared distances; the best frame, the ratio test against frames two or more
//! away, the parabola vertex through the best and its neighbours, and the vertex's sigma.
//!
//! A frame's mean pools two kinds of points: *shared* points scored in every frame (the
//! mobile points, so frame-to-frame differences cancel what does not move) and *own* points
//! scored in that frame only (the fixed frame's body points, a different set per frame). The
//! covariance of two frames' means has a shared part (sample covariance across the shared
//! points) and, on the diagonal, an own part (the own points' variance); the vertex sigma is
//! the delta method through that covariance.

/// n, sum and sum of squares of one frame's own clamped squared distances.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sums {
    pub n: usize,
    pub sum: f64,
    pub sum_sq: f64,
}

impl Sums {
    pub fn add(&mut self, x: f64) {
        self.n += 1;
        self.sum += x;
        self.sum_sq += x * x;
    }

    /// Population variance of the values.
    fn variance(&self) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let n = self.n as f64;
        (self.sum_sq / n - (self.sum / n).powi(2)).max(0.0)
    }
}

/// One frame of the curve.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveFrame {
    pub offset: i32,
    /// Clamped squared distance of each shared point, the same points in the same order in
    /// every frame of a curve.
    pub shared: Vec<f32>,
    pub own: Sums,
}

impl CurveFrame {
    fn n(&self) -> usize {
        self.shared.len() + self.own.n
    }

    fn shared_sum(&self) -> f64 {
        self.shared.iter().map(|&d| f64::from(d)).sum()
    }

    /// The frame's mean square; `None` when no point was scored in it.
    pub fn mean(&self) -> Option<f64> {
        let n = self.n();
        (n > 0).then(|| (self.shared_sum() + self.own.sum) / n as f64)
    }
}

/// What the curve says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurveFit {
    /// Offset of the best frame.
    pub best: i32,
    /// Best mean square over the best mean square two or more frames away (1 if none).
    pub ratio: f64,
    /// The parabola's vertex relative to `best`, in [-0.5, 0.5]; `None` when a neighbour is
    /// missing (minimum at the window's edge).
    pub refined: Option<f64>,
    /// One-sigma of the vertex (frame periods), at most 0.5; infinite without a parabola.
    pub sigma_frames: f64,
}

impl CurveFit {
    pub fn offset_frames(&self) -> f64 {
        f64::from(self.best) + self.refined.unwrap_or(0.0)
    }
}

/// Analyses `frames` sorted by offset. Frames without points are not candidates. `None` when
/// no frame has a point.
pub fn analyse(frames: &[CurveFrame]) -> Option<CurveFit> {
    let means: Vec<Option<f64>> = frames.iter().map(CurveFrame::mean).collect();
    let (bi, y0) = means
        .iter()
        .enumerate()
        .filter_map(|(i, m)| m.map(|m| (i, m)))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let best = frames.get(bi)?.offset;
    let rival = frames
        .iter()
        .zip(&means)
        .filter(|(f, _)| (f.offset - best).abs() >= 2)
        .filter_map(|(_, m)| *m)
        .fold(f64::INFINITY, f64::min);
    let ratio = if rival.is_finite() && rival > 0.0 {
        y0 / rival
    } else {
        1.0
    };
    let neighbour = |d: i32| {
        frames
            .iter()
            .zip(&means)
            .position(|(f, m)| f.offset == best + d && m.is_some())
    };
    let mut fit = CurveFit {
        best,
        ratio,
        refined: None,
        sigma_frames: f64::INFINITY,
    };
    let (Some(li), Some(ri)) = (neighbour(-1), neighbour(1)) else {
        return Some(fit);
    };
    let (Some(yl), Some(yr)) = (
        means.get(li).copied().flatten(),
        means.get(ri).copied().flatten(),
    ) else {
        return Some(fit);
    };
    let (a, b) = (yl - y0, yr - y0);
    fit.refined = Some(if a + b > 0.0 {
        (0.5 * (a - b) / (a + b)).clamp(-0.5, 0.5)
    } else {
        0.0
    });
    if let (Some(l), Some(c), Some(r)) = (frames.get(li), frames.get(bi), frames.get(ri)) {
        fit.sigma_frames = vertex_sigma(a, b, &covariance([l, c, r])).min(0.5);
    }
    Some(fit)
}

/// The 3 x 3 covariance of the means of frames l, c, r (see the module docs). Shared points
/// are taken as independent of each other, which neighbouring points on one object are not:
/// callers add a floor for that.
fn covariance(f: [&CurveFrame; 3]) -> [[f64; 3]; 3] {
    let ns = f[0]
        .shared
        .len()
        .min(f[1].shared.len())
        .min(f[2].shared.len());
    let total = f.map(|x| x.n() as f64);
    let shared_mean = f.map(|x| {
        if ns == 0 {
            0.0
        } else {
            x.shared.iter().take(ns).map(|&d| f64::from(d)).sum::<f64>() / ns as f64
        }
    });
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in i..3 {
            let mut v = 0.0;
            if ns > 0 {
                let s: f64 = f[i]
                    .shared
                    .iter()
                    .zip(&f[j].shared)
                    .take(ns)
                    .map(|(&x, &y)| {
                        (f64::from(x) - shared_mean[i]) * (f64::from(y) - shared_mean[j])
                    })
                    .sum();
                // n_s x the population covariance of the points.
                v += s;
            }
            if i == j {
                v += f[i].own.n as f64 * f[i].own.variance();
            }
            let d = total[i] * total[j];
            let v = if d > 0.0 { v / d } else { f64::INFINITY };
            c[i][j] = v;
            c[j][i] = v;
        }
    }
    c
}

/// One-sigma (frame periods) of the vertex 0.5 (a - b) / (a + b), with a = m(-1) - m(0) and
/// b = m(+1) - m(0), by the delta method through the means' covariance `c` (order -1, 0, +1).
fn vertex_sigma(a: f64, b: f64, c: &[[f64; 3]; 3]) -> f64 {
    let s = a + b;
    if s <= 0.0 {
        return f64::INFINITY;
    }
    let var_a = c[0][0] + c[1][1] - 2.0 * c[0][1];
    let var_b = c[2][2] + c[1][1] - 2.0 * c[2][1];
    let cov_ab = c[0][2] - c[0][1] - c[1][2] + c[1][1];
    // d vertex / da = b / s^2, d vertex / db = -a / s^2.
    let var = (b * b * var_a + a * a * var_b - 2.0 * a * b * cov_ab) / s.powi(4);
    if var.is_finite() {
        var.max(0.0).sqrt()
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn own(offset: i32, values: &[f64]) -> CurveFrame {
        let mut s = Sums::default();
        for &v in values {
            s.add(v);
        }
        CurveFrame {
            offset,
            shared: Vec::new(),
            own: s,
        }
    }

    #[test]
    fn a_parabola_gives_its_vertex_and_ratio() {
        // m(o) = (o - 0.3)^2 + 1 at o = -3..3: the vertex is at 0.3.
        let frames: Vec<CurveFrame> = (-3..=3)
            .map(|o| {
                let m = (f64::from(o) - 0.3).powi(2) + 1.0;
                own(o, &[m - 0.1, m + 0.1])
            })
            .collect();
        let fit = analyse(&frames).unwrap();
        assert_eq!(fit.best, 0);
        assert!((fit.offset_frames() - 0.3).abs() < 1e-9, "{fit:?}");
        // Best 1.09 over the smallest two away, m(2) = 3.89.
        assert!((fit.ratio - 1.09 / 3.89).abs() < 1e-9);
        assert!(fit.sigma_frames.is_finite() && fit.sigma_frames > 0.0);
    }

    #[test]
    fn own_variances_give_the_delta_method_sigma() {
        // Means 2, 1, 2 (vertex 0) with own-point variances 1 and n = 4 each: V(m) = 1/4.
        // a = b = 1; var_a = var_b = 1/2, cov_ab = V(m0) = 1/4;
        // var = (1/2 + 1/2 - 2/4) / 16 = 1/32.
        let frames = [
            own(-1, &[1.0, 3.0, 1.0, 3.0]),
            own(0, &[0.0, 2.0, 0.0, 2.0]),
            own(1, &[1.0, 3.0, 1.0, 3.0]),
        ];
        let fit = analyse(&frames).unwrap();
        assert_eq!(fit.refined, Some(0.0));
        assert!(
            (fit.sigma_frames - (1.0f64 / 32.0).sqrt()).abs() < 1e-12,
            "{fit:?}"
        );
    }

    #[test]
    fn shared_points_cancel_what_is_common_to_every_frame() {
        // Two shared points whose squared distances differ a lot between them but by the
        // same amount between frames: the differences have no scatter, so sigma is 0.
        let frame = |o: i32, add: f32| CurveFrame {
            offset: o,
            shared: vec![0.1 + add, 0.9 + add],
            own: Sums::default(),
        };
        let frames = [frame(-1, 0.2), frame(0, 0.0), frame(1, 0.2)];
        let fit = analyse(&frames).unwrap();
        assert!(fit.sigma_frames.abs() < 1e-6, "{fit:?}");
    }

    #[test]
    fn an_edge_minimum_and_empty_frames() {
        let frames = [own(-1, &[3.0]), own(0, &[2.0]), own(1, &[1.0])];
        let fit = analyse(&frames).unwrap();
        assert_eq!((fit.best, fit.refined), (1, None));
        assert!(fit.sigma_frames.is_infinite());
        // A frame without points is no candidate and no neighbour.
        let frames = [own(-1, &[]), own(0, &[1.0]), own(1, &[2.0])];
        let fit = analyse(&frames).unwrap();
        assert_eq!((fit.best, fit.refined), (0, None));
        assert_eq!(analyse(&[own(0, &[])]), None);
        assert_eq!(analyse(&[]), None);
    }
}
