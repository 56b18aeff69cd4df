//! Point kernels: the samples of one checked packet appended to a caller-owned
//! structure-of-arrays [`PointBuffer`]. The columns read from the wire (x, y, z,
//! reflectivity, tag) are stored per return; echo, line and time follow from the return's
//! index in its packet, so each packet stores one [`Span`] and they are computed where
//! they are used. Buffers are reused: after the first packets no call allocates.

use super::Layout;

/// How the returns of one packet are numbered and timed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    /// Index of the packet's first return in the buffer, and its number of returns.
    pub first: usize,
    pub returns: usize,
    /// Time of the packet's first sample, ns, on the packet's clock (see `SensorTime`).
    pub base_ns: u64,
    /// Sample interval, ps.
    pub interval_ps: u64,
    /// Returns per sample (1, 2 or 3).
    pub echoes: u8,
    /// Scan lines of the device (sample i is on line i % lines); 0 or 1: one line.
    pub lines: u8,
}

impl Span {
    pub fn contains(&self, i: usize) -> bool {
        i >= self.first && i - self.first < self.returns
    }

    /// Sample index inside the packet of return `i` (of the buffer).
    #[inline]
    pub fn sample(&self, i: usize) -> usize {
        (i - self.first) / usize::from(self.echoes.max(1))
    }

    /// Index of return `i` inside its sample (0 single; 0-1 dual; 0-2 triple).
    #[inline]
    pub fn echo(&self, i: usize) -> u8 {
        ((i - self.first) % usize::from(self.echoes.max(1))) as u8
    }

    /// Scan line of return `i`: its sample index modulo the device's line count.
    #[inline]
    pub fn line(&self, i: usize) -> u8 {
        match self.lines {
            0 | 1 => 0,
            l => (self.sample(i) % usize::from(l)) as u8,
        }
    }

    /// Sensor time of return `i`, ns: base + floor(sample x interval / 1000).
    #[inline]
    pub fn time_ns(&self, i: usize) -> u64 {
        self.base_ns + (self.sample(i) as u64 * self.interval_ps) / 1000
    }
}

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
    /// One per packet appended, in order; they cover every return exactly once.
    spans: Vec<Span>,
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
            spans: Vec::with_capacity(points / 96 + 1),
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
        self.spans.clear();
    }

    /// True when x = y = z = 0, the device's "no return" sample.
    pub fn is_empty_return(&self, i: usize) -> bool {
        self.x_mm.get(i) == Some(&0.0) && self.y_mm[i] == 0.0 && self.z_mm[i] == 0.0
    }

    pub fn spans(&self) -> &[Span] {
        &self.spans
    }

    /// The span of return `i`.
    pub fn span_of(&self, i: usize) -> Option<&Span> {
        let k = self.spans.partition_point(|s| s.first + s.returns <= i);
        self.spans.get(k).filter(|s| s.contains(i))
    }

    pub fn echo(&self, i: usize) -> Option<u8> {
        self.span_of(i).map(|s| s.echo(i))
    }

    pub fn line(&self, i: usize) -> Option<u8> {
        self.span_of(i).map(|s| s.line(i))
    }

    pub fn time_ns(&self, i: usize) -> Option<u64> {
        self.span_of(i).map(|s| s.time_ns(i))
    }

    /// Starts the span of the next `returns` returns (whoever appends the columns: the
    /// kernels here, the LVX2 reader, tests).
    pub fn push_span(
        &mut self,
        returns: usize,
        base_ns: u64,
        interval_ps: u64,
        echoes: u8,
        lines: u8,
    ) {
        self.spans.push(Span {
            first: self.x_mm.len(),
            returns,
            base_ns,
            interval_ps,
            echoes,
            lines,
        });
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

/// The new rows of the per-return columns after [`PointBuffer::grow`].
struct Tail<'a> {
    x: &'a mut [f32],
    y: &'a mut [f32],
    z: &'a mut [f32],
    reflectivity: &'a mut [u8],
    tag: &'a mut [u8],
}

