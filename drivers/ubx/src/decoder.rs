//! The whole receive side for one u-blox port: demultiplexer, typed UBX decode, epoch time
//! for every navigation message, and the stream's counts. Live and replay feed it the same
//! way: bytes in (any chunking), outputs out in stream order.

use crate::demux::{Demuxer, Event, Frame, NmeaSentence, Rtcm3Frame, UbxFrame};
use crate::error::{DecodeError, FrameError};
use crate::msg::{Message, decode};
use crate::stats::StreamStats;
use crate::time::{EpochTracker, GpsTime};

/// A decoded UBX message with where it was and when it is valid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UbxMessage<'a> {
    pub frame: UbxFrame<'a>,
    pub message: Message,
    /// GPS time of the navigation epoch (NAV messages) or of the next pulse (TIM-TP); None
    /// until the receiver has given a week.
    pub epoch: Option<GpsTime>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Output<'a> {
    Ubx(UbxMessage<'a>),
    Nmea(NmeaSentence<'a>),
    Rtcm3(Rtcm3Frame<'a>),
    /// Bytes that made no valid frame (already counted in the stats).
    FrameError(FrameError),
    /// A valid UBX frame whose payload did not decode (counted; the frame is lost).
    DecodeError(DecodeError),
}

#[derive(Debug, Default)]
pub struct GnssDecoder {
    demux: Demuxer,
    epochs: EpochTracker,
    /// GPS - UTC from the last NAV-TIMELS with validCurrLs (for UTC-based TIM-TP).
    leap_s: Option<i8>,
    stats: StreamStats,
}

impl GnssDecoder {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn push(&mut self, bytes: &[u8]) {
        self.demux.push(bytes);
    }

    /// End of a log: drain [`next`](Self::next) once more to get the last frames and the
    /// truncation error, if the log stops inside a frame.
    pub fn finish(&mut self) {
        self.demux.finish();
    }

    pub fn stats(&self) -> StreamStats {
        let mut s = self.stats.clone();
        s.demux = *self.demux.stats();
        s
    }

    #[allow(clippy::should_implement_trait)] // lending: outputs borrow the buffer
    pub fn next(&mut self) -> Option<Output<'_>> {
        let event = self.demux.next()?;
        let stats = &mut self.stats;
        Some(match event {
            Event::Error(e) => Output::FrameError(e),
            Event::Frame(Frame::Nmea(s)) => {
                let (addr, n) = s.address();
                stats.count_nmea(addr.get(..n).unwrap_or_default());
                Output::Nmea(s)
            }
            Event::Frame(Frame::Rtcm3(r)) => {
                stats.count_rtcm3(r.message_number());
                Output::Rtcm3(r)
            }
            Event::Frame(Frame::Ubx(frame)) => {
                stats.count_ubx(frame.class, frame.id);
                match decode(&frame) {
                    Err(e) => {
                        stats.decode_errors += 1;
                        Output::DecodeError(e)
                    }
                    Ok(message) => {
                        stats.unknown_codes += u64::from(message.unknown_codes());
                        let epoch = epoch_of(&message, &mut self.epochs, &mut self.leap_s);
                        if let Some(t) = epoch {
                            stats.see_epoch(t);
                        }
                        Output::Ubx(UbxMessage {
                            frame,
                            message,
                            epoch,
                        })
                    }
                }
            }
        })
    }
}

/// Epoch time of one message, updating what later messages of the stream need.
fn epoch_of(msg: &Message, epochs: &mut EpochTracker, leap_s: &mut Option<i8>) -> Option<GpsTime> {
    match msg {
        Message::NavPvt(m) => {
            let t = m.epoch();
            if let Some(t) = t {
                epochs.set(m.itow_ms, t);
            }
            t.or_else(|| epochs.epoch(m.itow_ms))
        }
        Message::NavTimeUtc(m) => {
            let t = m.epoch();
            if let Some(t) = t {
                epochs.set(m.itow_ms, t);
            }
            t.or_else(|| epochs.epoch(m.itow_ms))
        }
        Message::NavTimeGps(m) => {
            if let Some(t) = m.epoch() {
                epochs.offer(m.itow_ms, t);
            }
            epochs.epoch(m.itow_ms)
        }
        Message::NavTimeLs(m) => {
            if m.valid_curr_ls() {
                *leap_s = Some(m.curr_ls);
            }
            epochs.epoch(m.itow_ms)
        }
        Message::TimTp(m) => m.pulse_time(*leap_s),
        other => other.itow_ms().and_then(|i| epochs.epoch(i)),
    }
}
