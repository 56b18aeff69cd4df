//! The hot path: copy one validated lidar packet's columns into a `LidarFrame`'s row-major
//! arrays through the `PacketFormat` table. One generic kernel reads every profile: each
//! field is a 4-byte load at its table offset, masked and scaled; only the presence of a
//! second return is a compile-time switch.

use crate::format::{Field, PacketFormat, PixelLayout, pixel_layout};
use crate::frame::LidarFrame;
use crate::metadata::LidarProfile;

/// Reusable per-packet staging tiles (row-major H x columns_per_packet per field).
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    u32s: Vec<u32>,
    u16s: Vec<u16>,
}

/// Writes the pixel fields and per-column time/validity of `pkt` into `frame`.
/// `pkt` has been size-checked against `fmt` and `mids` validated against the frame width.
pub(crate) fn write_packet(
    pkt: &[u8],
    fmt: &PacketFormat,
    mids: &[usize],
    frame: &mut LidarFrame,
    scratch: &mut Scratch,
) {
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
    if !fused(pkt, fmt, mids, frame, scratch) {
        per_pixel(pkt, fmt, mids, frame);
    }
}

/// Reference path for packets the fast path declines (columns not consecutive in the
/// frame): every field of every pixel through `Field::read`, bounds-checked.
fn per_pixel(pkt: &[u8], fmt: &PacketFormat, mids: &[usize], frame: &mut LidarFrame) {
    let (h, w) = (fmt.pixels_per_column, fmt.columns_per_frame);
    let p = &fmt.pixel;
    fn put<T: TryFrom<u64> + Copy>(
        dst: &mut [T],
        i: usize,
        f: Option<Field>,
        pkt: &[u8],
        b: usize,
    ) {
        if let (Some(f), Some(o)) = (f, dst.get_mut(i))
            && let Ok(v) = T::try_from(f.read(pkt, b))
        {
            *o = v;
        }
    }
    for (c, &mid) in mids.iter().enumerate() {
        for row in 0..h {
            let b = fmt.pixel_offset(c, row);
            let i = row * w + mid;
            put(&mut frame.range_mm, i, Some(p.range), pkt, b);
            put(&mut frame.reflectivity, i, Some(p.reflectivity), pkt, b);
            put(&mut frame.near_ir, i, Some(p.near_ir), pkt, b);
            put(&mut frame.signal, i, p.signal, pkt, b);
            put(&mut frame.range2_mm, i, p.range2, pkt, b);
            put(&mut frame.reflectivity2, i, p.reflectivity2, pkt, b);
            put(&mut frame.signal2, i, p.signal2, pkt, b);
        }
    }
}

/// A field as a 32-bit load: `(u32 at offset & mask) * 2^upshift`. Every field is at most
/// 4 bytes, byte-aligned, and a packet always has at least 3 bytes after its last pixel (a
/// footer or the LEGACY column status), so one unaligned u32 load serves all widths.
#[derive(Clone, Copy)]
struct Load {
    offset: usize,
    mask: u32,
    /// 1 << upshift: a multiply needs no shift-count register.
    scale: u32,
}

impl Load {
    fn new(f: Field) -> Load {
        let width_mask = if f.width >= 4 {
            u32::MAX
        } else {
            (1u32 << (8 * u32::from(f.width))) - 1
        };
        Load {
            offset: f.offset,
            mask: (f.mask as u32) & width_mask,
            // Opaque to the optimiser, so the kernel multiplies (one instruction with a
            // memory operand) instead of turning it back into a variable shift, which on
            // x86 needs the count moved into CL before every use.
            scale: std::hint::black_box(1 << f.upshift.min(31)),
        }
    }

    /// A field the profile lacks: reads as 0.
    fn none() -> Load {
        Load {
            offset: 0,
            mask: 0,
            scale: 0,
        }
    }

    /// The field of the pixel starting at `buf[at]`.
    ///
    /// # Safety
    /// `at + self.offset + 4 <= buf.len()`.
    #[inline(always)]
    unsafe fn get_at(&self, buf: &[u8], at: usize) -> u32 {
        // SAFETY: in bounds by the caller's contract; `read_unaligned` has no alignment need.
        let raw = unsafe {
            buf.as_ptr()
                .add(at + self.offset)
                .cast::<[u8; 4]>()
                .read_unaligned()
        };
        (u32::from_le_bytes(raw) & self.mask).wrapping_mul(self.scale)
    }
}

