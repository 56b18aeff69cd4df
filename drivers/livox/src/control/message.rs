//! Typed SDK 1 control messages: host requests (`Request`, sent as CMD), device answers
//! (`Reply`, ACK) and device pushes (`Push`, MSG), each parsed from and emitted to a
//! [`FrameRepr`] payload. Unknown (cmd_set, cmd_id) pairs are kept as `Message::Unknown`.

use core::net::Ipv4Addr;

use super::frame::{CmdType, FrameRepr, VERSION};
use super::values::{
    BroadcastCode, BroadcastInfo, CommandId, Coordinate, Extrinsic, ImuRate, RetCode, ReturnMode,
    WorkState,
};
use crate::error::{EmitError, FrameError};
use crate::status::StatusCode;
use crate::utc::UtcHour;

/// Largest payload this module writes (extrinsic 24 bytes + ret code).
const MAX_PAYLOAD: usize = 32;

/// Handshake request: where the device should send data, IMU and command answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Handshake {
    pub host_ip: Ipv4Addr,
    pub data_port: u16,
    pub cmd_port: u16,
    pub imu_port: u16,
}

/// Heartbeat ACK body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct HeartbeatAck {
    pub ret: RetCode,
    pub work_state: WorkState,
    /// Feature bits (bit 0: rain/fog suppression on).
    pub feature: u8,
    /// Status code, or the init progress in percent while `Initializing`.
    pub status: u32,
}

impl HeartbeatAck {
    /// The status word as status bits; `None` while initialising (it is a progress then).
    pub fn status_code(&self) -> Option<StatusCode> {
        (self.work_state != WorkState::Initializing).then_some(StatusCode(self.status))
    }
}

/// A command the host sends (cmd_type CMD).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Request {
    Handshake(Handshake),
    QueryDeviceInfo,
    Heartbeat,
    /// true: start sampling, false: stop.
    SampleControl(bool),
    CoordinateSystem(Coordinate),
    Disconnect,
    SetExtrinsic(Extrinsic),
    GetExtrinsic,
    SetReturnMode(ReturnMode),
    GetReturnMode,
    SetImuPushFrequency(ImuRate),
    GetImuPushFrequency,
    /// Time of the last PPS edge, from the host's GPRMC (1/0x0A).
    SetUtcTime(UtcHour),
}

/// A device's answer (cmd_type ACK). Getters carry their value only when `ret` is success.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reply {
    Handshake(RetCode),
    DeviceInfo {
        ret: RetCode,
        firmware: Option<[u8; 4]>,
    },
    Heartbeat(HeartbeatAck),
    SampleControl(RetCode),
    CoordinateSystem(RetCode),
    Disconnect(RetCode),
    SetExtrinsic(RetCode),
    GetExtrinsic {
        ret: RetCode,
        extrinsic: Option<Extrinsic>,
    },
    SetReturnMode(RetCode),
    GetReturnMode {
        ret: RetCode,
        mode: Option<ReturnMode>,
    },
    SetImuPushFrequency(RetCode),
    GetImuPushFrequency {
        ret: RetCode,
        rate: Option<ImuRate>,
    },
    SetUtcTime(RetCode),
}

/// A device push (cmd_type MSG).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Push {
    Broadcast(BroadcastInfo),
    /// Abnormal status (0/0x07): the status bits that went wrong.
    AbnormalStatus(StatusCode),
}

/// Any control message, as decoded from one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    Request(Request),
    Reply(Reply),
    Push(Push),
    /// A command id or cmd_type this crate does not decode (counted by the caller).
    Unknown {
        cmd_type: CmdType,
        cmd_set: u8,
        cmd_id: u8,
    },
}

/// Payload reader that names the message in its errors.
struct Payload<'a> {
    b: &'a [u8],
    set: u8,
    id: u8,
}

