//! Errors of every layer: small `Copy` values with the kind and the byte offset, so the hot
//! path never allocates; ingest adds file, device and stream when it reports them.

use thiserror::Error;

use crate::mid::MessageId;

/// A stretch of the serial stream that did not yield a valid Xbus message. Offsets count
/// bytes from the start of the stream (the first byte ever fed to the `Deframer`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum FramingError {
    /// `len` bytes starting at `offset` were skipped looking for a 0xFA preamble (noise, a
    /// capture that starts mid-message, or the rest of a message that failed its checksum).
    #[error("{len} bytes skipped at stream byte {offset} before the next 0xFA preamble")]
    Skipped { offset: u64, len: u64 },
    /// The message whose preamble is at `offset` does not sum to 0 mod 256.
    #[error("checksum mismatch in {mid:?} ({len} payload bytes) at stream byte {offset}")]
    Checksum {
        offset: u64,
        mid: MessageId,
        len: usize,
    },
    /// The extended length field of the message at `offset` exceeds the protocol maximum.
    #[error("length {len} at stream byte {offset} exceeds the Xbus maximum of {max}")]
    Length { offset: u64, len: usize, max: usize },
    /// The stream ended inside the message that starts at `offset`.
    #[error("stream ends at byte {end} inside a message that starts at byte {offset}")]
    Truncated { offset: u64, end: u64 },
}

impl FramingError {
    /// Stream byte offset the error refers to.
    pub fn offset(&self) -> u64 {
        match *self {
            FramingError::Skipped { offset, .. }
            | FramingError::Checksum { offset, .. }
            | FramingError::Length { offset, .. }
            | FramingError::Truncated { offset, .. } => offset,
        }
    }
}

/// A single complete Xbus message that cannot be viewed (used by `Frame::new_checked`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum FrameError {
    /// Fewer bytes than the header or the length field promise.
    #[error("message is {actual} bytes, its header needs {expected}")]
    Size { expected: usize, actual: usize },
    /// Byte 0 is not the 0xFA preamble.
    #[error("byte 0 is {found:#04x}, not the 0xFA preamble")]
    Preamble { found: u8 },
    /// The bytes after the preamble do not sum to 0 mod 256.
    #[error("checksum byte at {offset} leaves a sum of {sum:#04x}, not 0")]
    Checksum { offset: usize, sum: u8 },
    /// Extended length above the protocol maximum.
    #[error("length {len} exceeds the Xbus maximum of {max}")]
    Length { len: usize, max: usize },
}

/// One MTData2 payload that cannot be decoded completely. Offsets are in the payload (add
/// the frame's header length and stream offset to place it in the stream). Packets decoded
/// before the error stay in the sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum DataError {
    /// A packet header (XDI u16 + size u8) does not fit in the bytes left.
    #[error("packet header at payload byte {offset} needs 3 bytes, {left} left")]
    Header { offset: usize, left: usize },
    /// A packet's size byte runs past the payload end.
    #[error("packet {xdi:#06x} at payload byte {offset} declares {size} bytes, {left} left")]
    Overrun {
        offset: usize,
        xdi: u16,
        size: usize,
        left: usize,
    },
    /// A known data type with a size its precision does not explain.
    #[error("packet {xdi:#06x} at payload byte {offset} is {size} bytes, expected {expected}")]
    Size {
        offset: usize,
        xdi: u16,
        size: usize,
        expected: usize,
    },
}

impl DataError {
    /// Payload byte offset of the packet at fault.
    pub fn offset(&self) -> usize {
        match *self {
            DataError::Header { offset, .. }
            | DataError::Overrun { offset, .. }
            | DataError::Size { offset, .. } => offset,
        }
    }
}

/// A command or reply payload that does not have the layout of its message id.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum MessageError {
    /// The payload length does not fit the message.
    #[error("{mid:?} payload is {actual} bytes, expected {expected}")]
    Size {
        mid: MessageId,
        expected: usize,
        actual: usize,
    },
    /// More output settings than the device accepts (32).
    #[error("{count} output settings, the device accepts at most {max}")]
    TooManySettings { count: usize, max: usize },
}

/// Output buffer too small for what is being written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum EmitError {
    #[error("output buffer has {available} bytes, the message needs {needed}")]
    Buffer { needed: usize, available: usize },
    #[error("payload of {len} bytes exceeds the Xbus maximum of {max}")]
    Length { len: usize, max: usize },
    #[error("packet {xdi:#06x} of {len} bytes exceeds the 255-byte packet limit")]
    PacketTooLong { xdi: u16, len: usize },
}
