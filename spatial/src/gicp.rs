//! G-ICP (Segal et al. 2009, as in small_gicp): plane-regularised per-point covariances,
//! the distribution-to-distribution cost r^T (C_t + R C_s R^T)^-1 r over nearest-point
//! correspondences within a maximum distance (found in the target's cell grid),
//! Levenberg-Marquardt steps on SE(3). The result carries its diagnostics and the position
//! guarantee's verdict.

use std::num::NonZero;

use nalgebra::{Isometry3, Matrix3, Matrix6, Vector3, Vector6};
use rayon::prelude::*;
use thiserror::Error;

use crate::cellgrid::CellGrid;
use crate::cloud::{Point, bounds};
use crate::covariance::plane_covariances;
pub use crate::degeneracy::{Degeneracy, Direction};
use crate::degeneracy::{analyse_holding, pin_axis};
use crate::se3::{exp, skew};
use crate::voxel::VoxelGrid;

/// How a cloud is prepared for G-ICP (small_gicp's `preprocess_points`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GicpPrep {
    /// Voxel leaf (m) of the downsampling; 0 keeps the points as they are.
    pub voxel: f32,
    /// Neighbours for each point's covariance.
    pub k: usize,
}

/// A cloud that cannot be prepared.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
pub enum GicpError {
    #[error("G-ICP voxel leaf {0} m is not positive and finite")]
    Voxel(f32),
    #[error("G-ICP needs k >= 3 neighbours for a covariance, got {0}")]
    Neighbours(usize),
    #[error("G-ICP cloud has {points} finite points after downsampling, needs at least {needed}")]
    TooFewPoints { points: usize, needed: usize },
}

/// A downsampled, indexed cloud with plane-regularised covariances: source or target.
pub struct GicpCloud {
    grid: CellGrid,
    covs: Vec<Matrix3<f64>>,
}

impl GicpCloud {
    /// Downsamples, indexes and estimates covariances.
    pub fn new(points: &[Point], prep: &GicpPrep) -> Result<Self, GicpError> {
        let k = NonZero::new(prep.k)
            .filter(|k| k.get() >= 3)
            .ok_or(GicpError::Neighbours(prep.k))?;
        let pts = if prep.voxel == 0.0 {
            points.to_vec()
        } else {
            let mut grid = VoxelGrid::new(prep.voxel).ok_or(GicpError::Voxel(prep.voxel))?;
            let mut out = Vec::new();
            grid.downsample(points, &mut out);
            out
        };
        // A first guess of the cell; the grid is rebuilt when the sampled spacing calls for
        // a cell outside 0.7-1.4 times it (the search time is flat within about that:
        // measured on the street pair from 0.65 to 1.3 times the chosen cell).
        let provisional = if prep.voxel > 0.0 {
            PROVISIONAL_CELL_PER_VOXEL * prep.voxel
        } else {
            typical_spacing(&pts)
        };
        let coarse = CellGrid::new(pts, provisional).ok_or(GicpError::TooFewPoints {
            points: 0,
            needed: k.get(),
        })?;
        if coarse.points().len() < k.get() {
            return Err(GicpError::TooFewPoints {
                points: coarse.points().len(),
                needed: k.get(),
            });
        }
        let cell = CELL_PER_KTH_DISTANCE * kth_distance(&coarse, k.get(), 64.0 * provisional);
        let grid = if cell > 0.0 && !(0.7..1.4).contains(&(cell / coarse.cell())) {
            CellGrid::new(coarse.points().to_vec(), cell).unwrap_or(coarse)
        } else {
            coarse
        };
        let covs = plane_covariances(&grid, k, GRID_SEARCH_CELLS * grid.cell());
        Ok(Self { grid, covs })
    }

    /// The prepared (downsampled, finite) points, in the grid's cell order.
    pub fn points(&self) -> &[Point] {
        self.grid.points()
    }

