//! Emit side of data packets, for the device emulator and round-trip tests: header plus raw
//! returns (or one IMU sample) written into a caller's buffer.

use super::imu::ImuSample;
use super::raw::RawReturn;
use super::{DataHeader, DataType, HEADER_LEN, Layout};
use crate::error::EmitError;

fn fault(data_type: DataType, reason: &'static str) -> EmitError {
    EmitError::Samples {
        data_type: data_type.into(),
        reason,
    }
}

fn out_slice(buf: &mut [u8], needed: usize) -> Result<&mut [u8], EmitError> {
    let actual = buf.len();
    buf.get_mut(..needed)
        .ok_or(EmitError::BufferSize { needed, actual })
}

/// Writes a point packet: `header` (its data type selects the layout) then `returns`, grouped
/// by sample (`echoes` consecutive returns each). Returns the packet length.
pub fn emit_points(
    header: &DataHeader,
    returns: &[RawReturn],
    buf: &mut [u8],
) -> Result<usize, EmitError> {
    let dt = header.data_type;
    let Some(layout) = dt.layout() else {
        return Err(fault(dt, "unknown data type"));
    };
    if dt.is_imu() {
        return Err(fault(dt, "IMU packets are written by emit_imu"));
    }
    if returns.is_empty() || !returns.len().is_multiple_of(layout.echoes) {
        return Err(fault(
            dt,
            "return count is not a positive multiple of the echoes",
        ));
    }
    let samples = returns.len() / layout.echoes;
    let len = HEADER_LEN + samples * layout.sample_size;
    let out = out_slice(buf, len)?;
    for (s, group) in out[HEADER_LEN..]
        .chunks_exact_mut(layout.sample_size)
        .zip(returns.chunks_exact(layout.echoes))
    {
        write_sample(s, group, &layout, dt)?;
    }
    header.emit(out)?;
    Ok(len)
}

fn write_sample(
    s: &mut [u8],
    group: &[RawReturn],
    layout: &Layout,
    dt: DataType,
) -> Result<(), EmitError> {
    for (e, r) in group.iter().enumerate() {
        if !layout.has_tag && r.tag() != 0 {
            return Err(fault(dt, "a tag on a data type without tags"));
        }
        match (*r, layout.spherical) {
            (
                RawReturn::Cartesian {
                    x_mm,
                    y_mm,
                    z_mm,
                    reflectivity,
                    tag,
                },
                false,
            ) => {
                let o = e * 14;
                s[o..o + 4].copy_from_slice(&x_mm.to_le_bytes());
                s[o + 4..o + 8].copy_from_slice(&y_mm.to_le_bytes());
                s[o + 8..o + 12].copy_from_slice(&z_mm.to_le_bytes());
                s[o + 12] = reflectivity;
                if layout.has_tag {
                    s[o + 13] = tag;
                }
            }
            (
                RawReturn::Spherical {
                    depth_mm,
                    theta_cdeg,
                    phi_cdeg,
                    reflectivity,
                    tag,
                },
                true,
            ) => {
                if layout.echoes == 1 {
                    s[0..4].copy_from_slice(&depth_mm.to_le_bytes());
                    s[4..6].copy_from_slice(&theta_cdeg.to_le_bytes());
                    s[6..8].copy_from_slice(&phi_cdeg.to_le_bytes());
                    s[8] = reflectivity;
                    if layout.has_tag {
                        s[9] = tag;
                    }
                } else {
                    if e == 0 {
                        s[0..2].copy_from_slice(&theta_cdeg.to_le_bytes());
                        s[2..4].copy_from_slice(&phi_cdeg.to_le_bytes());
                    } else if s[0..2] != theta_cdeg.to_le_bytes()
                        || s[2..4] != phi_cdeg.to_le_bytes()
                    {
                        return Err(fault(dt, "returns of one sample must share theta/phi"));
                    }
                    let o = 4 + 6 * e;
                    s[o..o + 4].copy_from_slice(&depth_mm.to_le_bytes());
                    s[o + 4] = reflectivity;
                    s[o + 5] = tag;
                }
            }
            _ => return Err(fault(dt, "cartesian and spherical returns mixed up")),
        }
    }
    Ok(())
}

/// Writes an IMU packet (`header.data_type` must be `Imu`); returns its length (42).
pub fn emit_imu(
    header: &DataHeader,
    sample: &ImuSample,
    buf: &mut [u8],
) -> Result<usize, EmitError> {
    if header.data_type != DataType::Imu {
        return Err(fault(header.data_type, "emit_imu needs data type 6"));
    }
    let len = HEADER_LEN + ImuSample::LEN;
    let out = out_slice(buf, len)?;
    sample.write(&mut out[HEADER_LEN..]);
    header.emit(out)?;
    Ok(len)
}
