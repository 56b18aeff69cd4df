//! twinfuse-livox: sans-IO Livox SDK 1 protocol (AVIA, HORIZON, Tele-15, Mid-40/70) and the
//! LVX/LVX2 recording formats. No sockets, files, clocks or threads: bytes in, typed values
//! and events out; control frames are built as bytes for ingest to send. Errors are small
//! `Copy` values naming the field and byte offset ([`error`]).
//!
//! # Layers
//!
//! 1. [`crc`]: the SDK's CRC-16 (header) and CRC-32 (frame) as `crc` crate algorithms.
//! 2. [`control`]: [`ControlFrame`] (checked view, setters), [`FrameRepr`] (parse/emit) and
//!    the typed [`Message`]s on top: [`Request`] (CMD), [`Reply`] (ACK), [`Push`] (MSG).
//! 3. [`connection`]: [`Connection`], one device's session (broadcast -> handshake ->
//!    heartbeats -> sampling; reconnect with back-off), driven by `handle_datagram`,
//!    `handle_timeout(now)`, `poll_transmit`, `poll_event`, `poll_timeout`.
//! 4. [`data`]: [`DataPacket`] (18-byte header view), [`SensorTime`] (timestamp types 0, 1,
//!    3, 4 with their [`ClockKind`]), point kernels into a caller-owned [`PointBuffer`],
//!    raw returns and the emit side ([`emit_points`], [`emit_imu`]).
//! 5. [`device`] + [`timing`]: per-model point interval and lines, and the
//!    [`IntervalEstimator`] measuring the real step from packet stamps.
//! 6. [`decoder`]: [`PointDecoder`], per-device decode with per-point times and counters.
//! 7. [`lvx`]: LVX v1.1 ([`lvx::v1::LvxFile`]) and LVX2 ([`lvx::v2::Lvx2File`]) over bytes.
//!
//! # Call order
//!
//! ```text
//! let mut conn = Connection::new(ConnectionConfig::new(host_ip, 1));
//! let mut dec = PointDecoder::new(DeviceType::Avia, IntervalSource::Estimated);
//! let mut points = PointBuffer::with_capacity(24_000);       // reused by the loop
//! loop {                                                      // ingest's loop
//!     match input {
//!         Cmd(bytes) => conn.handle_datagram(now, &bytes)?,   // port 55000 / cmd port
//!         Data(bytes) => dec.decode(&bytes, &mut points)?,    // data / IMU port
//!         Timer => conn.handle_timeout(now),
//!     }
//!     while let Some(t) = conn.poll_transmit() { sock.send_to(t.as_bytes(), (dev_ip, 65000)) }
//!     while let Some(ev) = conn.poll_event() { /* log, count */ }
//!     sleep_until(conn.poll_timeout());
//! }
//! ```

pub mod connection;
pub mod control;
pub mod crc;
pub mod data;
pub mod decoder;
pub mod device;
pub mod error;
pub mod lvx;
pub mod status;
pub mod timing;
pub mod utc;

pub use connection::{
    Connection, ConnectionConfig, ConnectionStats, DisconnectReason, Event, State, Transmit,
};
pub use control::{
    BroadcastCode, BroadcastInfo, CmdType, CommandId, ControlFrame, Coordinate, Extrinsic,
    FrameRepr, Handshake, HeartbeatAck, ImuRate, Message, Push, Reply, Request, RetCode,
    ReturnMode, WorkState,
};
pub use data::emit::{emit_imu, emit_points};
pub use data::imu::ImuSample;
pub use data::points::{PointBuffer, Span, Tag};
pub use data::raw::{IndexedReturn, RawReturn};
pub use data::time::{ClockKind, SensorTime};
pub use data::{DataHeader, DataPacket, DataType, Layout, TimestampType};
pub use decoder::{DecodeStats, Decoded, ErrorCounts, IntervalSource, PointDecoder, PointPacket};
pub use device::{DeviceType, PointTiming};
pub use error::{EmitError, FrameError, LvxError, PackageFault, PacketError};
pub use status::{Level, StatusCode, TimeSyncStatus};
pub use timing::IntervalEstimator;
pub use utc::UtcHour;
