//! Ray-casting throughput of the street scene and of the full OS1-32 packet pipeline
//! (cast + noise + encode); the demo needs 2 x 655 360 rays/s.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector3;
use std::hint::black_box;
use twinfuse_sim::scene::{Ray, Scene};
use twinfuse_sim::{SimConfig, Simulation};

fn rays(c: &mut Criterion) {
    let scene = Scene::street();
    let snap = scene.snapshot(5.0);
    // One OS1-32-like revolution from the middle of the street: 1024 azimuths x 32 beams.
    let origin = Vector3::new(30.0, 1.5, 1.9);
    let dirs: Vec<Vector3<f64>> = (0..1024)
        .flat_map(|a| {
            let az = a as f64 / 1024.0 * std::f64::consts::TAU;
            (0..32).map(move |b| {
                let el = (21.0 - 43.0 * b as f64 / 31.0).to_radians();
                Vector3::new(az.cos() * el.cos(), az.sin() * el.cos(), el.sin())
            })
        })
        .collect();
    let mut g = c.benchmark_group("street");
    g.throughput(Throughput::Elements(dirs.len() as u64));
    g.bench_function("cast_revolution_32x1024", |b| {
        b.iter(|| {
            let mut hits = 0usize;
            for d in &dirs {
                hits += scene.cast_in(&snap, &Ray::new(origin, *d), 120.0).is_some() as usize;
            }
            black_box(hits)
        })
    });
    g.finish();
}

fn packets(c: &mut Criterion) {
    // 0.05 s of the demo = one revolution of each OS1-32 at 1024x20 = 2 x 32 768 rays.
    let sim = Simulation::new(SimConfig::dual_os1_32_demo(), 0.05).unwrap();
    let n_rays = 16 * 32 * sim.packets().count() as u64;
    let mut g = c.benchmark_group("demo");
    g.throughput(Throughput::Elements(n_rays));
    g.bench_function("dual_os1_32_packets_50ms", |b| {
        b.iter(|| {
            black_box(
                sim.packets()
                    .map(|p| p.unwrap().payload[40])
                    .fold(0u8, |a, x| a ^ x),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, rays, packets);
criterion_main!(benches);
