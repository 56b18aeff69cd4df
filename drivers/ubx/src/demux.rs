//! Splits one serial byte stream carrying UBX, NMEA and RTCM3 into checked frames, fed in
//! chunks of any size. Check-then-parse: a frame is handed out only when complete and its
//! checksum holds; everything else is reported as an error with its stream byte offset.
//!
//! Resynchronisation: after a failed candidate the scan restarts one byte after its first
//! sync byte, so a frame whose length field was corrupted loses nothing that follows it. A
//! sync pattern inside a frame already rejected for its checksum is not counted as a second
//! checksum error (it is part of the same corruption), only as garbage.

use memchr::memchr3;
use ublox::UbxProtocol;
use ublox::proto27::Proto27;

use crate::checksum::{nmea_xor, rtcm_crc24q, ubx_fletcher};
use crate::error::{FrameError, FrameErrorKind, Protocol};

const UBX_SYNC: [u8; 2] = [0xB5, 0x62];
const RTCM_PREAMBLE: u8 = 0xD3;
/// UBX header (sync, class, id, length) plus checksum.
pub const UBX_OVERHEAD: usize = 8;
/// Largest payload the `ublox` crate accepts for protocol 27; longer is a false sync.
pub const UBX_MAX_PAYLOAD: usize = Proto27::MAX_PAYLOAD_LEN as usize;
/// NMEA-0183 says 82 characters, but u-blox PUBX,03 runs longer; beyond this a sentence
/// of printable characters without `*hh` CR LF is a bad length.
pub const NMEA_MAX_LEN: usize = 1024;

/// A checksum-valid UBX frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UbxFrame<'a> {
    /// Stream byte offset of the first sync byte.
    pub offset: u64,
    pub class: u8,
    pub id: u8,
    pub payload: &'a [u8],
}

/// A checksum-valid NMEA sentence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NmeaSentence<'a> {
    pub offset: u64,
    /// From `$` to the last checksum digit, without CR LF.
    pub text: &'a [u8],
}

impl<'a> NmeaSentence<'a> {
    /// The address field (talker + sentence type, e.g. `GNGGA`, or `PUBX` + message id
    /// `00` as `PUBX00`, the way u-blox documents name them).
    pub fn address(&self) -> ([u8; 8], usize) {
        let body = self.text.get(1..).unwrap_or_default();
        let end = body
            .iter()
            .position(|&c| c == b',' || c == b'*')
            .unwrap_or(body.len());
        let mut out = [0u8; 8];
        let mut n = 0;
        for &c in body.get(..end).unwrap_or_default() {
            if n < out.len() {
                out[n] = c;
                n += 1;
            }
        }
        if body.get(..end) == Some(b"PUBX".as_slice()) {
            for &c in body.get(end + 1..end + 3).unwrap_or_default() {
                if n < out.len() && c.is_ascii_alphanumeric() {
                    out[n] = c;
                    n += 1;
                }
            }
        }
        (out, n)
    }
}

/// A CRC-valid RTCM3 frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rtcm3Frame<'a> {
    pub offset: u64,
    /// The message body (between the 3-byte header and the CRC).
    pub payload: &'a [u8],
}

