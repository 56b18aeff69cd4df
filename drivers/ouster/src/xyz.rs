//! Range image -> Cartesian points in the sensor frame (ouster.md section 6.1, the SDK's
//! `make_xyz_lut`), on the staggered image, f32, metres, NaN where there is no return.
//!
//! The per-pixel direction `d(u, v)` and offset `o(u, v)` of the SDK lookup table are stored
//! factored into row terms and column terms (exact by the angle-addition identity): with
//! `c = cos(theta_e(v))`, `s = sin(theta_e(v))` and the row's beam angles,
//! `R d = c * p_u + s * q_u + z_u` and `R (r d + o) + t = (r - n) * R d + k_v`.
//! That is 6 floats per row and 5 per column instead of 6 per pixel: the tables stay in L1
//! and `compute` streams only the range in and x/y/z out, which is what makes it fast.

use std::f64::consts::TAU;

use crate::metadata::SensorInfo;

const MM_TO_M: f64 = 0.001;

/// Precomputed geometry of one sensor; `compute` turns ranges into points.
#[derive(Clone, Debug, PartialEq)]
pub struct XyzLut {
    width: usize,
    height: usize,
    /// (r - n) in metres = r_mm * 0.001 - n_m.
    n_m: f32,
    /// Per row, per sensor axis: coefficient of cos(theta_e), of sin(theta_e), constant.
    row_c: Vec<[f32; 3]>,
    row_s: Vec<[f32; 3]>,
    row_z: Vec<[f32; 3]>,
    /// Per column: cos(theta_e), sin(theta_e).
    col_cos: Vec<f32>,
    col_sin: Vec<f32>,
    /// Per column, per axis: offset of the beam origin in the sensor frame, metres.
    col_off: [Vec<f32>; 3],
}

