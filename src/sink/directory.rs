//! `DirectorySink`: writes each frame into one directory as PCD, NPY and/or PNG files,
//! each file atomically (temporary + rename), so a watcher never reads half a frame.
//!
//! File names, `{stem}` being `{prefix}{seq:06}` for a fused frame (its `seq`) and
//! `{prefix}s{sensor}_{n:06}` for a scan (`n` counts that sensor's scans reaching this sink;
//! the Ouster frame_id wraps at 65536, so it is kept in the PCD header comment instead):
//! `{stem}.pcd`, `{stem}_range.png`, `{stem}_intensity.png`, `{stem}_{channel}.npy` with the
//! channels of [`npy::fused_channels`] / [`npy::scan_channels`].

use std::path::{Path, PathBuf};

use super::batch_pcd::BatchPcdWriter;
use super::npy::{self, NpyWriter};
use super::pcd::PcdWriter;
use super::png::{PngOptions, PngRenderer};
use super::{FrameSink, SinkError, create_dir};
use crate::batch::PointBatch;
use crate::fuse::frame::FusedFrame;
use crate::scan::Scan;

/// Which files a [`DirectorySink`] writes per frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SinkFormats {
    pub pcd: bool,
    pub npy: bool,
    pub png: bool,
}

impl SinkFormats {
    pub const ALL: Self = Self {
        pcd: true,
        npy: true,
        png: true,
    };
}

/// Writes frames as files into one directory; see the module docs for the names.
#[derive(Debug)]
pub struct DirectorySink {
    dir: PathBuf,
    prefix: String,
    formats: SinkFormats,
    pcd: PcdWriter,
    npy: NpyWriter,
    png: PngRenderer,
    /// Scans seen per sensor, indexed by `SensorId`.
    scans_seen: Vec<u64>,
    batch_pcd: BatchPcdWriter,
}

