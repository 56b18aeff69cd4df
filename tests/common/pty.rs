//! Pseudo-terminal plumbing for the serial live tests: a pty pair whose slave is reached
//! through a symlink (the daemon's configured port path), so a test can unplug and replug.

use std::path::Path;
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};

/// Waits up to `secs` for `cond`, failing with `what`.
pub fn wait_for(what: &str, secs: u64, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(
            start.elapsed() < Duration::from_secs(secs),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A pty whose slave is reachable at `link`; the master reads with `read_timeout`.
pub fn plug(link: &Path, read_timeout: Duration) -> (TTYPort, TTYPort) {
    let (mut master, slave) = TTYPort::pair().unwrap();
    master.set_timeout(read_timeout).unwrap();
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(slave.name().unwrap(), link).unwrap();
    (master, slave)
}
