//! The caller-owned structure-of-arrays [`PointBuffer`] the point kernels (`kernel`) append
//! to. The columns read from the wire (x, y, z, reflectivity, tag) are stored per return;
//! echo, line and time follow from the return's index in its packet, so each packet stores
//! one [`Span`] and they are computed where they are used. Buffers are reused: after the
//! first packets no call allocates.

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

    /// Room for `n` more returns in every per-return column.
    #[inline]
    pub(crate) fn reserve_returns(&mut self, n: usize) {
        self.x_mm.reserve(n);
        self.y_mm.reserve(n);
        self.z_mm.reserve(n);
        self.reflectivity.reserve(n);
        self.tag.reserve(n);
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
    /// kernels of `data::kernel`, the LVX2 reader, tests).
    #[inline]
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tag_fields() {
        let t = Tag(0b0001_1001);
        assert_eq!(
            (t.return_number(), t.intensity_noise(), t.spatial_noise()),
            (1, 2, 1)
        );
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
}
