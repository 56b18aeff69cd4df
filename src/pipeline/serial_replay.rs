//! Raw serial logs (Xsens MT binary, .ubx) through the live path: each log is cut into
//! chunks that enter [`Processor::handle_serial`] where a port's reads would. Raw logs have
//! no receive times, so their samples are stamped by the devices' own GNSS/UTC time only.
//! Several logs are interleaved by their newest sample time, so the order stage sees them
//! side by side as it would live.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::config::SerialKind;
use crate::ingest::SerialChunk;

use super::processor::Processor;

/// Chunk size of raw-log replay (any size gives the same output).
pub const LOG_CHUNK: usize = 4096;

#[derive(Debug, thiserror::Error)]
pub enum SerialLogError {
    #[error("--serial `{arg}`: expected NAME=FILE")]
    Syntax { arg: String },
    #[error("--serial `{name}`: no [[serial]] device of that name in the config")]
    UnknownDevice { name: String },
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// A raw log and the device (index into the config's `[[serial]]`) it was recorded from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SerialLog {
    pub device: usize,
    pub path: PathBuf,
}

/// Parses `NAME=FILE` against the device names of the config.
pub fn parse_serial_arg(arg: &str, names: &[&str]) -> Result<SerialLog, SerialLogError> {
    let Some((name, file)) = arg
        .split_once('=')
        .filter(|(n, f)| !n.is_empty() && !f.is_empty())
    else {
        return Err(SerialLogError::Syntax { arg: arg.into() });
    };
    let device = names
        .iter()
        .position(|n| *n == name)
        .ok_or_else(|| SerialLogError::UnknownDevice { name: name.into() })?;
    Ok(SerialLog {
        device,
        path: file.into(),
    })
}

/// Feeds every log through `p` in chunks of `chunk` bytes. The processor is not finished:
/// the caller goes on (captures) or calls `finish`.
pub fn feed_serial_logs(
    p: &mut Processor,
    logs: &[SerialLog],
    chunk: usize,
) -> Result<(), SerialLogError> {
    let chunk = chunk.max(1);
    let mut data = Vec::with_capacity(logs.len());
    for log in logs {
        let bytes = std::fs::read(&log.path).map_err(|source| SerialLogError::Read {
            path: log.path.clone(),
            source,
        })?;
        data.push((bytes, 0usize));
        p.serial_mut().expect_log(log.device);
    }
    for (log, (bytes, _)) in logs.iter().zip(&data) {
        if bytes.is_empty() {
            p.serial_log_done(log.device);
        }
    }
    loop {
        // The log whose device is furthest behind in sample time goes next (no time yet
        // counts as furthest behind); ties by position.
        let next = data
            .iter()
            .enumerate()
            .filter(|(_, (bytes, at))| *at < bytes.len())
            .min_by_key(|(i, _)| (p.serial().newest_stamp(logs[*i].device), *i))
            .map(|(i, _)| i);
        let Some(i) = next else { break };
        let (bytes, at) = &mut data[i];
        let end = (*at + chunk).min(bytes.len());
        let piece = SerialChunk {
            host_rx: None,
            offset: *at as u64,
            session: 1,
            bytes: bytes[*at..end].to_vec(),
        };
        *at = end;
        let done = end == bytes.len();
        p.handle_serial(logs[i].device, &piece, Duration::ZERO);
        if done {
            p.serial_log_done(logs[i].device);
        }
    }
    Ok(())
}

/// What kind of raw log a file is: by content (a checksum-valid Xbus message or UBX frame
/// in the first 4 KiB), else by extension (`.ubx`). `None` for anything else (pcap, ...).
pub fn detect_serial_log(path: &Path) -> Option<SerialKind> {
    use std::io::Read;
    let mut head = Vec::with_capacity(4096);
    let file = std::fs::File::open(path).ok()?;
    file.take(4096).read_to_end(&mut head).ok()?;
    let is_pcap = matches!(
        head.get(..4),
        Some([0xd4, 0xc3, 0xb2, 0xa1] | [0xa1, 0xb2, 0xc3, 0xd4] | [0x4d, 0x3c, 0xb2, 0xa1])
            | Some([0xa1, 0xb2, 0x3c, 0x4d] | [0x0a, 0x0d, 0x0d, 0x0a])
    );
    if is_pcap {
        return None;
    }
    let mut deframer = twinfuse_xsens::Deframer::new();
    let mut xbus = 0;
    let mut messages = deframer.push(&head);
    while let Some(e) = messages.next() {
        if matches!(e, twinfuse_xsens::Event::Message { .. }) {
            xbus += 1;
        }
    }
    // Either protocol can fake the other's frame by chance; the one with more wins.
    let ubx = ubx_frames(&head);
    if xbus >= 2 && xbus > ubx {
        return Some(SerialKind::Xsens);
    }
    let ubx_name = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ubx"));
    (ubx > 0 || ubx_name).then_some(SerialKind::Ublox)
}

/// UBX frames with a valid checksum in `b`, as the u-blox driver's demux finds them.
fn ubx_frames(b: &[u8]) -> usize {
    let mut d = twinfuse_ubx::Demuxer::new();
    d.push(b);
    let mut n = 0;
    while let Some(e) = d.next() {
        if matches!(e, twinfuse_ubx::Event::Frame(twinfuse_ubx::Frame::Ubx(_))) {
            n += 1;
        }
    }
    n
}
