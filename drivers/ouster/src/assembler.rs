//! Frame assembly (ouster.md section 6.3, after the SDK's FrameBatcher): packets in, whole
//! `LidarFrame`s out. Column index = measurement_id; frame_id compared modulo 2^16 (2^32
//! FUSA); a frame is released as soon as every packet covering the column window arrived,
//! otherwise when a later frame starts (after up to `REORDER_DEPTH` of its packets were held
//! back in case the current frame's stragglers still come); an init_id change is a sensor
//! restart, which releases everything in flight.

use std::collections::VecDeque;

use crate::decode::write_packet;
use crate::error::{FormatError, PacketError};
use crate::format::PacketFormat;
use crate::frame::LidarFrame;
use crate::metadata::SensorInfo;
use crate::packet::{CrcStatus, LidarPacket};

/// Packets of the next frame held back while the current one may still complete (the SDK
/// uses the same depth); a fifth one releases the current frame as it is.
pub const REORDER_DEPTH: usize = 4;
/// Finished frames kept for reuse by `recycle`.
const POOL_DEPTH: usize = 4;

/// Counters since construction. Every rejected packet is counted in exactly one `*_errors`
/// (or `id_mismatch`) field; dropped-but-valid packets in `late_dropped`/`duplicates_dropped`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AssemblerStats {
    /// `push` calls.
    pub packets: u64,
    /// Frames released (by completion, a later frame, a restart or `flush`).
    pub frames: u64,
    /// Packets covering the column window that never arrived, summed over released frames.
    pub missing_packets: u64,
    /// Packets of a frame already released (or older).
    pub late_dropped: u64,
    /// A second packet for the same columns of the current frame.
    pub duplicates_dropped: u64,
    pub crc_errors: u64,
    pub size_errors: u64,
    /// Header packet_type not lidar.
    pub type_errors: u64,
    /// measurement_id not below columns_per_frame.
    pub column_errors: u64,
    /// Serial differs from metadata (packet rejected), or init_id differs from metadata
    /// (packet accepted: the sensor restarted since the metadata was read).
    pub id_mismatch: u64,
    /// init_id changes between packets.
    pub restarts: u64,
    /// frame_id wrapped (65535 -> 0, or 2^32-1 -> 0 for FUSA).
    pub frame_id_wraps: u64,
}

struct Building {
    frame: LidarFrame,
    /// Per packet slot (W / columns_per_packet): received.
    slots: Vec<bool>,
    /// Per column: written by a received packet.
    written: Vec<bool>,
    received_expected: usize,
}

/// Sans-IO frame assembler for one sensor.
pub struct FrameAssembler {
    fmt: PacketFormat,
    meta_sn: u64,
    meta_init_id: u32,
    /// Slots covering the column window.
    expected: Vec<bool>,
    expected_count: usize,
    current: Option<Building>,
    /// Bookkeeping vectors of the last released frame, reused by the next.
    parked: Option<(Vec<bool>, Vec<bool>)>,
    /// (init_id, frame_id) of the last released frame.
    last_released: Option<(u32, u32)>,
    /// init_id of the packets being assembled.
    init_id: Option<u32>,
    last_frame_id: Option<u32>,
    pending: Vec<Vec<u8>>,
    spare_buffers: Vec<Vec<u8>>,
    ready: VecDeque<LidarFrame>,
    pool: Vec<LidarFrame>,
    mids: Vec<usize>,
    stats: AssemblerStats,
}

impl FrameAssembler {
    pub fn new(info: &SensorInfo) -> Result<FrameAssembler, FormatError> {
        let fmt = PacketFormat::new(info)?;
        let (w, cpp) = (fmt.columns_per_frame, fmt.columns_per_packet);
        let mut expected = vec![false; w / cpp];
        let (a, b) = info.format.column_window;
        let (a, b) = (usize::from(a).min(w - 1), usize::from(b).min(w - 1));
        let mut mark = |cols: std::ops::RangeInclusive<usize>| {
            for c in cols.step_by(1) {
                expected[c / cpp] = true;
            }
        };
        if a <= b {
            mark(a..=b);
        } else {
            mark(a..=w - 1);
            mark(0..=b);
        }
        let expected_count = expected.iter().filter(|e| **e).count();
        Ok(FrameAssembler {
            meta_sn: info.prod_sn,
            meta_init_id: info.init_id,
            expected,
            expected_count,
            current: None,
            parked: None,
            last_released: None,
            init_id: None,
            last_frame_id: None,
            pending: Vec::with_capacity(REORDER_DEPTH),
            spare_buffers: Vec::new(),
            ready: VecDeque::new(),
            pool: Vec::new(),
            mids: Vec::with_capacity(cpp),
            stats: AssemblerStats::default(),
            fmt,
        })
    }

