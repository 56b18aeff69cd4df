//! PCD v0.7 files (the format of PCL, CloudCompare and small_gicp) for base maps, test pairs
//! and tools: [`parse`] reads x, y, z from `ascii` or `binary` data whatever the other
//! fields, [`emit`] writes x y z as f32. No PCD crate fits: the maintained ones pull in PCL
//! bindings or a derive framework for a ten-line header.

use std::path::Path;

use thiserror::Error;

use crate::cloud::Point;

/// Why a PCD file cannot be read. Header errors name the 1-based line; data errors the
/// byte offset of the record (binary) or the line (ascii).
#[derive(Debug, Error)]
pub enum PcdError {
    #[error("reading {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("PCD header line {line}: {reason}")]
    Header { line: usize, reason: &'static str },
    #[error("PCD header has no {key} line")]
    MissingKey { key: &'static str },
    #[error("PCD FIELDS has no {field} field")]
    MissingField { field: &'static str },
    #[error("PCD field {field} is TYPE {kind} SIZE {size}; x, y, z must be F 4 or F 8")]
    FieldType {
        field: &'static str,
        kind: char,
        size: usize,
    },
    #[error("PCD DATA {0} is not supported (ascii or binary)")]
    DataKind(String),
    #[error(
        "PCD binary data truncated at byte {offset}: {expected} bytes needed, {actual} present"
    )]
    Truncated {
        offset: usize,
        expected: usize,
        actual: usize,
    },
    #[error("PCD ascii data line {line}: {reason}")]
    AsciiRecord { line: usize, reason: &'static str },
}

/// Data encodings [`emit`] can write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PcdData {
    Ascii,
    Binary,
}

struct Field {
    name: String,
    size: usize,
    kind: char,
    count: usize,
}

/// Reads a PCD file.
pub fn read(path: &Path) -> Result<Vec<Point>, PcdError> {
    let bytes = std::fs::read(path).map_err(|source| PcdError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse(&bytes)
}

/// Writes `points` as a PCD file.
pub fn write(path: &Path, points: &[Point], data: PcdData) -> Result<(), PcdError> {
    std::fs::write(path, emit(points, data)).map_err(|source| PcdError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// x, y, z of every point of a PCD file's bytes, in file order (non-finite ones included:
/// the caller's cloud drops them and counts).
pub fn parse(bytes: &[u8]) -> Result<Vec<Point>, PcdError> {
    let mut fields: Vec<Field> = Vec::new();
    let mut points: Option<usize> = None;
    let mut width_height: (Option<usize>, Option<usize>) = (None, None);
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let (data_kind, data_start) = loop {
        if pos >= bytes.len() {
            return Err(PcdError::MissingKey { key: "DATA" });
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |e| pos + e);
        line_no += 1;
        let line = std::str::from_utf8(&bytes[pos..end]).map_err(|_| PcdError::Header {
            line: line_no,
            reason: "not UTF-8",
        })?;
        pos = (end + 1).min(bytes.len());
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut words = line.split_ascii_whitespace();
        let key = words.next().unwrap_or_default();
        let bad = |reason| PcdError::Header {
            line: line_no,
            reason,
        };
        match key {
            "FIELDS" => {
                fields = words
                    .map(|w| Field {
                        name: w.to_string(),
                        size: 4,
                        kind: 'F',
                        count: 1,
                    })
                    .collect();
            }
            "SIZE" | "TYPE" | "COUNT" => {
                let values: Vec<&str> = words.collect();
                if values.len() != fields.len() {
                    return Err(bad(
                        "SIZE/TYPE/COUNT must follow FIELDS with one value each",
                    ));
                }
                for (f, v) in fields.iter_mut().zip(values) {
                    match key {
                        "SIZE" => f.size = v.parse().map_err(|_| bad("SIZE is not a number"))?,
                        "COUNT" => f.count = v.parse().map_err(|_| bad("COUNT is not a number"))?,
                        _ => f.kind = v.chars().next().unwrap_or('?'),
                    }
                }
            }
            "WIDTH" | "HEIGHT" | "POINTS" => {
                let v: usize = words
                    .next()
                    .and_then(|w| w.parse().ok())
                    .ok_or(bad("WIDTH/HEIGHT/POINTS is not a number"))?;
                match key {
                    "WIDTH" => width_height.0 = Some(v),
                    "HEIGHT" => width_height.1 = Some(v),
                    _ => points = Some(v),
                }
            }
            "DATA" => break (words.next().unwrap_or_default().to_string(), pos),
            _ => {} // VERSION, VIEWPOINT: nothing to check for x, y, z
        }
    };
    let n = match (points, width_height) {
        (Some(n), _) => n,
        (None, (Some(w), Some(h))) => w.saturating_mul(h),
        _ => return Err(PcdError::MissingKey { key: "POINTS" }),
    };
    let mut column = [0usize; 3]; // ascii token index
    let mut offset = [0usize; 3]; // binary byte offset in a record
    let mut wide = [false; 3];
    for (a, name) in ["x", "y", "z"].into_iter().enumerate() {
        let mut tok = 0;
        let mut byte = 0;
        let mut found = false;
        for f in &fields {
            if f.name == name {
                if f.kind != 'F' || !(f.size == 4 || f.size == 8) {
                    return Err(PcdError::FieldType {
                        field: name,
                        kind: f.kind,
                        size: f.size,
                    });
                }
                (column[a], offset[a], wide[a], found) = (tok, byte, f.size == 8, true);
                break;
            }
            tok += f.count;
            byte += f.size.saturating_mul(f.count);
        }
        if !found {
            return Err(PcdError::MissingField { field: name });
        }
    }
    let record: usize = fields.iter().map(|f| f.size.saturating_mul(f.count)).sum();
    let data = &bytes[data_start..];
    match data_kind.as_str() {
        "binary" => {
            let expected = n.saturating_mul(record);
            if data.len() < expected {
                return Err(PcdError::Truncated {
                    offset: data_start + data.len() / record.max(1) * record,
                    expected,
                    actual: data.len(),
                });
            }
            let mut out = Vec::with_capacity(n);
            for rec in data.chunks_exact(record.max(1)).take(n) {
                let mut p = [0f32; 3];
                for a in 0..3 {
                    p[a] = read_float(rec, offset[a], wide[a]).unwrap_or(f32::NAN);
                }
                out.push(p);
            }
            Ok(out)
        }
        "ascii" => {
            let text = std::str::from_utf8(data).map_err(|_| PcdError::AsciiRecord {
                line: line_no + 1,
                reason: "not UTF-8",
            })?;
            let mut out = Vec::with_capacity(n);
            let mut tokens = [0f32; 3];
            for (i, line) in text.lines().enumerate() {
                if out.len() == n {
                    break;
                }
                let line = line.trim();
                if line.is_empty() {
                    continue;
                }
                let here = line_no + 1 + i;
                let mut seen = 0;
                for (t, word) in line.split_ascii_whitespace().enumerate() {
                    if let Some(a) = column.iter().position(|&c| c == t) {
                        tokens[a] = word.parse().map_err(|_| PcdError::AsciiRecord {
                            line: here,
                            reason: "x, y or z is not a number",
                        })?;
                        seen += 1;
                    }
                }
                if seen < 3 {
                    return Err(PcdError::AsciiRecord {
                        line: here,
                        reason: "fewer values than FIELDS",
                    });
                }
                out.push(tokens);
            }
            if out.len() < n {
                return Err(PcdError::AsciiRecord {
                    line: line_no + 1 + text.lines().count(),
                    reason: "fewer records than POINTS",
                });
            }
            Ok(out)
        }
        other => Err(PcdError::DataKind(other.to_string())),
    }
}

fn read_float(rec: &[u8], at: usize, wide: bool) -> Option<f32> {
    if wide {
        let b: [u8; 8] = rec.get(at..at + 8)?.try_into().ok()?;
        Some(f64::from_le_bytes(b) as f32)
    } else {
        let b: [u8; 4] = rec.get(at..at + 4)?.try_into().ok()?;
        Some(f32::from_le_bytes(b))
    }
}

/// The bytes of a PCD v0.7 file with fields x y z (f32).
pub fn emit(points: &[Point], data: PcdData) -> Vec<u8> {
    let kind = match data {
        PcdData::Ascii => "ascii",
        PcdData::Binary => "binary",
    };
    let n = points.len();
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n\
         TYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n\
         DATA {kind}\n"
    )
    .into_bytes();
    match data {
        PcdData::Ascii => {
            use std::io::Write;
            for p in points {
                // `{}` on f32 prints the shortest text that reads back to the same value.
                let _ = writeln!(out, "{} {} {}", p[0], p[1], p[2]);
            }
        }
        PcdData::Binary => {
            out.reserve(n * 12);
            for p in points {
                for c in p {
                    out.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<Point> {
        vec![
            [1.5, -2.25, 0.125],
            [16.290676, 7.108043, 0.327543],
            [0.0, 0.0, -1e-7],
        ]
    }

    #[test]
    fn ascii_and_binary_round_trip_bit_exact() {
        for data in [PcdData::Ascii, PcdData::Binary] {
            let back = parse(&emit(&sample(), data)).unwrap();
            assert_eq!(back, sample(), "{data:?}");
        }
    }

    #[test]
    fn extra_fields_and_f64_are_read() {
        let mut bytes = b"VERSION 0.7\nFIELDS intensity x y z\nSIZE 2 8 8 4\nTYPE U F F F\n\
COUNT 1 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n"
            .to_vec();
        bytes.extend_from_slice(&7u16.to_le_bytes());
        bytes.extend_from_slice(&1.5f64.to_le_bytes());
        bytes.extend_from_slice(&(-2.0f64).to_le_bytes());
        bytes.extend_from_slice(&3.0f32.to_le_bytes());
        assert_eq!(parse(&bytes).unwrap(), vec![[1.5, -2.0, 3.0]]);
        let ascii = b"FIELDS rgb x y z\nSIZE 4 4 4 4\nTYPE U F F F\nCOUNT 1 1 1 1\nPOINTS 2\n\
DATA ascii\n9 1 2 3\n9 4 5 6\n";
        assert_eq!(
            parse(ascii).unwrap(),
            vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
        );
    }

    #[test]
    fn bad_files_name_the_place() {
        let mut bin = emit(&sample(), PcdData::Binary);
        let full = bin.len();
        bin.truncate(full - 5);
        match parse(&bin) {
            Err(PcdError::Truncated {
                expected, actual, ..
            }) => {
                assert_eq!(expected, 36);
                assert_eq!(actual, 31);
            }
            other => panic!("{other:?}"),
        }
        let ascii = b"FIELDS x y z\nPOINTS 2\nDATA ascii\n1 2 3\n1 two 3\n";
        assert!(matches!(
            parse(ascii),
            Err(PcdError::AsciiRecord { line: 5, .. })
        ));
        assert!(matches!(
            parse(b"FIELDS x y\nPOINTS 1\nDATA ascii\n1 2\n"),
            Err(PcdError::MissingField { field: "z" })
        ));
        assert!(matches!(
            parse(b"FIELDS x y z\nSIZE 4 4\n"),
            Err(PcdError::Header { line: 2, .. })
        ));
        assert!(matches!(
            parse(b"FIELDS x y z\nPOINTS 1\nDATA binary_compressed\n"),
            Err(PcdError::DataKind(_))
        ));
        assert!(matches!(
            parse(b"FIELDS x y z\nPOINTS 1\n"),
            Err(PcdError::MissingKey { key: "DATA" })
        ));
        // Any prefix of a valid file is an error or a shorter cloud, never a panic.
        let good = emit(&sample(), PcdData::Binary);
        for cut in 0..good.len() {
            let _ = parse(&good[..cut]);
        }
    }
}
