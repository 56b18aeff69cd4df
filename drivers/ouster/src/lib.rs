//! twinfuse-ouster: sans-IO decoder for Ouster OS-series lidar and IMU packets. No sockets,
//! files, clocks or async runtime: bytes in, typed values out; the daemon's ingest layer owns
//! the I/O and passes each datagram in. Time only enters as the timestamps inside packets.
//! Errors are small `Copy` values with byte offsets ([`PacketError`]); metadata errors name
//! the JSON key ([`MetadataError`]).
//!
//! # Layers
//!
//! 1. [`metadata`]: sensor metadata JSON (flat FW <= 2.3, nested FW >= 2.4, reduced) ->
//!    [`SensorInfo`]; [`SensorInfo::to_json`] writes the nested form back;
//!    [`SensorInfo::os1`] builds one in code (simulator).
//! 2. [`format`](mod@format): [`PacketFormat::new`] turns the metadata into ONE table of field offsets,
//!    widths, masks and shifts (header, column, pixel, footer) for every profile.
//! 3. [`packet`]: [`LidarPacket`], a zero-copy, length-checked view with one accessor per
//!    field and the CRC-64/XZ check; [`identify`] reads the serial to demultiplex sensors that
//!    share a port. `emit` is the inverse: [`PacketFormat::emit_lidar`] from
//!    [`HeaderRepr`]/[`ColumnRepr`]/[`PixelRepr`].
//! 4. [`imu`]: [`ImuPacket`] (LEGACY and ACCEL32_GYRO32_NMEA) -> [`ImuSample`] in m/s^2, rad/s.
//! 5. [`assembler`]: [`FrameAssembler`] validates each packet (size, type, CRC, serial,
//!    measurement ids) and copies it into [`LidarFrame`]s ([`frame`]) (staggered,
//!    structure of arrays, row-major), counting every loss in [`AssemblerStats`]. The copy
//!    (private `decode`) is one kernel driven by the `PacketFormat` table; for the known
//!    layouts the table's values are fed to it as compile-time constants, and on x86-64 an
//!    SSE2 form of it (`decode/sse2.rs`; AVX2, `decode/avx2.rs`, where the CPU has it)
//!    does the work. Pixel channels are cache-line aligned [`ChannelBuf`]s read as slices.
//! 6. [`xyz`] and [`destagger`](mod@destagger): [`XyzLut`] turns a range image into sensor-frame
//!    points; [`destagger()`]/[`stagger`] move between staggered and azimuth-aligned images.
//!
//! # Call order
//!
//! ```text
//! let info = SensorInfo::from_json(&metadata_text)?;
//! let mut asm = FrameAssembler::new(&info)?;          // once per sensor
//! let lut = XyzLut::new(&info);                       // once per sensor
//! for datagram in lidar_port {                        // ingest's loop
//!     if let Err(e) = asm.push(&datagram) { /* counted in asm.stats(); log e */ }
//!     while let Some(frame) = asm.pop_frame() {
//!         lut.compute(&frame.range_mm, &mut x, &mut y, &mut z);   // reused buffers
//!         destagger(&info.format.pixel_shift_by_row, frame.width, &frame.range_mm, &mut img);
//!         asm.recycle(frame);                         // give the buffers back
//!     }
//! }
//! let last = asm.flush();                             // end of stream
//! ```

pub mod assembler;
mod decode;
pub mod destagger;
mod emit;
pub mod error;
pub mod format;
pub mod frame;
pub mod imu;
pub mod metadata;
pub mod packet;
pub mod xyz;

pub use assembler::{AssemblerStats, FrameAssembler};
pub use destagger::{destagger, stagger};
pub use error::{EmitError, FormatError, PacketError};
pub use format::{ColumnLayout, Field, Footer, HeaderLayout, PacketFormat, PixelLayout};
pub use frame::{ChannelBuf, LidarFrame};
pub use imu::{ImuFormat, ImuPacket, ImuSample};
pub use metadata::{
    DataFormat, HeaderType, ImuProfile, LidarMode, LidarProfile, MetadataError, SensorInfo,
    SensorInfoBuilder, TimestampMode,
};
pub use packet::{
    Column, ColumnRepr, CrcStatus, HeaderRepr, LidarPacket, PacketIdentity, PixelRepr, identify,
};
pub use xyz::XyzLut;