struct Loads {
    range: Load,
    refl: Load,
    nir: Load,
    signal: Load,
    range2: Load,
    refl2: Load,
    sig2: Load,
}

struct Tiles<'a> {
    range: &'a mut [u32],
    refl: &'a mut [u16],
    nir: &'a mut [u16],
    signal: &'a mut [u16],
    range2: &'a mut [u32],
    refl2: &'a mut [u16],
    sig2: &'a mut [u16],
}

/// All pixel fields in one pass over the packet in memory order (column by column, pixel by
/// pixel, which the hardware prefetcher streams), into per-field row-major tiles of H x n
/// that stay in L1; then each tile row goes to its image row as one contiguous run. Writing
/// the image column by column instead strides a whole image row per pixel (cache-set
/// aliasing and a TLB miss each). Returns false, writing nothing, when the packet's columns
/// are not consecutive in the frame or the table has a field the one-load form cannot read.
fn fused(
    pkt: &[u8],
    fmt: &PacketFormat,
    mids: &[usize],
    frame: &mut LidarFrame,
    t: &mut Scratch,
) -> bool {
    fused_with(pkt, fmt, mids, frame, t, true)
}

/// `fused`, optionally without the compile-time specialisations (tests compare the two).
fn fused_with(
    pkt: &[u8],
    fmt: &PacketFormat,
    mids: &[usize],
    frame: &mut LidarFrame,
    t: &mut Scratch,
    specialise: bool,
) -> bool {
    let (h, ps, w) = (fmt.pixels_per_column, fmt.pixel_size, fmt.columns_per_frame);
    let n = mids.len();
    let m0 = mids.first().copied().unwrap_or(0);
    if n == 0 || h == 0 || m0 + n > w || !mids.windows(2).all(|p| p[1] == p[0] + 1) {
        return false;
    }
    let p = &fmt.pixel;
    let fields = [
        Some(p.range),
        Some(p.reflectivity),
        Some(p.near_ir),
        p.signal,
        p.range2,
        p.reflectivity2,
        p.signal2,
    ];
    if fields
        .iter()
        .flatten()
        .any(|f| f.shift != 0 || f.width > 4 || f.offset >= ps)
    {
        return false;
    }
    let npx = w * h;
    let dual = p.range2.is_some();
    let has_signal2 = p.signal2.is_some();
    let sizes_ok = frame.range_mm.len() == npx
        && frame.reflectivity.len() == npx
        && frame.near_ir.len() == npx
        && frame.signal.len() == npx
        && (!dual || (frame.range2_mm.len() == npx && frame.reflectivity2.len() == npx))
        && (!has_signal2 || frame.signal2.len() == npx);
    if !sizes_ok || fmt.pixel_offset(n - 1, h - 1) + ps + 3 > pkt.len() {
        return false;
    }
    let loads = Loads {
        range: Load::new(p.range),
        refl: Load::new(p.reflectivity),
        nir: Load::new(p.near_ir),
        signal: p.signal.map_or(Load::none(), Load::new),
        range2: p.range2.map_or(Load::none(), Load::new),
        refl2: p.reflectivity2.map_or(Load::none(), Load::new),
        sig2: p.signal2.map_or(Load::none(), Load::new),
    };
    let tile = n * h;
    t.u32s.resize(2 * tile, 0);
    t.u16s.resize(5 * tile, 0);
    let (range, range2) = t.u32s.split_at_mut(tile);
    let (refl, rest) = t.u16s.split_at_mut(tile);
    let (nir, rest) = rest.split_at_mut(tile);
    let (signal, rest) = rest.split_at_mut(tile);
    let (refl2, sig2) = rest.split_at_mut(tile);
    let mut tiles = Tiles {
        range,
        refl,
        nir,
        signal,
        range2,
        refl2,
        sig2,
    };
    // Constant pixel size and packet width let the compiler fold the strides; other shapes
    // take the same kernel with runtime strides.
    // The table's values for the known profiles become compile-time constants of the same
    // kernel (so masks, widths and offsets fold into the instructions); any other table takes
    // the kernel with runtime values.
    macro_rules! constant {
        ($d:ident, $dual:literal, $ps:literal) => {
            fill_const::<
                $dual,
                $ps,
                { $d[0] },
                { $d[1] },
                { $d[2] },
                { $d[3] },
                { $d[4] },
                { $d[5] },
                { $d[6] },
            >(pkt, fmt, &mut tiles)
        };
    }
    let layout = if specialise { packed(p) } else { [u32::MAX; 7] };
    let filled = match (ps, n, layout) {
        (12, 16, LEGACY) => constant!(LEGACY, false, 12),
        (12, 16, RNG19) => constant!(RNG19, false, 12),
        (16, 16, RNG19_DUAL) => constant!(RNG19_DUAL, true, 16),
        (4, 16, RNG15) => constant!(RNG15, false, 4),
        (8, 16, RNG15_DUAL) => constant!(RNG15_DUAL, true, 8),
        _ if dual => fill_tiles::<true, 0, 0>(pkt, fmt, &loads, &mut tiles),
        _ => fill_tiles::<false, 0, 0>(pkt, fmt, &loads, &mut tiles),
    };
    if !filled {
        return false;
    }
    rows_out(tiles.range, n, w, m0, &mut frame.range_mm);
    rows_out(tiles.refl, n, w, m0, &mut frame.reflectivity);
    rows_out(tiles.nir, n, w, m0, &mut frame.near_ir);
    rows_out(tiles.signal, n, w, m0, &mut frame.signal);
    if dual {
        rows_out(tiles.range2, n, w, m0, &mut frame.range2_mm);
        rows_out(tiles.refl2, n, w, m0, &mut frame.reflectivity2);
        if has_signal2 {
            rows_out(tiles.sig2, n, w, m0, &mut frame.signal2);
        }
    }
    true
}

