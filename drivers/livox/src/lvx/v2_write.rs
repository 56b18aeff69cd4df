//! LVX2 emit side: a whole file image built in memory from device blocks and packages, the
//! inverse of [`super::v2`]. For round trips and for tests and tools that need an LVX2
//! file (no real one exists here); frames are chained by absolute offset as the spec says.

use super::v2::{DEVICE_INFO_LEN, DeviceInfo, PACKAGE_HEADER_LEN, Package, PointType};
use super::{LvxExtrinsic, MAGIC, SIGNATURE};
use crate::error::EmitError;

const VERSION: [u8; 4] = [2, 0, 0, 0];

/// Builds an LVX2 file: `new` writes the headers, `begin_frame` opens a frame, packages go
/// into the open frame, `finish` closes it and returns the bytes.
#[derive(Clone, Debug)]
pub struct Lvx2Writer {
    buf: Vec<u8>,
    /// Start of the open frame's header.
    open: Option<usize>,
    next_index: u64,
}

fn put_extrinsic(buf: &mut Vec<u8>, e: &LvxExtrinsic) {
    buf.push(u8::from(e.enabled));
    for v in [e.roll_deg, e.pitch_deg, e.yaw_deg, e.x_m, e.y_m, e.z_m] {
        buf.extend_from_slice(&v.to_le_bytes());
    }
}

impl Lvx2Writer {
    /// Public and private headers and one 63-byte block per device; at most 255 devices
    /// (the count is one byte).
    pub fn new(frame_duration_ms: u32, devices: &[DeviceInfo]) -> Result<Lvx2Writer, EmitError> {
        let count = u8::try_from(devices.len()).map_err(|_| EmitError::Samples {
            data_type: 0,
            reason: "an LVX2 file holds at most 255 devices",
        })?;
        let mut buf = Vec::with_capacity(29 + devices.len() * DEVICE_INFO_LEN);
        buf.extend_from_slice(SIGNATURE);
        buf.extend_from_slice(&VERSION);
        buf.extend_from_slice(&MAGIC.to_le_bytes());
        buf.extend_from_slice(&frame_duration_ms.to_le_bytes());
        buf.push(count);
        for d in devices {
            buf.extend_from_slice(&d.lidar_sn);
            buf.extend_from_slice(&d.hub_sn);
            buf.extend_from_slice(&d.lidar_id.to_le_bytes());
            buf.push(d.lidar_type);
            buf.push(d.device_type);
            put_extrinsic(&mut buf, &d.extrinsic);
        }
        Ok(Lvx2Writer {
            buf,
            open: None,
            next_index: 0,
        })
    }

    /// Closes the open frame (if any) and opens the next one.
    pub fn begin_frame(&mut self) {
        self.close_frame();
        let start = self.buf.len();
        self.buf.extend_from_slice(&(start as u64).to_le_bytes());
        // next_offset, written when the frame closes.
        self.buf.extend_from_slice(&[0u8; 8]);
        self.buf.extend_from_slice(&self.next_index.to_le_bytes());
        self.next_index += 1;
        self.open = Some(start);
    }

    fn close_frame(&mut self) {
        if let Some(start) = self.open.take() {
            let next = (self.buf.len() as u64).to_le_bytes();
            if let Some(field) = self.buf.get_mut(start + 8..start + 16) {
                field.copy_from_slice(&next);
            }
        }
    }

    /// Appends `p` (its `offset` is ignored) to the open frame, opening one if none is.
    pub fn push_package(&mut self, p: &Package<'_>) -> Result<(), EmitError> {
        let data_type = match p.point_type {
            PointType::CartesianHigh => 1,
            PointType::CartesianLow => 2,
            PointType::Unknown(v) => v,
        };
        let fault = |reason| EmitError::Samples { data_type, reason };
        let size = p
            .point_type
            .point_size()
            .ok_or(fault("unknown LVX2 point type"))?;
        if !p.points.len().is_multiple_of(size) {
            return Err(fault("points are not whole points of their type"));
        }
        let length = u32::try_from(p.points.len()).map_err(|_| fault("package over 4 GiB"))?;
        if self.open.is_none() {
            self.begin_frame();
        }
        let b = &mut self.buf;
        b.reserve(PACKAGE_HEADER_LEN + p.points.len());
        b.push(p.version);
        b.extend_from_slice(&p.lidar_id.to_le_bytes());
        b.push(p.lidar_type);
        b.push(p.timestamp_type);
        b.extend_from_slice(&p.timestamp_ns.to_le_bytes());
        b.extend_from_slice(&p.udp_counter.to_le_bytes());
        b.push(data_type);
        b.extend_from_slice(&length.to_le_bytes());
        b.push(p.frame_counter);
        b.extend_from_slice(&[0u8; 4]);
        b.extend_from_slice(p.points);
        Ok(())
    }

    /// Closes the open frame; the file image.
    pub fn finish(mut self) -> Vec<u8> {
        self.close_frame();
        self.buf
    }
}