impl<'a> Payload<'a> {
    fn need(&self, n: usize) -> Result<(), FrameError> {
        if self.b.len() < n {
            return Err(FrameError::Payload {
                cmd_set: self.set,
                cmd_id: self.id,
                needed: n,
                actual: self.b.len(),
            });
        }
        Ok(())
    }
    fn u8(&self, i: usize) -> Result<u8, FrameError> {
        self.need(i + 1)?;
        Ok(self.b[i])
    }
    fn u16(&self, i: usize) -> Result<u16, FrameError> {
        self.need(i + 2)?;
        Ok(u16::from_le_bytes([self.b[i], self.b[i + 1]]))
    }
    fn u32(&self, i: usize) -> Result<u32, FrameError> {
        self.need(i + 4)?;
        Ok(u32::from_le_bytes([
            self.b[i],
            self.b[i + 1],
            self.b[i + 2],
            self.b[i + 3],
        ]))
    }
    fn array<const N: usize>(&self, i: usize) -> Result<[u8; N], FrameError> {
        self.need(i + N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(&self.b[i..i + N]);
        Ok(out)
    }
    fn ret(&self) -> Result<RetCode, FrameError> {
        Ok(self.u8(0)?.into())
    }
    /// Value after the ret code, present only on success and when the bytes are there.
    fn on_success<T>(
        &self,
        read: impl FnOnce(&Self) -> Result<T, FrameError>,
    ) -> Result<Option<T>, FrameError> {
        if self.ret()?.is_ok() {
            read(self).map(Some)
        } else {
            Ok(None)
        }
    }
}

impl Message {
    /// Decodes the payload of a CRC-checked frame.
    pub fn parse(frame: &FrameRepr<'_>) -> Result<Message, FrameError> {
        let p = Payload {
            b: frame.payload,
            set: frame.cmd_set,
            id: frame.cmd_id,
        };
        let id = CommandId::from_set_id(frame.cmd_set, frame.cmd_id);
        let unknown = Message::Unknown {
            cmd_type: frame.cmd_type,
            cmd_set: frame.cmd_set,
            cmd_id: frame.cmd_id,
        };
        Ok(match frame.cmd_type {
            CmdType::Cmd => Request::parse(id, &p)?.map_or(unknown, Message::Request),
            // The Livox SDK sends its handshake request with cmd_type ACK (livox.md (a));
            // the 10-byte payload tells it from the 1-byte handshake answer.
            CmdType::Ack if id == CommandId::Handshake && p.b.len() >= 10 => {
                Request::parse(id, &p)?.map_or(unknown, Message::Request)
            }
            CmdType::Ack => Reply::parse(id, &p)?.map_or(unknown, Message::Reply),
            CmdType::Msg => Push::parse(id, &p)?.map_or(unknown, Message::Push),
            CmdType::Unknown(_) => unknown,
        })
    }

    /// Checks and decodes one datagram.
    pub fn parse_bytes(bytes: &[u8]) -> Result<(u16, Message), FrameError> {
        let frame = FrameRepr::parse_bytes(bytes)?;
        Ok((frame.seq, Message::parse(&frame)?))
    }

    /// Writes the message as a frame with `seq` into `buf`; returns the frame length.
    pub fn emit(&self, seq: u16, buf: &mut [u8]) -> Result<usize, EmitError> {
        let mut payload = [0u8; MAX_PAYLOAD];
        let (cmd_type, id, n) = match self {
            Message::Request(r) => (CmdType::Cmd, r.id(), r.write(&mut payload)),
            Message::Reply(r) => (CmdType::Ack, r.id(), r.write(&mut payload)),
            Message::Push(p) => (CmdType::Msg, p.id(), p.write(&mut payload)),
            Message::Unknown {
                cmd_type,
                cmd_set,
                cmd_id,
            } => (
                *cmd_type,
                CommandId::Unknown {
                    cmd_set: *cmd_set,
                    cmd_id: *cmd_id,
                },
                0,
            ),
        };
        let (cmd_set, cmd_id) = id.set_id();
        FrameRepr {
            version: VERSION,
            cmd_type,
            seq,
            cmd_set,
            cmd_id,
            payload: &payload[..n],
        }
        .emit(buf)
    }

