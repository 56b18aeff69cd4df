//! `SinkWorker`: one [`FrameSink`] on its own thread behind a bounded queue. The processing
//! loop only ever calls [`SinkWorker::try_send`], which never blocks: a full queue drops a
//! frame and counts it; failed writes are logged with their path and counted, never fatal.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender, TryRecvError, TrySendError};

use super::{FrameSink, SinkItem};

/// Which frame goes when the queue is full.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DropPolicy {
    /// The frame being sent is dropped and the queued ones are kept: the loop does no extra
    /// work, and a recording has one contiguous gap per overload. The default for files.
    #[default]
    DropNewest,
    /// The oldest queued frame is dropped to make room: the sink stays at most `capacity`
    /// frames behind the loop, for sinks whose newest output should be current.
    DropOldest,
}

/// What a worker did, frame by frame (a frame written to several files counts once).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SinkStats {
    /// Frames the sink wrote completely.
    pub written: u64,
    /// Frames dropped because the queue was full (or the worker was gone).
    pub dropped: u64,
    /// Frames whose write failed (the sink returned an error or panicked).
    pub errors: u64,
}

#[derive(Debug, Default)]
struct Counters {
    written: AtomicU64,
    dropped: AtomicU64,
    errors: AtomicU64,
}

impl Counters {
    fn snapshot(&self) -> SinkStats {
        SinkStats {
            written: self.written.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
            errors: self.errors.load(Ordering::Relaxed),
        }
    }
}

/// The worker thread could not be started.
#[derive(Debug, thiserror::Error)]
#[error("starting the thread of sink `{name}`: {source}")]
pub struct SpawnError {
    pub name: String,
    #[source]
    pub source: std::io::Error,
}

/// A sink running on its own thread; see the module docs. Dropping it closes it like
/// [`SinkWorker::close`] (drains the queue and joins the thread).
#[derive(Debug)]
pub struct SinkWorker {
    name: String,
    tx: Option<Sender<SinkItem>>,
    /// The loop's handle on the queue's far end, to evict the oldest frame under `DropOldest`.
    evict: Receiver<SinkItem>,
    policy: DropPolicy,
    counters: Arc<Counters>,
    thread: Option<JoinHandle<()>>,
}

/// Errors after the first few are logged only every this many, so a full disk does not
/// flood the log at frame rate; all are counted.
const LOG_EVERY: u64 = 100;
const LOG_FIRST: u64 = 10;

