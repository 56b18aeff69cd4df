//! `LidarFrame`: one revolution as the assembler hands it out: staggered, structure of arrays,
//! row-major (index = row * width + col, col = measurement_id), with per-column time and
//! validity and the completeness figures a consumer needs to judge it. Pixel channels are
//! cache-line aligned `ChannelBuf`s (read them as slices).

mod channel;

pub use channel::{CHANNEL_ALIGN, ChannelBuf, ChannelValue};

use crate::format::PacketFormat;

#[derive(Clone, Debug, PartialEq)]
pub struct LidarFrame {
    pub frame_id: u32,
    /// init_id of the packets (0 for LEGACY, which carries none).
    pub init_id: u32,
    /// Serial from the packet headers (0 for LEGACY).
    pub prod_sn: u64,
    pub width: usize,
    pub height: usize,
    /// Range in mm, 0 = no return or column not received.
    pub range_mm: ChannelBuf<u32>,
    /// Second return; empty for single-return profiles.
    pub range2_mm: ChannelBuf<u32>,
    /// Zero for profiles without a signal channel (RNG15 low data rate).
    pub signal: ChannelBuf<u16>,
    /// Second return; empty for profiles without one.
    pub signal2: ChannelBuf<u16>,
    pub reflectivity: ChannelBuf<u16>,
    /// Second return; empty for single-return profiles.
    pub reflectivity2: ChannelBuf<u16>,
    pub near_ir: ChannelBuf<u16>,
    /// Per column (len width), sensor clock ns; 0 where not received.
    pub column_timestamp: Vec<u64>,
    /// Per column: received with status bit 0 set.
    pub column_valid: Vec<bool>,
    /// Packets that contributed to this frame (including any outside the column window).
    pub packets_received: usize,
    /// Packets that cover the column window.
    pub expected_packets: usize,
    /// Expected packets that never arrived.
    pub missing_packets: usize,
    /// Values of the last packet header of the frame (0 for LEGACY).
    pub alert_flags: u8,
    pub countdown_thermal_shutdown: u8,
    pub countdown_shot_limiting: u8,
    pub thermal_shutdown: u8,
    pub shot_limiting: u8,
}

impl LidarFrame {
    /// A zeroed frame shaped for `fmt`.
    pub fn new(fmt: &PacketFormat) -> LidarFrame {
        let (w, h) = (fmt.columns_per_frame, fmt.pixels_per_column);
        let n = w * h;
        let p = &fmt.pixel;
        let opt_u32 = |present: bool| ChannelBuf::<u32>::zeroed(if present { n } else { 0 });
        let opt_u16 = |present: bool| ChannelBuf::<u16>::zeroed(if present { n } else { 0 });
        LidarFrame {
            frame_id: 0,
            init_id: 0,
            prod_sn: 0,
            width: w,
            height: h,
            range_mm: ChannelBuf::zeroed(n),
            range2_mm: opt_u32(p.range2.is_some()),
            signal: ChannelBuf::zeroed(n),
            signal2: opt_u16(p.signal2.is_some()),
            reflectivity: ChannelBuf::zeroed(n),
            reflectivity2: opt_u16(p.reflectivity2.is_some()),
            near_ir: ChannelBuf::zeroed(n),
            column_timestamp: vec![0; w],
            column_valid: vec![false; w],
            packets_received: 0,
            expected_packets: 0,
            missing_packets: 0,
            alert_flags: 0,
            countdown_thermal_shutdown: 0,
            countdown_shot_limiting: 0,
            thermal_shutdown: 0,
            shot_limiting: 0,
        }
    }

    /// Pixels per frame (width * height).
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every packet covering the column window arrived.
    pub fn is_complete(&self) -> bool {
        self.missing_packets == 0
    }

    pub fn valid_columns(&self) -> usize {
        self.column_valid.iter().filter(|v| **v).count()
    }

    /// Whether this frame's buffers fit `fmt` (so it can be reused for it).
    pub(crate) fn fits(&self, fmt: &PacketFormat) -> bool {
        let n = fmt.columns_per_frame * fmt.pixels_per_column;
        self.width == fmt.columns_per_frame
            && self.height == fmt.pixels_per_column
            && self.range_mm.len() == n
            && self.signal.len() == n
            && self.reflectivity.len() == n
            && self.near_ir.len() == n
            && self.range2_mm.len() == if fmt.pixel.range2.is_some() { n } else { 0 }
            && self.signal2.len() == if fmt.pixel.signal2.is_some() { n } else { 0 }
            && self.reflectivity2.len()
                == if fmt.pixel.reflectivity2.is_some() {
                    n
                } else {
                    0
                }
            && self.column_timestamp.len() == fmt.columns_per_frame
            && self.column_valid.len() == fmt.columns_per_frame
    }

    /// Zeroes every pixel of column `col` and marks it invalid (column never received).
    pub(crate) fn clear_column(&mut self, col: usize) {
        let w = self.width;
        if col >= w {
            return;
        }
        fn zero<T: Copy + Default>(v: &mut [T], col: usize, w: usize) {
            for x in v.iter_mut().skip(col).step_by(w) {
                *x = T::default();
            }
        }
        zero(&mut self.range_mm, col, w);
        zero(&mut self.range2_mm, col, w);
        zero(&mut self.signal, col, w);
        zero(&mut self.signal2, col, w);
        zero(&mut self.reflectivity, col, w);
        zero(&mut self.reflectivity2, col, w);
        zero(&mut self.near_ir, col, w);
        self.column_timestamp[col] = 0;
        self.column_valid[col] = false;
    }
}