    /// Which command this message is, request or answer.
    pub fn id(&self) -> CommandId {
        match self {
            Message::Request(r) => r.id(),
            Message::Reply(r) => r.id(),
            Message::Push(p) => p.id(),
            Message::Unknown {
                cmd_set, cmd_id, ..
            } => CommandId::from_set_id(*cmd_set, *cmd_id),
        }
    }
}

impl Request {
    fn parse(id: CommandId, p: &Payload<'_>) -> Result<Option<Request>, FrameError> {
        Ok(Some(match id {
            CommandId::Handshake => {
                let ip: [u8; 4] = p.array(0)?;
                Request::Handshake(Handshake {
                    host_ip: Ipv4Addr::from(ip),
                    data_port: p.u16(4)?,
                    cmd_port: p.u16(6)?,
                    imu_port: p.u16(8)?,
                })
            }
            CommandId::QueryDeviceInfo => Request::QueryDeviceInfo,
            CommandId::Heartbeat => Request::Heartbeat,
            CommandId::SampleControl => Request::SampleControl(p.u8(0)? == 1),
            CommandId::CoordinateSystem => Request::CoordinateSystem(p.u8(0)?.into()),
            CommandId::Disconnect => Request::Disconnect,
            CommandId::SetExtrinsic => Request::SetExtrinsic(Extrinsic::read(&p.array(0)?)),
            CommandId::GetExtrinsic => Request::GetExtrinsic,
            CommandId::SetReturnMode => Request::SetReturnMode(p.u8(0)?.into()),
            CommandId::GetReturnMode => Request::GetReturnMode,
            CommandId::SetImuPushFrequency => Request::SetImuPushFrequency(p.u8(0)?.into()),
            CommandId::GetImuPushFrequency => Request::GetImuPushFrequency,
            CommandId::SetUtcTime => {
                let utc = UtcHour::from_bytes(p.array(0)?);
                if utc.to_unix_ns().is_none() {
                    return Err(FrameError::Value {
                        cmd_set: p.set,
                        cmd_id: p.id,
                        offset: super::frame::PAYLOAD_OFFSET,
                    });
                }
                Request::SetUtcTime(utc)
            }
            CommandId::Broadcast | CommandId::AbnormalStatus | CommandId::Unknown { .. } => {
                return Ok(None);
            }
        }))
    }

    pub fn id(&self) -> CommandId {
        match self {
            Request::Handshake(_) => CommandId::Handshake,
            Request::QueryDeviceInfo => CommandId::QueryDeviceInfo,
            Request::Heartbeat => CommandId::Heartbeat,
            Request::SampleControl(_) => CommandId::SampleControl,
            Request::CoordinateSystem(_) => CommandId::CoordinateSystem,
            Request::Disconnect => CommandId::Disconnect,
            Request::SetExtrinsic(_) => CommandId::SetExtrinsic,
            Request::GetExtrinsic => CommandId::GetExtrinsic,
            Request::SetReturnMode(_) => CommandId::SetReturnMode,
            Request::GetReturnMode => CommandId::GetReturnMode,
            Request::SetImuPushFrequency(_) => CommandId::SetImuPushFrequency,
            Request::GetImuPushFrequency => CommandId::GetImuPushFrequency,
            Request::SetUtcTime(_) => CommandId::SetUtcTime,
        }
    }