impl XyzLut {
    /// Builds the tables from beam angles, `beam_to_lidar_transform` (or the beam origin
    /// offset it defaults to) and `lidar_to_sensor_transform`. Missing angles count as 0.
    pub fn new(info: &SensorInfo) -> XyzLut {
        let h = info.format.pixels_per_column;
        let w = info.format.columns_per_frame.max(1);
        let b2l = &info.beam_to_lidar_transform;
        let bx = b2l[3];
        let bz = b2l[11];
        let n = if bz != 0.0 { bx.hypot(bz) } else { bx };
        let l2s = &info.lidar_to_sensor_transform;
        let r = |k: usize, j: usize| l2s[4 * k + j];
        let t = [l2s[3], l2s[7], l2s[11]];

        let mut row_c = Vec::with_capacity(h);
        let mut row_s = Vec::with_capacity(h);
        let mut row_z = Vec::with_capacity(h);
        for u in 0..h {
            let az = info.beam_azimuth_angles.get(u).copied().unwrap_or(0.0);
            let alt = info.beam_altitude_angles.get(u).copied().unwrap_or(0.0);
            let theta_a = -TAU * az / 360.0;
            let phi = TAU * alt / 360.0;
            // d = (c A - s B, s A + c B, Z) in the lidar frame.
            let a = theta_a.cos() * phi.cos();
            let b = theta_a.sin() * phi.cos();
            let z = phi.sin();
            row_c.push(std::array::from_fn(|k| (r(k, 0) * a + r(k, 1) * b) as f32));
            row_s.push(std::array::from_fn(|k| (r(k, 1) * a - r(k, 0) * b) as f32));
            row_z.push(std::array::from_fn(|k| (r(k, 2) * z) as f32));
        }

        let mut col_cos = Vec::with_capacity(w);
        let mut col_sin = Vec::with_capacity(w);
        let mut col_off: [Vec<f32>; 3] = std::array::from_fn(|_| Vec::with_capacity(w));
        for v in 0..w {
            let theta_e = TAU * (1.0 - v as f64 / w as f64);
            let (s, c) = theta_e.sin_cos();
            col_cos.push(c as f32);
            col_sin.push(s as f32);
            // R (bx c, bx s, bz) + t, in metres.
            for (k, off) in col_off.iter_mut().enumerate() {
                let o = r(k, 0) * bx * c + r(k, 1) * bx * s + r(k, 2) * bz + t[k];
                off.push((o * MM_TO_M) as f32);
            }
        }

        XyzLut {
            width: w,
            height: h,
            n_m: (n * MM_TO_M) as f32,
            row_c,
            row_s,
            row_z,
            col_cos,
            col_sin,
            col_off,
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    /// Unit ray of pixel (row, staggered col) in the sensor frame (the SDK's direction
    /// rotated by lidar_to_sensor).
    pub fn direction(&self, row: usize, col: usize) -> Option<[f32; 3]> {
        let (c, s) = (*self.col_cos.get(col)?, *self.col_sin.get(col)?);
        let (pc, ps, pz) = (self.row_c.get(row)?, self.row_s[row], self.row_z[row]);
        Some(std::array::from_fn(|k| c * pc[k] + s * ps[k] + pz[k]))
    }

    /// Sensor-frame point, metres, of a range of 0 along the ray (`offset` of the SDK LUT,
    /// rotated and translated): point = range_m * direction + offset.
    pub fn offset(&self, row: usize, col: usize) -> Option<[f32; 3]> {
        let d = self.direction(row, col)?;
        Some(std::array::from_fn(|k| {
            self.col_off[k][col] - self.n_m * d[k]
        }))
    }

    /// Points of a staggered, row-major range image (index row * W + col), in metres in the
    /// sensor frame; NaN where range == 0. Works for either return (range or range2).
    /// Only whole rows present in all four slices (and in the table) are written.
    pub fn compute(&self, range_mm: &[u32], x: &mut [f32], y: &mut [f32], z: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { self.compute_avx2(range_mm, x, y, z) };
            return;
        }
        self.compute_rows(range_mm, x, y, z);
    }

    /// `compute_rows` with 8-wide vectors where the CPU has them (the build targets baseline
    /// x86-64, whose SSE2 gives 4). The same operations in the same order, no FMA
    /// contraction, so the points are bit for bit those of the SSE2 path.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn compute_avx2(&self, range_mm: &[u32], x: &mut [f32], y: &mut [f32], z: &mut [f32]) {
        self.compute_rows(range_mm, x, y, z);
    }

    #[inline(always)]
    fn compute_rows(&self, range_mm: &[u32], x: &mut [f32], y: &mut [f32], z: &mut [f32]) {
        let w = self.width;
        let rows = range_mm.len().min(x.len()).min(y.len()).min(z.len()) / w;
        let rows = rows.min(self.height);
        let n_m = self.n_m;
        let rows_iter = range_mm
            .chunks_exact(w)
            .zip(x.chunks_exact_mut(w))
            .zip(y.chunks_exact_mut(w))
            .zip(z.chunks_exact_mut(w))
            .take(rows)
            .enumerate();
        for (u, (((rr, xr), yr), zr)) in rows_iter {
            let (pc, ps, pz) = (self.row_c[u], self.row_s[u], self.row_z[u]);
            // The first few points go separately so the vector stores of the rest start on
            // a 32-byte boundary of `x` (a `Vec` from malloc starts 16 bytes into a line, so
            // otherwise every other store straddles two lines). Each point is computed on its
            // own, so the split does not change a bit.
            let head = (xr.as_ptr() as usize).wrapping_neg() % 32 / size_of::<f32>();
            let head = head.min(w);
            let (r0, r1) = rr.split_at(head);
            let (x0, x1) = xr.split_at_mut(head);
            let (y0, y1) = yr.split_at_mut(head);
            let (z0, z1) = zr.split_at_mut(head);
            for (from, r, [xo, yo, zo]) in [(0, r0, [x0, y0, z0]), (head, r1, [x1, y1, z1])] {
                let cols = from..w;
                compute_row(
                    r,
                    [xo, yo, zo],
                    (&self.col_cos[cols.clone()], &self.col_sin[cols.clone()]),
                    [
                        &self.col_off[0][cols.clone()],
                        &self.col_off[1][cols.clone()],
                        &self.col_off[2][cols],
                    ],
                    (pc, ps, pz),
                    n_m,
                );
            }
        }
    }
}

