//! The hot path: copy one validated lidar packet's columns into a `LidarFrame`'s row-major
//! arrays, field by field through the `PacketFormat` table. Each field is one tight loop
//! specialised only by its byte width (1, 2 or 4), not by profile.

use crate::format::{Field, PacketFormat};
use crate::frame::LidarFrame;

/// Integer types a pixel field lands in.
trait FromRaw: Copy {
    fn from_raw(v: u32) -> Self;
}

impl FromRaw for u32 {
    #[inline(always)]
    fn from_raw(v: u32) -> u32 {
        v
    }
}

impl FromRaw for u16 {
    #[inline(always)]
    fn from_raw(v: u32) -> u16 {
        v as u16
    }
}

/// Little-endian read of N <= 4 bytes.
#[inline(always)]
fn read_le<const N: usize>(bytes: &[u8]) -> u32 {
    let mut le = [0u8; 4];
    le[..N].copy_from_slice(&bytes[..N]);
    u32::from_le_bytes(le)
}

/// One field of every pixel of the packet into `dst` (row-major, `w` columns).
/// `mids[c]` is the frame column of packet column c, already checked `< w`.
#[inline(always)]
fn scatter_n<T: FromRaw, const N: usize>(
    pkt: &[u8],
    fmt: &PacketFormat,
    f: Field,
    mids: &[usize],
    dst: &mut [T],
) {
    let (h, ps, w) = (fmt.pixels_per_column, fmt.pixel_size, fmt.columns_per_frame);
    let (shift, mask, up) = (u32::from(f.shift), f.mask as u32, u32::from(f.upshift));
    for (c, &mid) in mids.iter().enumerate() {
        let start = fmt.pixel_offset(c, 0);
        let Some(pixels) = pkt.get(start..start + h * ps) else {
            return;
        };
        let Some(column) = dst.get_mut(mid..) else {
            return;
        };
        for (px, out) in pixels.chunks_exact(ps).zip(column.iter_mut().step_by(w)) {
            let raw = read_le::<N>(&px[f.offset..]);
            *out = T::from_raw(((raw >> shift) & mask) << up);
        }
    }
}

fn scatter<T: FromRaw>(pkt: &[u8], fmt: &PacketFormat, f: Field, mids: &[usize], dst: &mut [T]) {
    // Fields of a pixel never straddle the pixel block; the table guarantees it, and
    // `chunks_exact` slicing would otherwise only skip (never panic) via the offset check.
    if f.offset + usize::from(f.width) > fmt.pixel_size {
        return;
    }
    match f.width {
        1 => scatter_n::<T, 1>(pkt, fmt, f, mids, dst),
        2 => scatter_n::<T, 2>(pkt, fmt, f, mids, dst),
        4 => scatter_n::<T, 4>(pkt, fmt, f, mids, dst),
        3 => scatter_n::<T, 3>(pkt, fmt, f, mids, dst),
        _ => {}
    }
}

/// Writes the pixel fields and per-column time/validity of `pkt` into `frame`.
/// `pkt` has been size-checked against `fmt` and `mids` validated against the frame width.
pub(crate) fn write_packet(pkt: &[u8], fmt: &PacketFormat, mids: &[usize], frame: &mut LidarFrame) {
    let cl = &fmt.column;
    for (c, &mid) in mids.iter().enumerate() {
        let base = fmt.column_offset(c);
        if let (Some(ts), Some(valid)) = (
            frame.column_timestamp.get_mut(mid),
            frame.column_valid.get_mut(mid),
        ) {
            *ts = cl.timestamp.read(pkt, base);
            *valid = cl.status.read(pkt, base) & 1 == 1;
        }
    }
    let p = &fmt.pixel;
    scatter(pkt, fmt, p.range, mids, &mut frame.range_mm);
    scatter(pkt, fmt, p.reflectivity, mids, &mut frame.reflectivity);
    scatter(pkt, fmt, p.near_ir, mids, &mut frame.near_ir);
    if let Some(f) = p.signal {
        scatter(pkt, fmt, f, mids, &mut frame.signal);
    }
    if let Some(f) = p.range2 {
        scatter(pkt, fmt, f, mids, &mut frame.range2_mm);
    }
    if let Some(f) = p.reflectivity2 {
        scatter(pkt, fmt, f, mids, &mut frame.reflectivity2);
    }
    if let Some(f) = p.signal2 {
        scatter(pkt, fmt, f, mids, &mut frame.signal2);
    }
}
