//! On-CPU time of the process (every thread: the stages run on rayon's pool), beside
//! criterion's wall time: the machine is shared with other builds, and wall time then
//! counts the waits for a core too.

/// Runs `f` `n` times and prints the mean on-CPU time per run of all the process's threads
/// (Linux schedstat) and the wall time; prints nothing where those files do not exist.
pub fn print_cpu_time(name: &str, n: u32, mut f: impl FnMut()) {
    let read = || -> Option<u64> {
        let mut total = 0;
        for task in std::fs::read_dir("/proc/self/task").ok()? {
            let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
            total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
        }
        Some(total)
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
