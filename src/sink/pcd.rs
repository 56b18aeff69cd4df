//! Organized binary PCD v0.7 files (WIDTH = columns, HEIGHT = rows) that PCL and Open3D
//! open, for scans and fused frames. A frame is encoded into one reused buffer and leaves in
//! a single `write_all`, so a 64 x 1024 frame costs one memory pass and one system call.
//!
//! Fields, all little-endian, packed without padding:
//! - [`Scan`]: `x y z` F4 metres (NaN = no return), `range` U4 millimetres (0 = no return;
//!   kept integral as in ouster-ros so the sensor's value survives unrounded), `signal`,
//!   `reflectivity`, `near_ir` U2, `t` U4 nanoseconds after the frame stamp.
//! - [`FusedFrame`]: `x y z range signal reflectivity near_ir` F4 (metres for x..range, NaN
//!   where empty), `t` U4 ns after the frame stamp, `source` U1 (index into the frame's
//!   inputs, 255 = none), `mask` U1 (0 empty, 1 measured, 2 filled).
//!
//! The frame stamp goes into a second comment line (`# twinfuse ...`), which PCL and Open3D
//! skip, so `t` can be put back on the common timebase.

use std::io::Write;
use std::path::Path;

use super::{EncodeError, SinkError, StreamError, check_len, pixel_count, write_atomic};
use crate::fuse::frame::FusedFrame;
use crate::scan::Scan;
use crate::time::Stamp;

/// Bytes per point of a scan file: x y z range(4 each) + signal reflectivity near_ir (2) + t (4).
pub const SCAN_POINT_SIZE: usize = 4 * 4 + 3 * 2 + 4;
/// Bytes per point of a fused file: seven F4 channels + t (4) + source, mask (1).
pub const FUSED_POINT_SIZE: usize = 7 * 4 + 4 + 2;

const SCAN_FIELDS: &str = "FIELDS x y z range signal reflectivity near_ir t\n\
                           SIZE 4 4 4 4 2 2 2 4\n\
                           TYPE F F F U U U U U\n\
                           COUNT 1 1 1 1 1 1 1 1\n";
const FUSED_FIELDS: &str = "FIELDS x y z range signal reflectivity near_ir t source mask\n\
                            SIZE 4 4 4 4 4 4 4 4 1 1\n\
                            TYPE F F F F F F F U U U\n\
                            COUNT 1 1 1 1 1 1 1 1 1 1\n";

/// Encodes frames as PCD; keep one per sink so its buffer is reused frame after frame.
#[derive(Debug, Default)]
pub struct PcdWriter {
    buf: Vec<u8>,
}

impl PcdWriter {
    pub fn new() -> Self {
        Self::default()
    }

    /// The whole PCD file of `scan`, valid until the next call.
    pub fn encode_scan(&mut self, scan: &Scan) -> Result<&[u8], EncodeError> {
        let n = pixel_count("PCD", scan.height, scan.width)?;
        check_len("x", scan.x.len(), n)?;
        check_len("y", scan.y.len(), n)?;
        check_len("z", scan.z.len(), n)?;
        check_len("range_mm", scan.range_mm.len(), n)?;
        check_len("signal", scan.signal.len(), n)?;
        check_len("reflectivity", scan.reflectivity.len(), n)?;
        check_len("near_ir", scan.near_ir.len(), n)?;
        check_len("t_rel_ns", scan.t_rel_ns.len(), n)?;

        self.header(
            format_args!("scan sensor={} frame_id={}", scan.sensor, scan.frame_id),
            &scan.stamp,
            SCAN_FIELDS,
            scan.width,
            scan.height,
        );
        let body = self.body(n, SCAN_POINT_SIZE);
        let (x, y, z) = (&scan.x[..n], &scan.y[..n], &scan.z[..n]);
        let (range, t) = (&scan.range_mm[..n], &scan.t_rel_ns[..n]);
        let (sig, refl, nir) = (
            &scan.signal[..n],
            &scan.reflectivity[..n],
            &scan.near_ir[..n],
        );
        for (i, p) in body.chunks_exact_mut(SCAN_POINT_SIZE).enumerate() {
            p[0..4].copy_from_slice(&x[i].to_le_bytes());
            p[4..8].copy_from_slice(&y[i].to_le_bytes());
            p[8..12].copy_from_slice(&z[i].to_le_bytes());
            p[12..16].copy_from_slice(&range[i].to_le_bytes());
            p[16..18].copy_from_slice(&sig[i].to_le_bytes());
            p[18..20].copy_from_slice(&refl[i].to_le_bytes());
            p[20..22].copy_from_slice(&nir[i].to_le_bytes());
            p[22..26].copy_from_slice(&t[i].to_le_bytes());
        }
        Ok(&self.buf)
    }