impl Rtcm3Frame<'_> {
    /// The 12-bit message number at the start of the body (None for bodies under 2 bytes).
    pub fn message_number(&self) -> Option<u16> {
        match self.payload {
            [a, b, ..] => Some((u16::from(*a) << 4) | (u16::from(*b) >> 4)),
            _ => None,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frame<'a> {
    Ubx(UbxFrame<'a>),
    Nmea(NmeaSentence<'a>),
    Rtcm3(Rtcm3Frame<'a>),
}

impl Frame<'_> {
    pub fn offset(&self) -> u64 {
        match self {
            Frame::Ubx(f) => f.offset,
            Frame::Nmea(f) => f.offset,
            Frame::Rtcm3(f) => f.offset,
        }
    }
}

/// What [`Demuxer::next`] hands out, in stream order of where each ends: a garbage run is
/// reported when the next frame (or the end of the log) closes it, so a checksum error
/// inside it comes first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event<'a> {
    Frame(Frame<'a>),
    Error(FrameError),
}

/// Counts of everything the demultiplexer saw; every input byte is in exactly one of
/// `*_bytes` (accepted frames), `garbage_bytes` or `truncated_bytes`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DemuxStats {
    pub bytes_in: u64,
    pub ubx_frames: u64,
    pub ubx_bytes: u64,
    pub nmea_sentences: u64,
    pub nmea_bytes: u64,
    pub rtcm3_frames: u64,
    pub rtcm3_bytes: u64,
    pub ubx_bad_checksum: u64,
    pub nmea_bad_checksum: u64,
    pub rtcm3_bad_crc: u64,
    pub ubx_bad_length: u64,
    pub nmea_bad_length: u64,
    /// Contiguous runs of skipped bytes, and their total.
    pub garbage_runs: u64,
    pub garbage_bytes: u64,
    pub truncated_bytes: u64,
}

impl DemuxStats {
    pub fn checksum_errors(&self) -> u64 {
        self.ubx_bad_checksum + self.nmea_bad_checksum + self.rtcm3_bad_crc
    }
    pub fn length_errors(&self) -> u64 {
        self.ubx_bad_length + self.nmea_bad_length
    }
}

/// Outcome of looking at the candidate frame starting at one buffer position.
enum Candidate {
    /// A valid frame of this many bytes.
    Valid(usize),
    /// Not enough bytes yet to decide.
    Incomplete,
    /// Not a frame; skip the first byte.
    NoFrame,
    /// Header plausible but the check failed: a reportable error over `len` claimed bytes.
    Rejected(FrameErrorKind, Protocol, usize),
}

/// The demultiplexer. Feed with [`push`](Self::push), drain with [`next`](Self::next) until
/// `None`; at end of a log call [`finish`](Self::finish) and drain again.
#[derive(Debug, Default)]
pub struct Demuxer {
    buf: Vec<u8>,
    /// First byte of `buf` not consumed yet.
    pos: usize,
    /// Stream offset of `buf[0]`.
    base: u64,
    /// Pending garbage run: stream offset of its first byte and its length.
    garbage: Option<(u64, u64)>,
    /// End (stream offset) of the last frame rejected for its checksum or length.
    shadow_end: u64,
    eof: bool,
    stats: DemuxStats,
}

impl Demuxer {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends bytes read from the port or the log. Consumed bytes are dropped first, so
    /// the buffer only ever holds one incomplete frame plus the new chunk.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.pos > 0 {
            self.buf.drain(..self.pos);
            self.base += self.pos as u64;
            self.pos = 0;
        }
        self.buf.extend_from_slice(bytes);
        self.stats.bytes_in += bytes.len() as u64;
    }

    /// Marks the end of the stream: what is left is decoded as far as possible and the rest
    /// reported as [`FrameErrorKind::Truncated`].
    pub fn finish(&mut self) {
        self.eof = true;
    }

    pub fn stats(&self) -> &DemuxStats {
        &self.stats
    }

    /// Stream offset of the next byte not yet handed out or skipped.
    pub fn stream_position(&self) -> u64 {
        self.base + self.pos as u64
    }

    /// The next frame or error, or `None` when more bytes are needed (or, after `finish`,
    /// when the stream is exhausted).
    #[allow(clippy::should_implement_trait)] // lending: the frame borrows the buffer
    pub fn next(&mut self) -> Option<Event<'_>> {
        loop {
            let rest = self.buf.get(self.pos..).unwrap_or_default();
            if rest.is_empty() {
                return self.end_of_data();
            }
            let Some(skip) = memchr3(UBX_SYNC[0], b'$', RTCM_PREAMBLE, rest) else {
                self.skip(rest.len());
                continue;
            };
            if skip > 0 {
                self.skip(skip);
                continue;
            }
            match examine(rest) {
                Candidate::Valid(len) => {
                    if let Some(err) = self.take_garbage() {
                        return Some(Event::Error(err));
                    }
                    return Some(Event::Frame(self.accept(len)));
                }
                Candidate::NoFrame => self.skip(1),
                Candidate::Rejected(kind, protocol, len) => {
                    let offset = self.stream_position();
                    let inside_rejected = offset < self.shadow_end;
                    self.skip(1);
                    if !inside_rejected {
                        self.shadow_end = offset + len as u64;
                        self.count(kind, protocol);
                        return Some(Event::Error(FrameError {
                            kind,
                            protocol: Some(protocol),
                            offset,
                            len: len as u32,
                        }));
                    }
                }
                Candidate::Incomplete if !self.eof => return None,
                Candidate::Incomplete => {
                    // End of the log inside a candidate: if a valid frame starts later, the
                    // candidate was a false sync and the bytes up to that frame are garbage;
                    // otherwise the log was cut inside this frame.
                    let later = rest.get(1..).and_then(find_valid);
                    match later {
                        Some(at) => self.skip(at + 1),
                        None => return self.truncate(),
                    }
                }
            }
        }
    }

    fn end_of_data(&mut self) -> Option<Event<'_>> {
        if self.eof {
            self.take_garbage().map(Event::Error)
        } else {
            None
        }
    }

    fn truncate(&mut self) -> Option<Event<'_>> {
        if let Some(err) = self.take_garbage() {
            return Some(Event::Error(err));
        }
        let offset = self.stream_position();
        let len = self.buf.len() - self.pos;
        self.pos = self.buf.len();
        self.stats.truncated_bytes += len as u64;
        Some(Event::Error(FrameError {
            kind: FrameErrorKind::Truncated,
            protocol: None,
            offset,
            len: len as u32,
        }))
    }

    fn skip(&mut self, n: usize) {
        let at = self.stream_position();
        match &mut self.garbage {
            Some((_, len)) => *len += n as u64,
            None => self.garbage = Some((at, n as u64)),
        }
        self.pos += n;
    }

    fn take_garbage(&mut self) -> Option<FrameError> {
        let (offset, len) = self.garbage.take()?;
        self.stats.garbage_runs += 1;
        self.stats.garbage_bytes += len;
        Some(FrameError {
            kind: FrameErrorKind::Garbage,
            protocol: None,
            offset,
            len: u32::try_from(len).unwrap_or(u32::MAX),
        })
    }

    fn count(&mut self, kind: FrameErrorKind, protocol: Protocol) {
        let s = &mut self.stats;
        let counter = match (kind, protocol) {
            (FrameErrorKind::BadChecksum, Protocol::Ubx) => &mut s.ubx_bad_checksum,
            (FrameErrorKind::BadChecksum, Protocol::Nmea) => &mut s.nmea_bad_checksum,
            (FrameErrorKind::BadChecksum, Protocol::Rtcm3) => &mut s.rtcm3_bad_crc,
            (FrameErrorKind::BadLength, Protocol::Nmea) => &mut s.nmea_bad_length,
            (FrameErrorKind::BadLength, _) => &mut s.ubx_bad_length,
            (FrameErrorKind::Garbage | FrameErrorKind::Truncated, _) => return,
        };
        *counter += 1;
    }

    fn accept(&mut self, len: usize) -> Frame<'_> {
        let offset = self.stream_position();
        let start = self.pos;
        self.pos += len;
        let bytes = self.buf.get(start..start + len).unwrap_or_default();
        let s = &mut self.stats;
        match bytes.first() {
            Some(&RTCM_PREAMBLE) => {
                s.rtcm3_frames += 1;
                s.rtcm3_bytes += len as u64;
                Frame::Rtcm3(Rtcm3Frame {
                    offset,
                    payload: bytes.get(3..len.saturating_sub(3)).unwrap_or_default(),
                })
            }
            Some(b'$') => {
                s.nmea_sentences += 1;
                s.nmea_bytes += len as u64;
                Frame::Nmea(NmeaSentence {
                    offset,
                    text: bytes.get(..len.saturating_sub(2)).unwrap_or_default(),
                })
            }
            _ => {
                s.ubx_frames += 1;
                s.ubx_bytes += len as u64;
                Frame::Ubx(UbxFrame {
                    offset,
                    class: bytes.get(2).copied().unwrap_or_default(),
                    id: bytes.get(3).copied().unwrap_or_default(),
                    payload: bytes.get(6..len.saturating_sub(2)).unwrap_or_default(),
                })
            }
        }
    }
}

