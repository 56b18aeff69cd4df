//! Organized fusion of one 64 x 1024 frame from two synthetic OS1-32 scans (~10 % no-return
//! pixels, scattered and in patches): merge alone, merge + paper fill, merge + edge-aware
//! fill, beside a memcpy of all the fused frame's channels; in wall time and thread CPU time.
//! `merge_*_fill` is the one pass the processing loop runs (`merge_fill_into`);
//! `merge_then_*_fill` the two calls one after the other, for comparison.
//! `fusion_8x1024_cpu`: the same rig cut to 4 beams per sensor (a 278 KB frame, inside L2),
//! to see the fill's own cost apart from the frame's memory traffic.

// The daemon's allocator, so the figures are the daemon's (src/alloc.rs).
#[global_allocator]
static ALLOCATOR: twinfuse::alloc::LineAligned = twinfuse::alloc::LineAligned;

use std::hint::black_box;

use criterion::measurement::Measurement;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use twinfuse::fuse::fill::{EdgeAwareFill, FillConfig, FillMethod, PaperFill};
use twinfuse::fuse::frame::{FusedFrame, mask};
use twinfuse::fuse::merge::OrganizedMerger;
use twinfuse::fuse::sync::SyncedSet;
use twinfuse::fuse::synthetic::{HolePattern, Scene, dual_os1_32};
use twinfuse::time::{ClockSource, Stamp, Timestamp};

const P: i64 = 50_000_000;

fn setup() -> (OrganizedMerger, SyncedSet) {
    setup_beams(32)
}

fn setup_beams(beams: usize) -> (OrganizedMerger, SyncedSet) {
    // Walls tall enough that every beam hits something: the no-return share is the holes.
    let scene = Scene {
        wall_height_m: 15.0,
        ..Scene::street()
    };
    let mut sensors = dual_os1_32(0.3).to_vec();
    for s in &mut sensors {
        s.beam_altitude_deg.truncate(beams);
    }
    let scans: Vec<_> = sensors
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let holes = HolePattern::realistic(i as u64 + 11).mask(beams, 1024);
            let t = Timestamp::from_ns(i as i64 * 3_000_000);
            let stamp = Stamp::new(t, 1_000, ClockSource::Ptp);
            Some(scene.render(s, 1, stamp, P, Some(&holes)))
        })
        .collect();
    let set = SyncedSet {
        seq: 1,
        pair_error_ns: 3_000_000,
        reference: Timestamp::from_ns(0),
        scans,
    };
    let merger = OrganizedMerger::new(sensors).expect("valid rig");
    (merger, set)
}

/// Bytes of every per-pixel channel of a fused frame.
fn frame_bytes(f: &FusedFrame) -> usize {
    let n = f.height * f.width;
    n * (7 * size_of::<f32>() + size_of::<u32>() + 2)
}

fn copy_frame(src: &FusedFrame, dst: &mut FusedFrame) {
    dst.x.copy_from_slice(&src.x);
    dst.y.copy_from_slice(&src.y);
    dst.z.copy_from_slice(&src.z);
    dst.range_m.copy_from_slice(&src.range_m);
    dst.signal.copy_from_slice(&src.signal);
    dst.reflectivity.copy_from_slice(&src.reflectivity);
    dst.near_ir.copy_from_slice(&src.near_ir);
    dst.t_rel_ns.copy_from_slice(&src.t_rel_ns);
    dst.source.copy_from_slice(&src.source);
    dst.mask.copy_from_slice(&src.mask);
}

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::ThreadCpuTime;

fn wall(c: &mut Criterion) {
    bench_fusion(c, "fusion_64x1024");
}

fn cpu(c: &mut Criterion<ThreadCpuTime>) {
    bench_fusion(c, "fusion_64x1024_cpu");
}

fn small(c: &mut Criterion<ThreadCpuTime>) {
    let (merger, set) = setup_beams(4);
    let mut out = merger.new_frame();
    let mut g = c.benchmark_group("fusion_8x1024_cpu");
    merge_and_fills(&mut g, &merger, &set, &mut out);
    g.finish();
}

/// The merge alone and the one-pass merge + fill with each method, into `out`.
fn merge_and_fills<M: Measurement>(
    g: &mut BenchmarkGroup<'_, M>,
    merger: &OrganizedMerger,
    set: &SyncedSet,
    out: &mut FusedFrame,
) {
    g.bench_function("merge", |b| {
        b.iter(|| merger.merge_into(black_box(set), out).expect("merge"))
    });
    for (name, method) in [
        ("merge_paper_fill", FillMethod::Paper),
        ("merge_edge_aware_fill", FillMethod::EdgeAware),
    ] {
        let fill = FillConfig {
            method,
            ..FillConfig::default()
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                merger
                    .merge_fill_into(black_box(set), &fill, out)
                    .expect("merge + fill")
            })
        });
    }
}

fn bench_fusion<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let (merger, set) = setup();
    let mut out = merger.new_frame();
    merger.merge_into(&set, &mut out).expect("merge");
    let empty = out.mask.iter().filter(|&&m| m == mask::EMPTY).count();
    eprintln!(
        "fused frame {} x {}, {:.1} % no return, {} bytes",
        out.height,
        out.width,
        100.0 * empty as f64 / out.mask.len() as f64,
        frame_bytes(&out)
    );
    let src = out.clone();
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Bytes(frame_bytes(&out) as u64));
    g.bench_function("memcpy_frame", |b| {
        b.iter(|| copy_frame(black_box(&src), &mut out))
    });
    merge_and_fills(&mut g, &merger, &set, &mut out);
    g.bench_function("merge_then_paper_fill", |b| {
        b.iter(|| {
            merger.merge_into(black_box(&set), &mut out).expect("merge");
            PaperFill.fill(&mut out).expect("fill")
        })
    });
    let edge = EdgeAwareFill::default();
    g.bench_function("merge_then_edge_aware_fill", |b| {
        b.iter(|| {
            merger.merge_into(black_box(&set), &mut out).expect("merge");
            edge.fill(&mut out).expect("fill")
        })
    });
    g.finish();
}

criterion_group!(wall_time, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = cpu, small
}
criterion_main!(wall_time, cpu_time);