/// Stage 1 of `fused`: the packet in memory order into the row-major tiles (index
/// row * n + col). `DUAL` selects whether second-return fields exist; `PS` and `N` are the
/// pixel size and columns per packet when known at compile time (0 = read from `fmt`).
#[inline(always)]
fn fill_tiles<const DUAL: bool, const PS: usize, const N: usize>(
    pkt: &[u8],
    fmt: &PacketFormat,
    l: &Loads,
    t: &mut Tiles<'_>,
) -> bool {
    let h = fmt.pixels_per_column;
    let ps = if PS == 0 { fmt.pixel_size } else { PS };
    let n = if N == 0 { fmt.columns_per_packet } else { N };
    let tile = n * h;
    if ps != fmt.pixel_size
        || n != fmt.columns_per_packet
        || t.range.len() < tile
        || t.refl.len() < tile
        || t.nir.len() < tile
        || t.signal.len() < tile
        || (DUAL && (t.range2.len() < tile || t.refl2.len() < tile || t.sig2.len() < tile))
        || fmt.pixel_offset(n.saturating_sub(1), h.saturating_sub(1)) + ps + 3 > pkt.len()
        || [l.range, l.refl, l.nir, l.signal, l.range2, l.refl2, l.sig2]
            .iter()
            .any(|f| f.offset >= ps)
    {
        return false;
    }
    for c in 0..n {
        let start = fmt.pixel_offset(c, 0);
        // h pixels plus the 3 bytes a 4-byte load of the last field may reach past them.
        let Some(col) = pkt.get(start..start + h * ps + 3) else {
            return false;
        };
        for row in 0..h {
            let at = row * ps;
            let i = row * n + c;
            // SAFETY: `col` holds h * ps + 3 bytes and every field offset is < ps (checked
            // above), so each 4-byte load at `at + offset` lies inside `col`; `i` <
            // n * h <= every tile's length (checked above). Unchecked because the bounds
            // checks of safe indexing (8 per pixel) were half of this loop's cost.
            unsafe {
                *t.range.get_unchecked_mut(i) = l.range.get_at(col, at);
                *t.refl.get_unchecked_mut(i) = l.refl.get_at(col, at) as u16;
                *t.nir.get_unchecked_mut(i) = l.nir.get_at(col, at) as u16;
                *t.signal.get_unchecked_mut(i) = l.signal.get_at(col, at) as u16;
                if DUAL {
                    *t.range2.get_unchecked_mut(i) = l.range2.get_at(col, at);
                    *t.refl2.get_unchecked_mut(i) = l.refl2.get_at(col, at) as u16;
                    *t.sig2.get_unchecked_mut(i) = l.sig2.get_at(col, at) as u16;
                }
            }
        }
    }
    true
}

