//! Decode and emit errors: small `Copy` values with the kind and the byte offset, so the hot
//! path never allocates; ingest adds file, sensor and stream when it reports them.

use thiserror::Error;

/// A lidar or IMU packet that cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum PacketError {
    /// Length differs from the one the metadata implies (checked before anything is read).
    #[error("packet is {actual} bytes, expected {expected}")]
    Size { expected: usize, actual: usize },
    /// Header `packet_type` at byte 0 is not the expected one (1 = lidar, 2 = IMU).
    #[error("packet type {found} at byte 0, expected {expected}")]
    PacketType { expected: u16, found: u16 },
    /// The CRC-64/XZ footer at `offset` does not match the packet bytes.
    #[error(
        "CRC-64 mismatch at byte {offset}: computed {computed:#018x}, packet has {found:#018x}"
    )]
    Crc {
        offset: usize,
        computed: u64,
        found: u64,
    },
    /// The header serial at `offset` is not the serial of the sensor this stream belongs to.
    #[error("serial {found} at byte {offset}, expected {expected}")]
    SerialMismatch {
        offset: usize,
        expected: u64,
        found: u64,
    },
    /// A column's measurement_id at `offset` is not below columns_per_frame.
    #[error("measurement_id {found} at byte {offset} is not below columns_per_frame {columns}")]
    MeasurementId {
        offset: usize,
        found: u16,
        columns: u32,
    },
}

impl PacketError {
    /// Byte offset in the packet the error refers to (0 for whole-packet errors).
    pub fn offset(&self) -> usize {
        match *self {
            PacketError::Size { .. } | PacketError::PacketType { .. } => 0,
            PacketError::Crc { offset, .. }
            | PacketError::SerialMismatch { offset, .. }
            | PacketError::MeasurementId { offset, .. } => offset,
        }
    }
}

/// Metadata that describes no packet layout this crate can decode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum FormatError {
    /// The packet would exceed the 65507-byte UDP payload limit (e.g. OS1-MAX dual).
    #[error("lidar packet of {size} bytes does not fit in one UDP datagram")]
    PacketTooLarge { size: usize },
    /// Geometry the layout cannot describe (zero rows, columns, or columns per packet).
    #[error("unusable geometry: {rows} rows, {columns} columns, {per_packet} columns per packet")]
    Geometry {
        rows: usize,
        columns: usize,
        per_packet: usize,
    },
}

/// Arguments to `PacketFormat::emit_lidar` / `emit_imu` that do not match the format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum EmitError {
    #[error("output buffer is {actual} bytes, the packet needs {expected}")]
    BufferSize { expected: usize, actual: usize },
    #[error("{actual} columns given, a packet has {expected}")]
    ColumnCount { expected: usize, actual: usize },
    #[error("{actual} pixels given, a packet has {expected}")]
    PixelCount { expected: usize, actual: usize },
    #[error("column {column}: measurement_id {measurement_id} is not below {columns}")]
    MeasurementId {
        column: usize,
        measurement_id: u16,
        columns: u32,
    },
}