    /// The whole PCD file of `frame`, valid until the next call.
    pub fn encode_fused(&mut self, frame: &FusedFrame) -> Result<&[u8], EncodeError> {
        let n = pixel_count("PCD", frame.height, frame.width)?;
        check_len("x", frame.x.len(), n)?;
        check_len("y", frame.y.len(), n)?;
        check_len("z", frame.z.len(), n)?;
        check_len("range_m", frame.range_m.len(), n)?;
        check_len("signal", frame.signal.len(), n)?;
        check_len("reflectivity", frame.reflectivity.len(), n)?;
        check_len("near_ir", frame.near_ir.len(), n)?;
        check_len("t_rel_ns", frame.t_rel_ns.len(), n)?;
        check_len("source", frame.source.len(), n)?;
        check_len("mask", frame.mask.len(), n)?;

        self.header(
            format_args!("fused seq={}", frame.seq),
            &frame.stamp,
            FUSED_FIELDS,
            frame.width,
            frame.height,
        );
        let body = self.body(n, FUSED_POINT_SIZE);
        let (x, y, z, range) = (
            &frame.x[..n],
            &frame.y[..n],
            &frame.z[..n],
            &frame.range_m[..n],
        );
        let (sig, refl, nir) = (
            &frame.signal[..n],
            &frame.reflectivity[..n],
            &frame.near_ir[..n],
        );
        let (t, source, mask) = (&frame.t_rel_ns[..n], &frame.source[..n], &frame.mask[..n]);
        for (i, p) in body.chunks_exact_mut(FUSED_POINT_SIZE).enumerate() {
            p[0..4].copy_from_slice(&x[i].to_le_bytes());
            p[4..8].copy_from_slice(&y[i].to_le_bytes());
            p[8..12].copy_from_slice(&z[i].to_le_bytes());
            p[12..16].copy_from_slice(&range[i].to_le_bytes());
            p[16..20].copy_from_slice(&sig[i].to_le_bytes());
            p[20..24].copy_from_slice(&refl[i].to_le_bytes());
            p[24..28].copy_from_slice(&nir[i].to_le_bytes());
            p[28..32].copy_from_slice(&t[i].to_le_bytes());
            p[32] = source[i];
            p[33] = mask[i];
        }
        Ok(&self.buf)
    }

    /// Encodes `scan` and writes it to `out` in one `write_all` (flushing is the caller's).
    pub fn write_scan<W: Write>(&mut self, scan: &Scan, out: &mut W) -> Result<(), StreamError> {
        out.write_all(self.encode_scan(scan)?)?;
        Ok(())
    }

    /// Encodes `frame` and writes it to `out` in one `write_all` (flushing is the caller's).
    pub fn write_fused<W: Write>(
        &mut self,
        frame: &FusedFrame,
        out: &mut W,
    ) -> Result<(), StreamError> {
        out.write_all(self.encode_fused(frame)?)?;
        Ok(())
    }

    /// Writes `scan` to `path` atomically (see [`write_atomic`]).
    pub fn write_scan_file(&mut self, scan: &Scan, path: &Path) -> Result<(), SinkError> {
        let bytes = self
            .encode_scan(scan)
            .map_err(|e| SinkError::encode(path, e))?;
        write_atomic(path, bytes)
    }

    /// Writes `frame` to `path` atomically (see [`write_atomic`]).
    pub fn write_fused_file(&mut self, frame: &FusedFrame, path: &Path) -> Result<(), SinkError> {
        let bytes = self
            .encode_fused(frame)
            .map_err(|e| SinkError::encode(path, e))?;
        write_atomic(path, bytes)
    }

