//! The hot path: one validated lidar packet's columns straight into a `LidarFrame`'s
//! row-major arrays through the `PacketFormat` table. Known profiles and beam counts get the
//! table's values as compile-time constants of the same kernel; on x86-64 its SSE2 form
//! (`sse2`, or `avx2` where the CPU has it) runs and the scalar forms are the fallback
//! and the tests' reference.

use crate::format::{Field, PacketFormat, PixelLayout, pixel_layout};
use crate::frame::LidarFrame;
use crate::metadata::LidarProfile;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod sse2;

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
    if !fused(pkt, fmt, mids, frame, Kernel::Vector) {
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

/// Field indices of a `Reader`, in `PixelLayout` order.
const RANGE: usize = 0;
const REFL: usize = 1;
const NIR: usize = 2;
const SIGNAL: usize = 3;
const RANGE2: usize = 4;
const REFL2: usize = 5;
const SIGNAL2: usize = 6;

/// Reads one field of a pixel; absent fields read as 0.
trait Reader {
    /// Bytes from a pixel's start that a read of any field may touch.
    fn reach(&self) -> usize;

    /// Field `F` of the pixel starting at `buf[at]`.
    ///
    /// # Safety
    /// `at + self.reach() <= buf.len()`.
    unsafe fn get<const F: usize>(&self, buf: &[u8], at: usize) -> u32;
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
}

/// The table's fields with runtime values, in `PixelLayout` order.
struct Loads([Load; 7]);

impl Reader for Loads {
    fn reach(&self) -> usize {
        self.0.iter().map(|l| l.offset + 4).max().unwrap_or(4)
    }

    #[inline(always)]
    unsafe fn get<const F: usize>(&self, buf: &[u8], at: usize) -> u32 {
        let l = &self.0[F];
        // SAFETY: `at + l.offset + 4 <= at + reach <= buf.len()` by the caller's contract;
        // `read_unaligned` has no alignment need.
        let raw = unsafe {
            buf.as_ptr()
                .add(at + l.offset)
                .cast::<[u8; 4]>()
                .read_unaligned()
        };
        (u32::from_le_bytes(raw) & l.mask).wrapping_mul(l.scale)
    }
}

/// The table of a known profile as compile-time constants (fields packed by `pack`), so
/// masks, widths and offsets fold into the instructions.
struct Const<
    const R: u32,
    const F: u32,
    const NI: u32,
    const S: u32,
    const R2: u32,
    const F2: u32,
    const S2: u32,
>;

impl<
    const R: u32,
    const F: u32,
    const NI: u32,
    const S: u32,
    const R2: u32,
    const F2: u32,
    const S2: u32,
> Reader for Const<R, F, NI, S, R2, F2, S2>
{
    fn reach(&self) -> usize {
        let end = |d: u32| ((d & 0xFF) + ((d >> 8) & 0xF)) as usize;
        [R, F, NI, S, R2, F2, S2]
            .into_iter()
            .map(end)
            .max()
            .unwrap_or(0)
    }

    #[inline(always)]
    unsafe fn get<const FIELD: usize>(&self, buf: &[u8], at: usize) -> u32 {
        let d = match FIELD {
            RANGE => R,
            REFL => F,
            NIR => NI,
            SIGNAL => S,
            RANGE2 => R2,
            REFL2 => F2,
            _ => S2,
        };
        // SAFETY: the field ends within `reach` of `at`, which is in bounds by the caller's
        // contract.
        unsafe { get_packed(d, buf, at) }
    }
}

/// 16 columns per packet in every firmware: the kernel works in blocks of that many columns.
const BLOCK: usize = 16;

/// All pixel fields of a packet whose columns are consecutive in the frame, written row by
/// row: for each row, the packet's columns are one contiguous run per channel (one cache
/// line of range), each value read from the packet and stored once, with no staging copy.
/// Writing column by column instead strides a whole image row per pixel. Returns false,
/// writing nothing, when the columns are not consecutive or the table has a field the
/// one-load form cannot read. `kernel` picks the fastest form allowed (tests compare them).
fn fused(
    pkt: &[u8],
    fmt: &PacketFormat,
    mids: &[usize],
    frame: &mut LidarFrame,
    kernel: Kernel,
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
    if !sizes_ok || n != fmt.columns_per_packet {
        return false;
    }
    let mut out = Out {
        m0,
        has_signal2,
        frame,
    };
    // With the column size a constant too (one instance per usual beam count), every
    // pixel address is one base register plus an immediate.
    macro_rules! constant {
        ($d:ident, $dual:literal, $legacy:literal, $ps:literal) => {{
            macro_rules! with_col {
                ($col:expr) => {
                    vector_rows::<$dual, { $col }>(
                        pkt,
                        fmt,
                        const { vector_lanes($d) },
                        kernel,
                        &mut out,
                    ) || rows::<$dual, BLOCK, { $col }, _>(
                        pkt,
                        fmt,
                        &Const::<
                            { $d[0] },
                            { $d[1] },
                            { $d[2] },
                            { $d[3] },
                            { $d[4] },
                            { $d[5] },
                            { $d[6] },
                        >,
                        out.reborrow(),
                    )
                };
            }
            match h {
                16 => with_col!(column_bytes($legacy, 16, $ps)),
                32 => with_col!(column_bytes($legacy, 32, $ps)),
                64 => with_col!(column_bytes($legacy, 64, $ps)),
                128 => with_col!(column_bytes($legacy, 128, $ps)),
                _ => with_col!(0),
            }
        }};
    }
    let layout = if kernel == Kernel::Runtime {
        [u32::MAX; 7]
    } else {
        packed(p)
    };
    match (ps, n, layout) {
        (12, BLOCK, LEGACY) => constant!(LEGACY, false, true, 12),
        (12, BLOCK, RNG19) => constant!(RNG19, false, false, 12),
        (16, BLOCK, RNG19_DUAL) => constant!(RNG19_DUAL, true, false, 16),
        (4, BLOCK, RNG15) => constant!(RNG15, false, false, 4),
        (8, BLOCK, RNG15_DUAL) => constant!(RNG15_DUAL, true, false, 8),
        _ => {
            let load = |f: Option<Field>| f.map_or(Load::none(), Load::new);
            let loads = Loads(fields.map(load));
            if dual {
                rows::<true, 0, 0, _>(pkt, fmt, &loads, out)
            } else {
                rows::<false, 0, 0, _>(pkt, fmt, &loads, out)
            }
        }
    }
}

/// Which forms of the kernel `fused` may use.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Kernel {
    /// SIMD where the target has it (AVX2 if detected at run time, else SSE2), else
    /// compile-time tables.
    Vector,
    /// Scalar with compile-time tables for the known layouts (what `Vector` falls back to;
    /// only the tests ask for it directly).
    #[cfg_attr(not(test), allow(dead_code))]
    Const,
    /// Scalar with the table's values read at run time.
    Runtime,
}

