//! What a stream or raw log contained, for `twinfuse inspect`: per-MID counts with the first
//! and last stream offset and host receive time, per-XDI packet counts, and the first and
//! last device time (SampleTimeFine, UtcTime) of the MTData2 messages. Fixed-size tables.

use crate::mid::MessageId;
use crate::sample::{Sample, UtcTime};
use crate::xdi::DataId;

/// Distinct XDIs counted individually; more are lumped into `Inventory::data_ids_overflow`.
pub const MAX_DATA_IDS: usize = 64;

/// Messages of one MID.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MidCount {
    pub count: u64,
    pub first_offset: u64,
    pub last_offset: u64,
    /// Host receive times as the caller passed them (ns of its clock).
    pub first_rx: i64,
    pub last_rx: i64,
}

/// First and last value seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Span<T> {
    pub first: T,
    pub last: T,
}

#[derive(Clone, Debug)]
pub struct Inventory {
    mids: Box<[MidCount; 256]>,
    data_ids: [(DataId, u64); MAX_DATA_IDS],
    data_id_len: usize,
    /// Packets of XDIs beyond the first `MAX_DATA_IDS` distinct ones.
    pub data_ids_overflow: u64,
    /// MTData2 packets with an XDI the decoder does not know.
    pub unknown_packets: u64,
    /// MTData2 messages whose payload failed to decode (the packets before the fault count).
    pub data_errors: u64,
    /// Replies and commands whose payload did not fit their MID.
    pub message_errors: u64,
    pub sample_time_fine: Option<Span<u32>>,
    pub utc_time: Option<Span<UtcTime>>,
}

impl Default for Inventory {
    fn default() -> Self {
        Self::new()
    }
}

impl Inventory {
    pub fn new() -> Self {
        Inventory {
            mids: Box::new([MidCount::default(); 256]),
            data_ids: [(DataId(0), 0); MAX_DATA_IDS],
            data_id_len: 0,
            data_ids_overflow: 0,
            unknown_packets: 0,
            data_errors: 0,
            message_errors: 0,
            sample_time_fine: None,
            utc_time: None,
        }
    }

    /// Counts one checksum-valid message.
    pub fn note_message(&mut self, mid: MessageId, offset: u64, rx: i64) {
        let m = &mut self.mids[usize::from(mid.raw())];
        if m.count == 0 {
            m.first_offset = offset;
            m.first_rx = rx;
        }
        m.count += 1;
        m.last_offset = offset;
        m.last_rx = rx;
    }

    /// Counts one packet of an MTData2 message.
    pub fn note_packet(&mut self, id: DataId) {
        let known = &mut self.data_ids[..self.data_id_len];
        if let Some(entry) = known.iter_mut().find(|(d, _)| *d == id) {
            entry.1 += 1;
        } else if let Some(slot) = self.data_ids.get_mut(self.data_id_len) {
            *slot = (id, 1);
            self.data_id_len += 1;
        } else {
            self.data_ids_overflow += 1;
        }
    }

    /// Takes the device times and unknown-packet count of a decoded sample.
    pub fn note_sample(&mut self, s: &Sample) {
        self.unknown_packets += u64::from(s.unknown_packets);
        if let Some(t) = s.sample_time_fine {
            let span = self
                .sample_time_fine
                .get_or_insert(Span { first: t, last: t });
            span.last = t;
        }
        if let Some(t) = s.utc_time {
            let span = self.utc_time.get_or_insert(Span { first: t, last: t });
            span.last = t;
        }
    }

    /// MIDs seen, in MID order.
    pub fn mids(&self) -> impl Iterator<Item = (MessageId, &MidCount)> {
        self.mids
            .iter()
            .enumerate()
            .filter(|(_, m)| m.count > 0)
            .map(|(raw, m)| (MessageId::from_raw(raw as u8), m))
    }

    pub fn mid(&self, mid: MessageId) -> &MidCount {
        &self.mids[usize::from(mid.raw())]
    }

    /// XDIs seen with their packet counts, in order of first appearance.
    pub fn data_ids(&self) -> &[(DataId, u64)] {
        &self.data_ids[..self.data_id_len]
    }

    pub fn data_id_count(&self, id: DataId) -> u64 {
        self.data_ids()
            .iter()
            .find(|(d, _)| *d == id)
            .map_or(0, |(_, n)| *n)
    }
}
