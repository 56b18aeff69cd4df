//! LVX v1.1 and LVX2 recordings as replay input: each package becomes the datagram the
//! device would have sent (LVX2's SDK 2 packages as SDK 1 type-2 packets), so the rest of
//! the path is the live one. LVX keeps no receive times, so a
//! package is "received" at its own stamp when that is an absolute clock (PTP, GPS/UTC)
//! and at its frame's start (frame index x frame duration) otherwise. Device `i` of the
//! file sends to port 56001 + i (the SDK's numbering) from 0.0.0.0, points from port 60001
//! and IMU from 60003, as a directly wired device does.

use std::net::{Ipv4Addr, SocketAddr};
use std::path::Path;
use std::sync::Arc;

use twinfuse_livox::lvx::v1::LvxFile;
use twinfuse_livox::lvx::v2::Lvx2File;
use twinfuse_livox::{ClockKind, DataPacket, DataType, LvxError, PackageFault, SensorTime};

use super::capture::{CaptureError, CaptureStats};
use super::records::RecordError;
use super::{Datagram, DatagramOrigin};
use crate::time::Timestamp;

const POINT_SRC_PORT: u16 = 60001;
const IMU_SRC_PORT: u16 = 60003;
const FIRST_DATA_PORT: u16 = 56001;

/// True for a file named `*.lvx` or `*.lvx2` (which of the two it is, its header says).
pub fn is_lvx(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("lvx") || e.eq_ignore_ascii_case("lvx2"))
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

/// One package on its way to becoming a datagram.
struct PackageOut<'a> {
    offset: u64,
    device_index: u16,
    packet: &'a [u8],
}

/// Walks the file (LVX v1.1 or LVX2, by its version field), handing each datagram (or
/// error) to `emit` until it returns false. A broken frame chain ends the walk; a bad
/// package ends only its frame.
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
    let mut walk = Walk {
        file,
        stats: &mut stats,
        emit: &mut emit,
    };
    if buf.get(16..20) == Some(&[2, 0, 0, 0]) {
        walk.lvx2(&buf);
    } else {
        walk.lvx1(&buf);
    }
    stats
}

struct Walk<'s, F> {
    file: Arc<Path>,
    stats: &'s mut CaptureStats,
    emit: &'s mut F,
}

impl<F: FnMut(Result<(Datagram, DatagramOrigin), CaptureError>) -> bool> Walk<'_, F> {
    fn fail(&mut self, e: LvxError) -> bool {
        (self.emit)(Err(lvx_error(&self.file, e)))
    }

    fn lvx1(&mut self, buf: &[u8]) {
        let lvx = match LvxFile::parse(buf) {
            Ok(f) => f,
            Err(e) => {
                self.fail(e);
                return;
            }
        };
        let frame_ns = i64::from(lvx.header.frame_duration_ms) * 1_000_000;
        for frame in lvx.frames() {
            let (header, packages) = match frame {
                Ok(f) => f,
                Err(e) => {
                    self.fail(e);
                    return;
                }
            };
            let frame_start = frame_start(header.index, frame_ns);
            for package in packages {
                self.stats.records += 1;
                let go_on = match package {
                    Ok(p) => self.package(
                        &PackageOut {
                            offset: p.offset,
                            device_index: u16::from(p.device_index),
                            packet: p.packet,
                        },
                        frame_start,
                    ),
                    Err(e) => {
                        self.stats.malformed += 1;
                        self.fail(e)
                    }
                };
                if !go_on {
                    return;
                }
            }
        }
    }

    /// LVX2 packages are SDK 2 point packages: each is turned into the SDK 1 type-2 packet
    /// of the same points and stamp, so the decoder, clock and frames are the ones every
    /// other Livox input uses. The device index is the package's lidar id's place among
    /// the file's device blocks; an id not listed there gets the index past the last, so
    /// its datagrams are counted as unrouted rather than given to another device.
    fn lvx2(&mut self, buf: &[u8]) {
        let lvx = match Lvx2File::parse(buf) {
            Ok(f) => f,
            Err(e) => {
                self.fail(e);
                return;
            }
        };
        let frame_ns = i64::from(lvx.header.frame_duration_ms) * 1_000_000;
        let devices = &lvx.header.devices;
        // One SDK 1 packet, grown to the largest package and reused.
        let mut packet = Vec::new();
        for frame in lvx.frames() {
            let (header, packages) = match frame {
                Ok(f) => f,
                Err(e) => {
                    self.fail(e);
                    return;
                }
            };
            let frame_start = frame_start(header.index, frame_ns);
            for package in packages {
                self.stats.records += 1;
                let converted = package.and_then(|p| {
                    packet.resize(p.sdk1_packet_len(), 0);
                    let n = p
                        .to_sdk1_packet(&mut packet)
                        .map_err(|e| LvxError::Package {
                            offset: p.offset,
                            kind: PackageFault::NoSdk1Form(e.reason()),
                        })?;
                    Ok((p, n))
                });
                let go_on = match converted {
                    Ok((p, n)) => {
                        let index = devices
                            .iter()
                            .position(|d| d.lidar_id == p.lidar_id)
                            .unwrap_or(devices.len());
                        self.package(
                            &PackageOut {
                                offset: p.offset,
                                device_index: u16::try_from(index).unwrap_or(u16::MAX),
                                packet: packet.get(..n).unwrap_or_default(),
                            },
                            frame_start,
                        )
                    }
                    Err(e) => {
                        self.stats.malformed += 1;
                        self.fail(e)
                    }
                };
                if !go_on {
                    return;
                }
            }
        }
    }

    fn package(&mut self, p: &PackageOut<'_>, frame_start: Timestamp) -> bool {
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
        let port = FIRST_DATA_PORT.saturating_add(p.device_index);
        let d = Datagram {
            src: SocketAddr::new(Ipv4Addr::UNSPECIFIED.into(), src_port),
            dst: SocketAddr::new(Ipv4Addr::UNSPECIFIED.into(), port),
            host_rx,
            payload: p.packet.to_vec(),
        };
        let origin = DatagramOrigin::Capture {
            file: self.file.clone(),
            record: self.stats.records,
            offset: p.offset,
        };
        self.stats.datagrams += 1;
        (self.emit)(Ok((d, origin)))
    }
}

fn frame_start(index: u64, frame_ns: i64) -> Timestamp {
    Timestamp::from_ns(i64::try_from(index).unwrap_or(i64::MAX / frame_ns.max(1)) * frame_ns)
}

fn receive_time(t: Option<SensorTime>, frame_start: Timestamp) -> Timestamp {
    match t {
        Some(t) if matches!(t.clock, ClockKind::Ptp | ClockKind::GpsUtc) => {
            i64::try_from(t.ns).map_or(frame_start, Timestamp::from_unix_utc_ns)
        }
        _ => frame_start,
    }
}
