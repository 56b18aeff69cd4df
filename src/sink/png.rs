//! PNG pictures of a frame for people: a range image and an intensity image, H rows x W
//! columns (rows optionally repeated so a 64-row strip is visible), black where empty.
//!
//! - Range, [`RangeStyle::Turbo`] (default): 8-bit RGB, Turbo colour map at
//!   `ln(1 + range) / ln(1 + range_max_m)`: equal colour steps for equal range ratios, so an
//!   indoor scene (median ~2 m) and a street (~20 m) both use the map. At 120 m: 1 m dark
//!   blue, 3 m blue, 10 m green, 30 m orange, 120 m dark red; black = no return.
//!   [`RangeStyle::Gray16`]: 16-bit grey `round(range / range_max_m * 65535)` clamped to
//!   1..=65535, 0 = no return, for tools that want the number back (1.8 mm steps at 120 m).
//! - Intensity: 8-bit grey of one channel, `ln(1 + v)` stretched between the 1st and 99th
//!   percentile of the frame's valid pixels (fixed scales leave Ouster signal black: its values
//!   span four decades), to 1..=255; 0 = no return.
//! - With `mark_filled`, pixels the NaN fill invented are hatched: every other image pixel of
//!   them (checkerboard) is black.

use std::path::Path;

use ::png::{BitDepth, ColorType, Compression, Encoder};

use super::{EncodeError, SinkError, check_len, pixel_count, write_atomic};
use crate::fuse::frame::{FusedFrame, mask};
use crate::scan::Scan;

/// How the range image is drawn; see the module docs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RangeStyle {
    #[default]
    Turbo,
    Gray16,
}

/// Which channel the intensity image shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum IntensityChannel {
    #[default]
    Signal,
    Reflectivity,
    NearIr,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PngOptions {
    pub range_style: RangeStyle,
    /// Range drawn at the top of the scale; farther returns are clamped to it. Metres.
    pub range_max_m: f32,
    pub intensity: IntensityChannel,
    /// Percentiles (0..=100) of the valid pixels mapped to the darkest and brightest grey.
    pub intensity_percentiles: (f32, f32),
    /// Each frame row becomes this many image rows (at least 1); 2 gives an OS1-64 about
    /// square pixels in angle, 4 makes a 64 x 1024 frame easy to look at.
    pub row_repeat: u32,
    /// Hatch pixels that the fill stage invented.
    pub mark_filled: bool,
}

impl Default for PngOptions {
    fn default() -> Self {
        Self {
            range_style: RangeStyle::Turbo,
            range_max_m: 120.0,
            intensity: IntensityChannel::Signal,
            intensity_percentiles: (1.0, 99.0),
            row_repeat: 1,
            mark_filled: false,
        }
    }
}

/// One channel as the renderer reads it; `None` from `get` means "draw black".
struct Plane<'a> {
    height: usize,
    width: usize,
    values: Values<'a>,
    valid: Valid<'a>,
    /// Fused mask, for hatching filled pixels.
    mask: Option<&'a [u8]>,
}

