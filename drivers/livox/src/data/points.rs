//! Point kernels: the samples of one checked packet appended to a caller-owned
//! structure-of-arrays [`PointBuffer`], each return with its own time, line, echo and tag.
//! Buffers are reused: after the first packets no call allocates.

use super::Layout;

/// Unorganized points, one entry per return, in the sensor frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointBuffer {
    /// Cartesian coordinates in mm. Cartesian packets carry i32 mm, exact in f32 below
    /// 16.7 km; spherical packets are converted (x = r sin(theta) cos(phi), ...).
    pub x_mm: Vec<f32>,
    pub y_mm: Vec<f32>,
    pub z_mm: Vec<f32>,
    pub reflectivity: Vec<u8>,
    /// Tag byte as sent (0 for data types 0 and 1, which have none); see [`Tag`].
    pub tag: Vec<u8>,
    /// Index of the return inside its sample (0 single; 0-1 dual; 0-2 triple).
    pub echo: Vec<u8>,
    /// Scan line: sample index modulo the device's line count.
    pub line: Vec<u8>,
    /// Sensor time of the return, ns, on the packet's clock (see `SensorTime`).
    pub time_ns: Vec<u64>,
}

impl PointBuffer {
    pub fn new() -> PointBuffer {
        PointBuffer::default()
    }

    /// Room for `points` returns in every column.
    pub fn with_capacity(points: usize) -> PointBuffer {
        PointBuffer {
            x_mm: Vec::with_capacity(points),
            y_mm: Vec::with_capacity(points),
            z_mm: Vec::with_capacity(points),
            reflectivity: Vec::with_capacity(points),
            tag: Vec::with_capacity(points),
            echo: Vec::with_capacity(points),
            line: Vec::with_capacity(points),
            time_ns: Vec::with_capacity(points),
        }
    }

    pub fn len(&self) -> usize {
        self.x_mm.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x_mm.is_empty()
    }

    /// Empties every column, keeping the capacity.
    pub fn clear(&mut self) {
        self.x_mm.clear();
        self.y_mm.clear();
        self.z_mm.clear();
        self.reflectivity.clear();
        self.tag.clear();
        self.echo.clear();
        self.line.clear();
        self.time_ns.clear();
    }

    /// True when x = y = z = 0, the device's "no return" sample.
    pub fn is_empty_return(&self, i: usize) -> bool {
        self.x_mm.get(i) == Some(&0.0) && self.y_mm[i] == 0.0 && self.z_mm[i] == 0.0
    }
}

/// The tag byte of types 2-5, 7, 8 (Livox wiki 3.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Tag(pub u8);

impl Tag {
    /// Bits 1:0: noise confidence from spatial position (0 normal, 1 high, 2 moderate, 3 low).
    pub fn spatial_noise(self) -> u8 {
        self.0 & 0b11
    }
    /// Bits 3:2: noise confidence from intensity (0 normal, 1 high, 2 moderate).
    pub fn intensity_noise(self) -> u8 {
        (self.0 >> 2) & 0b11
    }
    /// Bits 5:4: return number as the device numbers it.
    pub fn return_number(self) -> u8 {
        (self.0 >> 4) & 0b11
    }
}

/// How sample times are spread inside a packet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Spread {
    pub base_ns: u64,
    pub interval_ps: u64,
    pub lines: u8,
}

impl Spread {
    #[inline(always)]
    fn time(&self, sample: usize) -> u64 {
        self.base_ns + (sample as u64 * self.interval_ps) / 1000
    }
}

#[inline(always)]
fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

#[inline(always)]
fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

/// Appends the returns of `payload` (whole samples of `layout`, checked by the caller);
/// returns how many were "no return" (x = y = z = 0, or depth 0).
pub(crate) fn append(
    payload: &[u8],
    layout: &Layout,
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    match (layout.spherical, layout.has_tag) {
        (false, false) => cartesian::<13, 1, false>(payload, spread, out),
        (false, true) => match layout.echoes {
            1 => cartesian::<14, 1, true>(payload, spread, out),
            2 => cartesian::<14, 2, true>(payload, spread, out),
            _ => cartesian::<14, 3, true>(payload, spread, out),
        },
        (true, false) => spherical_single::<9, false>(payload, spread, out),
        (true, true) => match layout.echoes {
            1 => spherical_single::<10, true>(payload, spread, out),
            2 => spherical_multi::<2>(payload, spread, out),
            _ => spherical_multi::<3>(payload, spread, out),
        },
    }
}

/// Cartesian types: every return is a contiguous block of `B` bytes (x, y, z, refl[, tag]),
/// `R` blocks per sample. Each column is one pass over the fixed-size blocks; the iterators
/// have an exact length, so `extend` writes straight into the reserved space with no
/// per-point capacity or bounds checks. Returns the empty returns seen.
fn cartesian<const B: usize, const R: usize, const TAG: bool>(
    payload: &[u8],
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    let (blocks, _) = payload.as_chunks::<B>();
    let n = blocks.len();
    let word = |b: &[u8; B], o: usize| i32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    out.x_mm.extend(blocks.iter().map(|b| word(b, 0) as f32));
    out.y_mm.extend(blocks.iter().map(|b| word(b, 4) as f32));
    out.z_mm.extend(blocks.iter().map(|b| word(b, 8) as f32));
    out.reflectivity.extend(blocks.iter().map(|b| b[12]));
    if TAG {
        out.tag.extend(blocks.iter().map(|b| b[B - 1]));
    } else {
        out.tag.extend(core::iter::repeat_n(0, n));
    }
    let empty = blocks
        .iter()
        .filter(|b| (word(b, 0) | word(b, 4) | word(b, 8)) == 0)
        .count();
    sample_columns::<R>(n, spread, out);
    empty as u64
}