impl PointBuffer {
    /// Adds `n` zeroed rows to the columns read from the samples and hands them out as
    /// slices: the kernels then write them in one fused pass with no per-point capacity or
    /// bounds checks, and a reused buffer does not reallocate. The zero fill is a memset of
    /// about 1.4 kB per packet.
    fn grow(&mut self, n: usize) -> Tail<'_> {
        let start = self.x_mm.len();
        fn tail<T: Copy + Default>(v: &mut Vec<T>, start: usize, n: usize) -> &mut [T] {
            v.resize(start + n, T::default());
            v.get_mut(start..).unwrap_or_default()
        }
        Tail {
            x: tail(&mut self.x_mm, start, n),
            y: tail(&mut self.y_mm, start, n),
            z: tail(&mut self.z_mm, start, n),
            reflectivity: tail(&mut self.reflectivity, start, n),
            tag: tail(&mut self.tag, start, n),
        }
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
            2 => cartesian::<28, 2, true>(payload, spread, out),
            _ => cartesian::<42, 3, true>(payload, spread, out),
        },
        (true, false) => spherical_single::<9, false>(payload, spread, out),
        (true, true) => match layout.echoes {
            1 => spherical_single::<10, true>(payload, spread, out),
            2 => spherical_multi::<16, 2>(payload, spread, out),
            _ => spherical_multi::<22, 3>(payload, spread, out),
        },
    }
}

/// Cartesian types: a sample of `S` bytes holds `R` contiguous returns (x, y, z, refl[,
/// tag]) of `S / R` bytes. The length was checked once per packet, so `as_chunks` gives
/// fixed-size samples and one fused pass writes every column with constant offsets.
fn cartesian<const S: usize, const R: usize, const TAG: bool>(
    payload: &[u8],
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    let (samples, _) = payload.as_chunks::<S>();
    let n = samples.len() * R;
    out.push_span(n, spread.base_ns, spread.interval_ps, R as u8, spread.lines);
    let t = out.grow(n);
    let word = |b: &[u8; S], o: usize| i32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    let rows =
        t.x.as_chunks_mut::<R>()
            .0
            .iter_mut()
            .zip(t.y.as_chunks_mut::<R>().0)
            .zip(t.z.as_chunks_mut::<R>().0)
            .zip(t.reflectivity.as_chunks_mut::<R>().0)
            .zip(t.tag.as_chunks_mut::<R>().0);
    for (((((x, y), z), refl), tag), s) in rows.zip(samples) {
        for e in 0..R {
            let o = e * (S / R);
            // i32 mm to f32: exact below 2^24 mm, the conversion the reference decode uses.
            x[e] = word(s, o) as f32;
            y[e] = word(s, o + 4) as f32;
            z[e] = word(s, o + 8) as f32;
            refl[e] = s[o + 12];
            if TAG {
                tag[e] = s[o + 13];
            }
        }
    }
    // "No return" counted afterwards over the f32 columns (i32 0 is exactly 0.0 and no
    // i32 converts to -0.0): a branch-free pass the compiler vectorizes, cheaper than a
    // compare per point inside the loop above.
    let none = t.x.iter().zip(t.y.iter()).zip(t.z.iter());
    none.map(|((x, y), z)| u32::from((*x == 0.0) & (*y == 0.0) & (*z == 0.0)))
        .sum::<u32>()
        .into()
}

fn to_cartesian(depth_mm: u32, theta_cdeg: u16, phi_cdeg: u16) -> (f32, f32, f32) {
    let r = f64::from(depth_mm);
    let theta = (f64::from(theta_cdeg) / 100.0).to_radians();
    let phi = (f64::from(phi_cdeg) / 100.0).to_radians();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    ((r * st * cp) as f32, (r * st * sp) as f32, (r * ct) as f32)
}

/// One converted return into row `i` of the new rows.
#[inline(always)]
fn put(t: &mut Tail<'_>, i: usize, xyz: (f32, f32, f32), refl: u8, tag: u8) {
    if let (Some(x), Some(y), Some(z), Some(r), Some(g)) = (
        t.x.get_mut(i),
        t.y.get_mut(i),
        t.z.get_mut(i),
        t.reflectivity.get_mut(i),
        t.tag.get_mut(i),
    ) {
        (*x, *y, *z, *r, *g) = (xyz.0, xyz.1, xyz.2, refl, tag);
    }
}

