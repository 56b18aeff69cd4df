//! The I/O side of the host clock: reads adjtimex and asks chronyc and pmc when they are
//! installed and their daemons answer (each with a short timeout), then hands the text to
//! the pure parsers and [`HostClock::assess`]. Any tool missing or silent is just absent.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::{ChronyTracking, HostClock, KernelClock, PtpStatus};

/// A tool that has not answered by then is treated as absent (its daemon is not running).
const TOOL_TIMEOUT: Duration = Duration::from_millis(1500);

/// What the host says about its clock now; `unsync_sigma_ns` is claimed if nothing vouches.
pub fn probe(unsync_sigma_ns: i64) -> HostClock {
    let kernel = KernelClock::read();
    let chrony =
        run(&["chronyc", "-c", "tracking"]).and_then(|out| ChronyTracking::parse_csv(&out).ok());
    let ptp = run(&[
        "pmc",
        "-u",
        "-b",
        "0",
        "GET TIME_STATUS_NP",
        "GET PORT_DATA_SET",
    ])
    .and_then(|out| PtpStatus::parse(&out).ok());
    HostClock::assess(
        kernel.as_ref(),
        chrony.as_ref(),
        ptp.as_ref(),
        unsync_sigma_ns,
    )
}

/// Runs a tool and returns its standard output if it exits successfully in time.
fn run(argv: &[&str]) -> Option<String> {
    let (prog, args) = argv.split_first()?;
    let mut child = Command::new(prog)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    let start = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(status)) if status.success() => break,
            Ok(Some(_)) | Err(_) => return None,
            Ok(None) if start.elapsed() > TOOL_TIMEOUT => {
                // Our own child, killed by its handle.
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(10)),
        }
    }
    let mut out = String::new();
    child.stdout.take()?.read_to_string(&mut out).ok()?;
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_tool_is_absent() {
        assert_eq!(run(&["twinfuse-no-such-tool-xyz"]), None);
        assert_eq!(run(&["false"]), None);
        assert_eq!(run(&["echo", "hi"]).as_deref(), Some("hi\n"));
    }

    /// Whatever this machine runs, the probe answers and never claims better than it knows.
    #[test]
    fn probe_answers_on_this_machine() {
        let h = probe(100_000_000);
        assert!(h.sigma_ns > 0);
        if !h.is_synchronised() {
            assert_eq!(h.sigma_ns, 100_000_000);
        }
    }
}
