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

#[cfg(test)]
mod tests {
    use super::*;
    use etherparse::IpFragOffset;

    const MS: i64 = 1_000_000;

    fn packet(id_src: u8, payload: &[u8]) -> IpPacket<'_> {
        IpPacket {
            src: IpAddr::from([10, 0, 0, id_src]),
            dst: IpAddr::from([10, 0, 0, 1]),
            protocol: 17,
            vlan: None,
            fragment: None,
            payload,
        }
    }

    fn frag(id: u32, byte_offset: u16, more: bool) -> Fragment {
        Fragment {
            id,
            offset: IpFragOffset::try_new(byte_offset / 8).unwrap(),
            more,
        }
    }

    fn at(ms: i64) -> Timestamp {
        Timestamp::from_ns(ms * MS)
    }

    /// Splits `data` into 8-byte-aligned pieces of `size` bytes: (offset, more, bytes).
    fn pieces(data: &[u8], size: usize) -> Vec<(u16, bool, &[u8])> {
        data.chunks(size)
            .enumerate()
            .map(|(i, c)| ((i * size) as u16, (i + 1) * size < data.len(), c))
            .collect()
    }

    fn datagram(n: usize, seed: u8) -> Vec<u8> {
        (0..n).map(|i| (i as u8).wrapping_mul(31) ^ seed).collect()
    }

    #[test]
    fn out_of_order_with_duplicates_reassembles() {
        let data = datagram(8000, 1);
        let mut r = Reassembler::new(ReassemblyConfig::default());
        let mut parts = pieces(&data, 1480);
        parts.reverse();
        let dup = parts[2];
        parts.insert(3, dup);
        let mut out = None;
        for (off, more, bytes) in parts {
            assert!(out.is_none());
            out = r.push(at(0), &packet(2, bytes), frag(7, off, more));
        }
        assert_eq!(out.as_deref(), Some(&data[..]));
        let s = r.stats();
        assert_eq!((s.fragments, s.reassembled, s.duplicates), (7, 1, 1));
        assert_eq!(r.in_flight(), 0);
    }

    #[test]
    fn stale_orphan_with_the_same_id_times_out() {
        let old = datagram(1480, 9);
        let data = datagram(4000, 3);
        let mut r = Reassembler::new(ReassemblyConfig::default());
        assert!(r.push(at(0), &packet(2, &old), frag(5, 0, true)).is_none());
        let mut out = None;
        for (off, more, bytes) in pieces(&data, 1480) {
            out = r.push(at(88_000), &packet(2, bytes), frag(5, off, more));
        }
        assert_eq!(out.as_deref(), Some(&data[..]));
        assert_eq!(r.stats().timed_out, 1);
    }

    #[test]
    fn overlap_with_other_bytes_restarts_the_datagram() {
        // No timeout: the id is reused within it and the overlap alone must sort it out.
        let cfg = ReassemblyConfig {
            timeout_ns: i64::MAX,
            ..Default::default()
        };
        let old = datagram(3000, 9);
        let data = datagram(3000, 4);
        let mut r = Reassembler::new(cfg);
        let (o0, m0, b0) = pieces(&old, 1480)[0];
        assert!(r.push(at(0), &packet(2, b0), frag(5, o0, m0)).is_none());
        let mut out = None;
        for (off, more, bytes) in pieces(&data, 1480) {
            out = r.push(at(1), &packet(2, bytes), frag(5, off, more));
        }
        assert_eq!(out.as_deref(), Some(&data[..]));
        assert_eq!(r.stats().overlaps, 1);
    }

    #[test]
    fn pool_bounds_evict_the_oldest() {
        let cfg = ReassemblyConfig {
            max_datagrams: 2,
            max_bytes: 4000,
            timeout_ns: i64::MAX,
        };
        let piece = datagram(1480, 0);
        let mut r = Reassembler::new(cfg);
        for id in 0..3 {
            r.push(at(id.into()), &packet(2, &piece), frag(id, 0, true));
        }
        assert_eq!((r.in_flight(), r.stats().pool_evicted), (2, 1));
        // A second piece of id 2 brings the bytes over 4000: id 1 (older) goes.
        r.push(at(5), &packet(2, &piece), frag(2, 1480, true));
        assert_eq!((r.in_flight(), r.stats().pool_evicted), (1, 2));
        // The first fragment of id 0 is gone, so its last fragment starts a new datagram,
        // and the bytes bound then evicts id 2, now the oldest.
        assert!(
            r.push(at(6), &packet(2, &piece), frag(0, 1480, false))
                .is_none()
        );
        assert_eq!((r.in_flight(), r.stats().pool_evicted), (1, 3));
        r.finish();
        assert_eq!(r.stats().incomplete_at_end, 1);
        assert_eq!(r.in_flight(), 0);
        assert_eq!(r.stats().reassembled, 0);
    }

    #[test]
    fn inconsistent_fragments_are_counted_not_fatal() {
        let mut r = Reassembler::new(ReassemblyConfig::default());
        // More fragments follow but the length is not a multiple of 8.
        assert!(
            r.push(at(0), &packet(2, &[0; 13]), frag(1, 0, true))
                .is_none()
        );
        assert_eq!(r.in_flight(), 0);
        // An end that contradicts an end already seen.
        r.push(at(0), &packet(2, &[0; 16]), frag(2, 16, false));
        r.push(at(0), &packet(2, &[0; 16]), frag(2, 64, false));
        assert_eq!(r.stats().malformed, 2);
        let done = r.push(at(0), &packet(2, &[0; 16]), frag(2, 0, true));
        assert_eq!(done.map(|d| d.len()), Some(32));
        // Different sources with the same id never mix.
        let a = r.push(at(0), &packet(3, &[1; 8]), frag(9, 0, true));
        let b = r.push(at(0), &packet(4, &[2; 8]), frag(9, 8, false));
        assert!(a.is_none() && b.is_none());
        assert_eq!(r.in_flight(), 2);
    }
}
