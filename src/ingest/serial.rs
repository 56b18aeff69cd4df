//! Serial receivers: one reader thread per port (serialport, built without libudev) stamps
//! every read with the host receive time and queues the bytes for the processing loop; when
//! the device disappears it reconnects with back-off. Bytes for the device (configuration
//! built by the drivers) are written by the same thread, between reads.

use std::io::{ErrorKind, Read, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::{Receiver, Sender};

use super::sink::QueueSink;
use crate::time::Timestamp;

/// One read from a serial port: the unit handed from ingest to the serial drivers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SerialChunk {
    /// Host receive time of the read on TAI (live), or `None` when replaying a raw log,
    /// which carries no receive times.
    pub host_rx: Option<Timestamp>,
    /// Byte offset of the chunk's first byte in this port's stream (log file offset in replay).
    pub offset: u64,
    /// Connection number, starting at 1: a new value means the device was reconnected and a
    /// decoder must drop any partial message it holds.
    pub session: u32,
    pub bytes: Vec<u8>,
}

/// How to reach one serial device and how patiently to retry it.
#[derive(Clone, Debug, PartialEq)]
pub struct SerialPortConfig {
    pub path: PathBuf,
    pub baud: u32,
    /// How long a read waits before the thread checks for writes and the stop flag.
    pub read_timeout: Duration,
    /// First wait after a failed open; doubles up to `backoff_max`.
    pub backoff_min: Duration,
    pub backoff_max: Duration,
}

impl SerialPortConfig {
    pub fn new(path: impl Into<PathBuf>, baud: u32) -> Self {
        Self {
            path: path.into(),
            baud,
            read_timeout: Duration::from_millis(20),
            backoff_min: Duration::from_millis(100),
            backoff_max: Duration::from_secs(5),
        }
    }
}

/// Counters of one port, shared with whoever reports them.
#[derive(Debug, Default)]
pub struct SerialStats {
    pub opens: AtomicU64,
    pub open_failures: AtomicU64,
    pub disconnects: AtomicU64,
    pub reads: AtomicU64,
    pub bytes: AtomicU64,
    pub writes: AtomicU64,
    pub write_errors: AtomicU64,
    last_error: Mutex<Option<String>>,
}

impl SerialStats {
    /// The newest open, read or write error, naming the port.
    pub fn last_error(&self) -> Option<String> {
        self.last_error.lock().ok().and_then(|e| e.clone())
    }

    fn record_error(&self, message: String) {
        tracing::warn!("{message}");
        if let Ok(mut e) = self.last_error.lock() {
            *e = Some(message);
        }
    }
}

/// A running reader thread; dropping it (or [`SerialReader::stop`]) ends the thread.
pub struct SerialReader {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    to_device: Sender<Vec<u8>>,
    stats: Arc<SerialStats>,
}

impl SerialReader {
    /// Starts the thread. `clock` gives the host time on TAI; it is read right after each
    /// read returns, so the stamp is the moment the bytes reached user space.
    pub fn spawn(
        cfg: SerialPortConfig,
        sink: QueueSink<SerialChunk>,
        clock: fn() -> Timestamp,
    ) -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(SerialStats::default());
        let (to_device, outgoing) = crossbeam_channel::unbounded();
        let name = format!("twinfuse-serial:{}", cfg.path.display());
        let worker = Worker {
            cfg,
            sink,
            clock,
            outgoing,
            stop: stop.clone(),
            stats: stats.clone(),
            offset: 0,
            session: 0,
        };
        let thread = std::thread::Builder::new()
            .name(name)
            .spawn(move || worker.run())?;
        Ok(Self {
            stop,
            thread: Some(thread),
            to_device,
            stats,
        })
    }

    /// Queues bytes for the device; written as soon as the port is open.
    pub fn send(&self, bytes: Vec<u8>) {
        // The receiver lives as long as the thread; after it ended there is nobody to tell.
        let _ = self.to_device.send(bytes);
    }

    pub fn stats(&self) -> Arc<SerialStats> {
        self.stats.clone()
    }

    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for SerialReader {
    fn drop(&mut self) {
        self.halt();
    }
}

struct Worker {
    cfg: SerialPortConfig,
    sink: QueueSink<SerialChunk>,
    clock: fn() -> Timestamp,
    outgoing: Receiver<Vec<u8>>,
    stop: Arc<AtomicBool>,
    stats: Arc<SerialStats>,
    offset: u64,
    session: u32,
}

impl Worker {
    fn run(mut self) {
        let mut backoff = self.cfg.backoff_min;
        while !self.stop.load(Ordering::Relaxed) {
            let opened = serialport::new(self.cfg.path.to_string_lossy(), self.cfg.baud)
                .timeout(self.cfg.read_timeout)
                .open_native();
            match opened {
                Ok(port) => {
                    self.stats.opens.fetch_add(1, Ordering::Relaxed);
                    self.session += 1;
                    backoff = self.cfg.backoff_min;
                    self.read_session(port);
                }
                Err(e) => {
                    self.stats.open_failures.fetch_add(1, Ordering::Relaxed);
                    self.stats.record_error(format!(
                        "serial {}: cannot open: {e}; retrying in {backoff:?}",
                        self.cfg.path.display()
                    ));
                    self.sleep(backoff);
                    backoff = (backoff * 2).min(self.cfg.backoff_max);
                }
            }
        }
    }