/// One image row, all three axes per point: the range is converted once and the column's
/// cos/sin are shared by the axes. Straight-line multiply-adds and a select over
/// equal-length slices, which the compiler vectorises.
#[inline(always)]
fn compute_row(
    range: &[u32],
    [xo, yo, zo]: [&mut [f32]; 3],
    (cos, sin): (&[f32], &[f32]),
    [ox, oy, oz]: [&[f32]; 3],
    (pc, ps, pz): ([f32; 3], [f32; 3], [f32; 3]),
    n_m: f32,
) {
    const MM: f32 = 0.001;
    const NAN_BITS: u32 = 0x7FC0_0000;
    let w = range.len();
    let (xo, yo, zo) = (&mut xo[..w], &mut yo[..w], &mut zo[..w]);
    let (cos, sin, ox, oy, oz) = (&cos[..w], &sin[..w], &ox[..w], &oy[..w], &oz[..w]);
    for v in 0..w {
        let r = range[v];
        // Ranges are at most 20 bits; through i32 the conversion is one instruction.
        let t = (r as i32) as f32 * MM - n_m;
        let (c, s) = (cos[v], sin[v]);
        let x = t * (c * pc[0] + s * ps[0] + pz[0]) + ox[v];
        let y = t * (c * pc[1] + s * ps[1] + pz[1]) + oy[v];
        let z = t * (c * pc[2] + s * ps[2] + pz[2]) + oz[v];
        // No return -> NaN, branch-free (OR-ing a quiet-NaN pattern makes any float NaN), so
        // the loop vectorises instead of branching per point.
        let nan = u32::from(r == 0).wrapping_neg() & NAN_BITS;
        xo[v] = f32::from_bits(x.to_bits() | nan);
        yo[v] = f32::from_bits(y.to_bits() | nan);
        zo[v] = f32::from_bits(z.to_bits() | nan);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metadata::{LidarMode, LidarProfile};

    /// The dispatching `compute` (AVX2 where the CPU has it) and the baseline path give the
    /// same bits, so the output does not depend on the machine.
    #[test]
    fn vector_widths_agree_bit_for_bit() {
        let mode = LidarMode {
            columns: 512,
            fps: 10,
        };
        let info = SensorInfo::os1(32, mode, LidarProfile::Rng19Rfl8Sig16Nir16)
            .build()
            .unwrap();
        let lut = XyzLut::new(&info);
        let n = 32 * 512;
        let range: Vec<u32> = (0..n as u32)
            .map(|i| if i % 7 == 0 { 0 } else { i * 7919 % 300_000 })
            .collect();
        let mut a = [vec![0f32; n], vec![0f32; n], vec![0f32; n]];
        let mut b = a.clone();
        let [ax, ay, az] = &mut a;
        lut.compute(&range, ax, ay, az);
        let [bx, by, bz] = &mut b;
        lut.compute_rows(&range, bx, by, bz);
        for (p, q) in a.iter().zip(&b) {
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(p), bits(q));
        }
        assert!(a[0].iter().any(|v| !v.is_nan()) && a[0][0].is_nan());

        // Wherever the output buffers start (so wherever each row is split for aligned
        // stores), the points are the same bits.
        let mut store = [vec![0f32; n + 8], vec![0f32; n + 8], vec![0f32; n + 8]];
        for k in 0..8 {
            let [sx, sy, sz] = &mut store;
            let (sx, sy, sz) = (&mut sx[k..k + n], &mut sy[k..k + n], &mut sz[k..k + n]);
            lut.compute(&range, sx, sy, sz);
            for (p, q) in [&*sx, &*sy, &*sz].into_iter().zip(&a) {
                assert!(
                    p.iter().zip(q).all(|(u, v)| u.to_bits() == v.to_bits()),
                    "{k}"
                );
            }
        }
    }
}
