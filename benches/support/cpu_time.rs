//! Thread (and process) CPU time as criterion `Measurement`s. On a shared machine wall time
//! also counts the time other processes hold the core; these count only the benchmark's own
//! execution (cache and memory-bandwidth interference from the others remains). Process CPU
//! time adds the threads of rayon's pool, for stages that run on it.

use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter, WallTime};

#[allow(dead_code)] // not every bench that includes this file uses it
pub struct ThreadCpuTime;

/// All threads of the process.
#[allow(dead_code)] // not every bench that includes this file uses it
pub struct ProcessCpuTime;

fn cpu_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid, exclusive pointer.
    let rc = unsafe { libc::clock_gettime(clock, &mut ts) };
    assert_eq!(rc, 0, "CPU-time clock {clock} unavailable");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// One criterion measurement per CPU-time clock.
macro_rules! cpu_measurement {
    ($t:ty, $clock:expr) => {
        impl Measurement for $t {
            type Intermediate = u64;
            type Value = Duration;
            fn start(&self) -> u64 {
                cpu_ns($clock)
            }
            fn end(&self, start: u64) -> Duration {
                Duration::from_nanos(cpu_ns($clock).saturating_sub(start))
            }
            fn add(&self, a: &Duration, b: &Duration) -> Duration {
                *a + *b
            }
            fn zero(&self) -> Duration {
                Duration::ZERO
            }
            fn to_f64(&self, value: &Duration) -> f64 {
                value.as_nanos() as f64
            }
            fn formatter(&self) -> &dyn ValueFormatter {
                // Same unit (ns) as wall time, so its formatter applies.
                static WALL: WallTime = WallTime;
                WALL.formatter()
            }
        }
    };
}

cpu_measurement!(ThreadCpuTime, libc::CLOCK_THREAD_CPUTIME_ID);
cpu_measurement!(ProcessCpuTime, libc::CLOCK_PROCESS_CPUTIME_ID);