    /// Reads until the device goes away or the reader is stopped.
    fn read_session(&mut self, mut port: serialport::TTYPort) {
        let mut buf = vec![0u8; 4096];
        while !self.stop.load(Ordering::Relaxed) {
            while let Ok(bytes) = self.outgoing.try_recv() {
                match port.write_all(&bytes).and_then(|()| port.flush()) {
                    Ok(()) => self.stats.writes.fetch_add(1, Ordering::Relaxed),
                    Err(e) => {
                        self.stats.write_errors.fetch_add(1, Ordering::Relaxed);
                        self.stats.record_error(format!(
                            "serial {}: write of {} bytes failed: {e}",
                            self.cfg.path.display(),
                            bytes.len()
                        ));
                        0
                    }
                };
            }
            match port.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    let host_rx = Some((self.clock)());
                    self.stats.reads.fetch_add(1, Ordering::Relaxed);
                    self.stats.bytes.fetch_add(n as u64, Ordering::Relaxed);
                    self.sink.push(SerialChunk {
                        host_rx,
                        offset: self.offset,
                        session: self.session,
                        bytes: buf[..n].to_vec(),
                    });
                    self.offset += n as u64;
                }
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::Interrupted) => {}
                Err(e) => {
                    self.stats.record_error(format!(
                        "serial {}: read failed at stream byte {}: {e}; reconnecting",
                        self.cfg.path.display(),
                        self.offset
                    ));
                    break;
                }
            }
        }
        self.stats.disconnects.fetch_add(1, Ordering::Relaxed);
    }

    /// Sleeps in short steps so that a stop request is honoured quickly.
    fn sleep(&self, total: Duration) {
        let step = Duration::from_millis(10);
        let mut left = total;
        while !left.is_zero() && !self.stop.load(Ordering::Relaxed) {
            let d = left.min(step);
            std::thread::sleep(d);
            left -= d;
        }
    }
}

/// Splits a raw log (a .ubx file, an Xsens binary log) into the chunks a live port would
/// have produced, so replay runs the serial drivers through the same code. Chunk size is
/// irrelevant to the output: the drivers reassemble messages across chunks.
pub fn log_chunks(bytes: &[u8], chunk: usize) -> impl Iterator<Item = SerialChunk> + '_ {
    let chunk = chunk.max(1);
    bytes
        .chunks(chunk)
        .enumerate()
        .map(move |(i, c)| SerialChunk {
            host_rx: None,
            offset: (i * chunk) as u64,
            session: 1,
            bytes: c.to_vec(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    fn fixed_clock() -> Timestamp {
        Timestamp::from_ns(42)
    }

    fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
        let start = Instant::now();
        while !cond() {
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "timed out waiting for {what}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn drain(sink: &QueueSink<SerialChunk>) -> Vec<SerialChunk> {
        std::iter::from_fn(|| sink.queue().pop()).collect()
    }

    #[test]
    fn log_chunks_cover_the_file_with_offsets() {
        let data: Vec<u8> = (0..=255).collect();
        let chunks: Vec<_> = log_chunks(&data, 100).collect();
        assert_eq!(chunks.len(), 3);
        assert_eq!(chunks[2].offset, 200);
        assert_eq!(chunks.concat_bytes(), data);
    }

    trait ConcatBytes {
        fn concat_bytes(&self) -> Vec<u8>;
    }
    impl ConcatBytes for [SerialChunk] {
        fn concat_bytes(&self) -> Vec<u8> {
            self.iter().flat_map(|c| c.bytes.iter().copied()).collect()
        }
    }

    /// A pseudo-terminal stands in for the device; a symlink is its stable device path, so
    /// the device can vanish (master closed, link removed) and come back on a new pty.
    #[test]
    fn reads_writes_and_reconnects_after_the_device_vanishes() {
        use serialport::{SerialPort, TTYPort};
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("ttyGNSS");
        let (mut master, slave) = TTYPort::pair().unwrap();
        std::os::unix::fs::symlink(slave.name().unwrap(), &link).unwrap();

        let mut cfg = SerialPortConfig::new(&link, 115_200);
        cfg.backoff_min = Duration::from_millis(10);
        cfg.backoff_max = Duration::from_millis(40);
        let sink = QueueSink::with_capacity(1024);
        let reader = SerialReader::spawn(cfg, sink.clone(), fixed_clock).unwrap();
        let stats = reader.stats();
        wait_for("first open", || stats.opens.load(Ordering::Relaxed) == 1);

        master.write_all(b"hello ").unwrap();
        master.write_all(b"device").unwrap();
        let mut got = Vec::new();
        wait_for("first bytes", || {
            got.extend(drain(&sink));
            got.concat_bytes() == b"hello device"
        });
        assert!(
            got.iter()
                .all(|c| c.session == 1 && c.host_rx == Some(fixed_clock()))
        );

        reader.send(b"CFG".to_vec());
        let mut echo = [0u8; 3];
        master.set_timeout(Duration::from_secs(5)).unwrap();
        master.read_exact(&mut echo).unwrap();
        assert_eq!(&echo, b"CFG");

        // The device goes away: the reader notices, fails to reopen, and keeps trying.
        drop(master);
        drop(slave);
        std::fs::remove_file(&link).unwrap();
        wait_for("disconnect", || {
            stats.disconnects.load(Ordering::Relaxed) == 1
        });
        wait_for("failed reopen", || {
            stats.open_failures.load(Ordering::Relaxed) >= 1
        });
        assert!(stats.last_error().unwrap().contains("ttyGNSS"));

        // It comes back on another pty behind the same path.
        let (mut master, slave) = TTYPort::pair().unwrap();
        std::os::unix::fs::symlink(slave.name().unwrap(), &link).unwrap();
        wait_for("reopen", || stats.opens.load(Ordering::Relaxed) == 2);
        master.write_all(b"again").unwrap();
        let mut again = Vec::new();
        wait_for("bytes after reconnect", || {
            again.extend(drain(&sink));
            again.concat_bytes() == b"again"
        });
        assert!(again.iter().all(|c| c.session == 2));
        assert_eq!(again[0].offset, 12, "offsets continue across sessions");
        reader.stop();
    }
}
