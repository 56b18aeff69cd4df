//! Capture-file records: classic pcap and pcapng, told apart by magic number. Each record is
//! framed here first (check-then-parse), so every record's byte offset is known and a cut
//! record is a truncation error, not a parse error; pcap-file then parses the fields.

use std::io::{self, Read};

use pcap_file::pcap::PcapParser;
use pcap_file::pcapng::blocks::interface_description::InterfaceDescriptionOption;
use pcap_file::pcapng::{Block, PcapNgParser};
use pcap_file::{Endianness, TsResolution};

use crate::time::Timestamp;

/// A record bigger than this is taken as a corrupt length field: classic pcap cannot be
/// resynchronised after one, so reading stops there instead of buffering the whole file.
pub const MAX_RECORD_BYTES: usize = 16 << 20;

const PCAPNG_SHB: u32 = 0x0A0D_0D0A;
const PCAP_RECORD_HEADER: usize = 16;
const PCAPNG_MIN_BLOCK: usize = 12;
/// pcapng default: microseconds (if_tsresol absent).
const PCAPNG_DEFAULT_TSRESOL: u8 = 6;

/// What went wrong, with the byte offset it happened at; the capture reader adds the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("not a pcap or pcapng file (magic {magic:02x?})")]
    UnknownFormat { magic: [u8; 4] },
    #[error("file header at byte offset 0: {reason}")]
    Header { reason: String },
    #[error("record at byte offset {offset} is cut short ({have} of {need} bytes present)")]
    Truncated {
        offset: u64,
        have: usize,
        need: usize,
    },
    #[error("record at byte offset {offset}: {reason}")]
    Framing { offset: u64, reason: &'static str },
    #[error("record at byte offset {offset} claims {len} bytes (limit {MAX_RECORD_BYTES})")]
    TooLarge { offset: u64, len: u64 },
    #[error("read error at byte offset {offset}: {source}")]
    Io { offset: u64, source: io::Error },
    /// An LVX recording (not a packet capture) that cannot be walked further.
    #[error("LVX file: {source}")]
    Lvx {
        offset: u64,
        source: twinfuse_livox::LvxError,
    },
}

