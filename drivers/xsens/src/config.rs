//! Configuration traffic (MT0101P 5.3, chapter 8): the commands start-up sends, built as
//! bytes for ingest to write, and the device's replies parsed from received frames. The
//! output configuration is a typed list of (XDI, rate) with a fixed capacity of 32.

use crate::error::{EmitError, MessageError};
use crate::frame::{Frame, FrameRepr};
use crate::mid::MessageId;
use crate::xdi::DataId;

/// Most entries SetOutputConfiguration accepts.
pub const MAX_OUTPUTS: usize = 32;
/// Rate value meaning "every sample / as fast as the output allows" (0 means the same).
pub const RATE_MAX: u16 = 0xFFFF;

/// One output and its rate in Hz.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutputSetting {
    pub id: DataId,
    pub rate_hz: u16,
}

/// The payload of Set/ReqOutputConfiguration and of its ack: up to 32 settings, inline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutputConfiguration {
    settings: [OutputSetting; MAX_OUTPUTS],
    len: usize,
}

impl Default for OutputConfiguration {
    fn default() -> Self {
        OutputConfiguration {
            settings: [OutputSetting {
                id: DataId(0),
                rate_hz: 0,
            }; MAX_OUTPUTS],
            len: 0,
        }
    }
}

impl OutputConfiguration {
    pub fn new(settings: &[OutputSetting]) -> Result<Self, MessageError> {
        let mut c = OutputConfiguration::default();
        let Some(dst) = c.settings.get_mut(..settings.len()) else {
            return Err(MessageError::TooManySettings {
                count: settings.len(),
                max: MAX_OUTPUTS,
            });
        };
        dst.copy_from_slice(settings);
        c.len = settings.len();
        Ok(c)
    }

    pub fn settings(&self) -> &[OutputSetting] {
        &self.settings[..self.len]
    }

    /// Parses `N x {XDI u16 BE, rate u16 BE}` (a bare payload, e.g. `einrideN.outputconfig.bin`).
    pub fn parse(payload: &[u8]) -> Result<Self, MessageError> {
        if !payload.len().is_multiple_of(4) {
            return Err(MessageError::Size {
                mid: MessageId::OutputConfiguration,
                expected: payload.len() / 4 * 4,
                actual: payload.len(),
            });
        }
        let count = payload.len() / 4;
        if count > MAX_OUTPUTS {
            return Err(MessageError::TooManySettings {
                count,
                max: MAX_OUTPUTS,
            });
        }
        let mut c = OutputConfiguration::default();
        for (slot, b) in c.settings.iter_mut().zip(payload.chunks_exact(4)) {
            if let &[x0, x1, r0, r1] = b {
                *slot = OutputSetting {
                    id: DataId(u16::from_be_bytes([x0, x1])),
                    rate_hz: u16::from_be_bytes([r0, r1]),
                };
            }
        }
        c.len = count;
        Ok(c)
    }

    /// Payload bytes, 4 per setting.
    pub fn emit_payload(&self, out: &mut Vec<u8>) {
        for s in self.settings() {
            out.extend_from_slice(&s.id.raw().to_be_bytes());
            out.extend_from_slice(&s.rate_hz.to_be_bytes());
        }
    }

    /// Same outputs in the same order; a rate of 0 and 0xFFFF both mean "max", and the
    /// device reports which one it applied.
    pub fn same_outputs(&self, other: &OutputConfiguration) -> bool {
        let norm = |r: u16| if r == 0 { RATE_MAX } else { r };
        self.len == other.len
            && self
                .settings()
                .iter()
                .zip(other.settings())
                .all(|(a, b)| a.id == b.id && norm(a.rate_hz) == norm(b.rate_hz))
    }
}

/// A host-to-device command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    GoToConfig,
    GoToMeasurement,
    ReqDid,
    ReqOutputConfiguration,
    SetOutputConfiguration(OutputConfiguration),
    WakeUpAck,
    Reset,
}

impl Command {
    pub fn mid(&self) -> MessageId {
        match self {
            Command::GoToConfig => MessageId::GoToConfig,
            Command::GoToMeasurement => MessageId::GoToMeasurement,
            Command::ReqDid => MessageId::ReqDid,
            Command::ReqOutputConfiguration | Command::SetOutputConfiguration(_) => {
                MessageId::OutputConfiguration
            }
            Command::WakeUpAck => MessageId::WakeUpAck,
            Command::Reset => MessageId::Reset,
        }
    }

    /// The MID of the acknowledgement the device answers with.
    pub fn ack_mid(&self) -> MessageId {
        MessageId::from_raw(self.mid().raw().wrapping_add(1))
    }

