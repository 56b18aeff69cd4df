//! Sans-IO start-up configuration: sends one CFG-VALSET per key and waits for its ACK-ACK
//! or ACK-NAK, with a timeout and resends, time passed in by the caller.
//!
//! One key per message because an ACK-NAK names only the message (class 0x06, id 0x8A),
//! and the receiver rejects a VALSET as a whole: sent alone, a NAK names the key. A NAK is
//! recorded and the next key is sent; a key that gets no reply after every attempt aborts
//! the run (the receiver is not listening: wrong port, baud or protocol).

use std::time::Duration;

use ublox::cfg_val::CfgKey;
use ublox::cfg_val::CfgVal;

use crate::cfg::{Layers, key_id, valset_frame};
use crate::error::ConfigError;
use crate::msg::{Message, id};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailReason {
    /// ACK-NAK: the receiver refused this key or value.
    Nak,
    /// No ACK-ACK / ACK-NAK within the timeout, this many times.
    NoReply { attempts: u8 },
}

/// A key the receiver did not take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KeyFailure {
    pub key: CfgKey,
    pub key_id: u32,
    pub reason: FailReason,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome<'a> {
    InProgress,
    /// Every key was answered; `rejected` lists the NAKed ones (empty: all set).
    Done {
        rejected: &'a [KeyFailure],
    },
    /// The receiver stopped answering at this key; keys after it were not sent.
    Aborted {
        at: KeyFailure,
        rejected: &'a [KeyFailure],
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    Send { attempts: u8 },
    Wait { deadline: Duration, attempts: u8 },
    Done,
    Aborted(KeyFailure),
}

struct Step {
    key: CfgKey,
    key_id: u32,
    frame: Vec<u8>,
}

pub struct Configurator {
    steps: Vec<Step>,
    current: usize,
    state: State,
    timeout: Duration,
    max_attempts: u8,
    rejected: Vec<KeyFailure>,
}

impl Configurator {
    /// `timeout` per attempt (u-blox answer within about a second); `max_attempts` >= 1.
    pub fn new(
        layers: Layers,
        items: &[CfgVal],
        timeout: Duration,
        max_attempts: u8,
    ) -> Result<Self, ConfigError> {
        let steps = items
            .iter()
            .map(|item| {
                Ok(Step {
                    key: item.key(),
                    key_id: key_id(item),
                    frame: valset_frame(layers, std::slice::from_ref(item))?,
                })
            })
            .collect::<Result<Vec<_>, ConfigError>>()?;
        let state = if steps.is_empty() {
            State::Done
        } else {
            State::Send { attempts: 0 }
        };
        Ok(Configurator {
            steps,
            current: 0,
            state,
            timeout,
            max_attempts: max_attempts.max(1),
            rejected: Vec::new(),
        })
    }

    /// Bytes to write to the port now, if any.
    pub fn poll_transmit(&mut self, now: Duration) -> Option<&[u8]> {
        let State::Send { attempts } = self.state else {
            return None;
        };
        let step = self.steps.get(self.current)?;
        self.state = State::Wait {
            deadline: now + self.timeout,
            attempts: attempts + 1,
        };
        Some(&step.frame)
    }

    /// When [`handle_timeout`](Self::handle_timeout) must next be called.
    pub fn poll_timeout(&self) -> Option<Duration> {
        match self.state {
            State::Wait { deadline, .. } => Some(deadline),
            _ => None,
        }
    }

    pub fn handle_timeout(&mut self, now: Duration) {
        let State::Wait { deadline, attempts } = self.state else {
            return;
        };
        if now < deadline {
            return;
        }
        if attempts < self.max_attempts {
            self.state = State::Send { attempts };
        } else if let Some(step) = self.steps.get(self.current) {
            self.state = State::Aborted(KeyFailure {
                key: step.key,
                key_id: step.key_id,
                reason: FailReason::NoReply { attempts },
            });
        }
    }

    /// Feed every decoded UBX message; ACKs for CFG-VALSET move the run on.
    pub fn handle_message(&mut self, msg: &Message) {
        let (ack, answered) = match msg {
            Message::AckAck(a) => (true, (a.class, a.id)),
            Message::AckNak(a) => (false, (a.class, a.id)),
            _ => return,
        };
        if answered != id::CFG_VALSET || !matches!(self.state, State::Wait { .. }) {
            return;
        }
        if let (false, Some(step)) = (ack, self.steps.get(self.current)) {
            self.rejected.push(KeyFailure {
                key: step.key,
                key_id: step.key_id,
                reason: FailReason::Nak,
            });
        }
        self.current += 1;
        self.state = if self.current < self.steps.len() {
            State::Send { attempts: 0 }
        } else {
            State::Done
        };
    }

    pub fn outcome(&self) -> Outcome<'_> {
        match self.state {
            State::Done => Outcome::Done {
                rejected: &self.rejected,
            },
            State::Aborted(at) => Outcome::Aborted {
                at,
                rejected: &self.rejected,
            },
            _ => Outcome::InProgress,
        }
    }

    /// Keys answered so far, of all keys.
    pub fn progress(&self) -> (usize, usize) {
        (self.current, self.steps.len())
    }
}
