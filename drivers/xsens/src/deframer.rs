//! Finds Xbus messages in a serial byte stream fed in arbitrary chunks (a read can split a
//! message anywhere). Check-then-parse: a message is handed out only once its checksum
//! holds; complete messages inside the chunk are lent without copying, and only a message
//! split across reads is kept in a buffer reserved once. A failed candidate skips just its
//! preamble byte, so a real message behind a false 0xFA is still found.

use crate::error::FramingError;
use crate::frame::{
    Frame, Header, MAX_FRAME, MAX_PAYLOAD, PREAMBLE, checksum_residue, plausible_bus_id,
    read_header,
};

/// Counts of everything the deframer saw, each error kind with the offset of its last case.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FramingStats {
    /// Bytes fed so far (the stream offset of the next byte).
    pub bytes: u64,
    /// Messages that passed the checksum.
    pub messages: u64,
    pub skipped_bytes: u64,
    pub skipped_runs: u64,
    pub checksum_errors: u64,
    pub length_errors: u64,
    pub truncated: u64,
    pub first_error: Option<FramingError>,
    pub last_error: Option<FramingError>,
}

impl FramingStats {
    pub fn errors(&self) -> u64 {
        self.skipped_runs + self.checksum_errors + self.length_errors + self.truncated
    }

    fn record(&mut self, e: FramingError) {
        match e {
            FramingError::Skipped { len, .. } => {
                self.skipped_runs += 1;
                self.skipped_bytes += len;
            }
            FramingError::Checksum { .. } => self.checksum_errors += 1,
            FramingError::Length { .. } => self.length_errors += 1,
            FramingError::Truncated { .. } => self.truncated += 1,
        }
        self.first_error.get_or_insert(e);
        self.last_error = Some(e);
    }
}

/// What the deframer hands out, in stream order.
#[derive(Clone, Copy, Debug)]
pub enum Event<'a> {
    /// A checksum-valid message whose preamble is at stream byte `offset`.
    Message { offset: u64, frame: Frame<&'a [u8]> },
    /// Bytes that did not form a message (already counted in `FramingStats`).
    Error(FramingError),
}

/// Stream state between reads. One per serial port or log file.
#[derive(Debug)]
pub struct Deframer {
    /// A candidate message split across reads, starting at its preamble (or leftovers of a
    /// failed candidate that still have to be rescanned).
    pending: Vec<u8>,
    /// Stream offset of `pending[0]`.
    pending_offset: u64,
    /// Bytes of `pending` lent out by the last event, dropped at the next call.
    lent: usize,
    /// The run of skipped bytes not yet reported: (start offset, length).
    skip: Option<(u64, u64)>,
    /// `finish` was called: incomplete candidates are truncations, not waits.
    eof: bool,
    stats: FramingStats,
}

impl Default for Deframer {
    fn default() -> Self {
        Self::new()
    }
}

impl Deframer {
    pub fn new() -> Self {
        Deframer {
            pending: Vec::with_capacity(MAX_FRAME),
            pending_offset: 0,
            lent: 0,
            skip: None,
            eof: false,
            stats: FramingStats::default(),
        }
    }

    pub fn stats(&self) -> &FramingStats {
        &self.stats
    }

    /// Feeds the next bytes of the stream; iterate the result with `while let Some(ev) =
    /// frames.next()` until it returns `None`, then read again.
    pub fn push<'d, 'i>(&'d mut self, input: &'i [u8]) -> Messages<'d, 'i> {
        self.eof = false;
        let base = self.stats.bytes;
        self.stats.bytes += input.len() as u64;
        Messages {
            d: self,
            input,
            pos: 0,
            base,
        }
    }

    /// End of stream: what is still buffered is rescanned, then reported as truncated or
    /// skipped. Iterate like `push`. Feeding more afterwards continues the same stream.
    pub fn finish(&mut self) -> Messages<'_, 'static> {
        self.eof = true;
        let base = self.stats.bytes;
        Messages {
            d: self,
            input: &[],
            pos: 0,
            base,
        }
    }

    fn extend_skip(&mut self, offset: u64, len: u64) {
        if len == 0 {
            return;
        }
        match &mut self.skip {
            Some((_, run)) => *run += len,
            None => self.skip = Some((offset, len)),
        }
    }