    /// Appends the framed command (bus id 0xFF) to `out` and returns its length.
    pub fn emit(&self, out: &mut Vec<u8>) -> Result<usize, EmitError> {
        let mut payload = [0u8; 4 * MAX_OUTPUTS];
        let len = match self {
            Command::SetOutputConfiguration(c) => {
                for (b, s) in payload.chunks_exact_mut(4).zip(c.settings()) {
                    b[..2].copy_from_slice(&s.id.raw().to_be_bytes());
                    b[2..].copy_from_slice(&s.rate_hz.to_be_bytes());
                }
                4 * c.settings().len()
            }
            _ => 0,
        };
        FrameRepr::new(self.mid(), &payload[..len]).emit_vec(out)
    }

    /// Reads a command back from a frame (for device emulators and round-trip tests).
    pub fn parse<T: AsRef<[u8]>>(frame: &Frame<T>) -> Result<Option<Self>, MessageError> {
        let p = frame.payload();
        let empty = |c: Command| {
            if p.is_empty() {
                Ok(Some(c))
            } else {
                Err(MessageError::Size {
                    mid: frame.mid(),
                    expected: 0,
                    actual: p.len(),
                })
            }
        };
        match frame.mid() {
            MessageId::GoToConfig => empty(Command::GoToConfig),
            MessageId::GoToMeasurement => empty(Command::GoToMeasurement),
            MessageId::ReqDid => empty(Command::ReqDid),
            MessageId::WakeUpAck => empty(Command::WakeUpAck),
            MessageId::Reset => empty(Command::Reset),
            MessageId::OutputConfiguration if p.is_empty() => {
                Ok(Some(Command::ReqOutputConfiguration))
            }
            MessageId::OutputConfiguration => Ok(Some(Command::SetOutputConfiguration(
                OutputConfiguration::parse(p)?,
            ))),
            _ => Ok(None),
        }
    }
}

/// Error codes of the Error message (MID 0x42).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorCode {
    PeriodOutOfRange,
    InvalidMessage,
    /// Too much output for the baud rate.
    TimerOverflow,
    BaudRateOutOfRange,
    InvalidParameter,
    DeviceError,
    Unknown(u8),
}

impl ErrorCode {
    pub fn from_raw(raw: u8) -> Self {
        match raw {
            0x03 => ErrorCode::PeriodOutOfRange,
            0x04 => ErrorCode::InvalidMessage,
            0x1E => ErrorCode::TimerOverflow,
            0x20 => ErrorCode::BaudRateOutOfRange,
            0x21 => ErrorCode::InvalidParameter,
            0x28 => ErrorCode::DeviceError,
            other => ErrorCode::Unknown(other),
        }
    }

    pub fn raw(self) -> u8 {
        match self {
            ErrorCode::PeriodOutOfRange => 0x03,
            ErrorCode::InvalidMessage => 0x04,
            ErrorCode::TimerOverflow => 0x1E,
            ErrorCode::BaudRateOutOfRange => 0x20,
            ErrorCode::InvalidParameter => 0x21,
            ErrorCode::DeviceError => 0x28,
            ErrorCode::Unknown(raw) => raw,
        }
    }
}

/// A device-to-host message other than MTData2.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reply {
    GoToConfigAck,
    GoToMeasurementAck,
    ResetAck,
    WakeUp,
    /// 4 bytes on 1/10/100-series devices, 8 on the 600-series (widened here).
    DeviceId(u64),
    OutputConfiguration(OutputConfiguration),
    Error(ErrorCode),
}

impl Reply {
    /// Parses a reply; `Ok(None)` for MIDs that are not replies (MTData2, commands, unknown).
    pub fn parse<T: AsRef<[u8]>>(frame: &Frame<T>) -> Result<Option<Self>, MessageError> {
        let p = frame.payload();
        let mid = frame.mid();
        let size = |expected: usize| MessageError::Size {
            mid,
            expected,
            actual: p.len(),
        };
        let empty = |r: Reply| {
            if p.is_empty() {
                Ok(Some(r))
            } else {
                Err(size(0))
            }
        };
        match mid {
            MessageId::GoToConfigAck => empty(Reply::GoToConfigAck),
            MessageId::GoToMeasurementAck => empty(Reply::GoToMeasurementAck),
            MessageId::ResetAck => empty(Reply::ResetAck),
            MessageId::WakeUp => empty(Reply::WakeUp),
            MessageId::DeviceId => match *p {
                [a, b, c, d] => Ok(Some(Reply::DeviceId(u64::from(u32::from_be_bytes([
                    a, b, c, d,
                ]))))),
                [a, b, c, d, e, f, g, h] => Ok(Some(Reply::DeviceId(u64::from_be_bytes([
                    a, b, c, d, e, f, g, h,
                ])))),
                _ => Err(size(4)),
            },
            MessageId::OutputConfigurationAck => Ok(Some(Reply::OutputConfiguration(
                OutputConfiguration::parse(p)?,
            ))),
            MessageId::Error => match *p {
                // Some firmware appends detail bytes after the code; the code comes first.
                [code, ..] => Ok(Some(Reply::Error(ErrorCode::from_raw(code)))),
                [] => Err(size(1)),
            },
            _ => Ok(None),
        }
    }