/// Position (in `bytes`) of the first complete valid frame, if any.
fn find_valid(bytes: &[u8]) -> Option<usize> {
    let mut at = 0;
    while let Some(rest) = bytes.get(at..) {
        let skip = memchr3(UBX_SYNC[0], b'$', RTCM_PREAMBLE, rest)?;
        at += skip;
        if let Candidate::Valid(_) = examine(bytes.get(at..)?) {
            return Some(at);
        }
        at += 1;
    }
    None
}

/// Looks at the candidate starting at `b[0]` (one of the three sync bytes).
fn examine(b: &[u8]) -> Candidate {
    match b.first() {
        Some(&0xB5) => examine_ubx(b),
        Some(b'$') => examine_nmea(b),
        Some(&RTCM_PREAMBLE) => examine_rtcm(b),
        _ => Candidate::NoFrame,
    }
}

fn examine_ubx(b: &[u8]) -> Candidate {
    let Some(header) = b.get(..6) else {
        return match b.get(1) {
            Some(&sync2) if sync2 != UBX_SYNC[1] => Candidate::NoFrame,
            _ => Candidate::Incomplete,
        };
    };
    if header[1] != UBX_SYNC[1] {
        return Candidate::NoFrame;
    }
    let len = usize::from(u16::from_le_bytes([header[4], header[5]]));
    if len > UBX_MAX_PAYLOAD {
        return Candidate::Rejected(FrameErrorKind::BadLength, Protocol::Ubx, 6);
    }
    let total = len + UBX_OVERHEAD;
    let (Some(body), Some(ck)) = (b.get(2..6 + len), b.get(6 + len..total)) else {
        return Candidate::Incomplete;
    };
    if ubx_fletcher(body) == [ck[0], ck[1]] {
        Candidate::Valid(total)
    } else {
        Candidate::Rejected(FrameErrorKind::BadChecksum, Protocol::Ubx, total)
    }
}