    /// One regularised covariance per point of [`Self::points`].
    pub fn covariances(&self) -> &[Matrix3<f64>] {
        &self.covs
    }
}

/// Grid cell edge per median k-th neighbour distance: the 3 x 3 x 3 cells around a point
/// then usually hold its k neighbours. The street pair (`benches/gicp.rs`) keeps its first
/// 1 m grid from 0.8 to 1.3 alike; a Livox frame at 0.1 m leaves (`benches/roadside.rs`,
/// 20th neighbour at 0.6 m) took 61 ms of CPU to prepare with a 0.4 m cell (0.8: the
/// first grid kept) and 44 ms with 0.6 m (1.0), 42 ms from 1.1 up.
const CELL_PER_KTH_DISTANCE: f32 = 1.0;

/// The street pair's voxelised clouds (0.25 m) have their 20th neighbour at 1.3 m: a cell
/// of four voxels.
const PROVISIONAL_CELL_PER_VOXEL: f32 = 4.0;

/// The covariances' grid search radius in cells; a point without k neighbours that close
/// is searched in the KD-tree.
const GRID_SEARCH_CELLS: f32 = 6.0;

/// A first cell edge for a cloud of unknown sampling: the edge of a cube per point of its
/// bounding box, as if the points filled it (surfaces are denser than that).
fn typical_spacing(points: &[Point]) -> f32 {
    let Some((lo, hi)) = bounds(points) else {
        return 1.0;
    };
    let volume: f64 = (0..3)
        .map(|a| (f64::from(hi[a]) - f64::from(lo[a])).max(1e-3))
        .product();
    ((volume / points.len().max(1) as f64).cbrt() as f32).max(1e-3)
}

/// Median distance to the k-th neighbour over up to 64 evenly spread points (searched
/// within `radius`); 0 when none has k neighbours there.
fn kth_distance(grid: &CellGrid, k: usize, radius: f32) -> f32 {
    let points = grid.points();
    let step = (points.len() / 64).max(1);
    let mut scratch = Vec::new();
    let mut kth: Vec<f32> = points
        .iter()
        .step_by(step)
        .filter_map(|p| {
            grid.knn_within_into(p, radius, k, &mut scratch);
            (scratch.len() == k).then(|| scratch.iter().map(|n| n.d2()).fold(0.0, f32::max))
        })
        .collect();
    if kth.is_empty() {
        return 0.0;
    }
    let mid = kth.len() / 2;
    kth.select_nth_unstable_by(mid, f32::total_cmp);
    kth[mid].sqrt()
}

/// Registration and verdict settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gicp {
    /// Correspondences farther apart than this (m) are not used.
    pub max_correspondence: f64,
    pub max_iterations: usize,
    /// Converged when a step rotates less than this (rad) ...
    pub rotation_eps: f64,
    /// ... and translates less than this (m).
    pub translation_eps: f64,
    /// Verdict: inliers / source points at least this.
    pub min_inlier_ratio: f64,
    /// Verdict: the smallest relative eigenvalue of the normalised Hessian at least this.
    pub min_relative_eigenvalue: f64,
}

impl Default for Gicp {
    /// small_gicp's settings of the reference run (2 m correspondences, 20 iterations,
    /// 0.1 deg / 1 mm convergence) and verdict thresholds set on the street, plane and
    /// corridor of `tests/gicp.rs`.
    fn default() -> Self {
        Self {
            max_correspondence: 2.0,
            max_iterations: 20,
            rotation_eps: 0.1f64.to_radians(),
            translation_eps: 1e-3,
            min_inlier_ratio: 0.3,
            min_relative_eigenvalue: 0.02,
        }
    }
}

/// Why a registration is not a position guarantee.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PositionReason {
    TooFewInliers {
        ratio: f64,
        required: f64,
    },
    NotConverged {
        iterations: usize,
    },
    /// The cost barely constrains `direction`: its relative eigenvalue is below `required`.
    Degenerate {
        direction: Direction,
        relative_eigenvalue: f64,
        required: f64,
    },
}

