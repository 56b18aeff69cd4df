//! The nav sink: every GNSS fix, attitude and IMU sample as one JSON object per line in
//! `<path>/nav.jsonl` (layout in docs/NAV.md), so a run can be checked with `jq` or a
//! notebook. Each line is flushed as written: the file is readable while the daemon runs.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::fuse::frame::FusedFrame;
use crate::nav::NavRecord;
use crate::scan::Scan;

use super::{FileOp, FrameSink, SinkError, create_dir};

pub const NAV_FILE: &str = "nav.jsonl";

pub struct NavJsonlSink {
    path: PathBuf,
    out: BufWriter<File>,
    line: Vec<u8>,
}

impl NavJsonlSink {
    /// Creates `dir` if needed and starts `dir/nav.jsonl` afresh.
    pub fn new(dir: &Path) -> Result<Self, SinkError> {
        create_dir(dir)?;
        let path = dir.join(NAV_FILE);
        let file = File::create(&path).map_err(|e| SinkError::io(FileOp::Create, &path, e))?;
        Ok(Self {
            path,
            out: BufWriter::new(file),
            line: Vec::with_capacity(512),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl FrameSink for NavJsonlSink {
    // Frames are routed by input; a `nav` sink is never sent one.
    fn write_fused(&mut self, _frame: &FusedFrame) -> Result<(), SinkError> {
        Ok(())
    }

    fn write_scan(&mut self, _scan: &Scan) -> Result<(), SinkError> {
        Ok(())
    }

    fn write_nav(&mut self, record: &NavRecord) -> Result<(), SinkError> {
        self.line.clear();
        let write = |e| SinkError::io(FileOp::Write, &self.path, e);
        serde_json::to_writer(&mut self.line, &record.json_line())
            .map_err(|e| write(std::io::Error::other(e)))?;
        self.line.push(b'\n');
        self.out.write_all(&self.line).map_err(write)?;
        self.out.flush().map_err(write)
    }
}
