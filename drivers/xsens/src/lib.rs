//! twinfuse-xsens: sans-IO Xsens MT binary protocol (Xbus) for the MTi-G-710 and kin. No
//! ports, files, clocks or async runtime: bytes in, typed values out, command bytes out.
//! Host time enters only as numbers the caller passes in. Errors are small `Copy` values
//! with stream or payload byte offsets ([`FramingError`], [`DataError`], [`MessageError`]).
//!
//! # Layers
//!
//! 1. [`frame`]: [`Frame`], one length- and checksum-checked message over any
//!    `AsRef<[u8]>`; [`FrameRepr`] writes one (normal and extended length).
//! 2. [`deframer`]: [`Deframer`] finds messages in a stream fed in arbitrary chunks,
//!    resynchronises after noise and counts each error kind ([`FramingStats`]).
//! 3. [`xdi`] and [`mtdata2`]: [`DataId`] (type, [`Precision`], [`CoordinateFrame`]),
//!    [`Packets`] over an MTData2 payload, [`decode_mtdata2`] into a reused [`Sample`]
//!    ([`sample`]); [`emit`] writes samples back ([`emit_mtdata2`]).
//! 4. [`config`]: [`Command`]s built as bytes, [`Reply`]s parsed, [`OutputConfiguration`];
//!    [`startup`]: the [`Startup`] state machine (config, outputs, measurement; timeouts).
//! 5. [`decoder`]: [`Decoder`] joins 2-4 for a port or log and keeps an [`Inventory`]
//!    ([`inventory`]) of MIDs, XDIs and first/last times.
//!
//! # Call order
//!
//! ```text
//! let mut dec = Decoder::new();                       // once per port or log
//! for (bytes, rx_ns) in reads {                       // ingest's read loop
//!     dec.push(&bytes, rx_ns, |out| match out {
//!         Output::Data { sample, .. } => { /* sample.acceleration, sample.utc_time, ... */ }
//!         Output::Reply { reply, .. } => startup_or_log(reply),
//!         Output::Framing(e) | ... => log(e),          // already counted
//!     });
//! }
//! dec.finish(rx_ns, |out| ...);                       // end of a log: truncation, noise
//! dec.inventory(); dec.framing();                     // for `twinfuse inspect`
//! ```

pub mod config;
pub mod decoder;
pub mod deframer;
pub mod emit;
pub mod error;
pub mod frame;
pub mod inventory;
pub mod mid;
pub mod mtdata2;
pub mod sample;
pub mod startup;
pub mod xdi;

pub use config::{Command, ErrorCode, OutputConfiguration, OutputSetting, RATE_MAX, Reply};
pub use decoder::{Decoder, Output};
pub use deframer::{Deframer, Event, FramingStats, Messages};
pub use emit::{emit_mtdata2, emit_payload, write_packet, write_real};
pub use error::{DataError, EmitError, FrameError, FramingError, MessageError};
pub use frame::{Frame, FrameRepr, MAX_PAYLOAD};
pub use inventory::{Inventory, MidCount, Span};
pub use mid::MessageId;
pub use mtdata2::{Packet, Packets, decode_mtdata2};
pub use sample::{
    FilterMode, FixType, GnssPvtData, GnssSatInfo, Reals, RtkStatus, Sample, Satellite, StatusWord,
    UtcTime,
};
pub use startup::{Startup, StartupError, StartupPolicy, StartupReport, Step};
pub use xdi::{CoordinateFrame, DataId, DataType, Precision};