/// The position guarantee.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PositionVerdict {
    Guaranteed,
    NotGuaranteed(PositionReason),
}

/// A registration result with its diagnostics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Registration {
    /// p_target = T p_source.
    pub t_target_source: Isometry3<f64>,
    /// Gauss-Newton Hessian of the last linearisation, ordered [rotation; translation] of a
    /// right perturbation T exp(delta) (small_gicp's information matrix).
    pub information: Matrix6<f64>,
    /// Covariance of that perturbation: the inverse information scaled by the cost per
    /// residual degree of freedom (the regularised covariances fix the shape of the
    /// Mahalanobis metric, not its scale). `None` when the Hessian is singular.
    pub covariance: Option<Matrix6<f64>>,
    pub inliers: usize,
    pub source_points: usize,
    pub inlier_ratio: f64,
    pub iterations: usize,
    pub converged: bool,
    /// Sum of r^T M r over the inliers at the last linearisation.
    pub error: f64,
    pub degeneracy: Degeneracy,
    pub verdict: PositionVerdict,
    /// The information before any axis was held, and the inliers' centroid (source frame)
    /// it is analysed about: what [`Registration::degeneracy_given`] reads.
    pub information_free: Matrix6<f64>,
    pub centroid: Vector3<f64>,
}

impl Registration {
    /// The degeneracy analysis of the other directions when `bounded` are known by other
    /// means, besides the directions the registration held (`held`).
    pub fn degeneracy_given(&self, held: &[Direction], bounded: &[Direction]) -> Degeneracy {
        let mut axes = [false; 6];
        for d in held.iter().chain(bounded) {
            axes[d.axis()] = true;
        }
        analyse_holding(
            &self.information_free,
            &self.centroid,
            self.degeneracy.lever_m,
            &axes,
        )
    }
}

impl Linearised {
    /// Takes the held axes out of the system: each one's row and column of H become a unit
    /// row scaled by the largest diagonal element of its own kind (rotation or translation,
    /// whose units differ), so the step along it is zero and the degeneracy analysis neither
    /// picks it nor measures the others against it; its gradient becomes zero.
    fn hold(&mut self, held: &[bool; 6]) {
        self.h_free = self.h;
        for i in (0..6).filter(|&i| held[i]) {
            let kind = if i < 3 { 0..3 } else { 3..6 };
            let d = kind
                .filter(|&k| !held[k])
                .map(|k| self.h_free[(k, k)])
                .fold(0.0, f64::max);
            pin_axis(&mut self.h, i, if d > 0.0 { d } else { 1.0 });
            self.b[i] = 0.0;
        }
    }
}

struct Linearised {
    h: Matrix6<f64>,
    /// H before an axis was held: what the degeneracy analysis reads.
    h_free: Matrix6<f64>,
    b: Vector6<f64>,
    error: f64,
    inliers: usize,
    centroid: Vector3<f64>,
    /// RMS distance of the inliers from the x, y and z axes through their centroid.
    spread: [f64; 3],
}

impl Gicp {
    /// Registers `source` onto `target` starting from `initial` (T_target_source).
    pub fn register(
        &self,
        target: &GicpCloud,
        source: &GicpCloud,
        initial: &Isometry3<f64>,
    ) -> Registration {
        self.register_holding(target, source, initial, &[])
    }

