//! Errors of this crate: small `Copy` values naming the stream byte offset, the protocol and
//! the message, so the hot path never allocates; ingest adds file and port when it logs them.

use thiserror::Error;

/// The three protocols a u-blox serial port can interleave.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Protocol {
    Ubx,
    Nmea,
    Rtcm3,
}

/// What went wrong with the bytes at one place of the stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrameErrorKind {
    /// A complete frame whose checksum (UBX Fletcher, NMEA `*hh`, RTCM3 CRC-24Q) is wrong.
    BadChecksum,
    /// A header whose length field cannot be right (UBX above the protocol maximum, NMEA
    /// longer than the sentence limit without a terminator).
    BadLength,
    /// A run of bytes that belongs to no valid frame: noise, a frame cut by a reconnect, or
    /// the body of a frame rejected above.
    Garbage,
    /// The stream ended inside a frame (a log cut mid-message): not corruption, but the
    /// bytes from `offset` on are not decoded.
    Truncated,
}

/// One demultiplexing error: kind, protocol (none for garbage), where it starts in the stream
/// and how many bytes it covers (garbage run, or the claimed frame length).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
#[error("{kind:?} ({protocol:?}) at stream byte {offset}, {len} bytes")]
pub struct FrameError {
    pub kind: FrameErrorKind,
    pub protocol: Option<Protocol>,
    pub offset: u64,
    pub len: u32,
}

/// A checksum-valid UBX frame whose payload cannot be decoded as the message its class and
/// id name (the `ublox` crate rejects the length or a field).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum DecodeError {
    #[error(
        "{name} (0x{class:02X} 0x{id:02X}) at stream byte {offset}: payload is {got} bytes, expected {expected}"
    )]
    PayloadLength {
        name: &'static str,
        class: u8,
        id: u8,
        offset: u64,
        expected: usize,
        got: usize,
    },
    #[error("{name} (0x{class:02X} 0x{id:02X}) at stream byte {offset}: invalid field {field}")]
    Field {
        name: &'static str,
        class: u8,
        id: u8,
        offset: u64,
        field: &'static str,
    },
}

/// A receiver configuration that cannot be sent as asked.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum ConfigError {
    /// Measurement period outside what a ZED-F9P accepts (25 ms .. 65535 ms).
    #[error("measurement period {0} ms is outside 25..=65535 ms")]
    MeasPeriod(u32),
    /// More key/value pairs than one CFG-VALSET may carry (64).
    #[error("{0} configuration items, CFG-VALSET carries at most 64")]
    TooManyItems(usize),
}