    pub fn format(&self) -> &PacketFormat {
        &self.fmt
    }

    pub fn stats(&self) -> AssemblerStats {
        self.stats
    }

    /// Packets covering the column window (the count a complete frame has).
    pub fn expected_packets(&self) -> usize {
        self.expected_count
    }

    /// One lidar datagram. A packet that cannot be used is rejected with an error (and
    /// counted); nothing accepted earlier is affected. Late and duplicate packets are
    /// dropped and counted, not errors.
    pub fn push(&mut self, packet: &[u8]) -> Result<(), PacketError> {
        self.stats.packets += 1;
        let (frame_id, init_id) = self.validate(packet)?;
        self.place(packet, frame_id, init_id);
        Ok(())
    }

    /// The oldest finished frame.
    pub fn pop_frame(&mut self) -> Option<LidarFrame> {
        self.ready.pop_front()
    }

    /// End of stream: releases the frame in progress (and any held-back packets' frame);
    /// returns the oldest finished frame; call `pop_frame` for any further ones.
    pub fn flush(&mut self) -> Option<LidarFrame> {
        self.finish_current();
        self.replay_pending();
        self.finish_current();
        self.pop_frame()
    }

    /// Gives a frame's buffers back for reuse, so steady state allocates nothing.
    pub fn recycle(&mut self, frame: LidarFrame) {
        if self.pool.len() < POOL_DEPTH && frame.fits(&self.fmt) {
            self.pool.push(frame);
        }
    }

    /// Checks size, type, CRC, serial and measurement ids; fills `self.mids`.
    fn validate(&mut self, packet: &[u8]) -> Result<(u32, u32), PacketError> {
        let pkt = match LidarPacket::new_checked(packet, &self.fmt) {
            Ok(p) => p,
            Err(e) => {
                match e {
                    PacketError::Size { .. } => self.stats.size_errors += 1,
                    _ => self.stats.type_errors += 1,
                }
                return Err(e);
            }
        };
        if let CrcStatus::Invalid { expected, found } = pkt.crc() {
            self.stats.crc_errors += 1;
            return Err(PacketError::Crc {
                offset: packet.len() - 8,
                computed: expected,
                found,
            });
        }
        if let Some(sn) = pkt.prod_sn()
            && self.meta_sn != 0
            && sn != self.meta_sn
        {
            self.stats.id_mismatch += 1;
            let offset = self.fmt.header.map_or(0, |h| h.prod_sn.offset);
            return Err(PacketError::SerialMismatch {
                offset,
                expected: self.meta_sn,
                found: sn,
            });
        }
        let w = self.fmt.columns_per_frame;
        self.mids.clear();
        for c in pkt.columns() {
            let mid = c.measurement_id();
            if usize::from(mid) >= w {
                self.stats.column_errors += 1;
                return Err(PacketError::MeasurementId {
                    offset: c.offset() + self.fmt.column.measurement_id.offset,
                    found: mid,
                    columns: w as u32,
                });
            }
            self.mids.push(usize::from(mid));
        }
        let init_id = pkt.init_id().unwrap_or(0);
        if pkt.init_id().is_some() && self.meta_init_id != 0 && init_id != self.meta_init_id {
            self.stats.id_mismatch += 1;
        }
        Ok((pkt.frame_id(), init_id))
    }

    /// Decides where a validated packet goes (`self.mids` holds its columns).
    fn place(&mut self, packet: &[u8], frame_id: u32, init_id: u32) {
        if self.init_id.is_some_and(|id| id != init_id) {
            // Sensor restart: whatever was in flight belongs to the old run.
            self.stats.restarts += 1;
            let mids = std::mem::take(&mut self.mids);
            self.finish_current();
            self.replay_pending();
            self.finish_current();
            self.mids = mids;
            self.last_released = None;
            self.last_frame_id = None;
        }
        self.init_id = Some(init_id);

        let Some(current_id) = self.current.as_ref().map(|b| b.frame.frame_id) else {
            if let Some((_, last)) = self.last_released
                && self.fmt.frame_id_difference(frame_id, last) <= 0
            {
                self.stats.late_dropped += 1;
                return;
            }
            self.start(frame_id, init_id);
            self.add(packet);
            return;
        };
        let d = self.fmt.frame_id_difference(frame_id, current_id);
        if d == 0 {
            self.add(packet);
        } else if d < 0 {
            self.stats.late_dropped += 1;
        } else if self.pending.len() < REORDER_DEPTH {
            let mut buf = self.spare_buffers.pop().unwrap_or_default();
            buf.clear();
            buf.extend_from_slice(packet);
            self.pending.push(buf);
        } else {
            let mids = std::mem::take(&mut self.mids);
            self.finish_current();
            self.replay_pending();
            self.mids = mids;
            self.place(packet, frame_id, init_id);
        }
    }