    /// As [`Self::register`], but the `held` directions of the right perturbation (source
    /// frame) keep their values from `initial`: the remedy of Zhang, Kaess and Singh
    /// (ICRA 2016) for a degenerate direction, where the cost has no say and a step along
    /// it only follows noise. The caller must know that direction from elsewhere; the
    /// degeneracy check looks at the other five.
    pub fn register_holding(
        &self,
        target: &GicpCloud,
        source: &GicpCloud,
        initial: &Isometry3<f64>,
        held: &[Direction],
    ) -> Registration {
        let mut hold = [false; 6];
        for d in held {
            hold[d.axis()] = true;
        }
        let mut t = *initial;
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(source.points().len());
        let mut lambda = 1e-6;
        let mut converged = false;
        let mut iterations = 0;
        // The previous correspondence of each source point, to start its search from.
        let mut hints = vec![NO_HINT; source.points().len()];
        let mut lin = self.linearise(target, source, &t, &mut pairs, &mut hints);
        lin.hold(&hold);
        for _ in 0..self.max_iterations {
            iterations += 1;
            // Levenberg-Marquardt on the current correspondences: damp until the cost drops.
            let mut accepted = None;
            for _ in 0..10 {
                let damped = lin.h + Matrix6::identity() * lambda;
                let Some(delta) = damped.cholesky().map(|c| c.solve(&(-lin.b))) else {
                    lambda *= 10.0;
                    continue;
                };
                let candidate = t * exp(&delta);
                if self.evaluate(target, source, &candidate, &pairs) <= lin.error {
                    lambda = (lambda / 10.0).max(1e-9);
                    accepted = Some((candidate, delta));
                    break;
                }
                lambda *= 10.0;
            }
            let Some((next, delta)) = accepted else {
                // No step lowers the cost: already at the minimum of this linearisation.
                converged = true;
                break;
            };
            t = next;
            let small = delta.fixed_rows::<3>(0).norm() < self.rotation_eps
                && delta.fixed_rows::<3>(3).norm() < self.translation_eps;
            if small {
                converged = true;
                break;
            }
            lin = self.linearise(target, source, &t, &mut pairs, &mut hints);
            lin.hold(&hold);
        }
        self.result(t, &lin, source.points().len(), iterations, converged, &hold)
    }

    fn result(
        &self,
        t: Isometry3<f64>,
        lin: &Linearised,
        source_points: usize,
        iterations: usize,
        converged: bool,
        held: &[bool; 6],
    ) -> Registration {
        let inlier_ratio = lin.inliers as f64 / source_points.max(1) as f64;
        let dof = (3 * lin.inliers).saturating_sub(6).max(1) as f64;
        let covariance = lin.h.try_inverse().map(|inv| inv * (lin.error / dof));
        let degeneracy = analyse_holding(&lin.h_free, &lin.centroid, lin.spread, held);
        let verdict = if inlier_ratio < self.min_inlier_ratio {
            PositionVerdict::NotGuaranteed(PositionReason::TooFewInliers {
                ratio: inlier_ratio,
                required: self.min_inlier_ratio,
            })
        } else if degeneracy.relative_eigenvalues[0] < self.min_relative_eigenvalue {
            // Before "not converged": sliding along an unconstrained direction is what keeps
            // a degenerate problem from converging, and the direction is the useful answer.
            PositionVerdict::NotGuaranteed(PositionReason::Degenerate {
                direction: degeneracy.weakest,
                relative_eigenvalue: degeneracy.relative_eigenvalues[0],
                required: self.min_relative_eigenvalue,
            })
        } else if !converged {
            PositionVerdict::NotGuaranteed(PositionReason::NotConverged { iterations })
        } else {
            PositionVerdict::Guaranteed
        };
        Registration {
            t_target_source: t,
            information: lin.h,
            covariance,
            inliers: lin.inliers,
            source_points,
            inlier_ratio,
            iterations,
            converged,
            error: lin.error,
            degeneracy,
            verdict,
            information_free: lin.h_free,
            centroid: lin.centroid,
        }
    }

