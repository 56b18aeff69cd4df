//! Test helpers for the sinks: consistent synthetic frames, and minimal readers (binary
//! organized PCD, NPY v1.0) so written files can be checked by reading them back.

use crate::fuse::frame::{FusedFrame, FusedInput, NO_SOURCE, Verdict, mask};
use crate::scan::Scan;
use crate::time::{ClockSource, Stamp, Timestamp};

const STAMP_NS: i64 = 1_700_000_037_123_456_789;

/// Range of pixel (row, col) in metres: smooth, distinct per pixel, within 2..60 m.
pub fn pixel_range_m(row: usize, col: usize, width: usize) -> f32 {
    2.0 + row as f32 * 1.5 + 20.0 * (col as f32 / width.max(1) as f32)
}

fn point(range_m: f32, row: usize, col: usize, height: usize, width: usize) -> [f32; 3] {
    let az = col as f32 / width.max(1) as f32 * std::f32::consts::TAU;
    let el = (22.5 - 45.0 * row as f32 / height.max(1) as f32).to_radians();
    [
        range_m * el.cos() * az.cos(),
        range_m * el.cos() * az.sin(),
        range_m * el.sin(),
    ]
}

/// An `height x width` fused frame: every 5th pixel empty, every 7th (offset 3) filled,
/// top half from input 0 and bottom half from input 1; all channels agree with the mask.
pub fn fused_frame(height: usize, width: usize) -> FusedFrame {
    let n = height * width;
    let mut f = FusedFrame {
        seq: 7,
        height,
        width,
        stamp: Stamp::new(Timestamp::from_ns(STAMP_NS), 250, ClockSource::Ptp),
        x: Vec::with_capacity(n),
        y: Vec::with_capacity(n),
        z: Vec::with_capacity(n),
        range_m: Vec::with_capacity(n),
        signal: Vec::with_capacity(n),
        reflectivity: Vec::with_capacity(n),
        near_ir: Vec::with_capacity(n),
        t_rel_ns: Vec::with_capacity(n),
        source: Vec::with_capacity(n),
        mask: Vec::with_capacity(n),
        inputs: vec![
            FusedInput {
                sensor: 0,
                frame_id: Some(10),
                stamp: None,
            },
            FusedInput {
                sensor: 1,
                frame_id: Some(20),
                stamp: None,
            },
        ],
        verdict: Verdict::default(),
    };
    for i in 0..n {
        let (row, col) = (i / width, i % width);
        let m = if i % 5 == 0 {
            mask::EMPTY
        } else if i % 7 == 3 {
            mask::FILLED
        } else {
            mask::MEASURED
        };
        f.mask.push(m);
        f.source.push(if m == mask::EMPTY {
            NO_SOURCE
        } else {
            u8::from(row >= height / 2)
        });
        if m == mask::EMPTY {
            for c in [&mut f.x, &mut f.y, &mut f.z, &mut f.range_m] {
                c.push(f32::NAN);
            }
            for c in [&mut f.signal, &mut f.reflectivity, &mut f.near_ir] {
                c.push(f32::NAN);
            }
            f.t_rel_ns.push(0);
            continue;
        }
        let r = pixel_range_m(row, col, width);
        let [x, y, z] = point(r, row, col, height, width);
        f.x.push(x);
        f.y.push(y);
        f.z.push(z);
        f.range_m.push(r);
        f.signal.push((i * 37 % 1000) as f32);
        f.reflectivity.push((i * 13 % 255) as f32);
        f.near_ir.push((i * 11 % 3000) as f32);
        f.t_rel_ns.push((col as u32) * 48_828);
    }
    f
}

/// An `height x width` scan of sensor 1: every 6th pixel has no return (range 0, xyz NaN).
pub fn scan(height: usize, width: usize) -> Scan {
    let n = height * width;
    let mut s = Scan {
        sensor: 1,
        frame_id: 99,
        height,
        width,
        stamp: Stamp::new(Timestamp::from_ns(STAMP_NS), 1000, ClockSource::Gnss),
        beam_altitude_deg: (0..height)
            .map(|r| 22.5 - 45.0 * r as f32 / height.max(1) as f32)
            .collect(),
        range_mm: Vec::with_capacity(n),
        signal: Vec::with_capacity(n),
        reflectivity: Vec::with_capacity(n),
        near_ir: Vec::with_capacity(n),
        x: Vec::with_capacity(n),
        y: Vec::with_capacity(n),
        z: Vec::with_capacity(n),
        t_rel_ns: Vec::with_capacity(n),
        valid_columns: width,
        missing_packets: 0,
    };
    for i in 0..n {
        let (row, col) = (i / width, i % width);
        s.near_ir.push((i * 11 % 3000) as u16);
        s.t_rel_ns.push((col as u32) * 97_656);
        if i % 6 == 0 {
            s.range_mm.push(0);
            s.signal.push(0);
            s.reflectivity.push(0);
            for c in [&mut s.x, &mut s.y, &mut s.z] {
                c.push(f32::NAN);
            }
            continue;
        }
        let r = pixel_range_m(row, col, width);
        let [x, y, z] = point(r, row, col, height, width);
        s.range_mm.push((r * 1000.0).round() as u32);
        s.signal.push((i * 37 % 1000) as u16);
        s.reflectivity.push((i * 13 % 255) as u16);
        s.x.push(x);
        s.y.push(y);
        s.z.push(z);
    }
    s
}

/// A binary organized PCD file, parsed just far enough to check what the writer wrote.
pub struct PcdCloud {
    pub width: usize,
    pub height: usize,
    /// (name, size, type) per field, in file order.
    pub fields: Vec<(String, usize, char)>,
    pub data: Vec<u8>,
}