/// Types 1 and 3: depth u32, theta u16, phi u16, refl[, tag] per sample.
fn spherical_single<const S: usize, const TAG: bool>(
    payload: &[u8],
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    let (samples, _) = payload.as_chunks::<S>();
    out.push_span(
        samples.len(),
        spread.base_ns,
        spread.interval_ps,
        1,
        spread.lines,
    );
    let mut t = out.grow(samples.len());
    let mut empty = 0;
    for (i, s) in samples.iter().enumerate() {
        let depth = u32_at(s, 0);
        empty += u64::from(depth == 0);
        let xyz = to_cartesian(depth, u16_at(s, 4), u16_at(s, 6));
        put(&mut t, i, xyz, s[8], if TAG { s[9] } else { 0 });
    }
    empty
}

/// Types 5 and 8: theta, phi shared by `R` (depth u32, refl, tag) returns; `S = 4 + 6 R`.
fn spherical_multi<const S: usize, const R: usize>(
    payload: &[u8],
    spread: Spread,
    out: &mut PointBuffer,
) -> u64 {
    let (samples, _) = payload.as_chunks::<S>();
    out.push_span(
        samples.len() * R,
        spread.base_ns,
        spread.interval_ps,
        R as u8,
        spread.lines,
    );
    let mut t = out.grow(samples.len() * R);
    let mut empty = 0;
    for (k, s) in samples.iter().enumerate() {
        let (theta, phi) = (u16_at(s, 0), u16_at(s, 2));
        for e in 0..R {
            let o = 4 + 6 * e;
            let depth = u32_at(s, o);
            empty += u64::from(depth == 0);
            let xyz = to_cartesian(depth, theta, phi);
            put(&mut t, k * R + e, xyz, s[o + 4], s[o + 5]);
        }
    }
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
        let col = |f: fn(&PointBuffer, usize) -> Option<u64>| -> Vec<u64> {
            (0..out.len()).map(|i| f(&out, i).unwrap()).collect()
        };
        assert_eq!(col(|b, i| b.echo(i).map(u64::from)), [0, 1, 0, 1, 0, 1]);
        assert_eq!(col(|b, i| b.line(i).map(u64::from)), [0, 0, 1, 1, 2, 2]);
        assert_eq!(
            col(PointBuffer::time_ns),
            [1000, 1000, 5167, 5167, 9334, 9334]
        );
        assert_eq!(out.tag, [0x10, 0x20, 0x10, 0x20, 0x10, 0x20]);
    }

    /// Several packets in one buffer: each return finds its own packet's span, and echo,
    /// line and time are the plain formula (k / R % lines, k % R, base + k * interval /
    /// 1000) for odd intervals, every echo count and line counts 1, 6 and another.
    #[test]
    fn spans_give_each_return_its_packet_numbering() {
        let mut out = PointBuffer::new();
        let packets = [
            (
                1u8,
                96usize,
                4_167_000u64,
                6u8,
                1_726_588_075_299_964_555u64,
            ),
            (2, 96, 4_159_793, 6, 1_000),
            (3, 90, 10_000_001, 1, 5),
            (1, 1000, 999, 4, 77),
        ];
        for &(echoes, n, interval_ps, lines, base_ns) in &packets {
            out.push_span(n, base_ns, interval_ps, echoes, lines);
            for _ in 0..n {
                out.x_mm.push(0.0);
            }
        }
        let mut i = 0;
        for &(echoes, n, interval_ps, lines, base_ns) in &packets {
            let r = usize::from(echoes);
            for k in 0..n {
                let sample = k / r;
                assert_eq!(out.echo(i), Some((k % r) as u8), "echo {i}");
                let l = if lines <= 1 {
                    0
                } else {
                    sample % usize::from(lines)
                };
                assert_eq!(out.line(i), Some(l as u8), "line {i}");
                let t = base_ns + sample as u64 * interval_ps / 1000;
                assert_eq!(out.time_ns(i), Some(t), "time {i}");
                i += 1;
            }
        }
        assert_eq!(out.time_ns(i), None);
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