    fn close_skip(&mut self) -> Option<FramingError> {
        let (offset, len) = self.skip.take()?;
        let e = FramingError::Skipped { offset, len };
        self.stats.record(e);
        Some(e)
    }

    fn fail(&mut self, e: FramingError) -> Step {
        self.stats.record(e);
        Step::Error(e)
    }

    /// Drops `n` bytes from the front of `pending`.
    fn drop_pending(&mut self, n: usize) {
        self.pending.drain(..n);
        self.pending_offset += n as u64;
    }
}

/// One decision of the scanner; frames are lent after it returns, so no borrow lives across
/// loop turns.
enum Step {
    FromPending(usize),
    FromInput { start: usize, len: usize },
    Error(FramingError),
    NeedMore,
    Again,
}

/// The events of one `push` (or `finish`), a lending iterator over the deframer.
pub struct Messages<'d, 'i> {
    d: &'d mut Deframer,
    input: &'i [u8],
    pos: usize,
    /// Stream offset of `input[0]`.
    base: u64,
}

impl Messages<'_, '_> {
    #[allow(clippy::should_implement_trait)] // lending: events borrow the deframer
    pub fn next(&mut self) -> Option<Event<'_>> {
        if self.d.lent > 0 {
            let n = self.d.lent;
            self.d.lent = 0;
            self.d.drop_pending(n);
        }
        loop {
            match self.step() {
                Step::FromPending(len) => {
                    self.d.lent = len;
                    self.d.stats.messages += 1;
                    let offset = self.d.pending_offset;
                    let bytes = &self.d.pending[..len];
                    let header = header_len(bytes);
                    return Some(Event::Message {
                        offset,
                        frame: Frame::new_unchecked(bytes, header),
                    });
                }
                Step::FromInput { start, len } => {
                    self.d.stats.messages += 1;
                    let input: &[u8] = self.input;
                    let bytes = &input[start..start + len];
                    return Some(Event::Message {
                        offset: self.base + start as u64,
                        frame: Frame::new_unchecked(bytes, header_len(bytes)),
                    });
                }
                Step::Error(e) => return Some(Event::Error(e)),
                Step::NeedMore => return None,
                Step::Again => {}
            }
        }
    }

    fn step(&mut self) -> Step {
        if self.d.pending.is_empty() {
            self.step_input()
        } else {
            self.step_pending()
        }
    }

    /// Moves up to `want - pending.len()` input bytes into `pending`; true once it is that long.
    fn top_up(&mut self, want: usize) -> bool {
        let missing = want.saturating_sub(self.d.pending.len());
        let take = missing.min(self.input.len() - self.pos);
        self.d
            .pending
            .extend_from_slice(&self.input[self.pos..self.pos + take]);
        self.pos += take;
        self.d.pending.len() >= want
    }

    fn step_pending(&mut self) -> Step {
        let d = &mut *self.d;
        if d.pending.first() != Some(&PREAMBLE) {
            let p = d
                .pending
                .iter()
                .position(|&b| b == PREAMBLE)
                .unwrap_or(d.pending.len());
            d.extend_skip(d.pending_offset, p as u64);
            d.drop_pending(p);
            return Step::Again;
        }
        match d.pending.get(1) {
            None => {
                if self.top_up(2) {
                    return Step::Again;
                }
                let offset = self.d.pending_offset;
                return self.wait_or_truncate(offset);
            }
            Some(&bid) if !plausible_bus_id(bid) => {
                d.extend_skip(d.pending_offset, 1);
                d.drop_pending(1);
                return Step::Again;
            }
            Some(_) => {}
        }
        if let Some(e) = d.close_skip() {
            return Step::Error(e);
        }
        let offset = self.d.pending_offset;
        match read_header(&self.d.pending) {
            Header::Incomplete { need } => {
                if self.top_up(need) {
                    Step::Again
                } else {
                    self.wait_or_truncate(offset)
                }
            }
            Header::TooLong { payload } => {
                self.d.extend_skip(offset, 1);
                self.d.drop_pending(1);
                self.d.fail(FramingError::Length {
                    offset,
                    len: payload,
                    max: MAX_PAYLOAD,
                })
            }
            Header::Sized { header, payload } => {
                let total = header + payload + 1;
                if !self.top_up(total) {
                    return self.wait_or_truncate(offset);
                }
                let Some(candidate) = self.d.pending.get(..total) else {
                    return Step::NeedMore;
                };
                if checksum_residue(candidate) == 0 {
                    Step::FromPending(total)
                } else {
                    let mid = crate::mid::MessageId::from_raw(candidate[2]);
                    self.d.extend_skip(offset, 1);
                    self.d.drop_pending(1);
                    self.d.fail(FramingError::Checksum {
                        offset,
                        mid,
                        len: payload,
                    })
                }
            }
        }
    }

    /// A candidate in `pending` lacks bytes: wait for the next read, or at end of stream
    /// report it and rescan what follows its preamble.
    fn wait_or_truncate(&mut self, offset: u64) -> Step {
        if !self.d.eof {
            return Step::NeedMore;
        }
        let end = self.d.stats.bytes;
        self.d.extend_skip(offset, 1);
        self.d.drop_pending(1);
        self.d.fail(FramingError::Truncated { offset, end })
    }

    fn step_input(&mut self) -> Step {
        let rest = &self.input[self.pos..];
        let found = rest.iter().position(|&b| b == PREAMBLE);
        let skipped = found.unwrap_or(rest.len());
        self.d
            .extend_skip(self.base + self.pos as u64, skipped as u64);
        self.pos += skipped;
        if found.is_none() {
            if self.d.eof
                && let Some(e) = self.d.close_skip()
            {
                return Step::Error(e);
            }
            return Step::NeedMore;
        }
        if let Some(&bid) = self.input.get(self.pos + 1)
            && !plausible_bus_id(bid)
        {
            self.d.extend_skip(self.base + self.pos as u64, 1);
            self.pos += 1;
            return Step::Again;
        }
        if let Some(e) = self.d.close_skip() {
            return Step::Error(e);
        }
        let start = self.pos;
        let offset = self.base + start as u64;
        let rest = &self.input[start..];
        let total = match read_header(rest) {
            Header::Incomplete { .. } => None,
            Header::TooLong { payload } => {
                self.d.extend_skip(offset, 1);
                self.pos += 1;
                return self.d.fail(FramingError::Length {
                    offset,
                    len: payload,
                    max: MAX_PAYLOAD,
                });
            }
            Header::Sized { header, payload } => Some(header + payload + 1),
        };
        match total.and_then(|t| rest.get(..t)) {
            None => {
                // Split across reads: keep it (at most MAX_FRAME bytes, reserved up front).
                self.d.pending.extend_from_slice(rest);
                self.d.pending_offset = offset;
                self.pos = self.input.len();
                Step::NeedMore
            }
            Some(candidate) if checksum_residue(candidate) == 0 => {
                self.pos = start + candidate.len();
                Step::FromInput {
                    start,
                    len: candidate.len(),
                }
            }
            Some(candidate) => {
                let e = FramingError::Checksum {
                    offset,
                    mid: crate::mid::MessageId::from_raw(candidate[2]),
                    len: candidate.len() - header_len(candidate) - 1,
                };
                self.d.extend_skip(offset, 1);
                self.pos += 1;
                self.d.fail(e)
            }
        }
    }
}

impl Drop for Messages<'_, '_> {
    /// Whatever the caller did not iterate is kept for the next read, so no byte is lost.
    fn drop(&mut self) {
        if self.d.lent > 0 {
            let n = self.d.lent;
            self.d.lent = 0;
            self.d.drop_pending(n);
        }
        if self.pos < self.input.len() {
            let rest = &self.input[self.pos..];
            // `pending` always ends where `pos` is, so the bytes stay contiguous.
            if self.d.pending.is_empty() {
                self.d.pending_offset = self.base + self.pos as u64;
            }
            self.d.pending.extend_from_slice(rest);
        }
    }
}

/// Header length of a message already known to be complete.
fn header_len(msg: &[u8]) -> usize {
    match read_header(msg) {
        Header::Sized { header, .. } => header,
        _ => crate::frame::HEADER_LEN,
    }
}
