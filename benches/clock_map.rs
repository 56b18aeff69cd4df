//! The cost of putting one packet's stamp on the common timebase in steady state: a
//! free-running clock (lower-envelope fit, 30 s of pairs already seen) and a PTP clock, each
//! as `map` alone and as the per-packet `observe` + `map`; the baseline is the same work
//! without a model: reading the same i64s and building a `Stamp` with a fixed offset.

// The daemon's allocator, so the figures are the daemon's (src/alloc.rs).
#[global_allocator]
static ALLOCATOR: twinfuse::alloc::LineAligned = twinfuse::alloc::LineAligned;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use twinfuse::time::{ClockSource, HostClock, SensorClock, SensorTimebase, Stamp, Timestamp};

const PERIOD_NS: i64 = 1_562_500; // 640 packets/s
const N: usize = 4096;

/// (sensor ns, host receive ns) pairs of a clock with skew and up to 1 ms of queueing.
fn pairs(sensor0: i64, host0: i64, from: i64, n: usize) -> Vec<(i64, i64)> {
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    (from..from + n as i64)
        .map(|k| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let s = sensor0 + k * PERIOD_NS + (k * PERIOD_NS) / 25_000; // +40 ppm
            (s, host0 + k * PERIOD_NS + 20_000 + (x % 1_000_000) as i64)
        })
        .collect()
}

fn warmed(timebase: SensorTimebase, sensor0: i64, host0: i64) -> SensorClock {
    let mut c = SensorClock::new(timebase, HostClock::configured(1_000_000));
    for (s, h) in pairs(sensor0, host0, 0, 640 * 30) {
        c.observe(s as u64, Timestamp::from_ns(h));
    }
    c
}

fn bench(c: &mut Criterion) {
    let host0 = 1_700_000_037_000_000_000i64;
    let cases = [
        (
            "free_running",
            SensorTimebase::FreeRunning,
            3_577_000_000_000i64,
        ),
        ("ptp", SensorTimebase::Ptp { utc: false }, host0),
    ];
    let mut g = c.benchmark_group("clock_map");
    let base = pairs(3_577_000_000_000, host0, 640 * 30, N);
    g.bench_function("baseline_copy", |b| {
        let mut i = 0;
        b.iter(|| {
            let (s, _) = base[i % N];
            i += 1;
            black_box(Stamp::new(
                Timestamp::from_ns(black_box(s) + 1_000),
                1_000,
                ClockSource::FreeRunning,
            ))
        })
    });
    for (name, tb, sensor0) in cases {
        let stream = pairs(sensor0, host0, 640 * 30, N);
        let clock = warmed(tb, sensor0, host0);
        g.bench_function(format!("{name}_map"), |b| {
            let mut i = 0;
            b.iter(|| {
                let (s, _) = stream[i % N];
                i += 1;
                black_box(clock.map(black_box(s) as u64))
            })
        });
        // 64 packets per iteration: divide by 64 for one packet.
        g.bench_function(format!("{name}_observe_map_x64"), |b| {
            // Each batch starts from the warmed clock so every pair is steady state.
            b.iter_batched_ref(
                || clock.clone(),
                |c| {
                    let mut last = None;
                    for &(s, h) in &stream[..64] {
                        c.observe(s as u64, Timestamp::from_ns(h));
                        last = c.map(s as u64);
                    }
                    black_box(last)
                },
                criterion::BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
