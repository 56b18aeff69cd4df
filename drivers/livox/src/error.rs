//! Decode and emit errors: small `Copy` values naming the kind, the field and the byte offset,
//! so the hot path never allocates; ingest adds file, device and stream when it reports them.

use thiserror::Error;

/// A control frame (SOF 0xAA) that cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum FrameError {
    /// Fewer bytes than the 15-byte empty frame, or than the header's `length` says.
    #[error("control frame truncated: {needed} bytes needed, {available} available")]
    Truncated { needed: usize, available: usize },
    /// Byte 0 is not 0xAA.
    #[error("control frame start byte {found:#04x} at byte 0, expected 0xaa")]
    Sof { found: u8 },
    /// `length` (bytes 2..4) below the 15-byte minimum or not the datagram's length.
    #[error("control frame length field {declared} at byte 2, datagram has {actual} bytes")]
    Length { declared: usize, actual: usize },
    /// Header CRC-16 at byte 7 does not match bytes 0..7.
    #[error(
        "control frame header CRC-16 at byte 7: computed {computed:#06x}, frame has {found:#06x}"
    )]
    HeaderCrc { computed: u16, found: u16 },
    /// Frame CRC-32 at `offset` does not match the bytes before it.
    #[error(
        "control frame CRC-32 at byte {offset}: computed {computed:#010x}, frame has {found:#010x}"
    )]
    FrameCrc {
        offset: usize,
        computed: u32,
        found: u32,
    },
    /// The payload (from byte 11) is shorter than the message `cmd_set`/`cmd_id` needs.
    #[error(
        "control message {cmd_set}/{cmd_id:#04x}: payload at byte 11 is {actual} bytes, needs {needed}"
    )]
    Payload {
        cmd_set: u8,
        cmd_id: u8,
        needed: usize,
        actual: usize,
    },
    /// A field inside the payload holds a value the message cannot carry (e.g. a UTC month 13).
    #[error("control message {cmd_set}/{cmd_id:#04x}: invalid value at byte {offset}")]
    Value {
        cmd_set: u8,
        cmd_id: u8,
        offset: usize,
    },
}

impl FrameError {
    /// Byte offset in the frame the error refers to.
    pub fn offset(&self) -> usize {
        match *self {
            FrameError::Truncated { available, .. } => available,
            FrameError::Sof { .. } => 0,
            FrameError::Length { .. } => 2,
            FrameError::HeaderCrc { .. } => 7,
            FrameError::FrameCrc { offset, .. } => offset,
            FrameError::Payload { .. } => 11,
            FrameError::Value { offset, .. } => offset,
        }
    }
}

/// A point or IMU data packet that cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum PacketError {
    /// Shorter than the 18-byte header.
    #[error("data packet of {actual} bytes is shorter than the 18-byte header")]
    Truncated { actual: usize },
    /// Byte 0 is not protocol version 5, the only SDK 1 data layout.
    #[error("data packet version {found} at byte 0, expected 5")]
    Version { found: u8 },
    /// Byte 9 names no data type this crate knows, so the samples cannot be cut.
    #[error("unknown data type {found} at byte 9")]
    UnknownDataType { found: u8 },
    /// The samples do not fill the packet: a partial sample starts at `offset`.
    #[error(
        "data type {data_type}: partial sample at byte {offset} ({actual} bytes, {sample_size}-byte samples)"
    )]
    PartialSample {
        data_type: u8,
        offset: usize,
        actual: usize,
        sample_size: usize,
    },
    /// No complete sample at all (header only), or an IMU packet with more than one.
    #[error(
        "data type {data_type}: packet of {actual} bytes holds {samples} complete samples (needs at least 1, IMU exactly 1)"
    )]
    SampleCount {
        data_type: u8,
        samples: usize,
        actual: usize,
    },
    /// The UTC-format timestamp at byte 10 is not a calendar date and hour.
    #[error("UTC-format timestamp at byte 10 is not a valid date/hour: {raw:02x?}")]
    UtcTimestamp { raw: [u8; 8] },
    /// A point packet given to the IMU decoder or the other way round.
    #[error("data type {found} at byte 9 is not {expected}")]
    WrongKind { found: u8, expected: &'static str },
}

impl PacketError {
    /// Byte offset in the packet the error refers to.
    pub fn offset(&self) -> usize {
        match *self {
            PacketError::Truncated { actual } => actual,
            PacketError::Version { .. } => 0,
            PacketError::UnknownDataType { .. } | PacketError::WrongKind { .. } => 9,
            PacketError::PartialSample { offset, .. } => offset,
            PacketError::SampleCount { .. } => crate::data::HEADER_LEN,
            PacketError::UtcTimestamp { .. } => 10,
        }
    }
}

/// Arguments to an `emit` that cannot produce a valid packet or frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum EmitError {
    #[error("output buffer is {actual} bytes, {needed} needed")]
    BufferSize { needed: usize, actual: usize },
    #[error("payload of {len} bytes does not fit a control frame (max {max})")]
    PayloadTooLong { len: usize, max: usize },
    #[error("data type {data_type} cannot carry these samples: {reason}")]
    Samples { data_type: u8, reason: &'static str },
}

impl EmitError {
    /// What is wrong, as a fixed phrase (for errors that must stay `Copy`).
    pub fn reason(&self) -> &'static str {
        match self {
            EmitError::BufferSize { .. } => "output buffer too small",
            EmitError::PayloadTooLong { .. } => "payload too long",
            EmitError::Samples { reason, .. } => reason,
        }
    }
}

/// An LVX / LVX2 file that cannot be read. "Not enough bytes yet" is `Incomplete` so a
/// caller reading in chunks knows how much more to read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum LvxError {
    #[error("{needed} bytes needed at file offset {offset}, {available} available")]
    Incomplete {
        offset: u64,
        needed: usize,
        available: usize,
    },
    #[error("file signature at offset 0 is not \"livox_tech\" with magic 0xac0ea767")]
    Signature,
    #[error("LVX version {found:?} at offset 16 is not {expected:?}")]
    Version { found: [u8; 4], expected: [u8; 4] },
    /// Frame header at `offset`: wrong current_offset, or next_offset not after it.
    #[error(
        "frame header at offset {offset}: current_offset {current}, next_offset {next} (frame {index})"
    )]
    FrameOffsets {
        offset: u64,
        current: u64,
        next: u64,
        index: u64,
    },
    /// A package inside a frame at `offset` whose data type is unknown or does not fit.
    #[error("package at file offset {offset}: {kind}")]
    Package { offset: u64, kind: PackageFault },
}

/// Why a package inside an LVX frame cannot be cut out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum PackageFault {
    #[error("unknown data type {0}")]
    UnknownDataType(u8),
    #[error("runs past the end of its frame")]
    PastFrameEnd,
    #[error("point length {length} is not a multiple of the {point_size}-byte point")]
    PointLength { length: u32, point_size: usize },
    /// An LVX2 package that has no SDK 1 packet form (replay converts every package).
    #[error("cannot be an SDK 1 packet: {0}")]
    NoSdk1Form(&'static str),
}
