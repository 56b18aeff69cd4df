//! File sinks on one 64 x 1024 fused frame (the 20 Hz budget is 50 ms): PCD encode into the
//! reused buffer, PCD to a file (temporary + rename, page cache), all ten NPY channels, and
//! both PNGs. Baseline: memcpy of the same number of bytes as the PCD file.
//!
//! Run: `cargo bench --bench sink_write -- --warm-up-time 1 --measurement-time 3`

// The daemon's allocator, so the figures are the daemon's (src/alloc.rs).
#[global_allocator]
static ALLOCATOR: twinfuse::alloc::LineAligned = twinfuse::alloc::LineAligned;

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use twinfuse::fuse::frame::{FusedFrame, FusedInput, mask};
use twinfuse::sink::npy::fused_channels;
use twinfuse::sink::{
    DirectorySink, FrameSink, NpyWriter, PcdWriter, PngOptions, PngRenderer, SinkFormats,
};
use twinfuse::time::{ClockSource, Stamp, Timestamp};

const H: usize = 64;
const W: usize = 1024;

/// A street-like frame: ranges 2..60 m, one pixel in 8 empty, one in 16 filled.
fn frame() -> FusedFrame {
    let n = H * W;
    let stamp = Stamp::new(
        Timestamp::from_ns(1_700_000_000_000_000_000),
        100,
        ClockSource::Ptp,
    );
    let mut f = FusedFrame::empty(H, W, stamp);
    f.seq = 1;
    f.inputs = vec![FusedInput {
        sensor: 0,
        frame_id: Some(1),
        stamp: None,
    }];
    for i in (0..n).filter(|i| i % 8 != 0) {
        let (row, col) = (i / W, i % W);
        let r = 2.0 + 58.0 * ((row * 31 + col * 7) % 997) as f32 / 997.0;
        let az = col as f32 / W as f32 * std::f32::consts::TAU;
        let el = (22.5 - 45.0 * row as f32 / H as f32).to_radians();
        f.x[i] = r * el.cos() * az.cos();
        f.y[i] = r * el.cos() * az.sin();
        f.z[i] = r * el.sin();
        f.range_m[i] = r;
        f.signal[i] = ((i * 37) % 2000) as f32;
        f.reflectivity[i] = ((i * 13) % 255) as f32;
        f.near_ir[i] = ((i * 11) % 3000) as f32;
        f.t_rel_ns[i] = col as u32 * 48_828;
        f.source[i] = 0;
        f.mask[i] = if i % 16 == 3 {
            mask::FILLED
        } else {
            mask::MEASURED
        };
    }
    f
}

fn sinks(c: &mut Criterion) {
    let frame = Arc::new(frame());
    let mut pcd = PcdWriter::new();
    let pcd_len = pcd.encode_fused(&frame).map(<[u8]>::len).unwrap_or(0);
    let mut group = c.benchmark_group("sink_64x1024");
    group.throughput(Throughput::Elements((H * W) as u64));

    let src = vec![7u8; pcd_len];
    let mut dst = vec![0u8; pcd_len];
    group.bench_function("memcpy_pcd_bytes", |b| {
        b.iter(|| {
            dst.copy_from_slice(black_box(&src));
            black_box(&dst);
        })
    });
    group.bench_function("pcd_encode", |b| {
        b.iter(|| black_box(pcd.encode_fused(&frame).map(<[u8]>::len)))
    });

    let Ok(dir) = tempfile::tempdir() else {
        eprintln!("no temporary directory; file benchmarks skipped");
        return;
    };
    let path = dir.path().join("frame.pcd");
    group.bench_function("pcd_file_atomic", |b| {
        b.iter(|| black_box(pcd.write_fused_file(&frame, &path).is_ok()))
    });

    let mut npy = NpyWriter::new();
    group.bench_function("npy_encode_10_channels", |b| {
        b.iter(|| {
            for (name, channel) in fused_channels(&frame) {
                black_box(npy.encode(name, H, W, channel).map(<[u8]>::len).ok());
            }
        })
    });

    let mut png = PngRenderer::new(PngOptions::default());
    group.bench_function("png_range_and_intensity", |b| {
        b.iter(|| {
            black_box(png.range_fused(&frame).map(<[u8]>::len).ok());
            black_box(png.intensity_fused(&frame).map(<[u8]>::len).ok());
        })
    });

    if let Ok(mut all) = DirectorySink::new(
        dir.path().join("all"),
        "",
        SinkFormats::ALL,
        PngOptions::default(),
    ) {
        group.bench_function("directory_sink_all_formats", |b| {
            b.iter(|| black_box(all.write_fused(&frame).is_ok()))
        });
    }
    group.finish();
}

criterion_group!(benches, sinks);
criterion_main!(benches);