fn examine_nmea(b: &[u8]) -> Candidate {
    let limit = b.len().min(NMEA_MAX_LEN);
    for (i, &c) in b.iter().enumerate().take(limit).skip(1) {
        match c {
            b'*' => return nmea_tail(b, i),
            b'$' => return Candidate::NoFrame,
            0x20..=0x7E => {}
            _ => return Candidate::NoFrame,
        }
    }
    if b.len() >= NMEA_MAX_LEN {
        Candidate::Rejected(FrameErrorKind::BadLength, Protocol::Nmea, NMEA_MAX_LEN)
    } else {
        Candidate::Incomplete
    }
}

/// `b[star]` is `*`: two hex digits and CR LF must follow.
fn nmea_tail(b: &[u8], star: usize) -> Candidate {
    let Some(tail) = b.get(star + 1..star + 5) else {
        // Decide early on what has arrived, so binary noise is not waited on.
        let part = b.get(star + 1..).unwrap_or_default();
        let ok = part.iter().enumerate().all(|(i, &c)| match i {
            0 | 1 => c.is_ascii_hexdigit(),
            2 => c == b'\r',
            _ => c == b'\n',
        });
        return if ok {
            Candidate::Incomplete
        } else {
            Candidate::NoFrame
        };
    };
    let digits = (hex(tail[0]), hex(tail[1]));
    let (Some(hi), Some(lo)) = digits else {
        return Candidate::NoFrame;
    };
    if tail[2] != b'\r' || tail[3] != b'\n' {
        return Candidate::NoFrame;
    }
    let total = star + 5;
    let sum = nmea_xor(b.get(1..star).unwrap_or_default());
    if sum == (hi << 4) | lo {
        Candidate::Valid(total)
    } else {
        Candidate::Rejected(FrameErrorKind::BadChecksum, Protocol::Nmea, total)
    }
}