    /// Finds correspondences at `t` (kept in `pairs`) and accumulates H, b and the cost.
    /// The source is cut into fixed blocks of [`BLOCK`] points that are linearised in
    /// parallel and summed in block order, so the result has the same bits on any number of
    /// threads (replays must be reproducible).
    fn linearise(
        &self,
        target: &GicpCloud,
        source: &GicpCloud,
        t: &Isometry3<f64>,
        pairs: &mut Vec<(u32, u32)>,
        hints: &mut [u32],
    ) -> Linearised {
        pairs.clear();
        let points = source.points();
        let blocks: Vec<Block> = if target.points().is_empty() {
            Vec::new()
        } else {
            points
                .par_chunks(BLOCK)
                .zip(source.covs.par_chunks(BLOCK))
                .zip(hints.par_chunks(BLOCK))
                .enumerate()
                .map(|(k, ((p, c), h))| self.linearise_block(target, t, k * BLOCK, p, c, h))
                .collect()
        };
        let mut acc = Sums::default();
        for block in &blocks {
            acc.add(&block.sums);
            pairs.extend_from_slice(&block.pairs);
        }
        hints.fill(NO_HINT);
        for &(i, j) in pairs.iter() {
            if let Some(h) = hints.get_mut(i as usize) {
                *h = j;
            }
        }
        let Sums {
            h_rr,
            h_rt,
            h_tt,
            b_r,
            b_t,
            error,
            sum,
            sum_sq,
        } = acc;
        let mut h = Matrix6::zeros();
        h.fixed_view_mut::<3, 3>(0, 0).copy_from(&h_rr);
        h.fixed_view_mut::<3, 3>(0, 3).copy_from(&h_rt);
        h.fixed_view_mut::<3, 3>(3, 0).copy_from(&h_rt.transpose());
        h.fixed_view_mut::<3, 3>(3, 3).copy_from(&h_tt);
        let mut b = Vector6::zeros();
        b.fixed_rows_mut::<3>(0).copy_from(&b_r);
        b.fixed_rows_mut::<3>(3).copy_from(&b_t);
        let n = pairs.len().max(1) as f64;
        let centroid = sum / n;
        let var = (sum_sq / n - centroid.component_mul(&centroid)).map(|v| v.max(0.0));
        let spread = [
            (var.y + var.z).sqrt(),
            (var.x + var.z).sqrt(),
            (var.x + var.y).sqrt(),
        ];
        Linearised {
            h,
            h_free: h,
            b,
            error,
            inliers: pairs.len(),
            centroid,
            spread,
        }
    }

    /// One block of source points, the first of which has index `first`.
    fn linearise_block(
        &self,
        target: &GicpCloud,
        t: &Isometry3<f64>,
        first: usize,
        points: &[Point],
        covs: &[Matrix3<f64>],
        hints: &[u32],
    ) -> Block {
        let r = t.rotation.to_rotation_matrix().into_inner();
        let tr = t.translation.vector;
        let max_distance = self.max_correspondence as f32;
        let rt = r.transpose();
        // Blocks of H and b. In the source frame J = R [[p]x, -I], so with
        // M' = R^T M R = (R^T C_t R + C_s)^-1 and r' = R^T r the blocks are [p]x^T M' [p]x,
        // -[p]x^T M', M' and [p]x^T M' r', -M' r': a third fewer flops than the 3x6 form.
        let mut s = Sums::default();
        let mut pairs = Vec::with_capacity(points.len());
        for (i, ((p, cs), &hint)) in points.iter().zip(covs).zip(hints).enumerate() {
            let ps = to_vec(p);
            let q = r * ps + tr;
            let query = [q.x as f32, q.y as f32, q.z as f32];
            let Some((j, _)) = target
                .grid
                .nearest_within_hinted(&query, max_distance, hint)
            else {
                continue;
            };
            let (Some(pt), Some(ct)) =
                (target.points().get(j as usize), target.covs.get(j as usize))
            else {
                continue;
            };
            let Some((m, res)) = source_frame_terms(&r, &rt, &q, pt, cs, ct) else {
                continue;
            };
            let px = skew(&ps);
            let a = px.transpose() * m;
            let m_res = m * res;
            s.h_rr += a * px;
            s.h_rt -= a;
            s.h_tt += m;
            s.b_r += a * res;
            s.b_t -= m_res;
            s.error += res.dot(&m_res);
            s.sum += ps;
            s.sum_sq += ps.component_mul(&ps);
            pairs.push(((first + i) as u32, j));
        }
        Block { sums: s, pairs }
    }

