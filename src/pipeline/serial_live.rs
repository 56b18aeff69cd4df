//! Live serial ports for the processing loop: one [`SerialReader`] per `[[serial]]` device
//! feeding a bounded queue; [`SerialPorts::pump`] moves the chunks into the processor,
//! runs configuration deadlines on the loop's monotonic time and writes what the drivers
//! want sent. Reconnecting is the reader's; the processor sees it as a new session, and
//! configuration starts as soon as a port (re)opens.

use std::cell::Cell;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Instant;

use crate::config::Config;
use crate::ingest::{QueueSink, SerialChunk, SerialPortConfig, SerialReader, SerialStats};
use crate::time::Timestamp;

use super::processor::Processor;

struct Port {
    reader: SerialReader,
    sink: QueueSink<SerialChunk>,
    stats: Arc<SerialStats>,
    /// Opens already handed to the processor. The reader numbers its connections by its
    /// opens (session n is the n-th open), so this is the newest session configured.
    opens_seen: Cell<u64>,
}

/// One device's port counters, kept by the caller after the loop took the ports.
#[derive(Clone, Debug)]
pub struct SerialPortHandle {
    pub name: String,
    pub path: String,
    pub stats: Arc<SerialStats>,
    pub queue: QueueSink<SerialChunk>,
}

/// How long a nav record may wait for a silent device before it goes out anyway.
const MAX_HOLD_NS: i64 = 2_000_000_000;

pub struct SerialPorts {
    ports: Vec<Port>,
    started: Instant,
    clock: fn() -> Timestamp,
}

impl SerialPorts {
    /// Starts a reader per device (in config order, which is the processor's device order).
    pub fn open(cfg: &Config, clock: fn() -> Timestamp) -> std::io::Result<Self> {
        let mut ports = Vec::with_capacity(cfg.serial.len());
        for d in &cfg.serial {
            let sink = QueueSink::with_capacity(cfg.daemon.queue_capacity);
            let port = SerialPortConfig::new(cfg.resolve(&d.path), d.baud);
            let reader = SerialReader::spawn(port, sink.clone(), clock)?;
            ports.push(Port {
                stats: reader.stats(),
                reader,
                sink,
                opens_seen: Cell::new(0),
            });
        }
        Ok(Self {
            ports,
            started: Instant::now(),
            clock,
        })
    }

    pub fn handles(&self, cfg: &Config) -> Vec<SerialPortHandle> {
        self.ports
            .iter()
            .zip(&cfg.serial)
            .map(|(p, d)| SerialPortHandle {
                name: d.name.clone(),
                path: cfg.resolve(&d.path).display().to_string(),
                stats: p.reader.stats(),
                queue: p.sink.clone(),
            })
            .collect()
    }

    /// Configures the devices whose ports are already open; the others are configured by
    /// `pump` once they open. Commands are never queued for a port that is not open: a
    /// device not there yet would miss them while their timeouts ran out.
    pub fn start(&self, p: &mut Processor) {
        self.notice_opens(p, self.started.elapsed());
        self.transmit(p);
    }

    /// A port that opened since the last look starts its device's configuration, before
    /// any byte from it: a device waiting for commands (just plugged in, in config mode)
    /// sends none, so waiting for its first read would wait forever.
    fn notice_opens(&self, p: &mut Processor, now: std::time::Duration) {
        for (i, port) in self.ports.iter().enumerate() {
            let opens = port.stats.opens.load(Ordering::Acquire);
            if opens > port.opens_seen.get() {
                port.opens_seen.set(opens);
                let session = u32::try_from(opens).unwrap_or(u32::MAX);
                p.serial_mut().port_opened(i, session, now);
            }
        }
    }

    /// Ports that opened start configuring; everything the readers queued goes to the
    /// processor; deadlines run; commands go out.
    pub fn pump(&self, p: &mut Processor) {
        let now = self.started.elapsed();
        self.notice_opens(p, now);
        for (i, port) in self.ports.iter().enumerate() {
            while let Some(chunk) = port.sink.queue().pop() {
                p.handle_serial(i, &chunk, now);
            }
        }
        p.serial_release_before((self.clock)().saturating_add_ns(-MAX_HOLD_NS));
        if p.serial_mut().poll_timeout().is_some_and(|d| d <= now) {
            p.serial_mut().handle_timeout(now);
        }
        self.transmit(p);
    }

    fn transmit(&self, p: &mut Processor) {
        while let Some((i, bytes)) = p.serial_mut().poll_transmit() {
            if let Some(port) = self.ports.get(i) {
                port.reader.send(bytes);
            }
        }
    }

    pub fn stop(self) {
        for p in self.ports {
            p.reader.stop();
        }
    }
}