enum Values<'a> {
    F32(&'a [f32]),
    U16(&'a [u16]),
    /// Millimetres, read as metres.
    Mm(&'a [u32]),
}

enum Valid<'a> {
    All,
    /// A scan pixel is valid where its range is non-zero.
    RangeMm(&'a [u32]),
    Mask(&'a [u8]),
}

impl Plane<'_> {
    fn get(&self, i: usize) -> Option<f32> {
        let valid = match self.valid {
            Valid::All => true,
            Valid::RangeMm(r) => r[i] != 0,
            Valid::Mask(m) => m[i] != mask::EMPTY,
        };
        let v = match self.values {
            Values::F32(v) => v[i],
            Values::U16(v) => f32::from(v[i]),
            Values::Mm(v) => v[i] as f32 * 1e-3,
        };
        (valid && v.is_finite()).then_some(v)
    }

    fn filled(&self, i: usize) -> bool {
        self.mask.is_some_and(|m| m[i] == mask::FILLED)
    }
}

/// Draws and encodes PNGs; keep one per sink so its buffers are reused.
#[derive(Debug)]
pub struct PngRenderer {
    options: PngOptions,
    turbo: Box<[[u8; 3]; 256]>,
    /// `ln(1 + intensity)` per pixel, NaN where invalid.
    levels: Vec<f32>,
    /// The valid levels, reordered by the percentile selection.
    scratch: Vec<f32>,
    canvas: Canvas,
}

/// Raw pixels and the encoded file, reused from frame to frame.
#[derive(Debug, Default)]
struct Canvas {
    pixels: Vec<u8>,
    out: Vec<u8>,
}

impl PngRenderer {
    pub fn new(options: PngOptions) -> Self {
        Self {
            options,
            turbo: Box::new(std::array::from_fn(|i| turbo(i as f32 / 255.0))),
            levels: Vec::new(),
            scratch: Vec::new(),
            canvas: Canvas::default(),
        }
    }

    pub fn options(&self) -> &PngOptions {
        &self.options
    }

    /// The range PNG of `frame`, valid until the next call.
    pub fn range_fused(&mut self, frame: &FusedFrame) -> Result<&[u8], EncodeError> {
        let n = pixel_count("PNG", frame.height, frame.width)?;
        check_len("range_m", frame.range_m.len(), n)?;
        check_len("mask", frame.mask.len(), n)?;
        let plane = Plane {
            height: frame.height,
            width: frame.width,
            values: Values::F32(&frame.range_m),
            valid: Valid::Mask(&frame.mask),
            mask: Some(&frame.mask),
        };
        self.range(&plane)
    }

    /// The intensity PNG of `frame` (channel per [`PngOptions::intensity`]), valid until the next call.
    pub fn intensity_fused(&mut self, frame: &FusedFrame) -> Result<&[u8], EncodeError> {
        let n = pixel_count("PNG", frame.height, frame.width)?;
        let (name, values) = match self.options.intensity {
            IntensityChannel::Signal => ("signal", &frame.signal),
            IntensityChannel::Reflectivity => ("reflectivity", &frame.reflectivity),
            IntensityChannel::NearIr => ("near_ir", &frame.near_ir),
        };
        check_len(name, values.len(), n)?;
        check_len("mask", frame.mask.len(), n)?;
        let plane = Plane {
            height: frame.height,
            width: frame.width,
            values: Values::F32(values),
            valid: Valid::Mask(&frame.mask),
            mask: Some(&frame.mask),
        };
        self.intensity(&plane)
    }

    /// The range PNG of `scan`, valid until the next call.
    pub fn range_scan(&mut self, scan: &Scan) -> Result<&[u8], EncodeError> {
        let n = pixel_count("PNG", scan.height, scan.width)?;
        check_len("range_mm", scan.range_mm.len(), n)?;
        let plane = Plane {
            height: scan.height,
            width: scan.width,
            values: Values::Mm(&scan.range_mm),
            valid: Valid::RangeMm(&scan.range_mm),
            mask: None,
        };
        self.range(&plane)
    }

    /// The intensity PNG of `scan`: signal and reflectivity where there is a return, near-IR
    /// (ambient light, present without a return) everywhere.
    pub fn intensity_scan(&mut self, scan: &Scan) -> Result<&[u8], EncodeError> {
        let n = pixel_count("PNG", scan.height, scan.width)?;
        check_len("range_mm", scan.range_mm.len(), n)?;
        let (name, values, valid) = match self.options.intensity {
            IntensityChannel::Signal => ("signal", &scan.signal, Valid::RangeMm(&scan.range_mm)),
            IntensityChannel::Reflectivity => (
                "reflectivity",
                &scan.reflectivity,
                Valid::RangeMm(&scan.range_mm),
            ),
            IntensityChannel::NearIr => ("near_ir", &scan.near_ir, Valid::All),
        };
        check_len(name, values.len(), n)?;
        let plane = Plane {
            height: scan.height,
            width: scan.width,
            values: Values::U16(values),
            valid,
            mask: None,
        };
        self.intensity(&plane)
    }

    /// Writes a PNG made by one of the methods above to `path` atomically.
    pub fn write_file<F>(&mut self, path: &Path, draw: F) -> Result<(), SinkError>
    where
        F: FnOnce(&mut Self) -> Result<&[u8], EncodeError>,
    {
        let bytes = draw(self).map_err(|e| SinkError::encode(path, e))?;
        write_atomic(path, bytes)
    }

    fn range(&mut self, plane: &Plane<'_>) -> Result<&[u8], EncodeError> {
        let max = self.options.range_max_m;
        let log_max = max.max(f32::MIN_POSITIVE).ln_1p();
        let turbo = &self.turbo;
        match self.options.range_style {
            RangeStyle::Turbo => {
                self.canvas
                    .draw(plane, &self.options, ColorType::Rgb, BitDepth::Eight, |i| {
                        plane.get(i).map(|r| turbo[turbo_index(r, log_max)])
                    })
            }
            RangeStyle::Gray16 => self.canvas.draw(
                plane,
                &self.options,
                ColorType::Grayscale,
                BitDepth::Sixteen,
                |i| plane.get(i).map(|r| gray16(r, max).to_be_bytes()),
            ),
        }
    }

    fn intensity(&mut self, plane: &Plane<'_>) -> Result<&[u8], EncodeError> {
        let n = plane.height * plane.width;
        self.levels.clear();
        self.levels
            .extend((0..n).map(|i| plane.get(i).map_or(f32::NAN, |v| v.max(0.0).ln_1p())));
        self.scratch.clear();
        self.scratch
            .extend(self.levels.iter().copied().filter(|l| !l.is_nan()));
        let (lo_pct, hi_pct) = self.options.intensity_percentiles;
        let lo = percentile(&mut self.scratch, lo_pct);
        let hi = percentile(&mut self.scratch, hi_pct);
        // A flat frame has no contrast to stretch: show its pixels bright rather than divide by 0.
        let span = if hi > lo { hi - lo } else { 1.0 };
        let lo = if hi > lo { lo } else { hi - 1.0 };
        let levels = &self.levels;
        self.canvas.draw(
            plane,
            &self.options,
            ColorType::Grayscale,
            BitDepth::Eight,
            |i| {
                let level = levels[i];
                let t = ((level - lo) / span).clamp(0.0, 1.0);
                (!level.is_nan()).then(|| [1 + (t * 254.0).round() as u8])
            },
        )
    }
}

impl Canvas {
    /// Paints every pixel (`[0; N]` where invalid or hatched), repeats rows and encodes.
    fn draw<const N: usize>(
        &mut self,
        plane: &Plane<'_>,
        options: &PngOptions,
        color: ColorType,
        depth: BitDepth,
        paint: impl Fn(usize) -> Option<[u8; N]>,
    ) -> Result<&[u8], EncodeError> {
        let (height, width) = (plane.height, plane.width);
        let repeat = options.row_repeat.max(1) as usize;
        let too_big = EncodeError::Size {
            format: "PNG",
            height,
            width,
        };
        let out_height = height.checked_mul(repeat).filter(|&h| h > 0 && width > 0);
        let (Some(img_h), Ok(img_w)) = (
            out_height.and_then(|h| u32::try_from(h).ok()),
            u32::try_from(width),
        ) else {
            return Err(too_big);
        };

        self.pixels.clear();
        let row_bytes = width * N;
        for row in 0..height {
            let start = self.pixels.len();
            for col in 0..width {
                let i = row * width + col;
                self.pixels.extend_from_slice(&paint(i).unwrap_or([0; N]));
            }
            for _ in 1..repeat {
                self.pixels.extend_from_within(start..start + row_bytes);
            }
            if options.mark_filled {
                for k in 0..repeat {
                    let line = start + k * row_bytes;
                    for col in (0..width).filter(|c| (row * repeat + k + c) % 2 == 1) {
                        if plane.filled(row * width + col) {
                            self.pixels[line + col * N..line + (col + 1) * N].fill(0);
                        }
                    }
                }
            }
        }

        self.out.clear();
        let mut encoder = Encoder::new(&mut self.out, img_w, img_h);
        encoder.set_color(color);
        encoder.set_depth(depth);
        encoder.set_compression(Compression::Fast);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&self.pixels)?;
        writer.finish()?;
        Ok(&self.out)
    }
}

/// Entry of the 256-colour map for a return at `range_m`, `log_max = ln(1 + range_max_m)`.
fn turbo_index(range_m: f32, log_max: f32) -> usize {
    ((range_m.max(0.0).ln_1p() / log_max).clamp(0.0, 1.0) * 255.0).round() as usize
}

/// The 16-bit grey of a return at `range_m`; 0 is kept for "no return".
pub fn gray16(range_m: f32, range_max_m: f32) -> u16 {
    ((range_m / range_max_m).clamp(0.0, 1.0) * 65535.0)
        .round()
        .max(1.0) as u16
}

/// Value at percentile `pct` (0..=100, nearest rank below) of `values`, reordering them; 0 if empty.
fn percentile(values: &mut [f32], pct: f32) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let rank = ((pct.clamp(0.0, 100.0) / 100.0) * (values.len() - 1) as f32).floor() as usize;
    *values.select_nth_unstable_by(rank, f32::total_cmp).1
}

