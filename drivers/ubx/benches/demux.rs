//! Demux + decode throughput (MB/s) beside a memcpy of the same bytes. Inputs: the real
//! 1.2 MB mixed UBX + NMEA log and the F9P high-precision log (every frame typed) from
//! ../shared/data/gnss when TWINFUSE_SHARED_DATA is set, else a synthetic stream of typed
//! epochs built with this crate's emit side. Fed in 4096-byte reads, like a serial loop.
//!
//! TWINFUSE_SHARED_DATA=/work/shared/data cargo bench -p twinfuse-ubx --bench demux

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use twinfuse_ubx::{GnssDecoder, Output, write_ubx_frame};

const READ: usize = 4096;

fn inputs() -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for name in [
        "gpsd_zed-f9p_hpg111_rawx_nmea.ubx",
        "gpsd_zed-f9p_hpg111_hp.ubx",
    ] {
        if let Some(path) = twinfuse_testdata::shared_data(&format!("gnss/{name}")) {
            let bytes = std::fs::read(&path).expect("capture");
            // Repeat small logs so one iteration is not dominated by setup.
            let reps = (1 << 20) / bytes.len() + 1;
            out.push((name.to_owned(), bytes.repeat(reps)));
        }
    }
    if out.is_empty() {
        out.push(("synthetic_epochs".to_owned(), synthetic()));
    }
    out
}

fn synthetic() -> Vec<u8> {
    let mut s = Vec::new();
    for i in 0..10_000u32 {
        let itow = (i * 100).to_le_bytes();
        let mut pvt = [0u8; 92];
        pvt[..4].copy_from_slice(&itow);
        write_ubx_frame(0x01, 0x07, &pvt, &mut s);
        let mut hp = [0u8; 36];
        hp[4..8].copy_from_slice(&itow);
        write_ubx_frame(0x01, 0x14, &hp, &mut s);
        write_ubx_frame(0x01, 0x61, &itow, &mut s);
    }
    s
}

/// Decodes the whole stream; returns a value that depends on every output.
fn decode(bytes: &[u8]) -> u64 {
    let mut dec = GnssDecoder::new();
    let mut acc = 0u64;
    for chunk in bytes.chunks(READ) {
        dec.push(chunk);
        while let Some(o) = dec.next() {
            acc = acc.wrapping_add(match o {
                Output::Ubx(m) => m.epoch.map_or(1, |t| t.0 as u64),
                Output::Nmea(s) => s.text.len() as u64,
                Output::Rtcm3(r) => r.payload.len() as u64,
                Output::FrameError(e) => e.offset,
                Output::DecodeError(_) => 7,
            });
        }
    }
    dec.finish();
    while dec.next().is_some() {}
    acc
}

fn bench(c: &mut Criterion) {
    for (name, bytes) in inputs() {
        let mut g = c.benchmark_group(format!("demux/{name}"));
        g.throughput(Throughput::Bytes(bytes.len() as u64));
        g.bench_function("demux_decode", |b| b.iter(|| decode(black_box(&bytes))));
        let mut dst = vec![0u8; bytes.len()];
        g.bench_function("memcpy", |b| {
            b.iter(|| {
                for (d, s) in dst.chunks_mut(READ).zip(black_box(&bytes).chunks(READ)) {
                    d.copy_from_slice(s);
                }
                black_box(&dst);
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