    fn write(&self, out: &mut [u8; MAX_PAYLOAD]) -> usize {
        match self {
            Request::Handshake(h) => {
                out[0..4].copy_from_slice(&h.host_ip.octets());
                out[4..6].copy_from_slice(&h.data_port.to_le_bytes());
                out[6..8].copy_from_slice(&h.cmd_port.to_le_bytes());
                out[8..10].copy_from_slice(&h.imu_port.to_le_bytes());
                10
            }
            Request::QueryDeviceInfo
            | Request::Heartbeat
            | Request::Disconnect
            | Request::GetExtrinsic
            | Request::GetReturnMode
            | Request::GetImuPushFrequency => 0,
            Request::SampleControl(start) => put(out, u8::from(*start)),
            Request::CoordinateSystem(c) => put(out, (*c).into()),
            Request::SetReturnMode(m) => put(out, (*m).into()),
            Request::SetImuPushFrequency(r) => put(out, (*r).into()),
            Request::SetExtrinsic(e) => {
                out[..Extrinsic::LEN].copy_from_slice(&e.write());
                Extrinsic::LEN
            }
            Request::SetUtcTime(u) => {
                out[..8].copy_from_slice(&u.to_bytes());
                8
            }
        }
    }
}

fn put(out: &mut [u8; MAX_PAYLOAD], v: u8) -> usize {
    out[0] = v;
    1
}

impl Reply {
    fn parse(id: CommandId, p: &Payload<'_>) -> Result<Option<Reply>, FrameError> {
        Ok(Some(match id {
            CommandId::Handshake => Reply::Handshake(p.ret()?),
            CommandId::QueryDeviceInfo => Reply::DeviceInfo {
                ret: p.ret()?,
                firmware: p.on_success(|p| p.array(1))?,
            },
            CommandId::Heartbeat => Reply::Heartbeat(HeartbeatAck {
                ret: p.ret()?,
                work_state: p.u8(1)?.into(),
                feature: p.u8(2)?,
                status: p.u32(3)?,
            }),
            CommandId::SampleControl => Reply::SampleControl(p.ret()?),
            CommandId::CoordinateSystem => Reply::CoordinateSystem(p.ret()?),
            CommandId::Disconnect => Reply::Disconnect(p.ret()?),
            CommandId::SetExtrinsic => Reply::SetExtrinsic(p.ret()?),
            CommandId::GetExtrinsic => Reply::GetExtrinsic {
                ret: p.ret()?,
                extrinsic: p.on_success(|p| Ok(Extrinsic::read(&p.array(1)?)))?,
            },
            CommandId::SetReturnMode => Reply::SetReturnMode(p.ret()?),
            CommandId::GetReturnMode => Reply::GetReturnMode {
                ret: p.ret()?,
                mode: p.on_success(|p| Ok(p.u8(1)?.into()))?,
            },
            CommandId::SetImuPushFrequency => Reply::SetImuPushFrequency(p.ret()?),
            CommandId::GetImuPushFrequency => Reply::GetImuPushFrequency {
                ret: p.ret()?,
                rate: p.on_success(|p| Ok(p.u8(1)?.into()))?,
            },
            CommandId::SetUtcTime => Reply::SetUtcTime(p.ret()?),
            CommandId::Broadcast | CommandId::AbnormalStatus | CommandId::Unknown { .. } => {
                return Ok(None);
            }
        }))
    }

    pub fn id(&self) -> CommandId {
        match self {
            Reply::Handshake(_) => CommandId::Handshake,
            Reply::DeviceInfo { .. } => CommandId::QueryDeviceInfo,
            Reply::Heartbeat(_) => CommandId::Heartbeat,
            Reply::SampleControl(_) => CommandId::SampleControl,
            Reply::CoordinateSystem(_) => CommandId::CoordinateSystem,
            Reply::Disconnect(_) => CommandId::Disconnect,
            Reply::SetExtrinsic(_) => CommandId::SetExtrinsic,
            Reply::GetExtrinsic { .. } => CommandId::GetExtrinsic,
            Reply::SetReturnMode(_) => CommandId::SetReturnMode,
            Reply::GetReturnMode { .. } => CommandId::GetReturnMode,
            Reply::SetImuPushFrequency(_) => CommandId::SetImuPushFrequency,
            Reply::GetImuPushFrequency { .. } => CommandId::GetImuPushFrequency,
            Reply::SetUtcTime(_) => CommandId::SetUtcTime,
        }
    }

