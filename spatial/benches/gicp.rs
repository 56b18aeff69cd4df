//! G-ICP on the shared 20 000-point street pair with small_gicp's reference settings (voxel
//! 0.25 m, k = 20, max correspondence 2 m, one thread): preprocessing and registration
//! apart, beside a copy of the same clouds' bytes. small_gicp 1.0.1 on this kind of machine
//! (data README): preprocessing 49.5 ms, registration 20.5 ms.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Isometry3;
use twinfuse_spatial::{Gicp, GicpCloud, GicpPrep, pcd};

mod common;

const PREP: GicpPrep = GicpPrep { voxel: 0.25, k: 20 };

fn bench(c: &mut Criterion) {
    let Some(dir) = twinfuse_testdata::shared_data("registration/street_pair_a") else {
        return;
    };
    let (Ok(target), Ok(source)) = (
        pcd::read(&dir.join("target.pcd")),
        pcd::read(&dir.join("source.pcd")),
    ) else {
        eprintln!("street_pair_a: cannot read the clouds");
        return;
    };
    let mut g = c.benchmark_group("gicp_street_pair_a");
    g.bench_function("memcpy_both_clouds_baseline", |b| {
        b.iter(|| {
            let t = black_box(&target).clone();
            let s = black_box(&source).clone();
            black_box((t, s))
        })
    });
    g.bench_function("preprocess_both", |b| {
        b.iter(|| {
            let t = GicpCloud::new(black_box(&target), &PREP);
            let s = GicpCloud::new(black_box(&source), &PREP);
            black_box((t.is_ok(), s.is_ok()))
        })
    });
    let (Ok(t), Ok(s)) = (
        GicpCloud::new(&target, &PREP),
        GicpCloud::new(&source, &PREP),
    ) else {
        return;
    };
    let gicp = Gicp::default();
    common::print_cpu_time("memcpy_both_clouds_baseline", 200, || {
        black_box((black_box(&target).clone(), black_box(&source).clone()));
    });
    common::print_cpu_time("preprocess_both", 20, || {
        black_box((
            GicpCloud::new(&target, &PREP).is_ok(),
            GicpCloud::new(&source, &PREP).is_ok(),
        ));
    });
    common::print_cpu_time("register", 20, || {
        black_box(gicp.register(&t, &s, &Isometry3::identity()).iterations);
    });
    g.bench_function("register", |b| {
        b.iter(|| black_box(gicp.register(&t, &s, &Isometry3::identity())).iterations)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
