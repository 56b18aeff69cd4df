//! Organized merge: several destaggered scans of a synchronised set become one H_total x W
//! matrix in the vehicle frame, rows ordered by beam elevation, columns aligned by azimuth.
//! The row map and column shifts are computed once; merging reuses the frame's buffers.

use std::f64::consts::TAU;

use nalgebra::{Isometry3, Vector3};

use super::fill::{FillConfig, FillError, FillStats};
use super::frame::{FusedFrame, FusedInput, NO_SOURCE, mask};
use super::sync::SyncedSet;
use crate::scan::{Scan, SensorId};
use crate::time::{ClockSource, Stamp, Timestamp};

/// One sensor's geometry as the merge needs it.
#[derive(Clone, Debug, PartialEq)]
pub struct MergeSensor {
    /// Expected `Scan::sensor` of this input (a mismatch means mis-wired streams).
    pub sensor: SensorId,
    pub width: usize,
    /// Beam elevation of each row in the sensor frame, degrees.
    pub beam_altitude_deg: Vec<f32>,
    /// Sensor-frame azimuth of destaggered column c minus `360 (1 - c/W) + 180` degrees;
    /// 0 takes the nominal convention. See [`destagger_azimuth_offset_deg`].
    pub azimuth_offset_deg: f32,
    pub vehicle_t_sensor: Isometry3<f64>,
}

impl MergeSensor {
    pub fn new(
        sensor: SensorId,
        width: usize,
        beam_altitude_deg: Vec<f32>,
        vehicle_t_sensor: Isometry3<f64>,
    ) -> Self {
        Self {
            sensor,
            width,
            beam_altitude_deg,
            azimuth_offset_deg: 0.0,
            vehicle_t_sensor,
        }
    }

    /// Vehicle-frame elevation (degrees) of row `row`'s ray at the vehicle's forward direction.
    pub fn vehicle_elevation_deg(&self, row: usize) -> Option<f64> {
        let phi = f64::from(*self.beam_altitude_deg.get(row)?).to_radians();
        let rot = self.vehicle_t_sensor.rotation;
        let fwd = rot.inverse_transform_vector(&Vector3::x());
        let az = fwd.y.atan2(fwd.x);
        let ray = Vector3::new(phi.cos() * az.cos(), phi.cos() * az.sin(), phi.sin());
        Some((rot * ray).z.clamp(-1.0, 1.0).asin().to_degrees())
    }

    /// Sensor yaw in the vehicle frame plus the azimuth offset, radians.
    fn column_azimuth_shift_rad(&self) -> f64 {
        let m = self.vehicle_t_sensor.rotation.to_rotation_matrix();
        m[(1, 0)].atan2(m[(0, 0)]) + f64::from(self.azimuth_offset_deg).to_radians()
    }
}