    /// The answer's return code.
    pub fn ret(&self) -> RetCode {
        match *self {
            Reply::Handshake(r)
            | Reply::SampleControl(r)
            | Reply::CoordinateSystem(r)
            | Reply::Disconnect(r)
            | Reply::SetExtrinsic(r)
            | Reply::SetReturnMode(r)
            | Reply::SetImuPushFrequency(r)
            | Reply::SetUtcTime(r) => r,
            Reply::DeviceInfo { ret, .. }
            | Reply::GetExtrinsic { ret, .. }
            | Reply::GetReturnMode { ret, .. }
            | Reply::GetImuPushFrequency { ret, .. } => ret,
            Reply::Heartbeat(h) => h.ret,
        }
    }

    fn write(&self, out: &mut [u8; MAX_PAYLOAD]) -> usize {
        out[0] = self.ret().into();
        match self {
            Reply::DeviceInfo {
                firmware: Some(fw), ..
            } => {
                out[1..5].copy_from_slice(fw);
                5
            }
            Reply::Heartbeat(h) => {
                out[1] = h.work_state.into();
                out[2] = h.feature;
                out[3..7].copy_from_slice(&h.status.to_le_bytes());
                7
            }
            Reply::GetExtrinsic {
                extrinsic: Some(e), ..
            } => {
                out[1..25].copy_from_slice(&e.write());
                25
            }
            Reply::GetReturnMode { mode: Some(m), .. } => {
                out[1] = (*m).into();
                2
            }
            Reply::GetImuPushFrequency { rate: Some(r), .. } => {
                out[1] = (*r).into();
                2
            }
            _ => 1,
        }
    }
}

impl Push {
    fn parse(id: CommandId, p: &Payload<'_>) -> Result<Option<Push>, FrameError> {
        Ok(Some(match id {
            CommandId::Broadcast => {
                p.need(19)?;
                Push::Broadcast(BroadcastInfo {
                    code: BroadcastCode(p.array(0)?),
                    device_type: p.u8(16)?.into(),
                })
            }
            CommandId::AbnormalStatus => Push::AbnormalStatus(StatusCode(p.u32(0)?)),
            _ => return Ok(None),
        }))
    }

    pub fn id(&self) -> CommandId {
        match self {
            Push::Broadcast(_) => CommandId::Broadcast,
            Push::AbnormalStatus(_) => CommandId::AbnormalStatus,
        }
    }