/// Echo, line and time columns for `n` returns of `R` per sample, each one exact-length pass.
fn sample_columns<const R: usize>(n: usize, spread: Spread, out: &mut PointBuffer) {
    out.echo.extend((0..n).map(|k| (k % R) as u8));
    match spread.lines {
        0 | 1 => out.line.extend(core::iter::repeat_n(0, n)),
        // The 6-line models, with a constant divisor.
        6 => out.line.extend((0..n).map(|k| (k / R % 6) as u8)),
        l => out
            .line
            .extend((0..n).map(|k| (k / R % usize::from(l)) as u8)),
    }
    out.time_ns.extend((0..n).map(|k| spread.time(k / R)));
}

fn to_cartesian(depth_mm: u32, theta_cdeg: u16, phi_cdeg: u16) -> (f32, f32, f32) {
    let r = f64::from(depth_mm);
    let theta = (f64::from(theta_cdeg) / 100.0).to_radians();
    let phi = (f64::from(phi_cdeg) / 100.0).to_radians();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    ((r * st * cp) as f32, (r * st * sp) as f32, (r * ct) as f32)
}

fn push_point(out: &mut PointBuffer, xyz: (f32, f32, f32), refl: u8, tag: u8) {
    out.x_mm.push(xyz.0);
    out.y_mm.push(xyz.1);
    out.z_mm.push(xyz.2);
    out.reflectivity.push(refl);
    out.tag.push(tag);
}

/// Types 1 and 3: depth u32, theta u16, phi u16, refl[, tag] per sample.
fn spherical_single<const B: usize, const TAG: bool>(
    payload: &[u8],
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    let samples = payload.chunks_exact(B);
    let n = samples.len();
    let mut empty = 0;
    for s in samples {
        let depth = u32_at(s, 0);
        empty += u64::from(depth == 0);
        let xyz = to_cartesian(depth, u16_at(s, 4), u16_at(s, 6));
        push_point(out, xyz, s[8], if TAG { s[9] } else { 0 });
    }
    sample_columns::<1>(n, spread, out);
    empty
}

/// Types 5 and 8: theta, phi shared by `R` (depth u32, refl, tag) returns.
fn spherical_multi<const R: usize>(payload: &[u8], spread: Spread, out: &mut PointBuffer) -> u64 {
    let size = 4 + 6 * R;
    let samples = payload.chunks_exact(size);
    let n = samples.len() * R;
    let mut empty = 0;
    for s in samples {
        let (theta, phi) = (u16_at(s, 0), u16_at(s, 2));
        for e in 0..R {
            let o = 4 + 6 * e;
            let depth = u32_at(s, o);
            empty += u64::from(depth == 0);
            let xyz = to_cartesian(depth, theta, phi);
            push_point(out, xyz, s[o + 4], s[o + 5]);
        }
    }
    sample_columns::<R>(n, spread, out);
    empty
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::DataType;

    #[test]
    fn tag_fields() {
        let t = Tag(0b0001_1001);
        assert_eq!(
            (t.return_number(), t.intensity_noise(), t.spatial_noise()),
            (1, 2, 1)
        );
    }

    #[test]
    fn dual_cartesian_columns() {
        let layout = DataType::DualCartesian.layout().unwrap();
        let mut payload = vec![0u8; 3 * 28];
        for (k, block) in payload.chunks_exact_mut(14).enumerate() {
            block[0..4].copy_from_slice(&(k as i32 * 10).to_le_bytes());
            block[12] = k as u8;
            block[13] = 0x10 << (k % 2);
        }
        let mut out = PointBuffer::new();
        let spread = Spread {
            base_ns: 1000,
            interval_ps: 4_167_000,
            lines: 6,
        };
        append(&payload, &layout, spread, &mut out);
        assert_eq!(out.x_mm, [0.0, 10.0, 20.0, 30.0, 40.0, 50.0]);
        assert_eq!(out.echo, [0, 1, 0, 1, 0, 1]);
        assert_eq!(out.line, [0, 0, 1, 1, 2, 2]);
        assert_eq!(out.time_ns, [1000, 1000, 5167, 5167, 9334, 9334]);
        assert_eq!(out.tag, [0x10, 0x20, 0x10, 0x20, 0x10, 0x20]);
    }

    #[test]
    fn spherical_conversion() {
        // theta 90 deg, phi 0: straight along x.
        let (x, y, z) = to_cartesian(10_000, 9000, 0);
        assert!((x - 10_000.0).abs() < 1e-3 && y.abs() < 1e-3 && z.abs() < 1e-3);
        let (x, y, z) = to_cartesian(10_000, 9000, 9000);
        assert!(x.abs() < 1e-3 && (y - 10_000.0).abs() < 1e-3 && z.abs() < 1e-3);
    }
}
