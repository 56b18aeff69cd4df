//! twinfuse-ubx: sans-IO driver for u-blox receivers (ZED-F9P). No serial port, file or
//! clock: bytes in, typed values out; ingest owns the port, passes every read in and writes
//! the configuration bytes this crate builds. Time only enters as the receiver's own times
//! and, for the configuration timeout, as a `Duration` the caller passes.
//!
//! # Layers
//!
//! 1. [`demux`]: [`Demuxer`] splits a byte stream carrying UBX, NMEA and RTCM3 into
//!    checked frames (Fletcher, `*hh`, CRC-24Q), fed in any chunking, resynchronising after
//!    garbage; every error is a [`FrameError`] with its stream byte offset, counted in
//!    [`DemuxStats`].
//! 2. [`msg`]: UBX payloads go to the `ublox` crate (protocol 27) and come back as this
//!    crate's [`Message`]s (NAV-PVT, NAV-HPPOSLLH, NAV-TIMEUTC, NAV-TIMEGPS, NAV-TIMELS,
//!    NAV-COV, NAV-RELPOSNED, NAV-EOE, TIM-TP, ACK), each with `emit` for the way back.
//! 3. [`time`](mod@time): [`GpsTime`] nanoseconds from iTOW + nano and the week (a leap
//!    second's sec = 60 is fine); TAI = GPS + 19 s.
//! 4. [`decoder`]: [`GnssDecoder`] = 1 + 2 + 3 + [`StreamStats`] (counts per message type,
//!    errors, first/last epoch) for live ports and raw logs alike.
//! 5. [`cfg`] and [`configurator`]: CFG-VALSET for a rover ([`RoverConfig`]) and the
//!    [`Configurator`] state machine that sends it at start and checks ACK-ACK / ACK-NAK.
//!
//! # Call order
//!
//! ```text
//! let mut gnss = GnssDecoder::new();
//! let mut conf = Configurator::new(cfg.layers, &cfg.items()?, Duration::from_secs(1), 3)?;
//! loop {                                         // ingest's reader loop
//!     if let Some(bytes) = conf.poll_transmit(now) { port.write_all(bytes)?; }
//!     let n = port.read(&mut buf)?;              // or a chunk of a raw log
//!     gnss.push(&buf[..n]);
//!     while let Some(out) = gnss.next() {
//!         match out {
//!             Output::Ubx(m) => { conf.handle_message(&m.message); /* m.epoch, m.message */ }
//!             Output::Nmea(_) | Output::Rtcm3(_) => {}
//!             Output::FrameError(e) => { /* counted in gnss.stats(); log e */ }
//!             Output::DecodeError(e) => { /* idem */ }
//!         }
//!     }
//!     conf.handle_timeout(now);                  // sleep until conf.poll_timeout()
//! }
//! gnss.finish();                                 // end of a log: drain next() again
//! ```

pub mod cfg;
mod checksum;
pub mod configurator;
pub mod decoder;
pub mod demux;
mod emit;
pub mod error;
pub mod msg;
pub mod stats;
pub mod time;

pub use cfg::{Layers, OutputMessage, Port, PortProtocols, RoverConfig, key_id, valset_frame};
pub use configurator::{Configurator, FailReason, KeyFailure, Outcome};
pub use decoder::{GnssDecoder, Output, UbxMessage};
pub use demux::{DemuxStats, Demuxer, Event, Frame, NmeaSentence, Rtcm3Frame, UbxFrame};
pub use emit::write_ubx_frame;
pub use error::{ConfigError, DecodeError, FrameError, FrameErrorKind, Protocol};
pub use msg::{
    Ack, CarrierSolution, FixType, Message, NavCov, NavEoe, NavHpPosLlh, NavPvt, NavRelPosNed,
    NavTimeGps, NavTimeLs, NavTimeUtc, TimTp, decode, ubx_name,
};
pub use stats::StreamStats;
pub use time::{GpsTime, UtcFields};

/// Re-exported so callers build configuration items without naming `ublox` themselves.
pub use ublox::cfg_val::{CfgKey, CfgVal};