    /// The cost at `t` over fixed correspondences.
    fn evaluate(
        &self,
        target: &GicpCloud,
        source: &GicpCloud,
        t: &Isometry3<f64>,
        pairs: &[(u32, u32)],
    ) -> f64 {
        let r = t.rotation.to_rotation_matrix().into_inner();
        let rt = r.transpose();
        let tr = t.translation.vector;
        // Blocks summed in order, as in `linearise`: the same bits on any number of threads.
        let block_error = |block: &[(u32, u32)]| {
            let mut error = 0.0;
            for &(i, j) in block {
                let (Some(ps), Some(cs), Some(pt), Some(ct)) = (
                    source.points().get(i as usize),
                    source.covs.get(i as usize),
                    target.points().get(j as usize),
                    target.covs.get(j as usize),
                ) else {
                    continue;
                };
                let q = r * to_vec(ps) + tr;
                let Some((m, res)) = source_frame_terms(&r, &rt, &q, pt, cs, ct) else {
                    continue;
                };
                error += res.dot(&(m * res));
            }
            error
        };
        let errors: Vec<f64> = pairs.par_chunks(BLOCK).map(block_error).collect();
        errors.iter().sum()
    }
}

/// No previous correspondence (see [`CellGrid::nearest_within_hinted`]).
const NO_HINT: u32 = u32::MAX;

/// Source points per block of the parallel linearisation: a few hundred microseconds of
/// work, enough to keep the scheduling cost small, and 20-50 blocks for a roadside frame.
const BLOCK: usize = 512;

/// The sums of one block's correspondences (H in blocks, b, the cost, the inlier moments).
#[derive(Clone, Copy)]
struct Sums {
    h_rr: Matrix3<f64>,
    h_rt: Matrix3<f64>,
    h_tt: Matrix3<f64>,
    b_r: Vector3<f64>,
    b_t: Vector3<f64>,
    error: f64,
    sum: Vector3<f64>,
    sum_sq: Vector3<f64>,
}

impl Default for Sums {
    fn default() -> Self {
        Sums {
            h_rr: Matrix3::zeros(),
            h_rt: Matrix3::zeros(),
            h_tt: Matrix3::zeros(),
            b_r: Vector3::zeros(),
            b_t: Vector3::zeros(),
            error: 0.0,
            sum: Vector3::zeros(),
            sum_sq: Vector3::zeros(),
        }
    }
}

impl Sums {
    fn add(&mut self, o: &Sums) {
        self.h_rr += o.h_rr;
        self.h_rt += o.h_rt;
        self.h_tt += o.h_tt;
        self.b_r += o.b_r;
        self.b_t += o.b_t;
        self.error += o.error;
        self.sum += o.sum;
        self.sum_sq += o.sum_sq;
    }
}

/// One block's sums and its correspondences (source index, target index).
struct Block {
    sums: Sums,
    pairs: Vec<(u32, u32)>,
}

/// One correspondence in the source frame: M' = (R^T C_t R + C_s)^-1 and r' = R^T (p_t - q)
/// with q = R p_s + t the transformed source point; `None` when the sum is singular.
#[inline]
fn source_frame_terms(
    r: &Matrix3<f64>,
    rt: &Matrix3<f64>,
    q: &Vector3<f64>,
    pt: &Point,
    cs: &Matrix3<f64>,
    ct: &Matrix3<f64>,
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let m = (rt * ct * r + cs).try_inverse()?;
    Some((m, rt * (to_vec(pt) - q)))
}

#[inline]
fn to_vec(p: &Point) -> Vector3<f64> {
    Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}
