//! Replay: captures enter where the sockets would. One reader thread per file feeds a
//! bounded queue (blocking, so nothing is dropped and output is deterministic); the loop
//! merges the files by capture time and ticks on the capture clock, so the result is the
//! same at any `--speed`.

use std::path::{Path, PathBuf};
use std::thread;

use crossbeam_channel::{Receiver, bounded};

use crate::ingest::{
    CaptureError, CaptureReader, CaptureStats, Datagram, DatagramOrigin, Pacer, replay_progress_bar,
};
use crate::time::Timestamp;

use super::processor::{Processor, ProcessorSummary};

/// A gap in the capture longer than this is jumped over instead of ticked through.
const MAX_TICK_GAP_NS: i64 = 5_000_000_000;

enum Item {
    Datagram(Box<(Datagram, DatagramOrigin)>),
    Error(CaptureError),
    Done(CaptureStats),
}

#[derive(Clone, Debug, Default)]
pub struct ReplayOptions {
    /// `None`: as fast as the CPU allows.
    pub speed: Option<f64>,
    pub progress: bool,
    pub queue_capacity: usize,
}

/// What replay saw of the files, beside the processor's summary.
#[derive(Debug, Default)]
pub struct ReplayReport {
    pub files: Vec<(PathBuf, CaptureStats)>,
    /// Errors that ended a file early (truncation, unreadable header), with file and offset.
    pub errors: Vec<CaptureError>,
    pub first_ts: Option<Timestamp>,
    pub last_ts: Option<Timestamp>,
    pub summary: ProcessorSummary,
}

struct Feed {
    rx: Receiver<Item>,
    head: Option<Box<(Datagram, DatagramOrigin)>>,
    done: bool,
}

impl Feed {
    /// Ensures `head` holds this file's next datagram (blocking), recording errors/stats.
    fn fill(&mut self, report: &mut ReplayReport, path: &Path) {
        while self.head.is_none() && !self.done {
            match self.rx.recv() {
                Ok(Item::Datagram(d)) => self.head = Some(d),
                Ok(Item::Error(e)) => report.errors.push(e),
                Ok(Item::Done(stats)) => {
                    report.files.push((path.to_owned(), stats));
                    self.done = true;
                }
                Err(_) => self.done = true,
            }
        }
    }
}

/// Replays `files` through `processor` at `rate_hz` ticks of capture time.
pub fn replay(
    mut processor: Processor,
    files: &[PathBuf],
    rate_hz: f64,
    opts: &ReplayOptions,
) -> ReplayReport {
    let mut report = ReplayReport::default();
    let mut feeds = Vec::new();
    let mut readers = Vec::new();
    for path in files {
        let (tx, rx) = bounded(opts.queue_capacity.max(16));
        let path = path.clone();
        let opts = opts.clone();
        readers.push(thread::spawn(move || read_file(&path, &tx, &opts)));
        feeds.push(Feed {
            rx,
            head: None,
            done: false,
        });
    }
    let period_ns = (1e9 / rate_hz).round().max(1.0) as i64;
    let mut next_tick: Option<i64> = None;
    loop {
        for (feed, path) in feeds.iter_mut().zip(files) {
            feed.fill(&mut report, path);
        }
        let Some(i) = feeds
            .iter()
            .enumerate()
            .filter_map(|(i, f)| f.head.as_ref().map(|h| (i, h.0.host_rx)))
            .min_by_key(|&(i, t)| (t, i))
            .map(|(i, _)| i)
        else {
            break;
        };
        let Some(item) = feeds[i].head.take() else {
            break;
        };
        let (d, origin) = *item;
        let t = d.host_rx.ns();
        report.first_ts.get_or_insert(d.host_rx);
        report.last_ts = Some(d.host_rx);
        let tick = next_tick.get_or_insert(t + period_ns);
        if t - *tick > MAX_TICK_GAP_NS {
            processor.tick(Timestamp::from_ns(*tick));
            *tick = t - (t - *tick) % period_ns;
        }
        while t >= *tick {
            processor.tick(Timestamp::from_ns(*tick));
            *tick += period_ns;
        }
        processor.handle(&d, &origin);
    }
    for r in readers {
        let _ = r.join();
    }
    let end = next_tick.unwrap_or(0);
    report.summary = processor.finish(Timestamp::from_ns(end));
    report
}

fn read_file(path: &Path, tx: &crossbeam_channel::Sender<Item>, opts: &ReplayOptions) {
    if crate::ingest::livox_lvx::is_lvx(path) {
        let mut pacer = Pacer::new(opts.speed);
        let stats = crate::ingest::livox_lvx::read_lvx(path, |r| {
            let item = match r {
                Ok(d) => {
                    pacer.pace(d.0.host_rx);
                    Item::Datagram(Box::new(d))
                }
                Err(e) => Item::Error(e),
            };
            tx.send(item).is_ok()
        });
        let _ = tx.send(Item::Done(stats));
        return;
    }
    let mut reader = match CaptureReader::open(path) {
        Ok(r) => r,
        Err(e) => {
            let _ = tx.send(Item::Error(e));
            let _ = tx.send(Item::Done(CaptureStats::default()));
            return;
        }
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let bar = opts
        .progress
        .then(|| replay_progress_bar(reader.total_bytes(), name.as_deref().unwrap_or("")));
    let mut pacer = Pacer::new(opts.speed);
    while let Some(next) = reader.next_datagram() {
        match next {
            Ok(d) => {
                pacer.pace(d.host_rx);
                let origin = reader.origin().cloned().unwrap_or(DatagramOrigin::Capture {
                    file: Path::new(path).into(),
                    record: 0,
                    offset: 0,
                });
                if let Some(b) = &bar {
                    b.set_position(reader.bytes_read());
                }
                if tx.send(Item::Datagram(Box::new((d, origin)))).is_err() {
                    return;
                }
            }
            Err(e) => {
                if tx.send(Item::Error(e)).is_err() {
                    return;
                }
            }
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let _ = tx.send(Item::Done(reader.stats()));
}
