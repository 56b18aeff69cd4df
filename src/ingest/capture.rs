//! Capture replay: reads a pcap or pcapng file and yields its UDP datagrams with their
//! capture time, IP fragments reassembled. Replay enters the pipeline where the socket
//! would; frames that are not UDP are counted and skipped, a cut record ends the file.

use std::borrow::Cow;
use std::fs::File;
use std::io::Read;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;

use etherparse::UdpSlice;

use super::linktype::{LinkType, ip_packet};
use super::reassembly::{Reassembler, ReassemblyConfig, ReassemblyStats};
use super::records::{CaptureFormat, RecordError, RecordReader};
use super::{Datagram, DatagramOrigin};

const UDP: u8 = 17;

/// A capture that cannot be read further, naming the file and the byte offset.
#[derive(Debug, thiserror::Error)]
#[error("{}: {error}", file.display())]
pub struct CaptureError {
    pub file: Arc<Path>,
    #[source]
    pub error: RecordError,
}

impl CaptureError {
    /// Byte offset in the file the error refers to.
    pub fn offset(&self) -> u64 {
        self.error.offset()
    }
}

/// What the reader saw; every frame that did not become a datagram is in one counter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CaptureStats {
    /// Packet records read.
    pub records: u64,
    /// UDP datagrams returned.
    pub datagrams: u64,
    /// Records whose fields or headers (record, link, IP, UDP) do not parse.
    pub malformed: u64,
    /// Frames that are not UDP over IP (ARP, TCP, ICMP, ...).
    pub not_udp: u64,
    /// Frames cut short by the capture's snapshot length.
    pub snapped: u64,
    /// Records on a link type this reader does not decode.
    pub unsupported_link: u64,
    pub reassembly: ReassemblyStats,
}

/// Pull reader of the UDP datagrams in one capture file.
pub struct CaptureReader<R = File> {
    file: Arc<Path>,
    records: RecordReader<R>,
    reassembler: Reassembler,
    stats: CaptureStats,
    total_bytes: Option<u64>,
    origin: Option<DatagramOrigin>,
    done: bool,
}

impl CaptureReader<File> {
    /// Opens a pcap or pcapng file with the default reassembly bounds.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, CaptureError> {
        Self::open_with(path, ReassemblyConfig::default())
    }

    pub fn open_with(path: impl AsRef<Path>, cfg: ReassemblyConfig) -> Result<Self, CaptureError> {
        let path = path.as_ref();
        let io_error = |source| CaptureError {
            file: path.into(),
            error: RecordError::Io { offset: 0, source },
        };
        let file = File::open(path).map_err(io_error)?;
        let total = file.metadata().map_err(io_error)?.len();
        Self::from_reader(file, path, Some(total), cfg)
    }
}

impl<R: Read> CaptureReader<R> {
    /// Reads a capture from any byte stream; `name` is what errors call it.
    pub fn from_reader(
        reader: R,
        name: impl AsRef<Path>,
        total_bytes: Option<u64>,
        cfg: ReassemblyConfig,
    ) -> Result<Self, CaptureError> {
        let file: Arc<Path> = name.as_ref().into();
        let records = RecordReader::new(reader).map_err(|error| CaptureError {
            file: file.clone(),
            error,
        })?;
        Ok(Self {
            file,
            records,
            reassembler: Reassembler::new(cfg),
            stats: CaptureStats::default(),
            total_bytes,
            origin: None,
            done: false,
        })
    }

    pub fn path(&self) -> &Path {
        &self.file
    }

    pub fn format(&self) -> CaptureFormat {
        self.records.format()
    }

    /// Bytes of the file consumed so far, for a progress bar.
    pub fn bytes_read(&self) -> u64 {
        self.records.bytes_consumed()
    }

    /// File size when known.
    pub fn total_bytes(&self) -> Option<u64> {
        self.total_bytes
    }

    pub fn stats(&self) -> CaptureStats {
        let r = self.records.stats();
        CaptureStats {
            records: r.records,
            malformed: self.stats.malformed + r.malformed,
            reassembly: self.reassembler.stats(),
            ..self.stats
        }
    }

    /// Where the datagram last returned by [`Self::next_datagram`] came from.
    pub fn origin(&self) -> Option<&DatagramOrigin> {
        self.origin.as_ref()
    }

    /// The next UDP datagram; `None` at the end of the file. After an error (a cut or
    /// corrupt record, a read error) the reader is finished.
    pub fn next_datagram(&mut self) -> Option<Result<Datagram, CaptureError>> {
        if self.done {
            return None;
        }
        loop {
            let rec = match self.records.next_record() {
                Some(Ok(rec)) => rec,
                Some(Err(error)) => {
                    self.done = true;
                    self.reassembler.finish();
                    let file = self.file.clone();
                    return Some(Err(CaptureError { file, error }));
                }
                None => {
                    self.done = true;
                    self.reassembler.finish();
                    return None;
                }
            };
            let Some(link) = LinkType::from_linktype(rec.linktype) else {
                self.stats.unsupported_link += 1;
                continue;
            };
            if rec.orig_len as usize > rec.data.len() {
                self.stats.snapped += 1;
                continue;
            }
            let ip = match ip_packet(link, rec.data) {
                Ok(Some(ip)) if ip.protocol == UDP => ip,
                Ok(_) => {
                    self.stats.not_udp += 1;
                    continue;
                }
                Err(_) => {
                    self.stats.malformed += 1;
                    continue;
                }
            };
            let segment = match ip.fragment {
                None => Cow::Borrowed(ip.payload),
                Some(frag) => match self.reassembler.push(rec.time, &ip, frag) {
                    Some(whole) => Cow::Owned(whole),
                    None => continue,
                },
            };
            let datagram = UdpSlice::from_slice(&segment).ok().map(|udp| Datagram {
                src: SocketAddr::new(ip.src, udp.source_port()),
                dst: SocketAddr::new(ip.dst, udp.destination_port()),
                host_rx: rec.time,
                payload: udp.payload().to_vec(),
            });
            let (number, offset) = (rec.number, rec.offset);
            if let Cow::Owned(buf) = segment {
                self.reassembler.recycle(buf);
            }
            let Some(datagram) = datagram else {
                self.stats.malformed += 1;
                continue;
            };
            self.stats.datagrams += 1;
            self.origin = Some(DatagramOrigin::Capture {
                file: self.file.clone(),
                record: number,
                offset,
            });
            return Some(Ok(datagram));
        }
    }
}

impl<R: Read> Iterator for CaptureReader<R> {
    type Item = Result<Datagram, CaptureError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_datagram()
    }
}
