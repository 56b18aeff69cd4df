//! Thread CPU time of the stage's steps: the loop thread shares two cores with ingest and
//! the sinks, so wall time would count their work as ours.

/// A running measurement of the calling thread's CPU time.
pub struct ThreadCpu(u64);

fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid, exclusive pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64).saturating_mul(1_000_000_000) + ts.tv_nsec as u64
}

impl ThreadCpu {
    pub fn start() -> Self {
        Self(thread_cpu_ns())
    }

    /// CPU ns since `start` (or the last lap).
    pub fn elapsed_ns(&self) -> u64 {
        thread_cpu_ns().saturating_sub(self.0)
    }

    /// CPU ns since the last lap, restarting the measurement.
    pub fn lap_ns(&mut self) -> u64 {
        let now = thread_cpu_ns();
        let d = now.saturating_sub(self.0);
        self.0 = now;
        d
    }
}