/// Where `rows` writes: the frame, from column `m0`.
struct Out<'a> {
    m0: usize,
    has_signal2: bool,
    frame: &'a mut LidarFrame,
}

impl Out<'_> {
    fn reborrow(&mut self) -> Out<'_> {
        Out {
            m0: self.m0,
            has_signal2: self.has_signal2,
            frame: self.frame,
        }
    }
}

#[cfg(target_arch = "x86_64")]
type Lanes = Option<[sse2::Lane; 7]>;
#[cfg(not(target_arch = "x86_64"))]
type Lanes = ();

/// The vector kernel's form of a packed table (computed at compile time).
const fn vector_lanes(d: [u32; 7]) -> Lanes {
    #[cfg(target_arch = "x86_64")]
    return sse2::lanes(d);
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = d;
    }
}

/// The SIMD kernel where the target has one and `kernel` allows it; false (nothing written)
/// otherwise, and the scalar kernel runs.
#[inline(always)]
fn vector_rows<const DUAL: bool, const COL: usize>(
    pkt: &[u8],
    fmt: &PacketFormat,
    lanes: Lanes,
    kernel: Kernel,
    out: &mut Out<'_>,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if kernel == Kernel::Vector
        && let Some(lanes) = lanes
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { avx2::rows::<DUAL, COL>(pkt, fmt, &lanes, out.reborrow()) };
        }
        // SAFETY: SSE2 is part of the x86-64 baseline.
        return unsafe { sse2::rows::<DUAL, COL>(pkt, fmt, &lanes, out.reborrow()) };
    }
    let _ = (pkt, fmt, lanes, kernel, out);
    false
}