    fn header(
        &mut self,
        what: std::fmt::Arguments<'_>,
        stamp: &Stamp,
        fields: &str,
        width: usize,
        height: usize,
    ) {
        self.buf.clear();
        // Writing into a Vec cannot fail.
        let _ = write!(
            self.buf,
            "# .PCD v0.7 - Point Cloud Data file format\n\
             # twinfuse {what} stamp_tai_ns={} sigma_ns={} clock={}\n\
             VERSION 0.7\n\
             {fields}\
             WIDTH {width}\n\
             HEIGHT {height}\n\
             VIEWPOINT 0 0 0 1 0 0 0\n\
             POINTS {}\n\
             DATA binary\n",
            stamp.t.ns(),
            stamp.sigma_ns,
            stamp.source.as_str(),
            width * height,
        );
    }

    /// Grows the buffer by `n` points and returns them; every byte is overwritten by the caller.
    fn body(&mut self, n: usize, point_size: usize) -> &mut [u8] {
        let start = self.buf.len();
        self.buf.resize(start + n * point_size, 0);
        &mut self.buf[start..]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuse::frame::mask;
    use crate::sink::testutil::{PcdCloud, fused_frame, scan};

    #[test]
    fn fused_header_is_exact_and_body_is_w_h_point_size() {
        let frame = fused_frame(4, 3);
        let mut w = PcdWriter::new();
        let bytes = w.encode_fused(&frame).unwrap().to_vec();
        let expected_header = format!(
            "# .PCD v0.7 - Point Cloud Data file format\n\
             # twinfuse fused seq=7 stamp_tai_ns={} sigma_ns=250 clock=ptp\n\
             VERSION 0.7\n\
             FIELDS x y z range signal reflectivity near_ir t source mask\n\
             SIZE 4 4 4 4 4 4 4 4 1 1\n\
             TYPE F F F F F F F U U U\n\
             COUNT 1 1 1 1 1 1 1 1 1 1\n\
             WIDTH 3\n\
             HEIGHT 4\n\
             VIEWPOINT 0 0 0 1 0 0 0\n\
             POINTS 12\n\
             DATA binary\n",
            frame.stamp.t.ns()
        );
        assert!(
            bytes.starts_with(expected_header.as_bytes()),
            "{}",
            String::from_utf8_lossy(&bytes)
        );
        assert_eq!(
            bytes.len(),
            expected_header.len() + 4 * 3 * FUSED_POINT_SIZE
        );
        assert_eq!(FUSED_POINT_SIZE, 34);
    }

    #[test]
    fn scan_header_is_exact_and_body_is_w_h_point_size() {
        let s = scan(2, 5);
        let mut w = PcdWriter::new();
        let bytes = w.encode_scan(&s).unwrap().to_vec();
        let expected_header = format!(
            "# .PCD v0.7 - Point Cloud Data file format\n\
             # twinfuse scan sensor=1 frame_id=99 stamp_tai_ns={} sigma_ns=1000 clock=gnss\n\
             VERSION 0.7\n\
             FIELDS x y z range signal reflectivity near_ir t\n\
             SIZE 4 4 4 4 2 2 2 4\n\
             TYPE F F F U U U U U\n\
             COUNT 1 1 1 1 1 1 1 1\n\
             WIDTH 5\n\
             HEIGHT 2\n\
             VIEWPOINT 0 0 0 1 0 0 0\n\
             POINTS 10\n\
             DATA binary\n",
            s.stamp.t.ns()
        );
        assert!(
            bytes.starts_with(expected_header.as_bytes()),
            "{}",
            String::from_utf8_lossy(&bytes)
        );
        assert_eq!(bytes.len(), expected_header.len() + 2 * 5 * SCAN_POINT_SIZE);
        assert_eq!(SCAN_POINT_SIZE, 26);
    }

    #[test]
    fn fused_round_trips_through_reader_with_nan_preserved() {
        let frame = fused_frame(6, 8);
        let mut w = PcdWriter::new();
        let cloud = PcdCloud::parse(w.encode_fused(&frame).unwrap()).unwrap();
        assert_eq!((cloud.width, cloud.height), (8, 6));
        let same_bits =
            |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same_bits(&cloud.f32s("x"), &frame.x));
        assert!(same_bits(&cloud.f32s("y"), &frame.y));
        assert!(same_bits(&cloud.f32s("z"), &frame.z));
        assert!(same_bits(&cloud.f32s("range"), &frame.range_m));
        assert!(same_bits(&cloud.f32s("signal"), &frame.signal));
        assert!(same_bits(&cloud.f32s("reflectivity"), &frame.reflectivity));
        assert!(same_bits(&cloud.f32s("near_ir"), &frame.near_ir));
        let as_u64 = |v: &[u32]| v.iter().map(|&x| u64::from(x)).collect::<Vec<_>>();
        assert_eq!(cloud.uints("t"), as_u64(&frame.t_rel_ns));
        assert_eq!(
            cloud.uints("source"),
            frame
                .source
                .iter()
                .map(|&s| u64::from(s))
                .collect::<Vec<_>>()
        );
        assert_eq!(
            cloud.uints("mask"),
            frame.mask.iter().map(|&m| u64::from(m)).collect::<Vec<_>>()
        );
        let empty = frame.mask.iter().position(|&m| m == mask::EMPTY).unwrap();
        assert!(cloud.f32s("x")[empty].is_nan() && cloud.f32s("range")[empty].is_nan());
    }

