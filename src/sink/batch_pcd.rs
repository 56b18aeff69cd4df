//! Unorganized binary PCD v0.7 files (HEIGHT 1) of Livox frames ([`PointBatch`]), which PCL
//! and Open3D open. Fields, little-endian and packed: `x y z` F4 metres in the vehicle frame,
//! `reflectivity tag echo line` U1, `t` U4 ns after the frame stamp. The stamp goes into a
//! second comment line, as for the organized files.

use std::io::Write;
use std::path::Path;

use super::{EncodeError, SinkError, check_len, write_atomic};
use crate::batch::PointBatch;

/// Bytes per point: x y z (4 each) + reflectivity tag echo line (1 each) + t (4).
pub const BATCH_POINT_SIZE: usize = 3 * 4 + 4 + 4;

const FIELDS: &str = "FIELDS x y z reflectivity tag echo line t\n\
                      SIZE 4 4 4 1 1 1 1 4\n\
                      TYPE F F F U U U U U\n\
                      COUNT 1 1 1 1 1 1 1 1\n";

/// Encodes Livox frames; one per sink so the buffer is reused.
#[derive(Debug, Default)]
pub struct BatchPcdWriter {
    buf: Vec<u8>,
}

impl BatchPcdWriter {
    pub fn new() -> Self {
        Self::default()
    }

    /// The whole PCD file of `b`, valid until the next call.
    pub fn encode(&mut self, b: &PointBatch) -> Result<&[u8], EncodeError> {
        let n = b.len();
        check_len("y", b.y.len(), n)?;
        check_len("z", b.z.len(), n)?;
        check_len("reflectivity", b.reflectivity.len(), n)?;
        check_len("tag", b.tag.len(), n)?;
        check_len("echo", b.echo.len(), n)?;
        check_len("line", b.line.len(), n)?;
        check_len("t_rel_ns", b.t_rel_ns.len(), n)?;
        self.buf.clear();
        // Writing into a Vec cannot fail.
        let _ = write!(
            self.buf,
            "# .PCD v0.7 - Point Cloud Data file format\n\
             # twinfuse points sensor={} seq={} period_ns={} stamp_tai_ns={} sigma_ns={} clock={}\n\
             VERSION 0.7\n\
             {FIELDS}\
             WIDTH {n}\n\
             HEIGHT 1\n\
             VIEWPOINT 0 0 0 1 0 0 0\n\
             POINTS {n}\n\
             DATA binary\n",
            b.sensor,
            b.seq,
            b.period_ns,
            b.stamp.t.ns(),
            b.stamp.sigma_ns,
            b.stamp.source.as_str(),
        );
        self.buf.reserve(n * BATCH_POINT_SIZE);
        for i in 0..n {
            self.buf.extend_from_slice(&b.x[i].to_le_bytes());
            self.buf.extend_from_slice(&b.y[i].to_le_bytes());
            self.buf.extend_from_slice(&b.z[i].to_le_bytes());
            self.buf
                .extend_from_slice(&[b.reflectivity[i], b.tag[i], b.echo[i], b.line[i]]);
            self.buf.extend_from_slice(&b.t_rel_ns[i].to_le_bytes());
        }
        Ok(&self.buf)
    }

    /// Writes `b` to `path` atomically.
    pub fn write_file(&mut self, b: &PointBatch, path: &Path) -> Result<(), SinkError> {
        let bytes = self.encode(b).map_err(|e| SinkError::encode(path, e))?;
        write_atomic(path, bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::{ClockSource, Stamp, Timestamp};

    #[test]
    fn header_and_body_size() {
        let mut b = PointBatch::new(
            2,
            7,
            Stamp::new(Timestamp::from_ns(1_000), 50, ClockSource::Ptp),
            100_000_000,
        );
        for k in 0..3u8 {
            b.x.push(f32::from(k));
            b.y.push(1.5);
            b.z.push(-2.0);
            b.reflectivity.push(k);
            b.tag.push(0x10);
            b.echo.push(0);
            b.line.push(k);
            b.t_rel_ns.push(u32::from(k) * 4167);
        }
        let mut w = BatchPcdWriter::new();
        let bytes = w.encode(&b).unwrap().to_vec();
        let text = String::from_utf8_lossy(&bytes);
        let header_end = text.find("DATA binary\n").unwrap() + "DATA binary\n".len();
        assert!(text.contains("# twinfuse points sensor=2 seq=7 period_ns=100000000 stamp_tai_ns=1000 sigma_ns=50 clock=ptp\n"));
        assert!(text.contains("WIDTH 3\nHEIGHT 1\n"));
        assert_eq!(bytes.len() - header_end, 3 * BATCH_POINT_SIZE);
        let p2 = &bytes[header_end + 2 * BATCH_POINT_SIZE..];
        assert_eq!(f32::from_le_bytes(p2[0..4].try_into().unwrap()), 2.0);
        assert_eq!(&p2[12..16], &[2, 0x10, 0, 2]);
        assert_eq!(u32::from_le_bytes(p2[16..20].try_into().unwrap()), 8334);
        b.tag.pop();
        assert!(matches!(
            w.encode(&b),
            Err(EncodeError::Shape { channel: "tag", .. })
        ));
    }
}