impl SinkWorker {
    /// Starts `sink` on a thread named `sink-{name}` with a queue of `capacity` frames
    /// (at least 1).
    pub fn spawn<S>(
        name: &str,
        mut sink: S,
        capacity: usize,
        policy: DropPolicy,
    ) -> Result<Self, SpawnError>
    where
        S: FrameSink + Send + 'static,
    {
        let (tx, rx) = crossbeam_channel::bounded::<SinkItem>(capacity.max(1));
        let counters = Arc::new(Counters::default());
        let evict = rx.clone();
        let thread_counters = Arc::clone(&counters);
        let thread_name = name.to_string();
        let thread = std::thread::Builder::new()
            .name(format!("sink-{name}"))
            .spawn(move || {
                // Ends once the sender is gone and the queue is empty: close() drains.
                for item in rx {
                    write_one(&thread_name, &mut sink, &item, &thread_counters);
                }
            })
            .map_err(|source| SpawnError {
                name: name.to_string(),
                source,
            })?;
        Ok(Self {
            name: name.to_string(),
            tx: Some(tx),
            evict,
            policy,
            counters,
            thread: Some(thread),
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Queues `item` without blocking; `false` if a frame (this one under `DropNewest`, the
    /// oldest queued under `DropOldest`) was dropped to keep the loop moving.
    pub fn try_send(&self, item: SinkItem) -> bool {
        let Some(tx) = &self.tx else {
            self.counters.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        };
        let item = match tx.try_send(item) {
            Ok(()) => return true,
            Err(TrySendError::Disconnected(_)) => {
                self.counters.dropped.fetch_add(1, Ordering::Relaxed);
                return false;
            }
            Err(TrySendError::Full(item)) => item,
        };
        if self.policy == DropPolicy::DropOldest {
            match self.evict.try_recv() {
                Ok(_oldest) => {
                    self.counters.dropped.fetch_add(1, Ordering::Relaxed);
                }
                // The worker emptied a slot meanwhile; nothing needs to go.
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => {}
            }
            if tx.try_send(item).is_ok() {
                return false;
            }
        }
        self.counters.dropped.fetch_add(1, Ordering::Relaxed);
        false
    }

    /// Counters so far (the worker may be writing meanwhile).
    pub fn stats(&self) -> SinkStats {
        self.counters.snapshot()
    }

    /// Stops accepting frames, writes everything still queued, joins the thread and
    /// returns the final counters.
    pub fn close(mut self) -> SinkStats {
        self.shutdown();
        self.counters.snapshot()
    }

    fn shutdown(&mut self) {
        self.tx = None;
        if let Some(thread) = self.thread.take() {
            // write_one catches sink panics, so the thread only ends by draining.
            if thread.join().is_err() {
                tracing::error!(sink = %self.name, "sink thread panicked");
            }
        }
    }
}

impl Drop for SinkWorker {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn write_one<S: FrameSink>(name: &str, sink: &mut S, item: &SinkItem, counters: &Counters) {
    match catch_unwind(AssertUnwindSafe(|| sink.write_item(item))) {
        Ok(Ok(())) => {
            counters.written.fetch_add(1, Ordering::Relaxed);
        }
        Ok(Err(error)) => {
            let n = counters.errors.fetch_add(1, Ordering::Relaxed) + 1;
            if n <= LOG_FIRST || n.is_multiple_of(LOG_EVERY) {
                tracing::warn!(sink = %name, path = %error.path().display(), errors = n, "sink write failed: {error}");
            }
        }
        Err(_) => {
            let n = counters.errors.fetch_add(1, Ordering::Relaxed) + 1;
            tracing::error!(sink = %name, errors = n, "sink panicked while writing a frame; frame skipped");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuse::frame::FusedFrame;
    use crate::scan::Scan;
    use crate::sink::testutil::{fused_frame, scan};
    use crate::sink::{FileOp, SinkError};
    use crossbeam_channel::unbounded;
    use std::sync::Mutex;

    /// Reports each frame it starts, then waits for one permit on `gate` before finishing it.
    struct GateSink {
        started: Sender<u64>,
        gate: Receiver<()>,
        seen: Arc<Mutex<Vec<u64>>>,
    }

    impl FrameSink for GateSink {
        fn write_fused(&mut self, frame: &FusedFrame) -> Result<(), SinkError> {
            let _ = self.started.send(frame.seq);
            let _ = self.gate.recv();
            self.seen.lock().unwrap().push(frame.seq);
            Ok(())
        }
        fn write_scan(&mut self, _scan: &Scan) -> Result<(), SinkError> {
            Ok(())
        }
    }

    struct Harness {
        started: Receiver<u64>,
        gate: Sender<()>,
        seen: Arc<Mutex<Vec<u64>>>,
    }

    fn gated(capacity: usize, policy: DropPolicy) -> (SinkWorker, Harness) {
        let (started_tx, started) = unbounded();
        let (gate, gate_rx) = unbounded();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let sink = GateSink {
            started: started_tx,
            gate: gate_rx,
            seen: Arc::clone(&seen),
        };
        let worker = SinkWorker::spawn("gate", sink, capacity, policy).unwrap();
        (
            worker,
            Harness {
                started,
                gate,
                seen,
            },
        )
    }

    fn frame(seq: u64) -> SinkItem {
        let mut f = fused_frame(1, 2);
        f.seq = seq;
        SinkItem::Fused(Arc::new(f))
    }

    /// Frame 1 is being written (blocked on the gate), 2 and 3 fill the queue, 4 overflows.
    fn overflow(policy: DropPolicy) -> (SinkStats, Vec<u64>, Vec<bool>) {
        let (worker, h) = gated(2, policy);
        let mut accepted = vec![worker.try_send(frame(1))];
        assert_eq!(h.started.recv().unwrap(), 1);
        accepted.extend([2, 3, 4].map(|s| worker.try_send(frame(s))));
        assert_eq!(worker.stats().dropped, 1);
        for _ in 0..3 {
            h.gate.send(()).unwrap();
        }
        let stats = worker.close();
        let seen = h.seen.lock().unwrap().clone();
        (stats, seen, accepted)
    }

    #[test]
    fn full_queue_drops_newest_and_counts() {
        let (stats, seen, accepted) = overflow(DropPolicy::DropNewest);
        assert_eq!(accepted, [true, true, true, false]);
        assert_eq!(seen, [1, 2, 3]);
        assert_eq!(
            stats,
            SinkStats {
                written: 3,
                dropped: 1,
                errors: 0
            }
        );
    }

    #[test]
    fn full_queue_drops_oldest_and_counts() {
        let (stats, seen, accepted) = overflow(DropPolicy::DropOldest);
        assert_eq!(accepted, [true, true, true, false]);
        assert_eq!(seen, [1, 3, 4]);
        assert_eq!(
            stats,
            SinkStats {
                written: 3,
                dropped: 1,
                errors: 0
            }
        );
    }

    #[test]
    fn close_drains_the_queue_in_order() {
        let (worker, h) = gated(8, DropPolicy::DropNewest);
        for _ in 0..5 {
            h.gate.send(()).unwrap();
        }
        for seq in 1..=5 {
            assert!(worker.try_send(frame(seq)));
        }
        let stats = worker.close();
        assert_eq!(*h.seen.lock().unwrap(), [1, 2, 3, 4, 5]);
        assert_eq!(
            stats,
            SinkStats {
                written: 5,
                dropped: 0,
                errors: 0
            }
        );
    }

    /// Fails on odd sequence numbers and panics on seq 4.
    struct FlakySink;

    impl FrameSink for FlakySink {
        fn write_fused(&mut self, frame: &FusedFrame) -> Result<(), SinkError> {
            assert_ne!(frame.seq, 4, "deliberate test panic");
            if frame.seq % 2 == 1 {
                return Err(SinkError::Io {
                    op: FileOp::Write,
                    path: format!("/nowhere/{}.pcd", frame.seq).into(),
                    source: std::io::Error::other("disk full"),
                });
            }
            Ok(())
        }
        fn write_scan(&mut self, _scan: &Scan) -> Result<(), SinkError> {
            Ok(())
        }
    }

    #[test]
    fn errors_and_panics_are_counted_and_the_worker_goes_on() {
        let worker = SinkWorker::spawn("flaky", FlakySink, 16, DropPolicy::DropNewest).unwrap();
        for seq in 1..=6 {
            assert!(worker.try_send(frame(seq)));
        }
        assert!(worker.try_send(SinkItem::Scan(Arc::new(scan(1, 1)))));
        // 1, 3, 5 fail, 4 panics; 2, 6 and the scan are written.
        assert_eq!(
            worker.close(),
            SinkStats {
                written: 3,
                dropped: 0,
                errors: 4
            }
        );
    }
}