    /// Appends the framed reply (device emulators and tests).
    pub fn emit(&self, out: &mut Vec<u8>) -> Result<usize, EmitError> {
        let mut buf = [0u8; 4 * MAX_OUTPUTS];
        let (mid, len) = match self {
            Reply::GoToConfigAck => (MessageId::GoToConfigAck, 0),
            Reply::GoToMeasurementAck => (MessageId::GoToMeasurementAck, 0),
            Reply::ResetAck => (MessageId::ResetAck, 0),
            Reply::WakeUp => (MessageId::WakeUp, 0),
            Reply::DeviceId(id) => match u32::try_from(*id) {
                Ok(short) => {
                    buf[..4].copy_from_slice(&short.to_be_bytes());
                    (MessageId::DeviceId, 4)
                }
                Err(_) => {
                    buf[..8].copy_from_slice(&id.to_be_bytes());
                    (MessageId::DeviceId, 8)
                }
            },
            Reply::OutputConfiguration(c) => {
                for (b, s) in buf.chunks_exact_mut(4).zip(c.settings()) {
                    b[..2].copy_from_slice(&s.id.raw().to_be_bytes());
                    b[2..].copy_from_slice(&s.rate_hz.to_be_bytes());
                }
                (MessageId::OutputConfigurationAck, 4 * c.settings().len())
            }
            Reply::Error(code) => {
                buf[0] = code.raw();
                (MessageId::Error, 1)
            }
        };
        FrameRepr::new(mid, &buf[..len]).emit_vec(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_round_trip() {
        let cfg = OutputConfiguration::new(&[
            OutputSetting {
                id: DataId(0x1020),
                rate_hz: RATE_MAX,
            },
            OutputSetting {
                id: DataId(0x2030),
                rate_hz: 100,
            },
        ])
        .unwrap();
        for cmd in [
            Command::GoToConfig,
            Command::GoToMeasurement,
            Command::ReqDid,
            Command::ReqOutputConfiguration,
            Command::SetOutputConfiguration(cfg),
            Command::WakeUpAck,
            Command::Reset,
        ] {
            let mut out = Vec::new();
            cmd.emit(&mut out).unwrap();
            let f = Frame::new_checked(&out[..]).unwrap();
            assert_eq!(Command::parse(&f).unwrap(), Some(cmd));
        }
        let mut out = Vec::new();
        Command::GoToConfig.emit(&mut out).unwrap();
        assert_eq!(out, [0xFA, 0xFF, 0x30, 0x00, 0xD1]);
        assert_eq!(Command::GoToConfig.ack_mid(), MessageId::GoToConfigAck);
    }

    #[test]
    fn replies_round_trip() {
        let cfg = OutputConfiguration::new(&[OutputSetting {
            id: DataId(0x7010),
            rate_hz: 4,
        }])
        .unwrap();
        for r in [
            Reply::GoToConfigAck,
            Reply::GoToMeasurementAck,
            Reply::ResetAck,
            Reply::WakeUp,
            Reply::DeviceId(0x0360_1234),
            Reply::DeviceId(0x0123_4567_89AB_CDEF),
            Reply::OutputConfiguration(cfg),
            Reply::Error(ErrorCode::TimerOverflow),
            Reply::Error(ErrorCode::Unknown(0x99)),
        ] {
            let mut out = Vec::new();
            r.emit(&mut out).unwrap();
            let f = Frame::new_checked(&out[..]).unwrap();
            assert_eq!(Reply::parse(&f).unwrap(), Some(r));
        }
    }

    #[test]
    fn malformed_replies_name_the_message() {
        let mut out = Vec::new();
        FrameRepr::new(MessageId::DeviceId, &[1, 2, 3])
            .emit_vec(&mut out)
            .unwrap();
        let f = Frame::new_checked(&out[..]).unwrap();
        assert_eq!(
            Reply::parse(&f),
            Err(MessageError::Size {
                mid: MessageId::DeviceId,
                expected: 4,
                actual: 3
            })
        );
        assert!(matches!(
            OutputConfiguration::parse(&[0; 6]),
            Err(MessageError::Size { .. })
        ));
        assert!(matches!(
            OutputConfiguration::parse(&[0; 4 * 33]),
            Err(MessageError::TooManySettings { count: 33, .. })
        ));
    }
}
