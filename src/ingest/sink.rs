//! Where a receiver hands its datagrams: a [`DatagramSink`]. The processing loop owns the
//! bounded queues and gives each receiver a [`QueueSink`] (drop-oldest, every drop counted);
//! tests and tools may pass a closure instead.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crossbeam_queue::ArrayQueue;

use super::Datagram;

/// Takes datagrams from a receiver. Must not block: a receiver stalled by its sink loses
/// datagrams in the kernel, where nobody counts them.
pub trait DatagramSink {
    fn deliver(&mut self, datagram: Datagram);
}

impl<F: FnMut(Datagram)> DatagramSink for F {
    fn deliver(&mut self, datagram: Datagram) {
        self(datagram)
    }
}

/// A bounded queue shared with the processing loop: when it is full the oldest item (a
/// datagram, a serial chunk) is dropped and counted, so the loop always sees the newest data.
#[derive(Debug)]
pub struct QueueSink<T = Datagram> {
    queue: Arc<ArrayQueue<T>>,
    dropped: Arc<AtomicU64>,
}

impl<T> Clone for QueueSink<T> {
    fn clone(&self) -> Self {
        Self {
            queue: self.queue.clone(),
            dropped: self.dropped.clone(),
        }
    }
}

impl<T> QueueSink<T> {
    pub fn new(queue: Arc<ArrayQueue<T>>) -> Self {
        Self {
            queue,
            dropped: Arc::new(AtomicU64::new(0)),
        }
    }

    /// A sink on a new queue of `capacity` (at least 1) items.
    pub fn with_capacity(capacity: usize) -> Self {
        Self::new(Arc::new(ArrayQueue::new(capacity.max(1))))
    }

    /// The queue, for the consumer side.
    pub fn queue(&self) -> &Arc<ArrayQueue<T>> {
        &self.queue
    }

    /// The drop counter, shared by all clones of this sink.
    pub fn dropped_counter(&self) -> Arc<AtomicU64> {
        self.dropped.clone()
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Queues `item`, dropping (and counting) the oldest one when the queue is full.
    pub fn push(&self, item: T) {
        if self.queue.force_push(item).is_some() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl DatagramSink for QueueSink {
    fn deliver(&mut self, datagram: Datagram) {
        self.push(datagram);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::Timestamp;

    fn datagram(n: u8) -> Datagram {
        Datagram {
            src: ([127, 0, 0, 1], 1).into(),
            dst: ([127, 0, 0, 1], 2).into(),
            host_rx: Timestamp::from_ns(i64::from(n)),
            payload: vec![n],
        }
    }

    #[test]
    fn full_queue_drops_oldest_and_counts() {
        let mut sink = QueueSink::with_capacity(2);
        for n in 0..5 {
            sink.deliver(datagram(n));
        }
        assert_eq!(sink.dropped(), 3);
        let q = sink.queue().clone();
        assert_eq!(q.pop().map(|d| d.payload), Some(vec![3]));
        assert_eq!(q.pop().map(|d| d.payload), Some(vec![4]));
        assert!(q.pop().is_none());
    }

    #[test]
    fn closure_is_a_sink() {
        let mut got = Vec::new();
        let mut sink = |d: Datagram| got.push(d.payload[0]);
        sink.deliver(datagram(7));
        sink.deliver(datagram(8));
        assert_eq!(got, [7, 8]);
    }
}