    /// Starts assembling `frame_id` in a recycled or new frame.
    fn start(&mut self, frame_id: u32, init_id: u32) {
        if let Some(last) = self.last_frame_id
            && frame_id < last
            && self.fmt.frame_id_difference(frame_id, last) > 0
        {
            self.stats.frame_id_wraps += 1;
        }
        self.last_frame_id = Some(frame_id);
        let mut frame = self
            .pool
            .pop()
            .unwrap_or_else(|| LidarFrame::new(&self.fmt));
        frame.frame_id = frame_id;
        frame.init_id = init_id;
        frame.prod_sn = 0;
        frame.packets_received = 0;
        frame.expected_packets = self.expected_count;
        frame.missing_packets = 0;
        let (slots, written) = self.parked.take().unwrap_or_else(|| {
            (
                vec![false; self.expected.len()],
                vec![false; self.fmt.columns_per_frame],
            )
        });
        let mut b = Building {
            frame,
            slots,
            written,
            received_expected: 0,
        };
        b.slots.fill(false);
        b.written.fill(false);
        self.current = Some(b);
    }

    /// Copies a packet of the current frame (columns in `self.mids`) into it.
    fn add(&mut self, packet: &[u8]) {
        let Some(b) = self.current.as_mut() else {
            return;
        };
        let cpp = self.fmt.columns_per_packet;
        let slot = self.mids.first().map_or(0, |m| m / cpp);
        if b.slots[slot] {
            self.stats.duplicates_dropped += 1;
            return;
        }
        b.slots[slot] = true;
        if self.expected[slot] {
            b.received_expected += 1;
        }
        write_packet(packet, &self.fmt, &self.mids, &mut b.frame);
        for &m in &self.mids {
            b.written[m] = true;
        }
        let f = &mut b.frame;
        f.packets_received += 1;
        if let Ok(p) = LidarPacket::new_checked(packet, &self.fmt) {
            f.prod_sn = p.prod_sn().unwrap_or(0);
            f.alert_flags = p.alert_flags();
            f.countdown_thermal_shutdown = p.countdown_thermal_shutdown();
            f.countdown_shot_limiting = p.countdown_shot_limiting();
            f.thermal_shutdown = p.thermal_shutdown();
            f.shot_limiting = p.shot_limiting();
        }
        if b.received_expected == self.expected_count {
            self.finish_current();
            self.replay_pending();
        }
    }

    /// Releases the current frame: zeroes columns never written, fills completeness.
    fn finish_current(&mut self) {
        let Some(b) = self.current.take() else {
            return;
        };
        let Building {
            mut frame,
            slots,
            written,
            received_expected,
        } = b;
        for (col, &w) in written.iter().enumerate() {
            if !w {
                frame.clear_column(col);
            }
        }
        let missing = self.expected_count - received_expected;
        frame.missing_packets = missing;
        self.stats.missing_packets += missing as u64;
        self.stats.frames += 1;
        self.last_released = Some((frame.init_id, frame.frame_id));
        self.ready.push_back(frame);
        self.parked = Some((slots, written));
    }

    /// Re-runs held-back packets through `place` (they were validated on arrival).
    fn replay_pending(&mut self) {
        if self.pending.is_empty() {
            return;
        }
        let mut held = std::mem::take(&mut self.pending);
        for buf in held.drain(..) {
            let (frame_id, init_id) = self.read_ids(&buf);
            self.place(&buf, frame_id, init_id);
            self.spare_buffers.push(buf);
        }
        if self.pending.is_empty() {
            self.pending = held;
        }
    }

    /// frame_id, init_id and columns of an already validated packet.
    fn read_ids(&mut self, packet: &[u8]) -> (u32, u32) {
        self.mids.clear();
        match LidarPacket::new_checked(packet, &self.fmt) {
            Ok(p) => {
                self.mids
                    .extend(p.columns().map(|c| usize::from(c.measurement_id())));
                (p.frame_id(), p.init_id().unwrap_or(0))
            }
            Err(_) => (0, 0),
        }
    }
}
