//! Georeferencing cost per point: JGD2011 geodetic -> JPRCS zone IX (the seed's Tokyo site)
//! and -> local ENU, over 24 000 points (100 ms of a 240 000 points/s Livox). Baseline: a copy
//! of the same coordinates. Goal (issue 7): <= 100 ns per point. Each case runs twice: wall
//! time, and the bench thread's CPU time (`_cpu` group), which on the shared machine does not
//! count the time other processes hold the core.
//!
//! Run: `cargo bench --bench georef -- --warm-up-time 1 --measurement-time 3`

// The daemon's allocator, so the figures are the daemon's (src/alloc.rs).
#[global_allocator]
static ALLOCATOR: twinfuse::alloc::LineAligned = twinfuse::alloc::LineAligned;

use std::hint::black_box;

use criterion::measurement::Measurement;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use twinfuse::geo::{Geodetic, GridPoint, JprcsZone, LocalEnu};

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::ThreadCpuTime;

const N: usize = 24_000;

/// Points scattered over about 2 km around Tokyo station, heights 30..60 m.
fn points() -> Vec<Geodetic> {
    (0..N)
        .map(|i| {
            let u = (i * 7919 % N) as f64 / N as f64;
            let v = (i * 104_729 % N) as f64 / N as f64;
            Geodetic::new(35.67 + 0.02 * u, 139.76 + 0.02 * v, 30.0 + 30.0 * u * v)
        })
        .collect()
}

fn wall(c: &mut Criterion) {
    georef(c, "georef_24k_points");
}

fn cpu(c: &mut Criterion<ThreadCpuTime>) {
    georef(c, "georef_24k_points_cpu");
}

fn georef<M: Measurement>(c: &mut Criterion<M>, group_name: &str) {
    let pts = points();
    let zone = JprcsZone::new(9).expect("zone IX exists");
    let enu = LocalEnu::new(pts[0]).expect("a valid origin");
    let zero = GridPoint {
        north_m: 0.0,
        east_m: 0.0,
        h_m: 0.0,
    };
    let mut grid = vec![zero; N];
    zone.forward_many(&pts, &mut grid)
        .expect("all points valid");
    let mut group = c.benchmark_group(group_name);
    group.throughput(Throughput::Elements(N as u64));
    group.bench_function("baseline_copy", |b| {
        let mut out = vec![[0.0f64; 3]; N];
        b.iter(|| {
            for (o, p) in out.iter_mut().zip(black_box(&pts)) {
                *o = [p.lat_deg, p.lon_deg, p.h_m];
            }
            black_box(&out);
        })
    });
    group.bench_function("jprcs_zone9_forward", |b| {
        let mut out = vec![[0.0f64; 3]; N];
        b.iter(|| {
            for (o, p) in out.iter_mut().zip(black_box(&pts)) {
                if let Ok(g) = zone.forward(*p) {
                    *o = [g.north_m, g.east_m, g.h_m];
                }
            }
            black_box(&out);
        })
    });
    group.bench_function("jprcs_zone9_forward_many", |b| {
        let mut out = vec![zero; N];
        b.iter(|| {
            zone.forward_many(black_box(&pts), &mut out)
                .expect("all points valid");
            black_box(&out);
        })
    });
    group.bench_function("jprcs_zone9_inverse", |b| {
        let mut out = vec![[0.0f64; 3]; N];
        b.iter(|| {
            for (o, p) in out.iter_mut().zip(black_box(&grid)) {
                if let Ok(g) = zone.inverse(*p) {
                    *o = [g.lat_deg, g.lon_deg, g.h_m];
                }
            }
            black_box(&out);
        })
    });
    group.bench_function("local_enu_forward", |b| {
        let mut out = vec![[0.0f64; 3]; N];
        b.iter(|| {
            for (o, p) in out.iter_mut().zip(black_box(&pts)) {
                if let Ok(v) = enu.forward(*p) {
                    *o = [v.x, v.y, v.z];
                }
            }
            black_box(&out);
        })
    });
    group.finish();
}

criterion_group!(wall_time, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = cpu
}
criterion_main!(wall_time, cpu_time);
