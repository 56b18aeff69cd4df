//! Xbus framing + MTData2 decode throughput on the real einride captures (all four
//! precisions, GNSS messages included) and the MTi-G-700 capture, each fed in 4 KiB reads
//! through `Decoder::push`, beside a memcpy of the same bytes. Throughput::Bytes, so
//! criterion reports MB/s directly.
//!
//! Data: $TWINFUSE_SHARED_DATA/xsens (default ../shared/data relative to the repo); a
//! capture that is absent is left out with a message.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use twinfuse_xsens::{Decoder, Output};

const CAPTURES: [&str; 2] = ["einride", "markvilar_mti-g-700_quat_20260412.bin"];

fn data_dir() -> PathBuf {
    match std::env::var_os("TWINFUSE_SHARED_DATA") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    }
    .join("xsens")
}

/// The five einride captures concatenated, or the named file.
fn load(name: &str) -> Vec<u8> {
    let dir = data_dir();
    if name == "einride" {
        (1..=5)
            .filter_map(|n| std::fs::read(dir.join(format!("einride{n}.output.bin"))).ok())
            .flatten()
            .collect()
    } else {
        std::fs::read(dir.join(name)).unwrap_or_default()
    }
}

fn bench(c: &mut Criterion) {
    for name in CAPTURES {
        let bytes = load(name);
        if bytes.is_empty() {
            eprintln!(
                "mtdata2 bench: {name} not found under {}",
                data_dir().display()
            );
            continue;
        }
        let mut g = c.benchmark_group(format!("xsens/{name}"));
        g.throughput(Throughput::Bytes(bytes.len() as u64));
        g.bench_function("deframe+decode", |b| {
            b.iter(|| {
                let mut dec = Decoder::new();
                let mut acc = 0.0f64;
                for chunk in bytes.chunks(4096) {
                    dec.push(black_box(chunk), 0, |o| {
                        if let Output::Data { sample, .. } = o {
                            acc += sample.sample_time_fine.map_or(0.0, f64::from);
                        }
                    });
                }
                black_box(acc)
            })
        });
        let mut dst = vec![0u8; bytes.len()];
        g.bench_function("memcpy", |b| {
            b.iter(|| {
                dst.copy_from_slice(black_box(&bytes));
                black_box(&dst);
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
