//! The whole receive path for one port or log: `Decoder` runs the `Deframer`, decodes each
//! MTData2 message into its reused `Sample`, parses replies, keeps the `Inventory`, and
//! hands every outcome to a callback in stream order. Ingest wraps it in its read loop.

use crate::config::Reply;
use crate::deframer::{Deframer, Event, FramingStats, Messages};
use crate::error::{DataError, FramingError, MessageError};
use crate::frame::Frame;
use crate::inventory::Inventory;
use crate::mid::MessageId;
use crate::mtdata2::{Packets, decode_packet};
use crate::sample::Sample;

/// One outcome of the stream. Offsets are stream byte offsets of the message's preamble.
#[derive(Debug)]
pub enum Output<'a> {
    /// A fully decoded MTData2 message.
    Data { offset: u64, sample: &'a Sample },
    /// An MTData2 message whose payload broke off; `sample` holds the packets before the
    /// fault (error offsets are within the payload, which starts at `payload_offset`).
    PartialData {
        offset: u64,
        payload_offset: usize,
        sample: &'a Sample,
        error: DataError,
    },
    /// A reply to configuration (acks, DeviceID, output configuration, Error).
    Reply { offset: u64, reply: Reply },
    /// A valid message of a MID this crate does not interpret, or a malformed reply.
    Other {
        offset: u64,
        frame: Frame<&'a [u8]>,
        error: Option<MessageError>,
    },
    /// Bytes that formed no message.
    Framing(FramingError),
}

#[derive(Debug, Default)]
pub struct Decoder {
    deframer: Deframer,
    sample: Sample,
    inventory: Inventory,
}

impl Decoder {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn framing(&self) -> &FramingStats {
        self.deframer.stats()
    }

    pub fn inventory(&self) -> &Inventory {
        &self.inventory
    }

    /// Feeds bytes read at host time `rx` (ns of the caller's clock).
    pub fn push(&mut self, bytes: &[u8], rx: i64, mut on: impl FnMut(Output<'_>)) {
        let messages = self.deframer.push(bytes);
        drain(messages, &mut self.sample, &mut self.inventory, rx, &mut on);
    }

    /// End of stream: reports a message cut short and trailing noise.
    pub fn finish(&mut self, rx: i64, mut on: impl FnMut(Output<'_>)) {
        let messages = self.deframer.finish();
        drain(messages, &mut self.sample, &mut self.inventory, rx, &mut on);
    }
}

fn drain(
    mut messages: Messages<'_, '_>,
    sample: &mut Sample,
    inventory: &mut Inventory,
    rx: i64,
    on: &mut impl FnMut(Output<'_>),
) {
    while let Some(event) = messages.next() {
        match event {
            Event::Error(e) => on(Output::Framing(e)),
            Event::Message { offset, frame } => {
                inventory.note_message(frame.mid(), offset, rx);
                handle(offset, frame, sample, inventory, on);
            }
        }
    }
}

fn handle(
    offset: u64,
    frame: Frame<&[u8]>,
    sample: &mut Sample,
    inventory: &mut Inventory,
    on: &mut impl FnMut(Output<'_>),
) {
    if frame.mid() == MessageId::MtData2 {
        sample.clear();
        let mut error = None;
        for packet in Packets::new(frame.payload()) {
            match packet.and_then(|p| {
                inventory.note_packet(p.id);
                decode_packet(p, sample)
            }) {
                Ok(()) => {}
                Err(e) => {
                    error = Some(e);
                    break;
                }
            }
        }
        inventory.note_sample(sample);
        match error {
            None => on(Output::Data { offset, sample }),
            Some(error) => {
                inventory.data_errors += 1;
                on(Output::PartialData {
                    offset,
                    payload_offset: frame.payload_offset(),
                    sample,
                    error,
                });
            }
        }
        return;
    }
    match Reply::parse(&frame) {
        Ok(Some(reply)) => on(Output::Reply { offset, reply }),
        Ok(None) => on(Output::Other {
            offset,
            frame,
            error: None,
        }),
        Err(e) => {
            inventory.message_errors += 1;
            on(Output::Other {
                offset,
                frame,
                error: Some(e),
            });
        }
    }
}
