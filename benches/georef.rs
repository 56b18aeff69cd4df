//! Georeferencing cost per point: JGD2011 geodetic -> JPRCS zone IX (the seed's Tokyo site)
//! and -> local ENU, over 24 000 points (100 ms of a 240 000 points/s Livox). Baseline: a copy
//! of the same coordinates. Goal (issue 7): <= 100 ns per point.
//!
//! Run: `cargo bench --bench georef -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use twinfuse::geo::{Geodetic, JprcsZone, LocalEnu};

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

fn georef(c: &mut Criterion) {
    let pts = points();
    let zone = JprcsZone::new(9).expect("zone IX exists");
    let enu = LocalEnu::new(pts[0]).expect("a valid origin");
    let mut group = c.benchmark_group("georef_24k_points");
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

criterion_group!(benches, georef);
criterion_main!(benches);