    fn write(&self, out: &mut [u8; MAX_PAYLOAD]) -> usize {
        match self {
            Push::Broadcast(b) => {
                out[..16].copy_from_slice(&b.code.0);
                out[16] = b.device_type.into();
                out[17] = 0;
                out[18] = 0;
                19
            }
            Push::AbnormalStatus(s) => {
                out[..4].copy_from_slice(&s.0.to_le_bytes());
                4
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// OpenPyLivox's start/stop/UTC frames (livox.md (a)).
    #[test]
    fn known_frames_decode_and_re_emit() {
        let start = [
            0xAA, 0x01, 0x10, 0x00, 0x00, 0x00, 0x00, 0xB8, 0x09, 0x00, 0x04, 0x01, 0x22, 0x8D,
            0x53, 0x07,
        ];
        let utc = [
            0xAA, 0x01, 0x17, 0x00, 0x00, 0x00, 0x00, 0x64, 0x39, 0x01, 0x0A, 0x14, 0x09, 0x0A,
            0x11, 0x00, 0xE9, 0xA4, 0x35, 0xD0, 0x33, 0x79, 0x94,
        ];
        let mut out = [0u8; 64];
        let (seq, m) = Message::parse_bytes(&start).unwrap();
        assert_eq!(m, Message::Request(Request::SampleControl(true)));
        let n = m.emit(seq, &mut out).unwrap();
        assert_eq!(&out[..n], &start);

        let (seq, m) = Message::parse_bytes(&utc).unwrap();
        let Message::Request(Request::SetUtcTime(u)) = m else {
            panic!("{m:?}")
        };
        assert_eq!((u.year, u.month, u.day, u.hour), (20, 9, 10, 17));
        assert_eq!(u.us_in_hour, 900_000_000);
        let n = m.emit(seq, &mut out).unwrap();
        assert_eq!(&out[..n], &utc);
    }

    #[test]
    fn every_message_round_trips() {
        let e = Extrinsic {
            roll_deg: 0.5,
            pitch_deg: -1.25,
            yaw_deg: 179.0,
            x_mm: 1200,
            y_mm: -30,
            z_mm: 1850,
        };
        let msgs = [
            Message::Request(Request::Handshake(Handshake {
                host_ip: Ipv4Addr::new(192, 168, 1, 50),
                data_port: 56001,
                cmd_port: 55501,
                imu_port: 56001,
            })),
            Message::Request(Request::QueryDeviceInfo),
            Message::Request(Request::Heartbeat),
            Message::Request(Request::SampleControl(false)),
            Message::Request(Request::CoordinateSystem(Coordinate::Spherical)),
            Message::Request(Request::Disconnect),
            Message::Request(Request::SetExtrinsic(e)),
            Message::Request(Request::GetExtrinsic),
            Message::Request(Request::SetReturnMode(ReturnMode::Triple)),
            Message::Request(Request::GetReturnMode),
            Message::Request(Request::SetImuPushFrequency(ImuRate::Hz200)),
            Message::Request(Request::GetImuPushFrequency),
            Message::Reply(Reply::Handshake(RetCode::Success)),
            Message::Reply(Reply::DeviceInfo {
                ret: RetCode::Success,
                firmware: Some([3, 7, 0, 0]),
            }),
            Message::Reply(Reply::DeviceInfo {
                ret: RetCode::Failure,
                firmware: None,
            }),
            Message::Reply(Reply::Heartbeat(HeartbeatAck {
                ret: RetCode::Success,
                work_state: WorkState::Normal,
                feature: 0,
                status: 0x200,
            })),
            Message::Reply(Reply::GetExtrinsic {
                ret: RetCode::Success,
                extrinsic: Some(e),
            }),
            Message::Reply(Reply::GetReturnMode {
                ret: RetCode::Success,
                mode: Some(ReturnMode::Dual),
            }),
            Message::Reply(Reply::GetImuPushFrequency {
                ret: RetCode::Success,
                rate: Some(ImuRate::Off),
            }),
            Message::Reply(Reply::SetUtcTime(RetCode::Unknown(7))),
            Message::Push(Push::Broadcast(BroadcastInfo {
                code: BroadcastCode::new("3WEDH7600101621").unwrap(),
                device_type: crate::device::DeviceType::Avia,
            })),
            Message::Push(Push::AbnormalStatus(StatusCode(0x4000_0200))),
        ];
        let mut out = [0u8; 64];
        for (i, m) in msgs.iter().enumerate() {
            let seq = i as u16 + 2;
            let n = m.emit(seq, &mut out).unwrap();
            assert_eq!(Message::parse_bytes(&out[..n]), Ok((seq, *m)), "{m:?}");
        }
    }

    #[test]
    fn short_payloads_name_the_message() {
        let mut out = [0u8; 64];
        let frame = FrameRepr {
            version: VERSION,
            cmd_type: CmdType::Ack,
            seq: 9,
            cmd_set: 0,
            cmd_id: 3,
            payload: &[0, 1],
        };
        let n = frame.emit(&mut out).unwrap();
        assert_eq!(
            Message::parse_bytes(&out[..n]),
            Err(FrameError::Payload {
                cmd_set: 0,
                cmd_id: 3,
                needed: 3,
                actual: 2
            })
        );
    }

    #[test]
    fn unknown_ids_are_kept() {
        let mut out = [0u8; 64];
        let frame = FrameRepr {
            version: VERSION,
            cmd_type: CmdType::Cmd,
            seq: 9,
            cmd_set: 2,
            cmd_id: 0x0E,
            payload: &[1, 2, 3],
        };
        let n = frame.emit(&mut out).unwrap();
        assert_eq!(
            Message::parse_bytes(&out[..n]).unwrap().1,
            Message::Unknown {
                cmd_type: CmdType::Cmd,
                cmd_set: 2,
                cmd_id: 0x0E
            }
        );
    }
}