/// Turbo colour map at `x` in 0..=1, by the polynomial approximation of Ruofei Du (Google,
/// 2019, Apache-2.0) of Anton Mikhailov's Turbo; written out because it is six rows of
/// coefficients and the crates that carry it bring a whole image stack.
fn turbo(x: f32) -> [u8; 3] {
    // f64: the coefficients are large and cancel, f32 would lose the last colour bit.
    const R4: [f64; 4] = [0.135_721_38, 4.615_392_60, -42.660_322_58, 132.131_082_34];
    const G4: [f64; 4] = [0.091_402_61, 2.194_188_39, 4.842_966_58, -14.185_033_33];
    const B4: [f64; 4] = [0.106_673_30, 12.641_946_08, -60.582_048_36, 110.362_767_71];
    const R2: [f64; 2] = [-152.942_393_96, 59.286_379_43];
    const G2: [f64; 2] = [4.277_298_57, 2.829_566_04];
    const B2: [f64; 2] = [-89.903_109_12, 27.348_249_73];
    let x = f64::from(x).clamp(0.0, 1.0);
    let v4 = [1.0, x, x * x, x * x * x];
    let v2 = [v4[2] * v4[2], v4[3] * v4[2]];
    let channel = |c4: [f64; 4], c2: [f64; 2]| {
        let v = v4.iter().zip(c4).map(|(a, b)| a * b).sum::<f64>() + v2[0] * c2[0] + v2[1] * c2[1];
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    };
    [channel(R4, R2), channel(G4, G2), channel(B4, B2)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sink::testutil::{fused_frame, pixel_range_m, scan};

    struct Decoded {
        width: u32,
        height: u32,
        color: ColorType,
        depth: BitDepth,
        data: Vec<u8>,
    }

    fn decode(bytes: &[u8]) -> Decoded {
        let mut reader = ::png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut data = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut data).unwrap();
        data.truncate(info.buffer_size());
        Decoded {
            width: info.width,
            height: info.height,
            color: info.color_type,
            depth: info.bit_depth,
            data,
        }
    }

    fn gray16_at(img: &Decoded, row: usize, col: usize) -> u16 {
        let i = 2 * (row * img.width as usize + col);
        u16::from_be_bytes([img.data[i], img.data[i + 1]])
    }

    #[test]
    fn gray16_range_has_known_value_and_zero_where_empty() {
        let frame = fused_frame(4, 10);
        let options = PngOptions {
            range_style: RangeStyle::Gray16,
            ..Default::default()
        };
        let img = decode(PngRenderer::new(options).range_fused(&frame).unwrap());
        assert_eq!(
            (img.width, img.height, img.color, img.depth),
            (10, 4, ColorType::Grayscale, BitDepth::Sixteen)
        );
        // Pixel (1, 3) = index 13 is measured in the test frame.
        let r = pixel_range_m(1, 3, 10);
        assert_eq!(frame.range_m[13], r);
        let expected = (r / 120.0 * 65535.0).round() as u16;
        assert_eq!(gray16_at(&img, 1, 3), expected);
        assert_eq!(gray16(r, 120.0), expected);
        assert_eq!(gray16_at(&img, 0, 0), 0, "pixel 0 is empty");
        assert_eq!(gray16(500.0, 120.0), u16::MAX);
        assert_eq!(gray16(0.0, 120.0), 1, "a return never looks empty");
    }

    #[test]
    fn scan_range_reads_millimetres() {
        let s = scan(2, 8);
        let options = PngOptions {
            range_style: RangeStyle::Gray16,
            range_max_m: 60.0,
            ..Default::default()
        };
        let img = decode(PngRenderer::new(options).range_scan(&s).unwrap());
        let i = 9;
        let expected = gray16(s.range_mm[i] as f32 / 1000.0, 60.0);
        assert_eq!(gray16_at(&img, 1, 1), expected);
        assert_eq!(gray16_at(&img, 1, 4), 0, "pixel 12 has no return");
    }

    #[test]
    fn turbo_range_is_colour_with_black_for_empty() {
        let frame = fused_frame(3, 10);
        let mut renderer = PngRenderer::new(PngOptions::default());
        let img = decode(renderer.range_fused(&frame).unwrap());
        assert_eq!(
            (img.width, img.height, img.color, img.depth),
            (10, 3, ColorType::Rgb, BitDepth::Eight)
        );
        let at = |i: usize| [img.data[3 * i], img.data[3 * i + 1], img.data[3 * i + 2]];
        assert_eq!(at(0), [0, 0, 0]);
        let r = frame.range_m[13];
        let index = ((r.ln_1p() / 120f32.ln_1p()) * 255.0).round() as usize;
        assert_eq!(turbo_index(r, 120f32.ln_1p()), index);
        assert_eq!(at(13), turbo(index as f32 / 255.0));
        // 10 m sits in the middle of the map at 120 m (ln 11 / ln 121 = 1/2).
        assert!((127..=128).contains(&turbo_index(10.0, 120f32.ln_1p())));
        // Turbo runs from dark blue to dark red.
        let (near, far) = (turbo(0.05), turbo(0.95));
        assert!(near[2] > near[0] && far[0] > far[2], "{near:?} {far:?}");
    }

    #[test]
    fn intensity_is_stretched_not_black() {
        let frame = fused_frame(8, 32);
        let img = decode(
            PngRenderer::new(PngOptions::default())
                .intensity_fused(&frame)
                .unwrap(),
        );
        assert_eq!(
            (img.color, img.depth),
            (ColorType::Grayscale, BitDepth::Eight)
        );
        let valid: Vec<u8> = (0..img.data.len())
            .filter(|&i| frame.mask[i] != mask::EMPTY)
            .map(|i| img.data[i])
            .collect();
        assert!(valid.iter().all(|&v| v >= 1));
        assert_eq!(valid.iter().max(), Some(&255));
        let mean = valid.iter().map(|&v| f64::from(v)).sum::<f64>() / valid.len() as f64;
        assert!(mean > 60.0, "mean grey {mean}");
        assert!(
            (0..img.data.len())
                .filter(|&i| frame.mask[i] == mask::EMPTY)
                .all(|i| img.data[i] == 0)
        );
    }

    #[test]
    fn flat_intensity_is_bright() {
        let mut s = scan(2, 4);
        s.near_ir.fill(7);
        let options = PngOptions {
            intensity: IntensityChannel::NearIr,
            ..Default::default()
        };
        let img = decode(PngRenderer::new(options).intensity_scan(&s).unwrap());
        assert!(img.data.iter().all(|&v| v == 255), "{:?}", img.data);
    }

    #[test]
    fn rows_repeat_and_filled_pixels_are_hatched() {
        let frame = fused_frame(2, 5);
        let options = PngOptions {
            row_repeat: 4,
            mark_filled: true,
            ..Default::default()
        };
        let img = decode(PngRenderer::new(options).intensity_fused(&frame).unwrap());
        assert_eq!((img.width, img.height), (5, 8));
        // Pixel 3 (row 0, col 3) is filled: black on odd image parity, grey on even.
        assert_eq!(frame.mask[3], mask::FILLED);
        let at = |y: usize, x: usize| img.data[y * 5 + x];
        assert_eq!([at(0, 3), at(2, 3)], [0, 0]);
        assert!(at(1, 3) > 0 && at(1, 3) == at(3, 3));
        // A measured pixel is the same on all four repeated rows.
        assert_eq!(frame.mask[1], mask::MEASURED);
        assert!((0..4).all(|y| at(y, 1) == at(0, 1) && at(0, 1) > 0));
    }

    #[test]
    fn empty_frame_is_a_size_error() {
        let frame = fused_frame(0, 0);
        let err = PngRenderer::new(PngOptions::default())
            .range_fused(&frame)
            .unwrap_err();
        assert!(
            matches!(err, EncodeError::Size { format: "PNG", .. }),
            "{err}"
        );
    }
}