/// Stage 2 of `fused`: tile rows into image rows.
fn rows_out<T: Copy>(tile: &[T], n: usize, w: usize, m0: usize, dst: &mut [T]) {
    const RUN: usize = 16;
    for (src, out) in tile.chunks_exact(n).zip(dst.chunks_exact_mut(w)) {
        let out = &mut out[m0..m0 + n];
        // 16 columns per packet in every firmware: a fixed-size copy is a few vector moves
        // instead of a memmove call per row.
        match (
            <&mut [T; RUN]>::try_from(&mut *out),
            <&[T; RUN]>::try_from(src),
        ) {
            (Ok(o), Ok(s)) => *o = *s,
            _ => out.copy_from_slice(src),
        }
    }
}

/// A field's layout packed into one integer so it can be a const generic parameter:
/// bits 0-7 offset, 8-11 width in bytes, 12-15 upshift, 16-21 mask bits; 0 = absent.
/// Fields whose mask is not `2^bits - 1` or that are shifted do not pack (`u32::MAX`).
const fn pack(f: Option<Field>) -> u32 {
    let Some(f) = f else { return 0 };
    let bits = 64 - f.mask.leading_zeros();
    let contiguous = bits < 64 && f.mask == (1u64 << bits) - 1;
    if !contiguous
        || f.shift != 0
        || f.offset > 255
        || f.width == 0
        || f.width > 4
        || f.upshift > 15
    {
        return u32::MAX;
    }
    f.offset as u32 | (f.width as u32) << 8 | (f.upshift as u32) << 12 | bits << 16
}

const fn packed(p: &PixelLayout) -> [u32; 7] {
    [
        pack(Some(p.range)),
        pack(Some(p.reflectivity)),
        pack(Some(p.near_ir)),
        pack(p.signal),
        pack(p.range2),
        pack(p.reflectivity2),
        pack(p.signal2),
    ]
}

const LEGACY: [u32; 7] = packed(&pixel_layout(LidarProfile::Legacy));
const RNG19: [u32; 7] = packed(&pixel_layout(LidarProfile::Rng19Rfl8Sig16Nir16));
const RNG19_DUAL: [u32; 7] = packed(&pixel_layout(LidarProfile::Rng19Rfl8Sig16Nir16Dual));
const RNG15: [u32; 7] = packed(&pixel_layout(LidarProfile::Rng15Rfl8Nir8));
/// Also the FUSA profile's layout (identical pixels, different header).
const RNG15_DUAL: [u32; 7] = packed(&pixel_layout(LidarProfile::Rng15Rfl8Nir8Dual));

/// Field `D` (packed) of the pixel at `col[at..]`, read with its exact width.
///
/// # Safety
/// `at + offset + width <= col.len()`.
#[inline(always)]
unsafe fn get_const<const D: u32>(col: &[u8], at: usize) -> u32 {
    let off = (D & 0xFF) as usize;
    let width = (D >> 8) & 0xF;
    let up = (D >> 12) & 0xF;
    let bits = (D >> 16) & 0x3F;
    // SAFETY: in bounds by the caller's contract; unaligned reads of plain bytes.
    let raw = unsafe {
        let p = col.as_ptr().add(at + off);
        match width {
            1 => u32::from(p.read()),
            2 => u32::from(u16::from_le_bytes(p.cast::<[u8; 2]>().read_unaligned())),
            3 => {
                let b = p.cast::<[u8; 3]>().read_unaligned();
                u32::from_le_bytes([b[0], b[1], b[2], 0])
            }
            _ => u32::from_le_bytes(p.cast::<[u8; 4]>().read_unaligned()),
        }
    };
    let masked = if bits >= 32 {
        raw
    } else {
        raw & ((1u32 << bits) - 1)
    };
    masked << up
}

/// Stage 1 of `fused` for a table known at compile time: the same loop as `fill_tiles`
/// with every field's offset, width, mask and unit as constants; 16 columns per packet.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fill_const<
    const DUAL: bool,
    const PS: usize,
    const R: u32,
    const F: u32,
    const NI: u32,
    const S: u32,
    const R2: u32,
    const F2: u32,
    const S2: u32,