/// Bytes of one column: header, `h` pixels, LEGACY status word (as `PacketFormat::new`).
const fn column_bytes(legacy: bool, h: usize, pixel_size: usize) -> usize {
    if legacy {
        16 + h * pixel_size + 4
    } else {
        12 + h * pixel_size
    }
}

/// The kernel of `fused`. `DUAL` selects whether second-return fields exist; `N` and `COL`
/// are the columns per packet and the column size in bytes when known at compile time
/// (0 = read from `fmt`; a constant that differs from `fmt` declines the packet).
#[inline(always)]
fn rows<const DUAL: bool, const N: usize, const COL: usize, Rd: Reader>(
    pkt: &[u8],
    fmt: &PacketFormat,
    rd: &Rd,
    out: Out<'_>,
) -> bool {
    let (h, ps, w) = (fmt.pixels_per_column, fmt.pixel_size, fmt.columns_per_frame);
    let n = if N == 0 { fmt.columns_per_packet } else { N };
    let col = if COL == 0 { fmt.column_size } else { COL };
    if n != fmt.columns_per_packet
        || col != fmt.column_size
        || n == 0
        || h == 0
        || rd.reach() > ps + 3
        || fmt.pixel_offset(n - 1, h - 1) + rd.reach() > pkt.len()
    {
        return false;
    }
    let Out {
        m0,
        has_signal2,
        frame: f,
    } = out;
    // Blocks counted rather than stepped, so with a constant `N` the block count, `c0` and
    // `k` are constants and each run is a fixed-size store.
    for block in 0..n.div_ceil(BLOCK) {
        let c0 = block * BLOCK;
        let k = (n - c0).min(BLOCK);
        let first = fmt.pixel_offset(c0, 0);
        let col0 = m0 + c0;
        for row in 0..h {
            let g = Gather {
                rd,
                pkt,
                base: first + row * ps,
                col,
                k,
            };
            let at = row * w + col0;
            // SAFETY (every `fill`): for c < k <= n and row < h, `base + c * col` is the
            // start of pixel (c0 + c, row), at most `pixel_offset(n - 1, h - 1)`, and a read
            // reaches at most `reach` bytes past it, which is within `pkt` (checked above).
            unsafe {
                g.fill::<RANGE, _>(&mut f.range_mm, at);
                g.fill::<REFL, _>(&mut f.reflectivity, at);
                g.fill::<NIR, _>(&mut f.near_ir, at);
                g.fill::<SIGNAL, _>(&mut f.signal, at);
                if DUAL {
                    g.fill::<RANGE2, _>(&mut f.range2_mm, at);
                    g.fill::<REFL2, _>(&mut f.reflectivity2, at);
                    if has_signal2 {
                        g.fill::<SIGNAL2, _>(&mut f.signal2, at);
                    }
                }
            }
        }
    }
    true
}

/// One row of a block: the pixels starting at `base + c * col` for c < k.
struct Gather<'a, Rd> {
    rd: &'a Rd,
    pkt: &'a [u8],
    base: usize,
    col: usize,
    k: usize,
}

impl<Rd: Reader> Gather<'_, Rd> {
    /// Field `F` of the row's pixels into `dst[at..at + k]` (one contiguous run; nothing if
    /// it does not fit, which the caller's size checks rule out).
    ///
    /// # Safety
    /// `base + c * col + rd.reach() <= pkt.len()` for every c < k.
    #[inline(always)]
    unsafe fn fill<const F: usize, T: FromRaw>(&self, dst: &mut [T], at: usize) {
        let Some(run) = dst.get_mut(at..at + self.k) else {
            return;
        };
        for (c, v) in run.iter_mut().enumerate() {
            // SAFETY: by this function's contract.
            *v = T::from_raw(unsafe { self.rd.get::<F>(self.pkt, self.base + c * self.col) });
        }
    }
}