impl RecordError {
    /// Byte offset in the file the error refers to.
    pub fn offset(&self) -> u64 {
        match self {
            Self::UnknownFormat { .. } | Self::Header { .. } => 0,
            Self::Truncated { offset, .. }
            | Self::Framing { offset, .. }
            | Self::TooLarge { offset, .. }
            | Self::Io { offset, .. }
            | Self::Lvx { offset, .. } => *offset,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CaptureFormat {
    Pcap,
    PcapNg,
}

/// One captured frame, borrowed from the reader's buffer.
#[derive(Debug)]
pub struct Record<'a> {
    /// 1-based packet record number (Wireshark's frame number).
    pub number: u64,
    /// Byte offset of the record (pcap record header / pcapng block) in the file.
    pub offset: u64,
    /// LINKTYPE_* value of the record's interface.
    pub linktype: u32,
    /// Capture time, converted from UTC to TAI.
    pub time: Timestamp,
    pub data: &'a [u8],
    /// Length on the wire; larger than `data.len()` when the capture cut the frame (snaplen).
    pub orig_len: u32,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecordStats {
    /// Packet records returned.
    pub records: u64,
    /// Well-framed records whose fields did not parse (skipped).
    pub malformed: u64,
    /// pcapng blocks that carry no packet (section, interface, statistics, ...).
    pub other_blocks: u64,
}

/// Refillable window over the input that knows the file offset of its first byte.
struct Window<R> {
    reader: R,
    buf: Vec<u8>,
    start: usize,
    end: usize,
    offset: u64,
    eof: bool,
}

impl<R: Read> Window<R> {
    fn available(&self) -> &[u8] {
        &self.buf[self.start..self.end]
    }

    /// Makes at least `need` bytes available; `false` if the input ends first.
    fn fill(&mut self, need: usize) -> io::Result<bool> {
        while self.end - self.start < need {
            if self.eof {
                return Ok(false);
            }
            if self.buf.len() - self.start < need || self.end == self.buf.len() {
                self.buf.copy_within(self.start..self.end, 0);
                self.end -= self.start;
                self.start = 0;
                if self.buf.len() < need {
                    self.buf.resize(need.next_power_of_two(), 0);
                }
            }
            match self.reader.read(&mut self.buf[self.end..]) {
                Ok(0) => self.eof = true,
                Ok(n) => self.end += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(true)
    }

    fn consume(&mut self, n: usize) {
        self.start += n;
        self.offset += n as u64;
    }

    /// Fills `need` bytes or reports the record at the current offset as truncated.
    fn require(&mut self, need: usize) -> Result<(), RecordError> {
        let offset = self.offset;
        match self.fill(need) {
            Ok(true) => Ok(()),
            Ok(false) => Err(RecordError::Truncated {
                offset,
                have: self.end - self.start,
                need,
            }),
            Err(source) => Err(RecordError::Io { offset, source }),
        }
    }
}

/// Per-interface facts a pcapng packet block needs; `None` linktype = unparsable IDB
/// (kept so that later interface ids still line up).
#[derive(Clone, Copy, Debug)]
struct Interface {
    linktype: Option<u32>,
    tsresol: u8,
    tsoffset_s: i64,
}

enum Format {
    Pcap {
        parser: PcapParser,
        linktype: u32,
        nanos: bool,
        endianness: Endianness,
    },
    PcapNg {
        parser: PcapNgParser,
        interfaces: Vec<Interface>,
    },
}

/// Pull reader of packet records from a pcap or pcapng stream.
pub struct RecordReader<R> {
    window: Window<R>,
    format: Format,
    stats: RecordStats,
    last_time: Timestamp,
}

impl<R: Read> RecordReader<R> {
    pub fn new(reader: R) -> Result<Self, RecordError> {
        let mut window = Window {
            reader,
            buf: vec![0; 1 << 20],
            start: 0,
            end: 0,
            offset: 0,
            eof: false,
        };
        window.require(4)?;
        let magic = [0, 1, 2, 3].map(|i| window.available()[i]);
        let format = match magic {
            [0xd4, 0xc3, 0xb2, 0xa1]
            | [0xa1, 0xb2, 0xc3, 0xd4]
            | [0x4d, 0x3c, 0xb2, 0xa1]
            | [0xa1, 0xb2, 0x3c, 0x4d] => {
                window.require(24)?;
                let (rem, parser) =
                    PcapParser::new(window.available()).map_err(|e| RecordError::Header {
                        reason: e.to_string(),
                    })?;
                let used = window.available().len() - rem.len();
                window.consume(used);
                let header = parser.header();
                Format::Pcap {
                    linktype: header.datalink.into(),
                    nanos: header.ts_resolution == TsResolution::NanoSecond,
                    endianness: header.endianness,
                    parser,
                }
            }
            [0x0a, 0x0d, 0x0d, 0x0a] => {
                let len = pcapng_block_len(&mut window, Endianness::Big)?;
                let (_, parser) = PcapNgParser::new(&window.available()[..len]).map_err(|e| {
                    RecordError::Header {
                        reason: e.to_string(),
                    }
                })?;
                window.consume(len);
                Format::PcapNg {
                    parser,
                    interfaces: Vec::new(),
                }
            }
            magic => return Err(RecordError::UnknownFormat { magic }),
        };
        Ok(Self {
            window,
            format,
            stats: RecordStats::default(),
            last_time: Timestamp::default(),
        })
    }

    pub fn format(&self) -> CaptureFormat {
        match self.format {
            Format::Pcap { .. } => CaptureFormat::Pcap,
            Format::PcapNg { .. } => CaptureFormat::PcapNg,
        }
    }

    /// Bytes of the file consumed so far (the offset of the next record).
    pub fn bytes_consumed(&self) -> u64 {
        self.window.offset
    }

    pub fn stats(&self) -> RecordStats {
        self.stats
    }

    /// The next packet record; `None` at a clean end of input.
    pub fn next_record(&mut self) -> Option<Result<Record<'_>, RecordError>> {
        loop {
            if self.window.available().is_empty() {
                match self.window.fill(1) {
                    Ok(true) => {}
                    Ok(false) => return None,
                    Err(source) => {
                        let offset = self.window.offset;
                        return Some(Err(RecordError::Io { offset, source }));
                    }
                }
            }
            match self.frame_one() {
                Ok(Some(found)) => {
                    self.stats.records += 1;
                    self.last_time = found.time;
                    return Some(Ok(Record {
                        number: self.stats.records,
                        offset: found.offset,
                        linktype: found.linktype,
                        time: found.time,
                        data: &self.window.buf[found.data],
                        orig_len: found.orig_len,
                    }));
                }
                Ok(None) => {}
                Err(e) => return Some(Err(e)),
            }
        }
    }

    /// Frames and parses one record or block; `Ok(None)` for skipped ones.
    fn frame_one(&mut self) -> Result<Option<Found>, RecordError> {
        let offset = self.window.offset;
        match &mut self.format {
            Format::Pcap {
                parser,
                linktype,
                nanos,
                endianness,
            } => {
                self.window.require(PCAP_RECORD_HEADER)?;
                let incl_len = read_u32(&self.window.available()[8..12], *endianness);
                let len = PCAP_RECORD_HEADER as u64 + u64::from(incl_len);
                if len > MAX_RECORD_BYTES as u64 {
                    return Err(RecordError::TooLarge { offset, len });
                }
                let len = len as usize;
                self.window.require(len)?;
                let bytes = &self.window.available()[..len];
                let parsed = parser.next_raw_packet(bytes).ok().and_then(|(_, raw)| {
                    let frac_ns = if *nanos {
                        raw.ts_frac
                    } else {
                        raw.ts_frac.checked_mul(1000)?
                    };
                    (frac_ns < 1_000_000_000).then(|| {
                        (
                            i64::from(raw.ts_sec) * 1_000_000_000 + i64::from(frac_ns),
                            raw,
                        )
                    })
                });
                let found = parsed.map(|(ns, raw)| Found {
                    offset,
                    linktype: *linktype,
                    time: Timestamp::from_unix_utc_ns(ns),
                    data: self.window.start + PCAP_RECORD_HEADER..self.window.start + len,
                    orig_len: raw.orig_len,
                });
                self.stats.malformed += u64::from(found.is_none());
                self.window.consume(len);
                Ok(found)
            }
            Format::PcapNg { parser, interfaces } => {
                let len = pcapng_block_len(&mut self.window, parser.section().endianness)?;
                let base = self.window.start;
                let found = match parser.next_block(&self.window.available()[..len]) {
                    Ok((_, block)) => {
                        pcapng_packet(block, interfaces, self.last_time, &mut self.stats).map(
                            |(range, time, linktype, orig_len)| Found {
                                offset,
                                linktype,
                                time,
                                data: base + range.start..base + range.end,
                                orig_len,
                            },
                        )
                    }
                    Err(_) => {
                        if read_u32(&self.window.available()[..4], parser.section().endianness) == 1
                        {
                            interfaces.push(Interface {
                                linktype: None,
                                tsresol: PCAPNG_DEFAULT_TSRESOL,
                                tsoffset_s: 0,
                            });
                        }
                        self.stats.malformed += 1;
                        None
                    }
                };
                self.window.consume(len);
                Ok(found)
            }
        }
    }
}

struct Found {
    offset: u64,
    linktype: u32,
    time: Timestamp,
    data: std::ops::Range<usize>,
    orig_len: u32,
}

/// Frames the pcapng block at the window's start and makes all of it available.
fn pcapng_block_len<R: Read>(
    window: &mut Window<R>,
    endianness: Endianness,
) -> Result<usize, RecordError> {
    let offset = window.offset;
    window.require(PCAPNG_MIN_BLOCK)?;
    let head = window.available();
    let endianness = if read_u32(&head[..4], Endianness::Big) == PCAPNG_SHB {
        // A section header carries its own byte order in its magic.
        match head[8..12] {
            [0x1a, 0x2b, 0x3c, 0x4d] => Endianness::Big,
            [0x4d, 0x3c, 0x2b, 0x1a] => Endianness::Little,
            _ => {
                return Err(RecordError::Framing {
                    offset,
                    reason: "section header with invalid byte-order magic",
                });
            }
        }
    } else {
        endianness
    };
    let len = read_u32(&head[4..8], endianness);
    if (len as usize) < PCAPNG_MIN_BLOCK || !len.is_multiple_of(4) {
        return Err(RecordError::Framing {
            offset,
            reason: "block length below 12 or not a multiple of 4",
        });
    }
    if len as usize > MAX_RECORD_BYTES {
        return Err(RecordError::TooLarge {
            offset,
            len: len.into(),
        });
    }
    window.require(len as usize)?;
    Ok(len as usize)
}

/// Data range (within the block), time, linktype and wire length of a packet block.
fn pcapng_packet(
    block: Block<'_>,
    interfaces: &mut Vec<Interface>,
    last_time: Timestamp,
    stats: &mut RecordStats,
) -> Option<(std::ops::Range<usize>, Timestamp, u32, u32)> {
    // Byte offsets of the packet data inside EPB / PB and SPB bodies (pcapng spec 4.3-4.5).
    const EPB_DATA: usize = 28;
    const SPB_DATA: usize = 12;
    let (iface, ticks, data_len, start, orig_len) = match block {
        Block::EnhancedPacket(p) => (
            p.interface_id as usize,
            Some(p.timestamp.as_nanos()),
            p.data.len(),
            EPB_DATA,
            p.original_len,
        ),
        Block::Packet(p) => (
            usize::from(p.interface_id),
            Some(u128::from(p.timestamp)),
            p.data.len(),
            EPB_DATA,
            p.original_len,
        ),
        // No timestamp in a simple packet block: it inherits the previous record's time.
        Block::SimplePacket(p) => (
            0,
            None,
            p.data.len().min(p.original_len as usize),
            SPB_DATA,
            p.original_len,
        ),
        Block::SectionHeader(_) => {
            interfaces.clear();
            stats.other_blocks += 1;
            return None;
        }
        Block::InterfaceDescription(idb) => {
            let mut iface = Interface {
                linktype: Some(idb.linktype.into()),
                tsresol: PCAPNG_DEFAULT_TSRESOL,
                tsoffset_s: 0,
            };
            for opt in &idb.options {
                match opt {
                    InterfaceDescriptionOption::IfTsResol(r) => iface.tsresol = *r,
                    InterfaceDescriptionOption::IfTsOffset(s) => {
                        iface.tsoffset_s = i64::try_from(*s).unwrap_or(0);
                    }
                    _ => {}
                }
            }
            interfaces.push(iface);
            stats.other_blocks += 1;
            return None;
        }
        _ => {
            stats.other_blocks += 1;
            return None;
        }
    };
    let decoded = interfaces.get(iface).and_then(|i| {
        let linktype = i.linktype?;
        let time = match ticks {
            Some(t) => {
                let ns = ticks_to_ns(t, i.tsresol)?;
                Timestamp::from_unix_utc_ns(
                    ns.checked_add(i.tsoffset_s.checked_mul(1_000_000_000)?)?,
                )
            }
            None => last_time,
        };
        Some((start..start + data_len, time, linktype, orig_len))
    });
    stats.malformed += u64::from(decoded.is_none());
    decoded
}

/// pcapng timestamp ticks to nanoseconds: if_tsresol is 10^-n s, or 2^-n s with the top bit.
fn ticks_to_ns(ticks: u128, tsresol: u8) -> Option<i64> {
    let n = u32::from(tsresol & 0x7f);
    let ns = if tsresol & 0x80 != 0 {
        ticks.checked_mul(1_000_000_000)? >> n.min(127)
    } else if n <= 9 {
        ticks.checked_mul(10u128.pow(9 - n))?
    } else {
        ticks / 10u128.checked_pow(n - 9)?
    };
    i64::try_from(ns).ok()
}

fn read_u32(b: &[u8], e: Endianness) -> u32 {
    let b = [b[0], b[1], b[2], b[3]];
    match e {
        Endianness::Big => u32::from_be_bytes(b),
        Endianness::Little => u32::from_le_bytes(b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_resolutions() {
        assert_eq!(ticks_to_ns(1_500_000, 6), Some(1_500_000_000));
        assert_eq!(ticks_to_ns(7, 9), Some(7));
        assert_eq!(ticks_to_ns(1_000_000_000_000, 12), Some(1_000_000_000));
        assert_eq!(ticks_to_ns(3 << 20, 0x80 | 20), Some(3_000_000_000));
        assert_eq!(ticks_to_ns(u128::MAX, 6), None);
        assert_eq!(ticks_to_ns(5, 30), Some(0));
        assert_eq!(ticks_to_ns(5, 127), None);
    }

    /// Hands out at most 7 bytes per read, so that every refill path is taken.
    struct Trickle<'a>(&'a [u8]);

    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            let n = buf.len().min(7).min(self.0.len());
            buf[..n].copy_from_slice(&self.0[..n]);
            self.0 = &self.0[n..];
            Ok(n)
        }
    }

    fn pcap(header: pcap_file::pcap::PcapHeader, frames: &[(u64, Vec<u8>)]) -> Vec<u8> {
        use pcap_file::pcap::{PcapPacket, PcapWriter};
        let mut w = PcapWriter::with_header(Vec::new(), header).unwrap();
        for (ns, data) in frames {
            let p = PcapPacket::new(
                std::time::Duration::from_nanos(*ns),
                data.len() as u32,
                data,
            );
            w.write_packet(&p).unwrap();
        }
        w.into_writer()
    }

    #[test]
    fn big_endian_nanosecond_pcap_with_a_record_larger_than_the_buffer() {
        let header = pcap_file::pcap::PcapHeader {
            endianness: Endianness::Big,
            ts_resolution: TsResolution::NanoSecond,
            snaplen: 4 << 20,
            ..Default::default()
        };
        let big: Vec<u8> = (0..(3 << 20)).map(|i: u32| i as u8).collect();
        let t = 1_700_000_000_123_456_789;
        let bytes = pcap(header, &[(t, vec![1, 2, 3]), (t + 1, big.clone())]);
        let mut r = RecordReader::new(Trickle(&bytes)).unwrap();
        assert_eq!(r.format(), CaptureFormat::Pcap);
        let a = r.next_record().unwrap().unwrap();
        assert_eq!((a.number, a.offset, a.data), (1, 24, &[1u8, 2, 3][..]));
        assert_eq!(a.time, Timestamp::from_unix_utc_ns(t as i64));
        assert_eq!(a.linktype, 1);
        let b = r.next_record().unwrap().unwrap();
        assert_eq!((b.number, b.offset), (2, 24 + 16 + 3));
        assert!(b.data == &big[..]);
        assert!(r.next_record().is_none());
        assert_eq!(r.bytes_consumed(), bytes.len() as u64);
    }

    #[test]
    fn bad_pcapng_block_is_skipped_and_counted() {
        use pcap_file::pcapng::PcapNgWriter;
        use pcap_file::pcapng::blocks::interface_description::InterfaceDescriptionBlock;
        let mut w = PcapNgWriter::new(Vec::new()).unwrap();
        let idb = InterfaceDescriptionBlock::new(pcap_file::DataLink::RAW, 0xffff);
        w.write_pcapng_block(idb).unwrap();
        let mut bytes = w.into_inner();
        let epb = |cap_len: u32, data: &[u8]| {
            let total = 32 + data.len() as u32;
            let mut b = Vec::new();
            for v in [6, total, 0, 0, 1_000_000, cap_len, data.len() as u32] {
                b.extend_from_slice(&u32::to_le_bytes(v));
            }
            b.extend_from_slice(data);
            b.extend_from_slice(&total.to_le_bytes());
            b
        };
        let bad_at = bytes.len() as u64;
        bytes.extend(epb(1000, &[9; 4])); // claims more data than the block holds
        bytes.extend(epb(4, &[7; 4]));
        assert!(
            Endianness::native() == Endianness::Little,
            "test writes little-endian blocks"
        );
        let mut r = RecordReader::new(&bytes[..]).unwrap();
        let rec = r.next_record().unwrap().unwrap();
        assert_eq!(
            (rec.number, rec.offset, rec.data),
            (1, bad_at + 36, &[7u8; 4][..])
        );
        assert_eq!(rec.time, Timestamp::from_unix_utc_ns(1_000_000_000));
        assert_eq!(rec.linktype, 101);
        assert!(r.next_record().is_none());
        assert_eq!(r.stats().malformed, 1);
        // A block length that is not a multiple of 4 cannot be skipped: framing error.
        let mut broken = bytes[..bad_at as usize].to_vec();
        broken.extend_from_slice(&[6, 0, 0, 0, 13, 0, 0, 0, 0, 0, 0, 0, 0]);
        let mut r = RecordReader::new(&broken[..]).unwrap();
        let e = r.next_record().unwrap().unwrap_err();
        assert!(matches!(e, RecordError::Framing { .. }));
        assert_eq!(e.offset(), bad_at);
    }

    #[test]
    fn unknown_magic_and_short_file() {
        let e = RecordReader::new(&b"GIF89a.........................."[..]).err();
        assert!(matches!(e, Some(RecordError::UnknownFormat { .. })));
        let e = RecordReader::new(&[0xd4u8, 0xc3][..]).err();
        assert!(matches!(
            e,
            Some(RecordError::Truncated {
                offset: 0,
                have: 2,
                need: 4
            })
        ));
    }
}
