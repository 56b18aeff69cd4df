//! Samples exactly as sent (integer mm or depth + 0.01-degree angles), for round trips, the
//! device emulator and checks against reference decodes. The hot path uses `points` instead.

use super::{DataPacket, Layout};
use crate::error::PacketError;

/// One return of one sample, in the packet's own units.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RawReturn {
    Cartesian {
        x_mm: i32,
        y_mm: i32,
        z_mm: i32,
        reflectivity: u8,
        /// 0 for data type 0, which has no tag.
        tag: u8,
    },
    Spherical {
        depth_mm: u32,
        /// Zenith angle, 0.01 degree, 0..=18000.
        theta_cdeg: u16,
        /// Azimuth, 0.01 degree, 0..=36000.
        phi_cdeg: u16,
        reflectivity: u8,
        /// 0 for data type 1, which has no tag.
        tag: u8,
    },
}

impl RawReturn {
    pub fn reflectivity(&self) -> u8 {
        match *self {
            RawReturn::Cartesian { reflectivity, .. }
            | RawReturn::Spherical { reflectivity, .. } => reflectivity,
        }
    }
    pub fn tag(&self) -> u8 {
        match *self {
            RawReturn::Cartesian { tag, .. } | RawReturn::Spherical { tag, .. } => tag,
        }
    }
}

fn le<const N: usize>(b: &[u8], i: usize) -> [u8; N] {
    let mut out = [0u8; N];
    out.copy_from_slice(&b[i..i + N]);
    out
}

/// Return `echo` of the sample starting at `s` (a slice of one whole sample).
pub(crate) fn read_return(s: &[u8], layout: &Layout, echo: usize) -> RawReturn {
    if !layout.spherical {
        let o = echo * 14;
        return RawReturn::Cartesian {
            x_mm: i32::from_le_bytes(le(s, o)),
            y_mm: i32::from_le_bytes(le(s, o + 4)),
            z_mm: i32::from_le_bytes(le(s, o + 8)),
            reflectivity: s[o + 12],
            tag: if layout.has_tag { s[o + 13] } else { 0 },
        };
    }
    if layout.echoes == 1 {
        return RawReturn::Spherical {
            depth_mm: u32::from_le_bytes(le(s, 0)),
            theta_cdeg: u16::from_le_bytes(le(s, 4)),
            phi_cdeg: u16::from_le_bytes(le(s, 6)),
            reflectivity: s[8],
            tag: if layout.has_tag { s[9] } else { 0 },
        };
    }
    let o = 4 + 6 * echo;
    RawReturn::Spherical {
        depth_mm: u32::from_le_bytes(le(s, o)),
        theta_cdeg: u16::from_le_bytes(le(s, 0)),
        phi_cdeg: u16::from_le_bytes(le(s, 2)),
        reflectivity: s[o + 4],
        tag: s[o + 5],
    }
}

/// One return with its place in the packet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IndexedReturn {
    pub sample: usize,
    pub echo: usize,
    pub ret: RawReturn,
}

impl<T: AsRef<[u8]>> DataPacket<T> {
    /// Every return of a point packet, in wire order; errors as `check_samples`, and
    /// `WrongKind` for an IMU packet.
    pub fn raw_returns(&self) -> Result<impl Iterator<Item = IndexedReturn> + '_, PacketError> {
        let (layout, _) = self.check_samples()?;
        if self.data_type().is_imu() {
            return Err(PacketError::WrongKind {
                found: self.data_type().into(),
                expected: "a point data type",
            });
        }
        Ok(self
            .payload()
            .chunks_exact(layout.sample_size)
            .enumerate()
            .flat_map(move |(sample, s)| {
                (0..layout.echoes).map(move |echo| IndexedReturn {
                    sample,
                    echo,
                    ret: read_return(s, &layout, echo),
                })
            }))
    }
}