fn hex(c: u8) -> Option<u8> {
    (c as char).to_digit(16).map(|d| d as u8)
}

fn examine_rtcm(b: &[u8]) -> Candidate {
    let Some(header) = b.get(..3) else {
        return match b.get(1) {
            Some(&x) if x & 0xFC != 0 => Candidate::NoFrame,
            _ => Candidate::Incomplete,
        };
    };
    // Six reserved bits must be zero: most 0xD3 bytes inside binary data fail here.
    if header[1] & 0xFC != 0 {
        return Candidate::NoFrame;
    }
    let len = (usize::from(header[1] & 0x03) << 8) | usize::from(header[2]);
    let total = len + 6;
    let (Some(body), Some(crc)) = (b.get(..3 + len), b.get(3 + len..total)) else {
        return Candidate::Incomplete;
    };
    let want = (u32::from(crc[0]) << 16) | (u32::from(crc[1]) << 8) | u32::from(crc[2]);
    if rtcm_crc24q(body) == want {
        Candidate::Valid(total)
    } else {
        Candidate::Rejected(FrameErrorKind::BadChecksum, Protocol::Rtcm3, total)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn events(bytes: &[u8]) -> (Vec<String>, DemuxStats) {
        let mut d = Demuxer::new();
        let mut out = Vec::new();
        for b in bytes {
            d.push(std::slice::from_ref(b));
            while let Some(e) = d.next() {
                out.push(format!("{e:?}"));
            }
        }
        d.finish();
        while let Some(e) = d.next() {
            out.push(format!("{e:?}"));
        }
        (out, *d.stats())
    }

    #[test]
    fn nmea_bad_checksum_names_its_offset() {
        let s = b"xx$GPGLL,4916.45,N,12311.12,W,225444,A*32\r\n$GPGLL,4916.45,N,12311.12,W,225444,A*31\r\n";
        let (ev, st) = events(s);
        assert_eq!(st.nmea_bad_checksum, 1);
        assert_eq!(st.nmea_sentences, 1);
        // The checksum error is reported when found; the garbage run holding it (from the
        // two stray bytes to the next sentence) when it ends.
        assert!(
            ev[0].contains("BadChecksum") && ev[0].contains("offset: 2"),
            "{ev:?}"
        );
        assert!(
            ev[1].contains("Garbage") && ev[1].contains("offset: 0, len: 43"),
            "{ev:?}"
        );
        assert_eq!(st.garbage_bytes + st.nmea_bytes, s.len() as u64);
    }

    #[test]
    fn ubx_length_above_the_maximum_is_a_bad_length() {
        let mut s = vec![0xB5, 0x62, 0x01, 0x07, 0xFF, 0xFF];
        let mut eoe = Vec::new();
        crate::write_ubx_frame(0x01, 0x61, &[1, 2, 3, 4], &mut eoe);
        s.extend_from_slice(&eoe);
        let (_, st) = events(&s);
        assert_eq!(
            (st.ubx_bad_length, st.ubx_frames, st.garbage_bytes),
            (1, 1, 6)
        );
    }

    #[test]
    fn stream_cut_inside_a_frame_is_truncated_not_corrupt() {
        let mut s = Vec::new();
        crate::write_ubx_frame(0x01, 0x61, &[1, 2, 3, 4], &mut s);
        crate::write_ubx_frame(0x01, 0x61, &[5, 6, 7, 8], &mut s);
        s.truncate(s.len() - 3);
        let (ev, st) = events(&s);
        assert_eq!(
            (st.ubx_frames, st.truncated_bytes, st.checksum_errors()),
            (1, 9, 0)
        );
        assert!(
            ev.last()
                .is_some_and(|e| e.contains("Truncated") && e.contains("offset: 12"))
        );
    }
}
