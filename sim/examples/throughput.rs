//! Prints rays/s of the dual OS1-32 demo (cast + noise + encode) in process CPU time,
//! which stays meaningful on a loaded machine: `cargo run --release -p twinfuse-sim
//! --example throughput [seconds]`.

use std::time::Instant;
use twinfuse_sim::{SimConfig, Simulation};

/// User + system CPU seconds of this process (Linux /proc; 0 elsewhere).
fn cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name; utime and stime are 14 and 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

fn main() -> Result<(), twinfuse_sim::SimError> {
    let secs: f64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(2.0);
    let sim = Simulation::new(SimConfig::dual_os1_32_demo(), secs)?;
    let (c0, w0) = (cpu_s(), Instant::now());
    let mut packets = 0u64;
    let mut rays = 0u64;
    for p in sim.packets() {
        let p = p?;
        packets += 1;
        rays += sim
            .ouster(p.sensor)
            .map_or(0, |o| 16 * o.rays().rows as u64);
    }
    let (cpu, wall) = (cpu_s() - c0, w0.elapsed().as_secs_f64());
    println!(
        "{secs} s simulated: {packets} packets, {rays} rays; cpu {cpu:.2} s ({:.0} rays/s), wall {wall:.2} s; real-time factor (cpu) {:.2}",
        rays as f64 / cpu,
        secs / cpu
    );
    Ok(())
}