impl DirectorySink {
    /// Creates `dir` (with parents) if needed. `prefix` is a plain file-name prefix.
    pub fn new(
        dir: impl Into<PathBuf>,
        prefix: impl Into<String>,
        formats: SinkFormats,
        png: PngOptions,
    ) -> Result<Self, SinkError> {
        let dir = dir.into();
        create_dir(&dir)?;
        Ok(Self {
            dir,
            prefix: prefix.into(),
            formats,
            pcd: PcdWriter::new(),
            npy: NpyWriter::new(),
            png: PngRenderer::new(png),
            scans_seen: Vec::new(),
            batch_pcd: BatchPcdWriter::new(),
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Path of the file of a fused frame `seq` with `suffix` (e.g. `.pcd`, `_range.png`).
    pub fn fused_path(&self, seq: u64, suffix: &str) -> PathBuf {
        self.dir.join(format!("{}{seq:06}{suffix}", self.prefix))
    }

    /// Path of the file of scan number `n` of `sensor` with `suffix`.
    pub fn scan_path(&self, sensor: u16, n: u64, suffix: &str) -> PathBuf {
        self.dir
            .join(format!("{}s{sensor}_{n:06}{suffix}", self.prefix))
    }
}

impl FrameSink for DirectorySink {
    /// `{prefix}s{sensor}_{seq:06}.pcd`, unorganized (only PCD takes unorganized points).
    fn write_points(&mut self, batch: &PointBatch) -> Result<(), SinkError> {
        if self.formats.pcd {
            let path = self.scan_path(batch.sensor, batch.seq, ".pcd");
            self.batch_pcd.write_file(batch, &path)?;
        }
        Ok(())
    }

    /// Stops at the first file that fails (the others would most likely fail alike).
    fn write_fused(&mut self, frame: &FusedFrame) -> Result<(), SinkError> {
        let (h, w) = (frame.height, frame.width);
        if self.formats.pcd {
            let path = self.fused_path(frame.seq, ".pcd");
            self.pcd.write_fused_file(frame, &path)?;
        }
        if self.formats.png {
            let path = self.fused_path(frame.seq, "_range.png");
            self.png.write_file(&path, |r| r.range_fused(frame))?;
            let path = self.fused_path(frame.seq, "_intensity.png");
            self.png.write_file(&path, |r| r.intensity_fused(frame))?;
        }
        if self.formats.npy {
            for (name, channel) in npy::fused_channels(frame) {
                let path = self.fused_path(frame.seq, &format!("_{name}.npy"));
                self.npy.write_file(name, h, w, channel, &path)?;
            }
        }
        Ok(())
    }

    fn write_scan(&mut self, scan: &Scan) -> Result<(), SinkError> {
        let sensor = usize::from(scan.sensor);
        if self.scans_seen.len() <= sensor {
            self.scans_seen.resize(sensor + 1, 0);
        }
        let n = self.scans_seen[sensor];
        self.scans_seen[sensor] += 1;

        let (h, w) = (scan.height, scan.width);
        if self.formats.pcd {
            let path = self.scan_path(scan.sensor, n, ".pcd");
            self.pcd.write_scan_file(scan, &path)?;
        }
        if self.formats.png {
            let path = self.scan_path(scan.sensor, n, "_range.png");
            self.png.write_file(&path, |r| r.range_scan(scan))?;
            let path = self.scan_path(scan.sensor, n, "_intensity.png");
            self.png.write_file(&path, |r| r.intensity_scan(scan))?;
        }
        if self.formats.npy {
            for (name, channel) in npy::scan_channels(scan) {
                let path = self.scan_path(scan.sensor, n, &format!("_{name}.npy"));
                self.npy.write_file(name, h, w, channel, &path)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sink::testutil::{NpyFile, PcdCloud, fused_frame, scan};
    use crate::sink::{DropPolicy, SinkItem, SinkStats, SinkWorker};
    use std::sync::Arc;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn fused_frame_writes_every_selected_file_under_its_name() {
        let dir = tempfile::tempdir().unwrap();
        let mut sink =
            DirectorySink::new(dir.path(), "run_", SinkFormats::ALL, PngOptions::default())
                .unwrap();
        let frame = fused_frame(4, 6);
        sink.write_fused(&frame).unwrap();
        let mut expected: Vec<String> = [
            "run_000007.pcd",
            "run_000007_range.png",
            "run_000007_intensity.png",
        ]
        .map(String::from)
        .to_vec();
        expected.extend(npy::fused_channels(&frame).map(|(n, _)| format!("run_000007_{n}.npy")));
        expected.sort();
        assert_eq!(names(dir.path()), expected);

        let cloud =
            PcdCloud::parse(&std::fs::read(dir.path().join("run_000007.pcd")).unwrap()).unwrap();
        assert_eq!((cloud.width, cloud.height), (6, 4));
        let t =
            NpyFile::parse(&std::fs::read(dir.path().join("run_000007_t.npy")).unwrap()).unwrap();
        assert_eq!((t.descr.as_str(), t.shape.as_slice()), ("<u4", &[4, 6][..]));
    }

    #[test]
    fn formats_select_files_and_scans_are_numbered_per_sensor() {
        let dir = tempfile::tempdir().unwrap();
        let formats = SinkFormats {
            pcd: true,
            ..Default::default()
        };
        let mut sink =
            DirectorySink::new(dir.path().join("a/b"), "", formats, PngOptions::default()).unwrap();
        let mut s = scan(2, 3);
        sink.write_scan(&s).unwrap();
        sink.write_scan(&s).unwrap();
        s.sensor = 0;
        sink.write_scan(&s).unwrap();
        assert_eq!(
            names(&dir.path().join("a/b")),
            ["s0_000000.pcd", "s1_000000.pcd", "s1_000001.pcd"]
        );
    }

    #[test]
    fn scan_png_and_npy_files_decode() {
        let dir = tempfile::tempdir().unwrap();
        let formats = SinkFormats {
            npy: true,
            png: true,
            pcd: false,
        };
        let mut sink = DirectorySink::new(dir.path(), "x", formats, PngOptions::default()).unwrap();
        sink.write_scan(&scan(3, 4)).unwrap();
        let range =
            NpyFile::parse(&std::fs::read(dir.path().join("xs1_000000_range_mm.npy")).unwrap())
                .unwrap();
        assert_eq!(
            (range.descr.as_str(), range.shape.as_slice()),
            ("<u4", &[3, 4][..])
        );
        let png = std::fs::read(dir.path().join("xs1_000000_intensity.png")).unwrap();
        let info = ::png::Decoder::new(std::io::Cursor::new(png))
            .read_info()
            .unwrap()
            .info()
            .clone();
        assert_eq!((info.width, info.height), (4, 3));
    }

    #[test]
    fn worker_counts_errors_when_the_directory_vanishes() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let sink = DirectorySink::new(&out, "", SinkFormats::ALL, PngOptions::default()).unwrap();
        let frame = Arc::new(fused_frame(2, 2));
        let worker = SinkWorker::spawn("dir", sink, 4, DropPolicy::DropNewest).unwrap();
        std::fs::remove_dir(&out).unwrap();
        assert!(worker.try_send(SinkItem::Fused(Arc::clone(&frame))));
        assert!(worker.try_send(SinkItem::Fused(frame)));
        assert_eq!(
            worker.close(),
            SinkStats {
                written: 0,
                dropped: 0,
                errors: 2
            }
        );
    }

    #[test]
    fn error_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let mut sink =
            DirectorySink::new(&out, "p", SinkFormats::ALL, PngOptions::default()).unwrap();
        std::fs::remove_dir(&out).unwrap();
        let err = sink.write_fused(&fused_frame(1, 1)).unwrap_err();
        assert_eq!(err.path(), out.join("p000007.pcd"));
        assert!(err.to_string().contains("p000007.pcd"), "{err}");
    }

    #[test]
    fn directory_under_a_file_cannot_be_created() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("f");
        std::fs::write(&file, b"").unwrap();
        let err = DirectorySink::new(
            file.join("sub"),
            "",
            SinkFormats::ALL,
            PngOptions::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("creating directory"), "{err}");
    }
}
