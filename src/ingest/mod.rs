//! Ingest: the receivers. Captures (pcap/pcapng) and live UDP sockets enter here and leave
//! as [`Datagram`]s with their receive time; everything after this is shared by live and
//! replay. Layers: records -> link type -> IP reassembly -> UDP -> stream selection -> sink.

pub mod capture;
pub mod linktype;
#[cfg(target_os = "linux")]
pub mod livox_control;
pub mod livox_lvx;
pub mod ouster_http;
pub mod pace;
pub mod reassembly;
pub mod records;
pub mod select;
#[cfg(unix)]
pub mod serial;
pub mod sink;
#[cfg(target_os = "linux")]
pub mod udp;

use std::fmt;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;

use crate::time::Timestamp;

pub use capture::{CaptureError, CaptureReader, CaptureStats};
pub use ouster_http::{HttpError, OusterConfigRequest, OusterHttp};
pub use pace::{Pacer, replay_progress_bar};
pub use reassembly::{ReassemblyConfig, ReassemblyStats};
pub use records::{CaptureFormat, RecordError};
pub use select::{
    SelectStats, SelectorError, StreamMatch, StreamRouter, StreamSelector, Unselected,
};
#[cfg(unix)]
pub use serial::{SerialChunk, SerialPortConfig, SerialReader, SerialStats, log_chunks};
pub use sink::{DatagramSink, QueueSink};
#[cfg(target_os = "linux")]
pub use udp::{UdpCounters, UdpError, UdpReceiver, UdpStats, UdpStreamConfig};

/// One UDP datagram as it left the network: the unit handed from ingest to the drivers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Datagram {
    pub src: SocketAddr,
    pub dst: SocketAddr,
    /// Receive time on TAI: the kernel receive time live, the capture record time in replay.
    pub host_rx: Timestamp,
    /// The UDP payload (IP fragments already reassembled).
    pub payload: Vec<u8>,
}

/// Where a datagram came from, so that later stages can name the place in their errors.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DatagramOrigin {
    /// A capture record: for a reassembled datagram, the record of its last fragment.
    Capture {
        file: Arc<Path>,
        /// 1-based record number, as Wireshark numbers frames.
        record: u64,
        /// Byte offset of the record's header in the file.
        offset: u64,
    },
    /// A live socket, by its local address.
    Live { local: SocketAddr },
}

impl fmt::Display for DatagramOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Capture {
                file,
                record,
                offset,
            } => write!(
                f,
                "{}: record #{record} at byte offset {offset}",
                file.display()
            ),
            Self::Live { local } => write!(f, "socket {local}"),
        }
    }
}