impl PcdCloud {
    pub fn parse(bytes: &[u8]) -> Result<Self, String> {
        let mut pos = 0;
        let (mut names, mut sizes, mut types) = (Vec::new(), Vec::new(), Vec::new());
        let (mut width, mut height, mut points) = (None, None, None);
        loop {
            let end = bytes[pos..]
                .iter()
                .position(|&b| b == b'\n')
                .ok_or("header without DATA")?
                + pos;
            let line = std::str::from_utf8(&bytes[pos..end]).map_err(|e| e.to_string())?;
            pos = end + 1;
            if line.starts_with('#') {
                continue;
            }
            let mut words = line.split_whitespace();
            let key = words.next().ok_or("empty header line")?;
            let rest: Vec<&str> = words.collect();
            let one = |rest: &[&str]| rest.first().and_then(|v| v.parse::<usize>().ok());
            match key {
                "VERSION" if rest == ["0.7"] => {}
                "FIELDS" => names = rest.iter().map(|s| s.to_string()).collect(),
                "SIZE" => {
                    sizes = rest
                        .iter()
                        .map(|s| s.parse::<usize>().map_err(|e| e.to_string()))
                        .collect::<Result<_, _>>()?
                }
                "TYPE" => {
                    types = rest
                        .iter()
                        .map(|s| s.chars().next().unwrap_or('?'))
                        .collect()
                }
                "COUNT" if rest.iter().all(|c| *c == "1") => {}
                "WIDTH" => width = one(&rest),
                "HEIGHT" => height = one(&rest),
                "POINTS" => points = one(&rest),
                "VIEWPOINT" if rest == ["0", "0", "0", "1", "0", "0", "0"] => {}
                "DATA" if rest == ["binary"] => break,
                _ => return Err(format!("unexpected header line `{line}`")),
            }
        }
        let (width, height) = (width.ok_or("no WIDTH")?, height.ok_or("no HEIGHT")?);
        if points != Some(width * height)
            || names.len() != sizes.len()
            || names.len() != types.len()
        {
            return Err("inconsistent header".into());
        }
        let fields: Vec<(String, usize, char)> = names
            .into_iter()
            .zip(sizes)
            .zip(types)
            .map(|((n, s), t)| (n, s, t))
            .collect();
        let point: usize = fields.iter().map(|f| f.1).sum();
        let data = bytes[pos..].to_vec();
        if data.len() != point * width * height {
            return Err(format!(
                "{} data bytes, expected {}",
                data.len(),
                point * width * height
            ));
        }
        Ok(Self {
            width,
            height,
            fields,
            data,
        })
    }

    fn field(&self, name: &str) -> (usize, usize, char, usize) {
        let point: usize = self.fields.iter().map(|f| f.1).sum();
        let mut offset = 0;
        for (n, size, ty) in &self.fields {
            if n == name {
                return (offset, *size, *ty, point);
            }
            offset += size;
        }
        panic!("no field {name}");
    }

    pub fn f32s(&self, name: &str) -> Vec<f32> {
        let (offset, size, ty, point) = self.field(name);
        assert_eq!((size, ty), (4, 'F'), "{name}");
        self.data
            .chunks_exact(point)
            .map(|p| f32::from_le_bytes(p[offset..offset + 4].try_into().unwrap()))
            .collect()
    }

    pub fn uints(&self, name: &str) -> Vec<u64> {
        let (offset, size, ty, point) = self.field(name);
        assert_eq!(ty, 'U', "{name}");
        self.data
            .chunks_exact(point)
            .map(|p| {
                let mut le = [0u8; 8];
                le[..size].copy_from_slice(&p[offset..offset + size]);
                u64::from_le_bytes(le)
            })
            .collect()
    }
}

/// An NPY v1.0 file split into its header dictionary text and its data bytes.
pub struct NpyFile {
    pub descr: String,
    pub fortran_order: bool,
    pub shape: Vec<usize>,
    /// Offset of the data, i.e. the full header length.
    pub data_offset: usize,
    pub data: Vec<u8>,
}

impl NpyFile {
    pub fn parse(bytes: &[u8]) -> Result<Self, String> {
        if bytes.len() < 10 || &bytes[..8] != b"\x93NUMPY\x01\x00" {
            return Err("not an NPY v1.0 file".into());
        }
        let header_len = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
        let data_offset = 10 + header_len;
        let text = std::str::from_utf8(bytes.get(10..data_offset).ok_or("short header")?)
            .map_err(|e| e.to_string())?;
        if !text.ends_with('\n') {
            return Err("header does not end in a newline".into());
        }
        let value = |key: &str| -> Result<&str, String> {
            let start = text
                .find(&format!("'{key}': "))
                .ok_or(format!("no {key}"))?
                + key.len()
                + 4;
            let rest = &text[start..];
            let end = if rest.starts_with('(') {
                rest.find(')').map(|e| e + 1)
            } else {
                rest.find(',')
            };
            Ok(&rest[..end.ok_or(format!("unterminated {key}"))?])
        };
        let descr = value("descr")?.trim_matches('\'').to_string();
        let fortran_order = match value("fortran_order")? {
            "False" => false,
            "True" => true,
            other => return Err(format!("fortran_order {other}")),
        };
        let shape = value("shape")?
            .trim_matches(|c| c == '(' || c == ')')
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<usize>().map_err(|e| e.to_string()))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            descr,
            fortran_order,
            shape,
            data_offset,
            data: bytes[data_offset..].to_vec(),
        })
    }
}