    #[test]
    fn scan_round_trips_through_reader() {
        let s = scan(4, 16);
        let mut w = PcdWriter::new();
        let cloud = PcdCloud::parse(w.encode_scan(&s).unwrap()).unwrap();
        assert_eq!((cloud.width, cloud.height), (16, 4));
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&cloud.f32s("x")), bits(&s.x));
        assert_eq!(bits(&cloud.f32s("z")), bits(&s.z));
        let widen16 = |v: &[u16]| v.iter().map(|&x| u64::from(x)).collect::<Vec<_>>();
        let widen32 = |v: &[u32]| v.iter().map(|&x| u64::from(x)).collect::<Vec<_>>();
        assert_eq!(cloud.uints("range"), widen32(&s.range_mm));
        assert_eq!(cloud.uints("signal"), widen16(&s.signal));
        assert_eq!(cloud.uints("reflectivity"), widen16(&s.reflectivity));
        assert_eq!(cloud.uints("near_ir"), widen16(&s.near_ir));
        assert_eq!(cloud.uints("t"), widen32(&s.t_rel_ns));
        let no_return = s.range_mm.iter().position(|&r| r == 0).unwrap();
        assert!(cloud.f32s("y")[no_return].is_nan());
    }

    #[test]
    fn mismatched_channel_is_a_shape_error() {
        let mut frame = fused_frame(2, 2);
        frame.mask.pop();
        let err = PcdWriter::new().encode_fused(&frame).unwrap_err();
        assert!(
            matches!(
                err,
                EncodeError::Shape {
                    channel: "mask",
                    got: 3,
                    expected: 4
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn buffer_is_reused_and_second_frame_is_not_polluted_by_the_first() {
        let mut w = PcdWriter::new();
        let big = w.encode_fused(&fused_frame(8, 8)).unwrap().len();
        let small_frame = fused_frame(1, 2);
        let small = w.encode_fused(&small_frame).unwrap().to_vec();
        assert!(small.len() < big);
        let mut fresh = PcdWriter::new();
        assert_eq!(small, fresh.encode_fused(&small_frame).unwrap());
    }

    #[test]
    fn file_write_is_atomic_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.pcd");
        let frame = fused_frame(3, 3);
        let mut w = PcdWriter::new();
        w.write_fused_file(&frame, &path).unwrap();
        let on_disk = std::fs::read(&path).unwrap();
        assert_eq!(on_disk, w.encode_fused(&frame).unwrap());
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("f.pcd")]);
    }

    #[test]
    fn stream_write_equals_encoded_bytes() {
        let s = scan(2, 3);
        let mut w = PcdWriter::new();
        let mut out = Vec::new();
        w.write_scan(&s, &mut out).unwrap();
        assert_eq!(out, w.encode_scan(&s).unwrap());
    }

    #[test]
    fn missing_directory_error_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gone").join("f.pcd");
        let err = PcdWriter::new()
            .write_scan_file(&scan(1, 1), &path)
            .unwrap_err();
        assert!(err.to_string().contains("gone"), "{err}");
    }
}
