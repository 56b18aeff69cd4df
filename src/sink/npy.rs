//! NPY (NumPy format v1.0) files, one per channel, for ML users: `np.load` gives an (H, W)
//! C-order array per channel, with the header padded to 64 bytes exactly as NumPy writes it.
//!
//! Hand-written on purpose: the format is a magic, a length and one Python dict literal, and
//! the crate that writes it (npyz) aligns data to 16 bytes, not NumPy's 64, while pulling in a
//! Python-literal parser and big integers the daemon has no other use for.

use std::io::Write;
use std::path::Path;

use super::{EncodeError, SinkError, StreamError, check_len, pixel_count, write_atomic};
use crate::fuse::frame::FusedFrame;
use crate::scan::Scan;

const MAGIC: &[u8] = b"\x93NUMPY\x01\x00";
/// NumPy pads so that data starts on a multiple of this (`numpy.lib.format.ARRAY_ALIGN`).
const ARRAY_ALIGN: usize = 64;
/// NumPy leaves room after the dict for the first axis to grow to this many digits
/// (`GROWTH_AXIS_MAX_DIGITS`), so that an appending writer can rewrite the header in place.
const GROWTH_AXIS_MAX_DIGITS: usize = 21;

/// One channel's pixels, typed as they are stored.
#[derive(Clone, Copy, Debug)]
pub enum NpyChannel<'a> {
    F32(&'a [f32]),
    U32(&'a [u32]),
    U16(&'a [u16]),
    U8(&'a [u8]),
}

impl NpyChannel<'_> {
    /// NumPy's `dtype.str`: little-endian, or `|` where byte order does not apply.
    pub fn descr(&self) -> &'static str {
        match self {
            NpyChannel::F32(_) => "<f4",
            NpyChannel::U32(_) => "<u4",
            NpyChannel::U16(_) => "<u2",
            NpyChannel::U8(_) => "|u1",
        }
    }

    pub fn len(&self) -> usize {
        match self {
            NpyChannel::F32(v) => v.len(),
            NpyChannel::U32(v) => v.len(),
            NpyChannel::U16(v) => v.len(),
            NpyChannel::U8(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn extend_le(&self, out: &mut Vec<u8>) {
        match self {
            NpyChannel::F32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            NpyChannel::U32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            NpyChannel::U16(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            NpyChannel::U8(v) => out.extend_from_slice(v),
        }
    }
}

/// The channels of a fused frame under their file names: x, y, z, range (metres), signal,
/// reflectivity, near_ir as `<f4` (NaN where empty), t as `<u4` ns, source and mask as `|u1`.
pub fn fused_channels(frame: &FusedFrame) -> [(&'static str, NpyChannel<'_>); 10] {
    [
        ("x", NpyChannel::F32(&frame.x)),
        ("y", NpyChannel::F32(&frame.y)),
        ("z", NpyChannel::F32(&frame.z)),
        ("range", NpyChannel::F32(&frame.range_m)),
        ("signal", NpyChannel::F32(&frame.signal)),
        ("reflectivity", NpyChannel::F32(&frame.reflectivity)),
        ("near_ir", NpyChannel::F32(&frame.near_ir)),
        ("t", NpyChannel::U32(&frame.t_rel_ns)),
        ("source", NpyChannel::U8(&frame.source)),
        ("mask", NpyChannel::U8(&frame.mask)),
    ]
}

/// The channels of a scan under their file names: x, y, z as `<f4` metres (NaN = no return),
/// range_mm as `<u4` millimetres (0 = no return; the name carries the unit because the fused
/// `range` is float metres), signal, reflectivity, near_ir as `<u2`, t as `<u4` ns.
pub fn scan_channels(scan: &Scan) -> [(&'static str, NpyChannel<'_>); 8] {
    [
        ("x", NpyChannel::F32(&scan.x)),
        ("y", NpyChannel::F32(&scan.y)),
        ("z", NpyChannel::F32(&scan.z)),
        ("range_mm", NpyChannel::U32(&scan.range_mm)),
        ("signal", NpyChannel::U16(&scan.signal)),
        ("reflectivity", NpyChannel::U16(&scan.reflectivity)),
        ("near_ir", NpyChannel::U16(&scan.near_ir)),
        ("t", NpyChannel::U32(&scan.t_rel_ns)),
    ]
}

/// Encodes (H, W) arrays as NPY; keep one per sink so its buffer is reused.
#[derive(Debug, Default)]
pub struct NpyWriter {
    buf: Vec<u8>,
}

impl NpyWriter {
    pub fn new() -> Self {
        Self::default()
    }

    /// The whole `.npy` file of one `height x width` channel, valid until the next call.
    pub fn encode(
        &mut self,
        name: &'static str,
        height: usize,
        width: usize,
        channel: NpyChannel<'_>,
    ) -> Result<&[u8], EncodeError> {
        let n = pixel_count("NPY", height, width)?;
        check_len(name, channel.len(), n)?;
        self.buf.clear();
        write_header(&mut self.buf, channel.descr(), height, width);
        channel.extend_le(&mut self.buf);
        Ok(&self.buf)
    }

    /// Encodes one channel and writes it to `out` in one `write_all`.
    pub fn write<W: Write>(
        &mut self,
        name: &'static str,
        height: usize,
        width: usize,
        channel: NpyChannel<'_>,
        out: &mut W,
    ) -> Result<(), StreamError> {
        out.write_all(self.encode(name, height, width, channel)?)?;
        Ok(())
    }

    /// Writes one channel to `path` atomically (see [`write_atomic`]).
    pub fn write_file(
        &mut self,
        name: &'static str,
        height: usize,
        width: usize,
        channel: NpyChannel<'_>,
        path: &Path,
    ) -> Result<(), SinkError> {
        let bytes = self
            .encode(name, height, width, channel)
            .map_err(|e| SinkError::encode(path, e))?;
        write_atomic(path, bytes)
    }
}

/// Appends the v1.0 header of a C-order (height, width) array, byte-identical to
/// `numpy.save` (NumPy 2.x): dict, growth spaces, padding to 64, newline.
fn write_header(out: &mut Vec<u8>, descr: &str, height: usize, width: usize) {
    let first_axis = height.to_string();
    let mut dict = format!(
        "{{'descr': '{descr}', 'fortran_order': False, 'shape': ({first_axis}, {width}), }}"
    );
    dict.extend(std::iter::repeat_n(
        ' ',
        GROWTH_AXIS_MAX_DIGITS.saturating_sub(first_axis.len()),
    ));
    let with_newline = dict.len() + 1;
    // As NumPy: a header already on the boundary still gets a full 64 bytes of padding.
    let pad = ARRAY_ALIGN - (MAGIC.len() + 2 + with_newline) % ARRAY_ALIGN;
    let header_len = with_newline + pad;
    out.extend_from_slice(MAGIC);
    // A 2-D dict is < 150 bytes, far below v1.0's u16 limit.
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend(std::iter::repeat_n(b' ', pad));
    out.push(b'\n');
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sink::testutil::{NpyFile, fused_frame, scan};

    /// `np.save(f, np.zeros((2, 3), np.float32))` with NumPy 2.4.6: the first 128 bytes.
    const NUMPY_F4_2X3: &[u8] = b"\x93NUMPY\x01\x00v\x00{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }                                                          \n";
    /// `np.save(f, np.zeros((64, 1024), np.uint8))` with NumPy 2.4.6: the first 128 bytes.
    const NUMPY_U1_64X1024: &[u8] = b"\x93NUMPY\x01\x00v\x00{'descr': '|u1', 'fortran_order': False, 'shape': (64, 1024), }                                                      \n";

    #[test]
    fn header_is_byte_identical_to_numpy() {
        let mut out = Vec::new();
        write_header(&mut out, "<f4", 2, 3);
        assert_eq!(out, NUMPY_F4_2X3);
        out.clear();
        write_header(&mut out, "|u1", 64, 1024);
        assert_eq!(out, NUMPY_U1_64X1024);
    }

    #[test]
    fn header_is_64_aligned_for_any_shape() {
        for (h, w) in [
            (0, 0),
            (1, 1),
            (128, 2048),
            (123_456_789, 7),
            (1, 10_000_000_000),
        ] {
            let mut out = Vec::new();
            write_header(&mut out, "<u4", h, w);
            assert_eq!(out.len() % 64, 0, "{h}x{w}");
            let parsed = NpyFile::parse(&out).unwrap();
            assert_eq!(parsed.shape, vec![h, w]);
            assert_eq!(parsed.data_offset, out.len());
        }
    }

    #[test]
    fn fused_channels_parse_back_with_shape_dtype_and_data() {
        let frame = fused_frame(3, 5);
        let mut w = NpyWriter::new();
        for (name, channel) in fused_channels(&frame) {
            let file = NpyFile::parse(w.encode(name, 3, 5, channel).unwrap()).unwrap();
            assert_eq!(file.shape, vec![3, 5], "{name}");
            assert!(!file.fortran_order);
            assert_eq!(file.data_offset % 64, 0);
            assert_eq!(file.descr, channel.descr());
            let mut expected = Vec::new();
            channel.extend_le(&mut expected);
            assert_eq!(file.data, expected, "{name}");
        }
        let descrs: Vec<_> = fused_channels(&frame)
            .iter()
            .map(|(n, c)| (*n, c.descr()))
            .collect();
        assert_eq!(descrs[3], ("range", "<f4"));
        assert_eq!(descrs[7], ("t", "<u4"));
        assert_eq!(descrs[9], ("mask", "|u1"));
    }

    #[test]
    fn data_is_little_endian_c_order_and_keeps_nan() {
        let frame = fused_frame(2, 3);
        let mut w = NpyWriter::new();
        let file = NpyFile::parse(w.encode("x", 2, 3, NpyChannel::F32(&frame.x)).unwrap()).unwrap();
        let values: Vec<f32> = file
            .data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        // Row-major: element (1, 2) is the last one.
        assert_eq!(values[5].to_bits(), frame.x[5].to_bits());
        assert!(values[0].is_nan(), "pixel 0 of the test frame is empty");
    }

    #[test]
    fn scan_range_is_u4_millimetres() {
        let s = scan(2, 4);
        let (name, channel) = scan_channels(&s)[3];
        assert_eq!((name, channel.descr()), ("range_mm", "<u4"));
        let file = NpyFile::parse(NpyWriter::new().encode(name, 2, 4, channel).unwrap()).unwrap();
        let mm: Vec<u32> = file
            .data
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        assert_eq!(mm, s.range_mm);
    }

    #[test]
    fn wrong_length_is_a_shape_error_naming_the_channel() {
        let frame = fused_frame(2, 2);
        let err = NpyWriter::new()
            .encode("signal", 2, 3, NpyChannel::F32(&frame.signal))
            .unwrap_err();
        assert!(
            matches!(
                err,
                EncodeError::Shape {
                    channel: "signal",
                    got: 4,
                    expected: 6
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn file_write_goes_to_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.npy");
        let frame = fused_frame(2, 2);
        let mut w = NpyWriter::new();
        w.write_file("mask", 2, 2, NpyChannel::U8(&frame.mask), &path)
            .unwrap();
        let file = NpyFile::parse(&std::fs::read(&path).unwrap()).unwrap();
        assert_eq!(file.descr, "|u1");
        assert_eq!(file.data, frame.mask);
    }
}