/// Mean offset (degrees) between the azimuth of a destaggered column and the nominal
/// `360 (1 - c/W) + 180`, from metadata: per row `360 shift / W - beam_azimuth`
/// (docs/ouster.md 6.1-6.2). Identical sensors share it; mixed models need it.
pub fn destagger_azimuth_offset_deg(
    pixel_shift_by_row: &[i32],
    beam_azimuth_deg: &[f32],
    width: usize,
) -> Option<f32> {
    if width == 0
        || pixel_shift_by_row.len() != beam_azimuth_deg.len()
        || beam_azimuth_deg.is_empty()
    {
        return None;
    }
    let sum: f64 = pixel_shift_by_row
        .iter()
        .zip(beam_azimuth_deg)
        .map(|(&s, &a)| 360.0 * f64::from(s) / width as f64 - f64::from(a))
        .sum();
    Some((sum / beam_azimuth_deg.len() as f64) as f32)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MergeError {
    #[error("organized merge needs at least one sensor")]
    NoSensors,
    #[error("organized merge supports at most 254 sensors, got {0}")]
    TooManySensors(usize),
    #[error("sensor {index}: width {width} differs from sensor 0's {expected}")]
    WidthMismatch {
        index: usize,
        width: usize,
        expected: usize,
    },
    #[error("sensor {index}: width and beam count must be positive")]
    EmptyGeometry { index: usize },
    #[error("fused frame of {rows} x {width} pixels does not fit in memory")]
    TooLarge { rows: usize, width: usize },
    #[error("sensor {index}: beam altitude of row {row} is not finite")]
    BadAltitude { index: usize, row: usize },
    #[error("set has {got} scans, merger has {expected} sensors")]
    SetSize { got: usize, expected: usize },
    #[error("set has no scan at all")]
    EmptySet,
    #[error("input {index}: scan of sensor {got}, configured sensor {expected}")]
    SensorMismatch {
        index: usize,
        got: SensorId,
        expected: SensorId,
    },
    #[error("input {index}: {field} has {len} elements, expected {expected}")]
    ScanShape {
        index: usize,
        field: &'static str,
        len: usize,
        expected: usize,
    },
}

/// Why [`OrganizedMerger::merge_fill_into`] failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MergeFillError {
    #[error(transparent)]
    Merge(#[from] MergeError),
    #[error(transparent)]
    Fill(#[from] FillError),
}

/// Vehicle-from-sensor transform as a row-major 3x4 f32 matrix (rotation | translation).
type Affine = [f32; 12];

/// Merges a [`SyncedSet`] into a [`FusedFrame`]; built once per sensor configuration.
#[derive(Clone, Debug)]
pub struct OrganizedMerger {
    sensors: Vec<MergeSensor>,
    width: usize,
    /// Output row -> (input index, row in that input's scan).
    rows: Vec<(usize, usize)>,
    /// Per input: output column c reads input column (c + shift) mod W.
    col_shift: Vec<usize>,
    affine: Vec<Affine>,
    isa: Isa,
}

impl OrganizedMerger {
    pub fn new(sensors: Vec<MergeSensor>) -> Result<Self, MergeError> {
        let first = sensors.first().ok_or(MergeError::NoSensors)?;
        if sensors.len() > usize::from(NO_SOURCE) {
            return Err(MergeError::TooManySensors(sensors.len()));
        }
        let width = first.width;
        // Elevations are compared at micro-degree resolution so that identical beams of
        // identical sensors tie exactly despite rounding, and ties go by sensor index.
        let mut keyed = Vec::new();
        for (index, s) in sensors.iter().enumerate() {
            if s.width != width {
                return Err(MergeError::WidthMismatch {
                    index,
                    width: s.width,
                    expected: width,
                });
            }
            if s.width == 0 || s.beam_altitude_deg.is_empty() {
                return Err(MergeError::EmptyGeometry { index });
            }
            for row in 0..s.beam_altitude_deg.len() {
                let elev = s
                    .vehicle_elevation_deg(row)
                    .filter(|e| e.is_finite())
                    .ok_or(MergeError::BadAltitude { index, row })?;
                keyed.push(((elev * 1e6).round() as i64, index, row));
            }
        }
        keyed.sort_by_key(|&(key, index, row)| (std::cmp::Reverse(key), index, row));
        if keyed.len().checked_mul(width).is_none() {
            return Err(MergeError::TooLarge {
                rows: keyed.len(),
                width,
            });
        }
        let rows = keyed.into_iter().map(|(_, i, r)| (i, r)).collect();
        let col_shift = sensors
            .iter()
            .map(|s| {
                let k = (s.column_azimuth_shift_rad() * width as f64 / TAU).round() as i64;
                k.rem_euclid(width as i64) as usize
            })
            .collect();
        let affine = sensors
            .iter()
            .map(|s| affine_of(&s.vehicle_t_sensor))
            .collect();
        Ok(Self {
            sensors,
            width,
            rows,
            col_shift,
            affine,
            isa: Isa::detect(),
        })
    }

    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows of the fused frame (sum of all sensors' beams).
    pub fn height(&self) -> usize {
        self.rows.len()
    }

    pub fn sensors(&self) -> &[MergeSensor] {
        &self.sensors
    }

    /// Output row -> (input index, row in that input's scan), top (highest elevation) first.
    pub fn row_map(&self) -> &[(usize, usize)] {
        &self.rows
    }

    /// Output column c of input `index` reads that input's column (c + shift) mod W.
    pub fn column_shift(&self, index: usize) -> Option<usize> {
        self.col_shift.get(index).copied()
    }

    /// A frame with this merger's shape, all pixels empty, ready for [`Self::merge_into`].
    pub fn new_frame(&self) -> FusedFrame {
        let stamp = Stamp::new(Timestamp::default(), 0, ClockSource::FreeRunning);
        let mut f = FusedFrame::empty(self.height(), self.width, stamp);
        f.inputs.reserve(self.sensors.len());
        f.verdict.missing_sensors.reserve(self.sensors.len());
        f
    }

    /// Writes `set` into `out`, reusing its buffers (no allocation once `out` has this
    /// merger's shape). On error `out` is left unchanged.
    pub fn merge_into(&self, set: &SyncedSet, out: &mut FusedFrame) -> Result<(), MergeError> {
        self.run(set, out)
    }

    /// [`Self::merge_into`] followed by `fill.apply(out)`, in one pass: each row is filled
    /// right after the row below it is merged, while the three rows a fill reads are still in
    /// cache (the same result bit for bit, tested). This is what the processing loop calls.
    /// On a merge error `out` is left unchanged.
    pub fn merge_fill_into(
        &self,
        set: &SyncedSet,
        fill: &FillConfig,
        out: &mut FusedFrame,
    ) -> Result<FillStats, MergeFillError> {
        self.run_filled(set, fill, out)
    }

    /// Checks the set, sizes `out` and writes its header; returns the reference time.
    fn prepare(&self, set: &SyncedSet, out: &mut FusedFrame) -> Result<Timestamp, MergeError> {
        self.check(set)?;
        let present = || set.scans.iter().flatten();
        let (Some(first), Some(last)) = (
            present().min_by_key(|s| s.stamp.t),
            present().max_by_key(|s| s.stamp.t),
        ) else {
            return Err(MergeError::EmptySet);
        };
        let reference = first.stamp;
        let n = self.height() * self.width;
        out.seq = set.seq;
        out.height = self.height();
        out.width = self.width;
        out.stamp = reference;
        for v in out.float_channels_mut() {
            v.resize(n, f32::NAN);
        }
        out.t_rel_ns.resize(n, 0);
        out.source.resize(n, NO_SOURCE);
        out.mask.resize(n, mask::EMPTY);
        out.inputs.clear();
        out.verdict.missing_sensors.clear();
        out.verdict.pair_error_ns = last.stamp.t.diff_ns(reference.t);
        for (cfg, scan) in self.sensors.iter().zip(&set.scans) {
            out.inputs.push(FusedInput {
                sensor: cfg.sensor,
                frame_id: scan.as_ref().map(|s| s.frame_id),
                stamp: scan.as_ref().map(|s| s.stamp),
            });
            if scan.is_none() {
                out.verdict.missing_sensors.push(cfg.sensor);
            }
        }
        Ok(reference.t)
    }

    /// Writes output row `out_row`; `prepare` has checked the set and sized `out`.
    #[inline(always)]
    fn merge_row(
        &self,
        set: &SyncedSet,
        reference: Timestamp,
        out_row: usize,
        out: &mut FusedFrame,
    ) {
        let w = self.width;
        let (index, src_row) = self.rows[out_row];
        let o = out_row * w..(out_row + 1) * w;
        let Some(scan) = &set.scans[index] else {
            empty_row(out, o);
            return;
        };
        let dt = scan
            .stamp
            .t
            .diff_ns(reference)
            .clamp(0, i64::from(u32::MAX)) as u32;
        let ctx = RowCtx {
            affine: &self.affine[index],
            dt,
            source: index as u8,
        };
        let base = src_row * w;
        let k = self.col_shift[index];
        // Output column c reads input column (c + k) mod W: two contiguous spans.
        merge_span(&ctx, scan, base + k..base + w, out, o.start);
        merge_span(&ctx, scan, base..base + k, out, o.start + (w - k));
    }

    fn check(&self, set: &SyncedSet) -> Result<(), MergeError> {
        if set.scans.len() != self.sensors.len() {
            return Err(MergeError::SetSize {
                got: set.scans.len(),
                expected: self.sensors.len(),
            });
        }
        for (index, (cfg, scan)) in self.sensors.iter().zip(&set.scans).enumerate() {
            let Some(s) = scan else { continue };
            if s.sensor != cfg.sensor {
                return Err(MergeError::SensorMismatch {
                    index,
                    got: s.sensor,
                    expected: cfg.sensor,
                });
            }
            let expected = cfg.beam_altitude_deg.len() * self.width;
            let lens = [
                ("height", s.height, cfg.beam_altitude_deg.len()),
                ("width", s.width, self.width),
                ("range_mm", s.range_mm.len(), expected),
                ("signal", s.signal.len(), expected),
                ("reflectivity", s.reflectivity.len(), expected),
                ("near_ir", s.near_ir.len(), expected),
                ("x", s.x.len(), expected),
                ("y", s.y.len(), expected),
                ("z", s.z.len(), expected),
                ("t_rel_ns", s.t_rel_ns.len(), expected),
            ];
            for (field, len, expected) in lens {
                if len != expected {
                    return Err(MergeError::ScanShape {
                        index,
                        field,
                        len,
                        expected,
                    });
                }
            }
        }
        if set.scans.iter().all(Option::is_none) {
            return Err(MergeError::EmptySet);
        }
        Ok(())
    }
}

fn affine_of(iso: &Isometry3<f64>) -> Affine {
    let r = iso.rotation.to_rotation_matrix();
    let t = iso.translation.vector;
    let mut a = [0.0f32; 12];
    for i in 0..3 {
        for j in 0..3 {
            a[i * 4 + j] = r[(i, j)] as f32;
        }
        a[i * 4 + 3] = t[i] as f32;
    }
    a
}

struct RowCtx<'a> {
    affine: &'a Affine,
    dt: u32,
    source: u8,
}

#[inline(always)]
fn empty_row(out: &mut FusedFrame, o: std::ops::Range<usize>) {
    for v in out.float_channels_mut() {
        v[o.clone()].fill(f32::NAN);
    }
    out.t_rel_ns[o.clone()].fill(0);
    out.source[o.clone()].fill(NO_SOURCE);
    out.mask[o].fill(mask::EMPTY);
}

const NAN_BITS: u32 = 0x7FC0_0000;
// The mask is written as `is_measured * MEASURED`.
const _: () = assert!(mask::EMPTY == 0);
const EXP_BITS: u32 = 0x7F80_0000;

/// All ones if `c`, else zero. The selects below are written on bits because LLVM does not
/// vectorise `if c { v } else { NAN }` for baseline x86-64 (SSE2), but does this.
#[inline(always)]
fn ones_if(c: bool) -> u32 {
    0u32.wrapping_sub(u32::from(c))
}

#[inline(always)]
fn keep_or_nan(v: f32, keep: u32) -> f32 {
    f32::from_bits((v.to_bits() & keep) | (NAN_BITS & !keep))
}

#[inline(always)]
fn is_finite_bits(v: f32) -> bool {
    v.to_bits() & EXP_BITS != EXP_BITS
}

/// Copies input pixels `src` to output pixels starting at `dst`, transforming XYZ into the
/// vehicle frame. Each loop runs over equal-length slices of one lane width without
/// branches, so that it vectorises.
#[inline(always)]
fn merge_span(
    ctx: &RowCtx<'_>,
    scan: &Scan,
    src: std::ops::Range<usize>,
    out: &mut FusedFrame,
    dst: usize,
) {
    let n = src.len();
    let d = dst..dst + n;
    let [m00, m01, m02, tx, m10, m11, m12, ty, m20, m21, m22, tz] = *ctx.affine;
    let dt = ctx.dt;
    let sx = &scan.x[src.clone()][..n];
    let sy = &scan.y[src.clone()][..n];
    let sz = &scan.z[src.clone()][..n];
    let range = &scan.range_mm[src.clone()][..n];
    let st = &scan.t_rel_ns[src.clone()][..n];
    let ox = &mut out.x[d.clone()][..n];
    let oy = &mut out.y[d.clone()][..n];
    let oz = &mut out.z[d.clone()][..n];
    let or = &mut out.range_m[d.clone()][..n];
    let ot = &mut out.t_rel_ns[d.clone()][..n];
    for i in 0..n {
        let (x, y, z, r) = (sx[i], sy[i], sz[i], range[i]);
        let vx = m00 * x + m01 * y + m02 * z + tx;
        let vy = m10 * x + m11 * y + m12 * z + ty;
        let vz = m20 * x + m21 * y + m22 * z + tz;
        // A return needs a range and a finite point; anything else is no return.
        let keep = ones_if(r != 0) & ones_if(is_finite_bits(vx + vy + vz));
        ox[i] = keep_or_nan(vx, keep);
        oy[i] = keep_or_nan(vy, keep);
        oz[i] = keep_or_nan(vz, keep);
        // Ranges beyond 2^31 mm (2147 km) do not exist; the mask keeps the cast signed.
        or[i] = keep_or_nan((r & 0x7FFF_FFFF) as i32 as f32 * 1e-3, keep);
        let t = st[i].wrapping_add(dt);
        ot[i] = (t | ones_if(t < dt)) & keep; // saturating add, written vectorisably
    }
    let or = &out.range_m[d.clone()][..n];
    for (o, i) in [
        (&mut out.signal, &scan.signal),
        (&mut out.reflectivity, &scan.reflectivity),
        (&mut out.near_ir, &scan.near_ir),
    ] {
        let (o, i) = (&mut o[d.clone()][..n], &i[src.clone()][..n]);
        for k in 0..n {
            o[k] = keep_or_nan(f32::from(i[k]), ones_if(is_finite_bits(or[k])));
        }
    }
    let om = &mut out.mask[d.clone()][..n];
    for k in 0..n {
        om[k] = u8::from(is_finite_bits(or[k])) * mask::MEASURED;
    }
    out.source[d].fill(ctx.source);
}

#[path = "merge_isa.rs"]
mod fused;
use fused::Isa;

#[cfg(test)]
#[path = "merge_tests.rs"]
mod tests;
