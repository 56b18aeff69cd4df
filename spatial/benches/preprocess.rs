//! Voxel downsampling (2, 5, 10 cm) and difference detection against a base map on 24 000
//! points (100 ms of a 240 000 points/s Livox), beside a copy of the same bytes.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use twinfuse_spatial::synthetic::{self, Rng};
use twinfuse_spatial::{BaseMap, DifferenceDetector, Point, VoxelGrid};

mod common;

const POINTS: usize = 24_000;

/// Exactly `n` points spread evenly over a denser sampling of `scene`.
fn frame(scene: &[synthetic::Patch], n: usize, seed: u64) -> Vec<Point> {
    let dense = synthetic::sample(scene, 30.0, 0.02, &mut Rng::new(seed));
    (0..n)
        .filter_map(|i| dense.get(i * dense.len() / n).copied())
        .collect()
}

fn bench(c: &mut Criterion) {
    let street = synthetic::street();
    let mut with_cars = street.clone();
    with_cars.extend(synthetic::boxed([2.0, 0.0], [4.4, 1.8, 1.5], 0.1, 0.0));
    with_cars.extend(synthetic::boxed([-8.0, 2.0], [0.6, 0.6, 1.7], 0.0, 0.0));
    let pts = frame(&with_cars, POINTS, 1);
    let mut g = c.benchmark_group("preprocess_24k");
    g.bench_function("memcpy_baseline", |b| b.iter(|| black_box(&pts).clone()));
    common::print_cpu_time("memcpy_baseline", 1000, || {
        black_box(black_box(&pts).clone());
    });
    let mut out = Vec::with_capacity(POINTS);
    for leaf in [0.02f32, 0.05, 0.10] {
        let Some(mut grid) = VoxelGrid::new(leaf) else {
            return;
        };
        let name = format!("voxel_{:.0}cm", leaf * 100.0);
        common::print_cpu_time(&name, 50, || {
            black_box(grid.downsample(black_box(&pts), &mut out));
        });
        g.bench_function(name, |b| {
            b.iter(|| grid.downsample(black_box(&pts), &mut out).output)
        });
    }
    // Base map: the static street, 5 cm voxels of a dense sampling.
    let mut map_pts = Vec::new();
    let Some(mut grid) = VoxelGrid::new(0.05) else {
        return;
    };
    grid.downsample(
        &synthetic::sample(&street, 200.0, 0.02, &mut Rng::new(2)),
        &mut map_pts,
    );
    let map = BaseMap::from_points(map_pts);
    let Some(det) = DifferenceDetector::new(0.1) else {
        return;
    };
    let mut dynamic = Vec::with_capacity(POINTS);
    eprintln!(
        "base map {} points; {} of {} frame points dynamic",
        map.cloud().len(),
        det.detect(&map, &pts, &mut dynamic).dynamic,
        pts.len()
    );
    common::print_cpu_time("difference_detection", 10, || {
        black_box(det.detect(&map, black_box(&pts), &mut dynamic));
    });
    g.bench_function("difference_detection", |b| {
        b.iter(|| det.detect(&map, black_box(&pts), &mut dynamic).dynamic)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
