//! On-CPU time of the bench thread, beside criterion's wall time: the machine is shared
//! with other builds, and wall time then counts the waits for a core too.

/// Runs `f` `n` times and prints the mean on-CPU time per run (Linux schedstat); prints
/// nothing where that file does not exist.
pub fn print_cpu_time(name: &str, n: u32, mut f: impl FnMut()) {
    let read = || -> Option<u64> {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    };
    let Some(start) = read() else { return };
    let wall = std::time::Instant::now();
    for _ in 0..n {
        f();
    }
    let (Some(end), wall) = (read(), wall.elapsed()) else {
        return;
    };
    let cpu_ms = (end - start) as f64 / 1e6 / f64::from(n);
    let wall_ms = wall.as_secs_f64() * 1e3 / f64::from(n);
    eprintln!("cpu-time {name}: {cpu_ms:.3} ms on CPU, {wall_ms:.3} ms wall, mean of {n}");
}
