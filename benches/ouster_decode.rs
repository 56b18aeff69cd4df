//! Ouster decode + XYZ of one OS-2-128-U1 frame (128 x 1024 RNG19, 64 packets already in
//! RAM): push every packet into a `FrameAssembler`, pop the frame, compute XYZ into reused
//! buffers, recycle the frame. Baseline: memcpy of the same packet bytes. Both report
//! Throughput::Elements(128 * 1024) so criterion's points/s figures compare directly. In wall
//! time (`ouster_decode`) and thread CPU time (`ouster_decode_cpu`, robust to other
//! processes taking the core on a shared machine).
//!
//! Data: $TWINFUSE_SHARED_DATA/ouster (default ../shared/data relative to the repo); if the
//! capture is absent, prints a message and benchmarks nothing.

// The daemon's allocator, so the figures are the daemon's (src/alloc.rs).
#[global_allocator]
static ALLOCATOR: twinfuse::alloc::LineAligned = twinfuse::alloc::LineAligned;

use std::hint::black_box;
use std::path::PathBuf;

use criterion::measurement::Measurement;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use twinfuse_ouster::{FrameAssembler, SensorInfo, XyzLut};

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::ThreadCpuTime;

const STEM: &str = "OS-2-128-U1_v2.3.0_1024x10";

fn data_dir() -> PathBuf {
    match std::env::var_os("TWINFUSE_SHARED_DATA") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"),
    }
    .join("ouster")
}

#[path = "support/pcap_udp.rs"]
mod pcap_udp;
use pcap_udp::udp_payloads;

fn wall(c: &mut Criterion) {
    bench(c, "ouster_decode");
}

fn cpu(c: &mut Criterion<ThreadCpuTime>) {
    bench(c, "ouster_decode_cpu");
}

fn bench<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let dir = data_dir();
    let (pcap, meta) = (
        dir.join(format!("{STEM}.pcap")),
        dir.join(format!("{STEM}.json")),
    );
    let Ok(text) = std::fs::read_to_string(&meta) else {
        eprintln!(
            "ouster_decode: {} not found; nothing to benchmark",
            meta.display()
        );
        return;
    };
    let info = SensorInfo::from_json(&text).expect("metadata of the benchmark capture");
    let mut asm = FrameAssembler::new(&info).expect("packet format");
    let size = asm.format().lidar_packet_size();
    let mut packets: Vec<Vec<u8>> = udp_payloads(&pcap)
        .into_iter()
        .filter(|p| p.len() == size)
        .collect();
    if packets.len() != 64 {
        eprintln!(
            "ouster_decode: expected 64 lidar packets in {}, found {}",
            pcap.display(),
            packets.len()
        );
        return;
    }
    let lut = XyzLut::new(&info);
    let points = info.format.pixels_per_column * info.format.columns_per_frame;
    let (mut x, mut y, mut z) = (vec![0f32; points], vec![0f32; points], vec![0f32; points]);

    // The same 64 packets are replayed as frame after frame: the assembler would drop a
    // repeated frame_id as late, so each iteration stamps the next one (bytes 2-3 of the
    // STANDARD header; this capture's footer is the FW 2.3 filler, no CRC to redo).
    let mut frame_id = 0u16;
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(points as u64));
    g.bench_function("assemble_xyz_os2_128x1024", |b| {
        b.iter(|| {
            next_frame(&mut packets, &mut frame_id);
            for p in &packets {
                let _ = asm.push(black_box(p));
            }
            let frame = asm.pop_frame().expect("complete frame");
            lut.compute(&frame.range_mm, &mut x, &mut y, &mut z);
            black_box((&x, &y, &z));
            asm.recycle(frame);
        })
    });
    g.bench_function("assemble_only_os2_128x1024", |b| {
        b.iter(|| {
            next_frame(&mut packets, &mut frame_id);
            for p in &packets {
                let _ = asm.push(black_box(p));
            }
            let frame = asm.pop_frame().expect("complete frame");
            black_box(&frame.range_mm);
            asm.recycle(frame);
        })
    });
    let mut sink = vec![0u8; size * packets.len()];
    g.bench_function("memcpy_baseline_same_bytes", |b| {
        b.iter(|| {
            for (dst, p) in sink.chunks_exact_mut(size).zip(&packets) {
                dst.copy_from_slice(black_box(p));
            }
            black_box(&sink);
        })
    });
    g.finish();
}

fn next_frame(packets: &mut [Vec<u8>], frame_id: &mut u16) {
    *frame_id = frame_id.wrapping_add(1);
    for p in packets {
        p[2..4].copy_from_slice(&frame_id.to_le_bytes());
    }
}

criterion_group!(wall_time, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = cpu
}
criterion_main!(wall_time, cpu_time);
