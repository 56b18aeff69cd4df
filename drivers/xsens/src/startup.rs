//! Sans-IO start-up of an MTi: GoToConfig, ReqDID, SetOutputConfiguration, GoToMeasurement,
//! each acknowledged before the next, with a timeout and a bounded number of sends per
//! step. Time is passed in; the caller writes `poll_transmit` bytes to the port, feeds every
//! received frame to `handle_frame` (or every reply a `Decoder` parsed to `handle_reply`)
//! and sleeps until `poll_timeout`. The first command is ready at once: a device waiting
//! in config mode says nothing until spoken to.

use std::time::Duration;

use thiserror::Error;

use crate::config::{Command, ErrorCode, OutputConfiguration, Reply};
use crate::frame::{Frame, MAX_FRAME};

/// A step of the start-up sequence, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    GoToConfig,
    ReqDid,
    SetOutputConfiguration,
    GoToMeasurement,
}

/// Timing and retry policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StartupPolicy {
    /// How long to wait for each ack before sending the command again.
    pub timeout: Duration,
    /// Sends per step before giving up (at least 1). A device streaming at 100 Hz can miss
    /// GoToConfig, so more than one is advisable.
    pub attempts: u32,
}

impl Default for StartupPolicy {
    fn default() -> Self {
        StartupPolicy {
            timeout: Duration::from_millis(500),
            attempts: 5,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum StartupError {
    #[error("no ack for {step:?} after {attempts} attempts")]
    Timeout { step: Step, attempts: u32 },
    #[error("device answered {step:?} with error {code:?} after {attempts} attempts")]
    Rejected {
        step: Step,
        code: ErrorCode,
        attempts: u32,
    },
    /// The ack of SetOutputConfiguration lists other outputs than requested.
    #[error("device applied {applied} outputs other than the {requested} requested")]
    ConfigMismatch { requested: usize, applied: usize },
}

/// What a finished start-up learned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StartupReport {
    pub device_id: Option<u64>,
    /// The output configuration as the device acknowledged it.
    pub applied: OutputConfiguration,
    /// Commands sent in total (retries included).
    pub sends: u32,
    /// Frames received during start-up that were not the awaited reply (MTData2 mostly).
    pub ignored_frames: u64,
}

#[derive(Debug)]
pub struct Startup {
    outputs: OutputConfiguration,
    policy: StartupPolicy,
    step: Step,
    attempts: u32,
    deadline: Option<Duration>,
    outbox: Vec<u8>,
    outbox_ready: bool,
    device_id: Option<u64>,
    sends: u32,
    ignored: u64,
    outcome: Option<Result<StartupReport, StartupError>>,
}

impl Startup {
    /// Starts the sequence at `now`: GoToConfig is ready to send.
    pub fn new(outputs: OutputConfiguration, policy: StartupPolicy, now: Duration) -> Self {
        let mut s = Startup {
            outputs,
            policy: StartupPolicy {
                attempts: policy.attempts.max(1),
                ..policy
            },
            step: Step::GoToConfig,
            attempts: 0,
            deadline: None,
            outbox: Vec::with_capacity(MAX_FRAME),
            outbox_ready: false,
            device_id: None,
            sends: 0,
            ignored: 0,
            outcome: None,
        };
        s.send(now);
        s
    }

    pub fn step(&self) -> Step {
        self.step
    }

    /// `Some` once finished, successfully or not.
    pub fn outcome(&self) -> Option<&Result<StartupReport, StartupError>> {
        self.outcome.as_ref()
    }

    /// Bytes to write to the device now; each command is handed out once.
    pub fn poll_transmit(&mut self) -> Option<&[u8]> {
        if !self.outbox_ready {
            return None;
        }
        self.outbox_ready = false;
        Some(&self.outbox)
    }

    /// When `handle_timeout` must next run (`None` once finished).
    pub fn poll_timeout(&self) -> Option<Duration> {
        self.deadline
    }

    pub fn handle_timeout(&mut self, now: Duration) {
        match self.deadline {
            Some(deadline) if now >= deadline => {}
            _ => return,
        }
        if self.attempts >= self.policy.attempts {
            self.finish(Err(StartupError::Timeout {
                step: self.step,
                attempts: self.attempts,
            }));
        } else {
            self.send(now);
        }
    }

    /// Feeds one received frame; anything but the awaited reply is counted and ignored.
    pub fn handle_frame<T: AsRef<[u8]>>(&mut self, frame: &Frame<T>, now: Duration) {
        match Reply::parse(frame) {
            Ok(Some(reply)) => self.handle_reply(reply, now),
            _ if self.outcome.is_some() => {}
            _ => self.ignored += 1,
        }
    }

    /// Feeds one reply already parsed (by a `Decoder`); anything but the awaited reply is
    /// counted and ignored.
    pub fn handle_reply(&mut self, reply: Reply, now: Duration) {
        if self.outcome.is_some() {
            return;
        }
        match (self.step, reply) {
            (step, Reply::Error(code)) => {
                if self.attempts >= self.policy.attempts {
                    self.finish(Err(StartupError::Rejected {
                        step,
                        code,
                        attempts: self.attempts,
                    }));
                } else {
                    self.send(now);
                }
            }
            (Step::GoToConfig, Reply::GoToConfigAck) => self.advance(Step::ReqDid, now),
            (Step::ReqDid, Reply::DeviceId(id)) => {
                self.device_id = Some(id);
                self.advance(Step::SetOutputConfiguration, now);
            }
            (Step::SetOutputConfiguration, Reply::OutputConfiguration(applied)) => {
                if applied.same_outputs(&self.outputs) {
                    self.outputs = applied;
                    self.advance(Step::GoToMeasurement, now);
                } else {
                    self.finish(Err(StartupError::ConfigMismatch {
                        requested: self.outputs.settings().len(),
                        applied: applied.settings().len(),
                    }));
                }
            }
            (Step::GoToMeasurement, Reply::GoToMeasurementAck) => {
                self.finish(Ok(StartupReport {
                    device_id: self.device_id,
                    applied: self.outputs,
                    sends: self.sends,
                    ignored_frames: self.ignored,
                }));
            }
            _ => self.ignored += 1,
        }
    }

    fn advance(&mut self, step: Step, now: Duration) {
        self.step = step;
        self.attempts = 0;
        self.send(now);
    }

    fn command(&self) -> Command {
        match self.step {
            Step::GoToConfig => Command::GoToConfig,
            Step::ReqDid => Command::ReqDid,
            Step::SetOutputConfiguration => Command::SetOutputConfiguration(self.outputs),
            Step::GoToMeasurement => Command::GoToMeasurement,
        }
    }

    fn send(&mut self, now: Duration) {
        self.outbox.clear();
        // A command is at most 5 + 128 bytes, always within MAX_PAYLOAD.
        if self.command().emit(&mut self.outbox).is_err() {
            self.outbox.clear();
        }
        self.outbox_ready = true;
        self.attempts += 1;
        self.sends += 1;
        self.deadline = Some(now + self.policy.timeout);
    }

    fn finish(&mut self, outcome: Result<StartupReport, StartupError>) {
        self.deadline = None;
        self.outbox_ready = false;
        self.outcome = Some(outcome);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::OutputSetting;
    use crate::decoder::{Decoder, Output};
    use crate::frame::FrameRepr;
    use crate::mid::MessageId;
    use crate::xdi::DataId;

    fn outputs() -> OutputConfiguration {
        OutputConfiguration::new(&[
            OutputSetting {
                id: DataId(0x1020),
                rate_hz: 0xFFFF,
            },
            OutputSetting {
                id: DataId(0x2020),
                rate_hz: 100,
            },
        ])
        .unwrap()
    }

    fn command(s: &mut Startup) -> Option<Command> {
        let bytes = s.poll_transmit()?.to_vec();
        Command::parse(&Frame::new_checked(&bytes[..]).unwrap()).unwrap()
    }

    fn framed(r: Reply) -> Vec<u8> {
        let mut out = Vec::new();
        r.emit(&mut out).unwrap();
        out
    }

    /// The daemon's fault was to wait for the device's first bytes before configuring it
    /// again after a replug; the machine itself must never need them.
    #[test]
    fn the_first_command_is_ready_before_the_device_said_anything() {
        let t0 = Duration::from_secs(7);
        let mut s = Startup::new(outputs(), StartupPolicy::default(), t0);
        assert_eq!(command(&mut s), Some(Command::GoToConfig));
        assert_eq!(command(&mut s), None, "each command is handed out once");
        assert_eq!(
            s.poll_timeout(),
            Some(t0 + StartupPolicy::default().timeout)
        );
        // Replies meant for a previous connection's later steps do not move it on.
        s.handle_reply(Reply::DeviceId(1), t0);
        s.handle_reply(Reply::GoToMeasurementAck, t0);
        s.handle_reply(Reply::OutputConfiguration(outputs()), t0);
        assert_eq!((s.step(), s.outcome()), (Step::GoToConfig, None));
        assert_eq!(command(&mut s), None);
    }

    /// What a real MTi sends while being configured, fed one byte per read: MTData2 (one of
    /// extended length) before GoToConfig takes effect and again before the
    /// GoToMeasurement ack, the SetOutputConfiguration ack echoing its payload, and a
    /// second GoToConfigAck for a resent GoToConfig.
    #[test]
    fn replies_split_across_reads_among_data_reach_measurement() {
        let t = Duration::ZERO;
        let mut s = Startup::new(outputs(), StartupPolicy::default(), t);
        let mut dec = Decoder::new();
        let mut sent = vec![command(&mut s).unwrap()];
        let mut long = Vec::new();
        for _ in 0..2 {
            long.extend_from_slice(&[0x77, 0x70, 150]);
            long.extend_from_slice(&[0x5A; 150]);
        }
        let mut data = Vec::new();
        FrameRepr::new(MessageId::MtData2, &long)
            .emit_vec(&mut data)
            .unwrap();
        assert_eq!(data[3], 0xFF, "extended length");
        let replies = [
            framed(Reply::GoToConfigAck),
            framed(Reply::GoToConfigAck),
            framed(Reply::DeviceId(0x0371_0042)),
            framed(Reply::OutputConfiguration(outputs())),
            data.clone(),
            framed(Reply::GoToMeasurementAck),
            data,
        ];
        for bytes in replies.iter().flatten() {
            dec.push(std::slice::from_ref(bytes), 0, |o| {
                if let Output::Reply { reply, .. } = o {
                    s.handle_reply(reply, t);
                }
            });
            sent.extend(command(&mut s));
        }
        assert_eq!(
            sent,
            [
                Command::GoToConfig,
                Command::ReqDid,
                Command::SetOutputConfiguration(outputs()),
                Command::GoToMeasurement
            ]
        );
        let report = s.outcome().unwrap().unwrap();
        assert_eq!(report.device_id, Some(0x0371_0042));
        assert_eq!(report.applied, outputs());
        assert_eq!(report.sends, 4);
        // The second GoToConfigAck came while ReqDID was awaited.
        assert_eq!(report.ignored_frames, 1);
        assert_eq!(dec.framing().errors(), 0);
    }
}
