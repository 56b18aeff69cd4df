//! IP fragment reassembly for captures: a bounded pool of in-flight datagrams keyed by
//! (source, destination, protocol, id, VLAN) and timed on capture time. etherparse's
//! `IpDefragBuf` joins the pieces; the pool is ours because etherparse's own is unbounded.

use std::collections::HashMap;
use std::net::IpAddr;

use etherparse::IpNumber;
use etherparse::defrag::{IpDefragBuf, IpFragRange};

use super::linktype::{Fragment, IpPacket};
use crate::time::Timestamp;

/// Bounds of the reassembly pool.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReassemblyConfig {
    /// Datagrams being reassembled at once; the oldest is evicted beyond this.
    pub max_datagrams: usize,
    /// Bytes held by all of them together.
    pub max_bytes: usize,
    /// A datagram whose first fragment is older than this (capture time) is dropped.
    pub timeout_ns: i64,
}

impl Default for ReassemblyConfig {
    /// 64 datagrams of up to 64 KiB each (4 MiB) covers several sensors interleaving their
    /// fragments. 1 s: a sensor sends all fragments of a datagram back to back (an 8 kB
    /// datagram takes ~70 us at 1 Gb/s), while a sensor's 16-bit IP id wraps only after
    /// 65 536 datagrams (51 s at 1280 packets/s); 1 s leaves room for capture-time jitter and
    /// still drops a stale orphan long before its id comes round again. (Linux's 30 s
    /// `ipfrag_time` is meant for the internet and is too close to the wrap.)
    fn default() -> Self {
        Self {
            max_datagrams: 64,
            max_bytes: 64 * 65_536,
            timeout_ns: 1_000_000_000,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReassemblyStats {
    /// Fragments offered.
    pub fragments: u64,
    /// Datagrams completed.
    pub reassembled: u64,
    /// Incomplete datagrams dropped because their first fragment was older than the timeout.
    pub timed_out: u64,
    /// Incomplete datagrams dropped to stay within `max_datagrams` / `max_bytes`.
    pub pool_evicted: u64,
    /// Fragments that repeated bytes already held exactly (ignored).
    pub duplicates: u64,
    /// Fragments that overlapped held bytes with other content: the id was reused, so the
    /// older partial datagram was dropped and reassembly restarted from this fragment.
    pub overlaps: u64,
    /// Fragments rejected as inconsistent (unaligned length, conflicting end, > 64 KiB).
    pub malformed: u64,
    /// Incomplete datagrams left when the capture ended.
    pub incomplete_at_end: u64,
}

/// An empty buffer whose whole capacity (the largest IP payload) is initialised: the
/// defragment buffer grows its length over spare capacity without writing it, so the
/// capacity must never hold uninitialised bytes, and 64 KiB means it never reallocates.
fn initialised_buffer() -> Vec<u8> {
    let mut buf = vec![0u8; 65_536];
    buf.clear();
    buf
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Key {
    src: IpAddr,
    dst: IpAddr,
    protocol: u8,
    id: u32,
    vlan: Option<u16>,
}

struct Pending {
    buf: IpDefragBuf,
    first_seen: Timestamp,
    /// Insertion order, so that eviction among equal times is deterministic.
    seq: u64,
}

/// The pool of datagrams being reassembled.
pub struct Reassembler {
    cfg: ReassemblyConfig,
    pending: HashMap<Key, Pending>,
    bytes: usize,
    seq: u64,
    last_sweep: Option<Timestamp>,
    spare_data: Vec<Vec<u8>>,
    spare_sections: Vec<Vec<IpFragRange>>,
    stats: ReassemblyStats,
}

impl Reassembler {
    pub fn new(cfg: ReassemblyConfig) -> Self {
        Self {
            cfg,
            pending: HashMap::new(),
            bytes: 0,
            seq: 0,
            last_sweep: None,
            spare_data: Vec::new(),
            spare_sections: Vec::new(),
            stats: ReassemblyStats::default(),
        }
    }

    pub fn stats(&self) -> ReassemblyStats {
        self.stats
    }

    /// Datagrams currently incomplete.
    pub fn in_flight(&self) -> usize {
        self.pending.len()
    }

    /// Adds one fragment captured at `now`; returns the whole IP payload when it completes
    /// a datagram (hand the buffer back with [`Self::recycle`] when done with it).
    pub fn push(
        &mut self,
        now: Timestamp,
        packet: &IpPacket<'_>,
        frag: Fragment,
    ) -> Option<Vec<u8>> {
        self.stats.fragments += 1;
        self.sweep(now);
        let key = Key {
            src: packet.src,
            dst: packet.dst,
            protocol: packet.protocol,
            id: frag.id,
            vlan: packet.vlan,
        };
        let payload = packet.payload;
        let start = usize::from(frag.offset.byte_offset());
        let end = start + payload.len();
        if let Some(p) = self.pending.get(&key) {
            if self.is_stale(p, now) {
                self.drop_pending(&key);
                self.stats.timed_out += 1;
            } else if let Some(held) = p
                .buf
                .sections()
                .iter()
                .find(|s| usize::from(s.start) < end && start < usize::from(s.end))
            {
                let same = start >= usize::from(held.start)
                    && end <= usize::from(held.end)
                    && p.buf.data().get(start..end) == Some(payload);
                if same {
                    self.stats.duplicates += 1;
                    return None;
                }
                self.drop_pending(&key);
                self.stats.overlaps += 1;
            }
        }
        if !self.pending.contains_key(&key) {
            if self.pending.len() >= self.cfg.max_datagrams {
                self.evict_oldest(None);
            }
            let data = self.spare_data.pop().unwrap_or_else(initialised_buffer);
            let sections = self.spare_sections.pop().unwrap_or_default();
            self.seq += 1;
            let pending = Pending {
                buf: IpDefragBuf::new(IpNumber(packet.protocol), data, sections),
                first_seen: now,
                seq: self.seq,
            };
            self.pending.insert(key, pending);
        }
        let p = self.pending.get_mut(&key)?;
        let before = p.buf.data().len();
        if p.buf.add(frag.offset, frag.more, payload).is_err() {
            self.stats.malformed += 1;
            if p.buf.sections().is_empty() {
                self.drop_pending(&key);
            }
            return None;
        }
        let after = p.buf.data().len();
        self.bytes = (self.bytes + after).saturating_sub(before);
        if p.buf.is_complete() {
            let p = self.pending.remove(&key)?;
            let (data, sections) = p.buf.take_bufs();
            self.bytes = self.bytes.saturating_sub(data.len());
            self.recycle_sections(sections);
            self.stats.reassembled += 1;
            return Some(data);
        }
        while self.bytes > self.cfg.max_bytes && !self.pending.is_empty() {
            let spared = (self.pending.len() > 1).then_some(key);
            self.evict_oldest(spared);
        }
        None
    }

    /// Hands a buffer returned by [`Self::push`] back for reuse. Only such buffers: their
    /// spare capacity is known to be initialised (see [`initialised_buffer`]).
    pub(super) fn recycle(&mut self, mut buf: Vec<u8>) {
        if self.spare_data.len() < self.cfg.max_datagrams && buf.capacity() >= 65_536 {
            buf.clear();
            self.spare_data.push(buf);
        }
    }

    /// End of input: whatever is still incomplete is counted and dropped.
    pub fn finish(&mut self) {
        self.stats.incomplete_at_end += self.pending.len() as u64;
        let keys: Vec<Key> = self.pending.keys().copied().collect();
        for k in keys {
            self.drop_pending(&k);
        }
    }

    fn is_stale(&self, p: &Pending, now: Timestamp) -> bool {
        now.diff_ns(p.first_seen) > self.cfg.timeout_ns
    }

    /// Drops every stale datagram, at most once per timeout period of capture time.
    fn sweep(&mut self, now: Timestamp) {
        let due = self
            .last_sweep
            .is_none_or(|t| now.diff_ns(t) >= self.cfg.timeout_ns || now < t);
        if !due {
            return;
        }
        self.last_sweep = Some(now);
        let stale: Vec<Key> = self
            .pending
            .iter()
            .filter(|(_, p)| self.is_stale(p, now))
            .map(|(k, _)| *k)
            .collect();
        self.stats.timed_out += stale.len() as u64;
        for k in stale {
            self.drop_pending(&k);
        }
    }

    /// Evicts the datagram with the oldest first fragment, except `spare`.
    fn evict_oldest(&mut self, spare: Option<Key>) {
        let oldest = self
            .pending
            .iter()
            .filter(|(k, _)| Some(**k) != spare)
            .min_by_key(|(_, p)| (p.first_seen, p.seq))
            .map(|(k, _)| *k);
        if let Some(k) = oldest {
            self.drop_pending(&k);
            self.stats.pool_evicted += 1;
        }
    }

    fn drop_pending(&mut self, key: &Key) {
        if let Some(p) = self.pending.remove(key) {
            let (data, sections) = p.buf.take_bufs();
            self.bytes = self.bytes.saturating_sub(data.len());
            self.recycle(data);
            self.recycle_sections(sections);
        }
    }

    fn recycle_sections(&mut self, sections: Vec<IpFragRange>) {
        if self.spare_sections.len() < self.cfg.max_datagrams {
            self.spare_sections.push(sections);
        }
    }
}
