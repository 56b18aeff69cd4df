//! Livox point-packet decode: the 556 type-2 packets (53 376 points) of the real Tele-15
//! capture, already in RAM, decoded by `PointDecoder` as the daemon's `LivoxSource` does it:
//! one reused `PointBuffer` cleared before each packet (x, y, z, reflectivity, tag per
//! point; one span per packet from which echo, line and time follow). Baseline: memcpy of
//! the same packet bytes.
//! Both report Throughput::Elements(points) so criterion's points/s figures compare directly,
//! once in wall time and once in the bench thread's CPU time (`livox_point_decode_cpu`:
//! steadier on the shared machine, where other processes hold the cores).
//!
//! Data: $TWINFUSE_SHARED_DATA/livox (default ../shared/data relative to the repo); if the
//! capture is absent, prints a message and benchmarks nothing.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::measurement::Measurement;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use twinfuse_livox::{DeviceType, IntervalSource, PointBuffer, PointDecoder};

fn capture() -> PathBuf {
    match std::env::var_os("TWINFUSE_SHARED_DATA") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    }
    .join("livox/tele15_ptp_type2_imu_first600.pcap")
}

#[path = "../../../benches/support/pcap_udp.rs"]
mod pcap_udp;
use pcap_udp::udp_payloads;

#[path = "../../../benches/support/cpu_time.rs"]
mod cpu_time;
use cpu_time::ThreadCpuTime;

fn wall(c: &mut Criterion) {
    bench(c, "livox_point_decode");
}

fn cpu(c: &mut Criterion<ThreadCpuTime>) {
    bench(c, "livox_point_decode_cpu");
}

fn bench<M: Measurement>(c: &mut Criterion<M>, group_name: &str) {
    let path = capture();
    let packets: Vec<Vec<u8>> = udp_payloads(&path)
        .into_iter()
        .filter(|p| p.len() == 1362)
        .collect();
    if packets.len() != 556 {
        eprintln!(
            "point_decode: expected 556 type-2 packets in {}, found {}; nothing to benchmark",
            path.display(),
            packets.len()
        );
        return;
    }
    let points = packets.len() as u64 * 96;
    let mut group = c.benchmark_group(group_name);
    group.throughput(Throughput::Elements(points));

    let mut dec = PointDecoder::new(DeviceType::Tele15, IntervalSource::Estimated);
    // The daemon's buffer: one packet's returns at most, cleared per packet.
    let mut buf = PointBuffer::with_capacity(128);
    group.bench_function("decode_tele15_556_packets", |b| {
        b.iter(|| {
            let mut returns = 0;
            for p in &packets {
                buf.clear();
                let _ = black_box(dec.decode(black_box(p), &mut buf));
                returns += black_box(&buf).len();
            }
            returns
        })
    });

    let mut copy = vec![0u8; packets.len() * 1362];
    group.bench_function("memcpy_same_bytes", |b| {
        b.iter(|| {
            for (dst, p) in copy.chunks_exact_mut(1362).zip(&packets) {
                dst.copy_from_slice(black_box(p));
            }
            black_box(copy.as_ptr())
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
