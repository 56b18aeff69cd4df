//! LVX v1.1 recordings as replay input: each package becomes the datagram the device would
//! have sent, so the rest of the path is the live one. LVX keeps no receive times, so a
//! package is "received" at its own stamp when that is an absolute clock (PTP, GPS/UTC)
//! and at its frame's start (frame index x frame duration) otherwise. Device `i` of the
//! file sends to port 56001 + i (the SDK's numbering) from 0.0.0.0, points from port 60001
//! and IMU from 60003, as a directly wired device does.

use std::net::{Ipv4Addr, SocketAddr};
use std::path::Path;
use std::sync::Arc;

use twinfuse_livox::lvx::v1::LvxFile;
use twinfuse_livox::{ClockKind, DataPacket, DataType, LvxError, SensorTime};

use super::capture::{CaptureError, CaptureStats};
use super::records::RecordError;
use super::{Datagram, DatagramOrigin};
use crate::time::Timestamp;

const POINT_SRC_PORT: u16 = 60001;
const IMU_SRC_PORT: u16 = 60003;
const FIRST_DATA_PORT: u16 = 56001;

/// True for a file named `*.lvx`.
pub fn is_lvx(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("lvx"))
}

fn lvx_error(file: &Arc<Path>, e: LvxError) -> CaptureError {
    let offset = match e {
        LvxError::Incomplete { offset, .. }
        | LvxError::FrameOffsets { offset, .. }
        | LvxError::Package { offset, .. } => offset,
        LvxError::Signature => 0,
        LvxError::Version { .. } => 16,
    };
    CaptureError {
        file: file.clone(),
        error: RecordError::Lvx { offset, source: e },
    }
}

/// Walks the file, handing each datagram (or error) to `emit` until it returns false.
/// A broken frame chain ends the walk; a bad package ends only its frame.
pub fn read_lvx(
    path: &Path,
    mut emit: impl FnMut(Result<(Datagram, DatagramOrigin), CaptureError>) -> bool,
) -> CaptureStats {
    let file: Arc<Path> = path.into();
    let mut stats = CaptureStats::default();
    let buf = match std::fs::read(path) {
        Ok(b) => b,
        Err(source) => {
            emit(Err(CaptureError {
                file,
                error: RecordError::Io { offset: 0, source },
            }));
            return stats;
        }
    };
    let lvx = match LvxFile::parse(&buf) {
        Ok(f) => f,
        Err(e) => {
            emit(Err(lvx_error(&file, e)));
            return stats;
        }
    };
    let frame_ns = i64::from(lvx.header.frame_duration_ms) * 1_000_000;
    for frame in lvx.frames() {
        let (header, packages) = match frame {
            Ok(f) => f,
            Err(e) => {
                emit(Err(lvx_error(&file, e)));
                break;
            }
        };
        let frame_start = Timestamp::from_ns(
            i64::try_from(header.index).unwrap_or(i64::MAX / frame_ns.max(1)) * frame_ns,
        );
        for package in packages {
            stats.records += 1;
            let p = match package {
                Ok(p) => p,
                Err(e) => {
                    stats.malformed += 1;
                    if !emit(Err(lvx_error(&file, e))) {
                        return stats;
                    }
                    continue;
                }
            };
            let (src_port, host_rx) = match DataPacket::new_checked(p.packet) {
                Ok(pkt) => {
                    let src = if pkt.data_type() == DataType::Imu {
                        IMU_SRC_PORT
                    } else {
                        POINT_SRC_PORT
                    };
                    let t = SensorTime::decode(pkt.timestamp_type(), pkt.timestamp_raw()).ok();
                    (src, receive_time(t, frame_start))
                }
                // The decoder names what is wrong with it.
                Err(_) => (POINT_SRC_PORT, frame_start),
            };
            let port = FIRST_DATA_PORT.saturating_add(u16::from(p.device_index));
            let d = Datagram {
                src: SocketAddr::new(Ipv4Addr::UNSPECIFIED.into(), src_port),
                dst: SocketAddr::new(Ipv4Addr::UNSPECIFIED.into(), port),
                host_rx,
                payload: p.packet.to_vec(),
            };
            let origin = DatagramOrigin::Capture {
                file: file.clone(),
                record: stats.records,
                offset: p.offset,
            };
            stats.datagrams += 1;
            if !emit(Ok((d, origin))) {
                return stats;
            }
        }
    }
    stats
}

fn receive_time(t: Option<SensorTime>, frame_start: Timestamp) -> Timestamp {
    match t {
        Some(t) if matches!(t.clock, ClockKind::Ptp | ClockKind::GpsUtc) => {
            i64::try_from(t.ns).map_or(frame_start, Timestamp::from_unix_utc_ns)
        }
        _ => frame_start,
    }
}