>(
    pkt: &[u8],
    fmt: &PacketFormat,
    t: &mut Tiles<'_>,
) -> bool {
    const N: usize = 16;
    let h = fmt.pixels_per_column;
    let tile = N * h;
    let end = |d: u32| ((d & 0xFF) + ((d >> 8) & 0xF)) as usize;
    let fields_fit = [R, F, NI, S, R2, F2, S2].iter().all(|&d| end(d) <= PS);
    if PS != fmt.pixel_size
        || N != fmt.columns_per_packet
        || !fields_fit
        || t.range.len() < tile
        || t.refl.len() < tile
        || t.nir.len() < tile
        || t.signal.len() < tile
        || (DUAL && (t.range2.len() < tile || t.refl2.len() < tile || t.sig2.len() < tile))
    {
        return false;
    }
    for c in 0..N {
        let start = fmt.pixel_offset(c, 0);
        let Some(col) = pkt.get(start..start + h * PS) else {
            return false;
        };
        for row in 0..h {
            let at = row * PS;
            let i = row * N + c;
            // SAFETY: `col` holds h * PS bytes and every field ends within its PS-byte pixel
            // (`fields_fit`), so each read lies inside `col`; `i` < N * h <= every tile's
            // length (checked above).
            unsafe {
                *t.range.get_unchecked_mut(i) = get_const::<R>(col, at);
                *t.refl.get_unchecked_mut(i) = get_const::<F>(col, at) as u16;
                *t.nir.get_unchecked_mut(i) = get_const::<NI>(col, at) as u16;
                *t.signal.get_unchecked_mut(i) = if S == 0 {
                    0
                } else {
                    get_const::<S>(col, at) as u16
                };
                if DUAL {
                    *t.range2.get_unchecked_mut(i) = get_const::<R2>(col, at);
                    *t.refl2.get_unchecked_mut(i) = get_const::<F2>(col, at) as u16;
                    *t.sig2.get_unchecked_mut(i) = if S2 == 0 {
                        0
                    } else {
                        get_const::<S2>(col, at) as u16
                    };
                }
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metadata::{LidarMode, SensorInfo};
    use crate::packet::{ColumnRepr, HeaderRepr, PixelRepr};

    /// The runtime-table kernel, the constant kernels and the per-pixel reference path give
    /// the same frame for every profile.
    #[test]
    fn all_kernels_agree() {
        let mode = LidarMode {
            columns: 256,
            fps: 10,
        };
        for profile in LidarProfile::ALL {
            let info = SensorInfo::os1(8, mode, profile).build().unwrap();
            let fmt = PacketFormat::new(&info).unwrap();
            let cols: Vec<ColumnRepr> = (0..16)
                .map(|c| ColumnRepr {
                    timestamp_ns: c,
                    measurement_id: 32 + c as u16,
                    valid: true,
                })
                .collect();
            let px: Vec<PixelRepr> = (0..16 * 8u32)
                .map(|i| PixelRepr {
                    range_mm: i * 4099 % 500_000,
                    reflectivity: (i * 7 % 256) as u16,
                    signal: (i * 13) as u16,
                    near_ir: (i * 17 % 4000) as u16,
                    range2_mm: i * 31 % 200_000,
                    reflectivity2: (i % 256) as u16,
                    signal2: (i * 3) as u16,
                })
                .collect();
            let mut pkt = vec![0u8; fmt.lidar_packet_size()];
            fmt.emit_lidar(&HeaderRepr::default(), &cols, &px, &mut pkt)
                .unwrap();
            let mids: Vec<usize> = (32..48).collect();
            let mut t = Scratch::default();
            let mut a = LidarFrame::new(&fmt);
            let mut b = LidarFrame::new(&fmt);
            let mut c = LidarFrame::new(&fmt);
            assert!(fused_with(&pkt, &fmt, &mids, &mut a, &mut t, true));
            assert!(fused_with(&pkt, &fmt, &mids, &mut b, &mut t, false));
            per_pixel(&pkt, &fmt, &mids, &mut c);
            assert_eq!(a, b, "{profile:?}");
            assert_eq!(a, c, "{profile:?}");
            assert!(a.range_mm.iter().any(|&r| r != 0));
        }
    }
}