/// A channel's element type from a field read as u32 (16-bit channels keep the low bits;
/// the field widths guarantee the value fits).
trait FromRaw {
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

/// Field `d` (packed by `pack`; 0 = absent, reads 0) of the pixel at `buf[at..]`, read with
/// its exact width. Inlined with a constant `d`, everything but the load folds away.
///
/// # Safety
/// `at + offset + width <= buf.len()`.
#[inline(always)]
unsafe fn get_packed(d: u32, buf: &[u8], at: usize) -> u32 {
    if d == 0 {
        return 0;
    }
    let off = (d & 0xFF) as usize;
    let width = (d >> 8) & 0xF;
    let up = (d >> 12) & 0xF;
    let bits = (d >> 16) & 0x3F;
    // SAFETY: in bounds by the caller's contract; unaligned reads of plain bytes.
    let raw = unsafe {
        let p = buf.as_ptr().add(at + off);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metadata::{LidarMode, SensorInfo};
    use crate::packet::{ColumnRepr, HeaderRepr, PixelRepr};

    /// The constant kernels (every profile, each beam count with a constant column size and
    /// one without), the runtime-table kernel and the per-pixel reference path give the same
    /// frame.
    #[test]
    fn all_kernels_agree() {
        let mode = LidarMode {
            columns: 256,
            fps: 10,
        };
        for h in [8, 16, 32, 64, 128] {
            for profile in LidarProfile::ALL {
                let info = SensorInfo::os1(h, mode, profile).build().unwrap();
                let fmt = PacketFormat::new(&info).unwrap();
                let cols: Vec<ColumnRepr> = (0..16)
                    .map(|c| ColumnRepr {
                        timestamp_ns: c,
                        measurement_id: 32 + c as u16,
                        valid: true,
                    })
                    .collect();
                let px: Vec<PixelRepr> = (0..16 * h as u32)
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
                let mut a = LidarFrame::new(&fmt);
                let mut b = LidarFrame::new(&fmt);
                let mut c = LidarFrame::new(&fmt);
                let mut d = LidarFrame::new(&fmt);
                assert!(fused(&pkt, &fmt, &mids, &mut a, Kernel::Vector));
                assert!(fused(&pkt, &fmt, &mids, &mut b, Kernel::Runtime));
                assert!(fused(&pkt, &fmt, &mids, &mut d, Kernel::Const));
                per_pixel(&pkt, &fmt, &mids, &mut c);
                assert_eq!(a, b, "{profile:?} h {h}");
                assert_eq!(a, c, "{profile:?} h {h}");
                assert_eq!(a, d, "{profile:?} h {h}");
                #[cfg(target_arch = "x86_64")]
                {
                    // The vector kernels themselves (not a fallback) ran and agree, and they decline
                    // a buffer whose last pixel has fewer than 16 bytes after its start.
                    let lanes = sse2::lanes(packed(&fmt.pixel)).expect("vector form");
                    let last = fmt.pixel_offset(15, h - 1);
                    let avx2 = std::arch::is_x86_feature_detected!("avx2");
                    for wide in [false, true].into_iter().filter(|&w| !w || avx2) {
                        let mut e = LidarFrame::new(&fmt);
                        for (buf, ok) in [(&pkt[..last + 15], false), (&pkt[..], true)] {
                            let out = Out {
                                m0: 32,
                                has_signal2: fmt.pixel.signal2.is_some(),
                                frame: &mut e,
                            };
                            let dual = fmt.pixel.range2.is_some();
                            // SAFETY: x86-64 always has SSE2; AVX2 only when detected.
                            let ran = unsafe {
                                match (wide, dual) {
                                    (false, false) => {
                                        sse2::rows::<false, 0>(buf, &fmt, &lanes, out)
                                    }
                                    (false, true) => sse2::rows::<true, 0>(buf, &fmt, &lanes, out),
                                    (true, false) => avx2::rows::<false, 0>(buf, &fmt, &lanes, out),
                                    (true, true) => avx2::rows::<true, 0>(buf, &fmt, &lanes, out),
                                }
                            };
                            assert_eq!(ran, ok, "{profile:?} h {h} avx2 {wide}");
                            if !ok {
                                assert_eq!(e, LidarFrame::new(&fmt), "wrote nothing");
                            }
                        }
                        assert_eq!(e, c, "{profile:?} h {h} avx2 {wide}");
                    }
                }
                assert!(a.range_mm.iter().any(|&r| r != 0));
                assert!(a.near_ir.iter().any(|&r| r != 0));
            }
        }
    }
}
