//! Shared by the integration tests: run a byte stream through the decoder in a given
//! chunking and keep every output as an owned record, so runs can be compared.

#![allow(dead_code)] // each test binary uses part of this

use twinfuse_ubx::{DecodeError, FrameError, GnssDecoder, GpsTime, Message, Output, StreamStats};

#[derive(Clone, Debug, PartialEq)]
pub enum Rec {
    Ubx {
        offset: u64,
        class: u8,
        id: u8,
        message: Message,
        epoch: Option<GpsTime>,
    },
    Nmea {
        offset: u64,
        text: Vec<u8>,
    },
    Rtcm3 {
        offset: u64,
        number: Option<u16>,
        len: usize,
    },
    FrameError(FrameError),
    DecodeError(DecodeError),
}

impl Rec {
    pub fn is_frame(&self) -> bool {
        matches!(self, Rec::Ubx { .. } | Rec::Nmea { .. } | Rec::Rtcm3 { .. })
    }
}

pub fn drain(dec: &mut GnssDecoder, out: &mut Vec<Rec>) {
    while let Some(o) = dec.next() {
        out.push(match o {
            Output::Ubx(m) => Rec::Ubx {
                offset: m.frame.offset,
                class: m.frame.class,
                id: m.frame.id,
                message: m.message,
                epoch: m.epoch,
            },
            Output::Nmea(s) => Rec::Nmea {
                offset: s.offset,
                text: s.text.to_vec(),
            },
            Output::Rtcm3(r) => Rec::Rtcm3 {
                offset: r.offset,
                number: r.message_number(),
                len: r.payload.len(),
            },
            Output::FrameError(e) => Rec::FrameError(e),
            Output::DecodeError(e) => Rec::DecodeError(e),
        });
    }
}

/// Decodes `bytes` fed `chunk` bytes at a time, then finishes the stream.
pub fn run(bytes: &[u8], chunk: usize) -> (Vec<Rec>, StreamStats) {
    let mut dec = GnssDecoder::new();
    let mut out = Vec::new();
    for c in bytes.chunks(chunk.max(1)) {
        dec.push(c);
        drain(&mut dec, &mut out);
    }
    dec.finish();
    drain(&mut dec, &mut out);
    (out, dec.stats())
}

/// The shared capture `gnss/<name>`, or None (test skips) without TWINFUSE_SHARED_DATA.
pub fn capture(name: &str) -> Option<Vec<u8>> {
    let path = twinfuse_testdata::shared_data(&format!("gnss/{name}"))?;
    Some(std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
}

/// Rows of `gnss/expected/<name>` as (header, rows) with fields split on commas.
pub fn expected_csv(name: &str) -> Option<(Vec<String>, Vec<Vec<String>>)> {
    let path = twinfuse_testdata::shared_data(&format!("gnss/expected/{name}"))?;
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines().filter(|l| !l.is_empty());
    let header = lines.next()?.split(',').map(str::to_owned).collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    Some((header, rows))
}

/// Looks a column up by name in one CSV row.
pub struct Row<'a> {
    pub header: &'a [String],
    pub fields: &'a [String],
}

impl Row<'_> {
    pub fn get(&self, col: &str) -> &str {
        let i = self
            .header
            .iter()
            .position(|h| h == col)
            .unwrap_or_else(|| panic!("no column {col}"));
        &self.fields[i]
    }
    pub fn int(&self, col: &str) -> i64 {
        self.get(col)
            .parse()
            .unwrap_or_else(|e| panic!("{col} = {:?}: {e}", self.get(col)))
    }
    pub fn float(&self, col: &str) -> f64 {
        self.get(col)
            .parse()
            .unwrap_or_else(|e| panic!("{col} = {:?}: {e}", self.get(col)))
    }
}

/// An integer in units of 10^-decimals as the exact decimal string the expected CSVs use.
pub fn fixed(value: i64, decimals: u32) -> String {
    let scale = 10i64.pow(decimals);
    let sign = if value < 0 { "-" } else { "" };
    let a = value.unsigned_abs();
    let s = scale as u64;
    if decimals == 0 {
        return format!("{sign}{a}");
    }
    format!(
        "{sign}{}.{:0width$}",
        a / s,
        a % s,
        width = decimals as usize
    )
}

/// The frames of the stream in order (1-based index as the expected CSVs count them).
pub fn frames(recs: &[Rec]) -> Vec<&Rec> {
    recs.iter().filter(|r| r.is_frame()).collect()
}
