//! Replay pacing: sleeps so that capture time advances at `speed` x wall time, measured from
//! the first datagram (no speed = as fast as the CPU allows); plus a progress bar by bytes
//! for long files. Output does not depend on the speed: the loop runs on capture time.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

use crate::time::Timestamp;

/// Holds replay back to `speed` x real time.
#[derive(Clone, Debug)]
pub struct Pacer {
    speed: Option<f64>,
    origin: Option<(Timestamp, Instant)>,
}

impl Pacer {
    /// `None`: no pacing. A speed that is not finite and positive also means no pacing (and
    /// is reported), since no sensible schedule follows from it.
    pub fn new(speed: Option<f64>) -> Self {
        let speed = speed.filter(|s| {
            let ok = s.is_finite() && *s > 0.0;
            if !ok {
                tracing::warn!(speed = s, "replay speed must be finite and > 0; not pacing");
            }
            ok
        });
        Self {
            speed,
            origin: None,
        }
    }

    pub fn speed(&self) -> Option<f64> {
        self.speed
    }

    /// Sleeps until `capture_ts` is due. The first call only anchors the schedule.
    pub fn pace(&mut self, capture_ts: Timestamp) {
        if let Some(due) = self.deadline(capture_ts) {
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
    }

    /// The wall-clock instant at which `capture_ts` is due (for async callers); `None`
    /// when not pacing.
    pub fn deadline(&mut self, capture_ts: Timestamp) -> Option<Instant> {
        self.deadline_from(capture_ts, Instant::now())
    }

    /// As [`Self::deadline`], with `now` the wall time used if this call anchors the schedule.
    pub fn deadline_from(&mut self, capture_ts: Timestamp, now: Instant) -> Option<Instant> {
        let speed = self.speed?;
        let (t0, wall0) = *self.origin.get_or_insert((capture_ts, now));
        // Capture time running backwards (merged captures, clock steps) is never waited for.
        let ahead_ns = capture_ts.diff_ns(t0).max(0) as f64 / speed;
        let wait = Duration::try_from_secs_f64(ahead_ns / 1e9).unwrap_or(Duration::MAX);
        Some(wall0.checked_add(wait).unwrap_or(wall0))
    }
}

/// Files smaller than this replay in a moment; no bar for them.
pub const PROGRESS_MIN_BYTES: u64 = 64 << 20;

/// A progress bar over a capture's bytes (feed it `CaptureReader::bytes_read`), drawn on
/// stderr; hidden when stderr is not a terminal, the size is unknown or the file is small.
pub fn replay_progress_bar(total_bytes: Option<u64>, name: &str) -> ProgressBar {
    let Some(total) = total_bytes.filter(|t| *t >= PROGRESS_MIN_BYTES) else {
        return ProgressBar::hidden();
    };
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let style = ProgressStyle::with_template(
        "{msg} [{bar:40}] {bytes}/{total_bytes} {binary_bytes_per_sec} eta {eta}",
    )
    .map(|s| s.progress_chars("=> "))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    ProgressBar::new(total)
        .with_style(style)
        .with_message(name.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    #[test]
    fn schedule_follows_speed_from_first_datagram() {
        let now = Instant::now();
        let t0 = Timestamp::from_ns(1_700_000_000 * S);
        let mut p = Pacer::new(Some(2.0));
        assert_eq!(p.deadline_from(t0, now), Some(now));
        let later = now + Duration::from_secs(100);
        let due = p.deadline_from(t0.saturating_add_ns(3 * S), later);
        assert_eq!(due, Some(now + Duration::from_millis(1500)));
        // backwards in capture time: due at once (the anchor), never in the past of it
        assert_eq!(p.deadline_from(t0.saturating_add_ns(-S), later), Some(now));
    }

    #[test]
    fn unpaced_and_invalid_speeds_never_wait() {
        for speed in [
            None,
            Some(0.0),
            Some(-1.0),
            Some(f64::NAN),
            Some(f64::INFINITY),
        ] {
            let mut p = Pacer::new(speed);
            assert_eq!(p.speed(), None);
            assert_eq!(p.deadline(Timestamp::from_ns(0)), None);
            assert_eq!(p.deadline(Timestamp::from_ns(1000 * S)), None);
        }
    }

    #[test]
    fn pace_sleeps_at_least_the_scaled_gap() {
        let mut p = Pacer::new(Some(10.0));
        let start = Instant::now();
        p.pace(Timestamp::from_ns(0));
        p.pace(Timestamp::from_ns(S / 5));
        assert!(start.elapsed() >= Duration::from_millis(20));
    }

    #[test]
    fn small_or_unknown_files_get_a_hidden_bar() {
        assert!(replay_progress_bar(Some(1000), "x.pcap").is_hidden());
        assert!(replay_progress_bar(None, "x.pcap").is_hidden());
    }
}
