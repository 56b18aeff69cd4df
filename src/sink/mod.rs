//! Sinks: where fused frames and scans leave the daemon as files (PCD, NPY, PNG).
//! Each sink runs on its own thread behind a bounded queue ([`SinkWorker`]), so a slow disk
//! drops and counts frames instead of stalling the processing loop.

pub mod batch_pcd;
pub mod directory;
pub mod jsonl;
pub mod npy;
pub mod pcd;
pub mod png;
pub mod worker;

#[cfg(test)]
mod testutil;

use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::batch::PointBatch;
use crate::fuse::frame::FusedFrame;
use crate::scan::Scan;

pub use directory::{DirectorySink, SinkFormats};
pub use jsonl::NavJsonlSink;
pub use npy::{NpyChannel, NpyWriter};
pub use pcd::PcdWriter;
pub use png::{IntensityChannel, PngOptions, PngRenderer, RangeStyle};
pub use worker::{DropPolicy, SinkStats, SinkWorker};

/// One frame on its way to the sinks; shared, so several sinks read one copy.
#[derive(Clone, Debug)]
pub enum SinkItem {
    Fused(Arc<FusedFrame>),
    Scan(Arc<Scan>),
    /// An unorganized Livox frame.
    Points(Arc<PointBatch>),
    Nav(Arc<crate::nav::NavRecord>),
}

/// A destination for frames. Runs on a [`SinkWorker`] thread, never on the loop.
pub trait FrameSink {
    fn write_fused(&mut self, frame: &FusedFrame) -> Result<(), SinkError>;
    fn write_scan(&mut self, scan: &Scan) -> Result<(), SinkError>;
    /// Unorganized frames; sinks that only take organized frames leave them alone.
    fn write_points(&mut self, _batch: &PointBatch) -> Result<(), SinkError> {
        Ok(())
    }

    /// Nav records go only to sinks of the `nav` input (the builder routes by input), so a
    /// frame sink never sees one.
    fn write_nav(&mut self, _record: &crate::nav::NavRecord) -> Result<(), SinkError> {
        Ok(())
    }

    fn write_item(&mut self, item: &SinkItem) -> Result<(), SinkError> {
        match item {
            SinkItem::Fused(frame) => self.write_fused(frame),
            SinkItem::Scan(scan) => self.write_scan(scan),
            SinkItem::Points(batch) => self.write_points(batch),
            SinkItem::Nav(record) => self.write_nav(record),
        }
    }
}

/// A frame that cannot be put into a file format as it is.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    #[error("channel `{channel}` has {got} values, expected {expected} (height x width)")]
    Shape {
        channel: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("{height} x {width} does not fit a {format} image")]
    Size {
        format: &'static str,
        height: usize,
        width: usize,
    },
    #[error("PNG encoding: {0}")]
    Png(#[from] ::png::EncodingError),
}

/// Writing an encoded frame to a caller's stream failed.
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    #[error(transparent)]
    Encode(#[from] EncodeError),
    #[error("writing to the output stream: {0}")]
    Io(#[from] io::Error),
}

/// What a file sink was doing when the file system said no.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileOp {
    CreateDir,
    Create,
    Write,
    Rename,
}

impl fmt::Display for FileOp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FileOp::CreateDir => "creating directory",
            FileOp::Create => "creating the temporary file for",
            FileOp::Write => "writing the temporary file for",
            FileOp::Rename => "renaming into",
        })
    }
}

/// A file sink failure; always names the file it was writing.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    #[error("encoding {}: {source}", path.display())]
    Encode {
        path: PathBuf,
        #[source]
        source: EncodeError,
    },
    #[error("{op} {}: {source}", path.display())]
    Io {
        op: FileOp,
        path: PathBuf,
        #[source]
        source: io::Error,
    },
}

impl SinkError {
    /// The file the sink was writing.
    pub fn path(&self) -> &Path {
        match self {
            SinkError::Encode { path, .. } | SinkError::Io { path, .. } => path,
        }
    }

    pub(crate) fn encode(path: &Path, source: EncodeError) -> Self {
        SinkError::Encode {
            path: path.to_path_buf(),
            source,
        }
    }

    fn io(op: FileOp, path: &Path, source: io::Error) -> Self {
        SinkError::Io {
            op,
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Checks that a channel holds exactly one value per pixel.
pub(crate) fn check_len(
    channel: &'static str,
    got: usize,
    expected: usize,
) -> Result<(), EncodeError> {
    if got == expected {
        Ok(())
    } else {
        Err(EncodeError::Shape {
            channel,
            got,
            expected,
        })
    }
}

/// Pixel count of an `height x width` frame, refusing sizes that overflow `usize`.
pub(crate) fn pixel_count(
    format: &'static str,
    height: usize,
    width: usize,
) -> Result<usize, EncodeError> {
    height.checked_mul(width).ok_or(EncodeError::Size {
        format,
        height,
        width,
    })
}

/// Writes `bytes` to `path` so that a reader sees either the old file or the whole new one:
/// the bytes go to a hidden temporary file in the same directory (same file system, so the
/// rename is atomic) which is then renamed over `path`. No fsync: the files are a recording,
/// and a sync per file at 20 Hz would tie the sink to the disk's flush latency; after a power
/// loss the newest files may be missing, never half-written under their final name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SinkError> {
    static TEMP_SERIAL: AtomicU64 = AtomicU64::new(0);
    let serial = TEMP_SERIAL.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    let temp = path.with_file_name(format!(".{name}.{}.{serial}.tmp", std::process::id()));

    let result = (|| {
        let mut file =
            std::fs::File::create(&temp).map_err(|e| SinkError::io(FileOp::Create, path, e))?;
        file.write_all(bytes)
            .map_err(|e| SinkError::io(FileOp::Write, path, e))?;
        drop(file);
        std::fs::rename(&temp, path).map_err(|e| SinkError::io(FileOp::Rename, path, e))
    })();
    if result.is_err() {
        // Best effort: the temporary may not even exist (e.g. the directory is gone).
        let _ = std::fs::remove_file(&temp);
    }
    result
}

/// Creates `dir` (and its parents) for a sink.
pub(crate) fn create_dir(dir: &Path) -> Result<(), SinkError> {
    std::fs::create_dir_all(dir).map_err(|e| SinkError::io(FileOp::CreateDir, dir, e))
}
