//! twinfuse-ouster: sans-IO decoder for Ouster OS-series lidar and IMU packets.
//!
//! Layers (so far): `metadata` (JSON -> `SensorInfo`, and back), `format` (one table of field
//! offsets, `PacketFormat`), `packet` (zero-copy `LidarPacket` view, CRC), `emit` (the
//! inverse, for the simulator), `imu` (IMU packets in SI units).
pub mod emit;
pub mod error;
pub mod format;
pub mod imu;
pub mod metadata;
pub mod packet;

pub use error::{EmitError, FormatError, LengthError, PacketError};
pub use format::{ColumnLayout, Field, Footer, HeaderLayout, PacketFormat, PixelLayout};
pub use imu::{ImuFormat, ImuPacket, ImuSample};
pub use metadata::{
    DataFormat, HeaderType, ImuProfile, LidarMode, LidarProfile, MetadataError, SensorInfo,
    SensorInfoBuilder, TimestampMode,
};
pub use packet::{
    Column, ColumnRepr, CrcStatus, HeaderRepr, LidarPacket, PacketIdentity, PixelRepr, identify,
};
