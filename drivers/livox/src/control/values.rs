//! Command identities (cmd_set, cmd_id) and the small value types carried in control
//! payloads: return codes, work state, coordinate system, return mode, IMU rate, extrinsic,
//! broadcast code.

use crate::device::DeviceType;

/// The (cmd_set, cmd_id) pairs a host uses; anything else is `Unknown` and counted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CommandId {
    Broadcast,
    Handshake,
    QueryDeviceInfo,
    Heartbeat,
    SampleControl,
    CoordinateSystem,
    Disconnect,
    AbnormalStatus,
    SetExtrinsic,
    GetExtrinsic,
    SetReturnMode,
    GetReturnMode,
    SetImuPushFrequency,
    GetImuPushFrequency,
    SetUtcTime,
    Unknown { cmd_set: u8, cmd_id: u8 },
}

/// cmd_set 0: general commands; 1: LiDAR commands.
const TABLE: [(CommandId, u8, u8); 15] = [
    (CommandId::Broadcast, 0, 0x00),
    (CommandId::Handshake, 0, 0x01),
    (CommandId::QueryDeviceInfo, 0, 0x02),
    (CommandId::Heartbeat, 0, 0x03),
    (CommandId::SampleControl, 0, 0x04),
    (CommandId::CoordinateSystem, 0, 0x05),
    (CommandId::Disconnect, 0, 0x06),
    (CommandId::AbnormalStatus, 0, 0x07),
    (CommandId::SetExtrinsic, 1, 0x01),
    (CommandId::GetExtrinsic, 1, 0x02),
    (CommandId::SetReturnMode, 1, 0x06),
    (CommandId::GetReturnMode, 1, 0x07),
    (CommandId::SetImuPushFrequency, 1, 0x08),
    (CommandId::GetImuPushFrequency, 1, 0x09),
    (CommandId::SetUtcTime, 1, 0x0A),
];

impl CommandId {
    pub fn from_set_id(cmd_set: u8, cmd_id: u8) -> CommandId {
        TABLE
            .iter()
            .find(|(_, s, i)| *s == cmd_set && *i == cmd_id)
            .map_or(CommandId::Unknown { cmd_set, cmd_id }, |(c, _, _)| *c)
    }

    /// (cmd_set, cmd_id) on the wire.
    pub fn set_id(self) -> (u8, u8) {
        if let CommandId::Unknown { cmd_set, cmd_id } = self {
            return (cmd_set, cmd_id);
        }
        TABLE
            .iter()
            .find(|(c, _, _)| *c == self)
            .map_or((0xFF, 0xFF), |(_, s, i)| (*s, *i))
    }
}

/// `ret_code` of every ACK.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RetCode {
    Success,
    Failure,
    Unknown(u8),
}

impl RetCode {
    pub fn is_ok(self) -> bool {
        self == RetCode::Success
    }
}

impl From<u8> for RetCode {
    fn from(v: u8) -> Self {
        match v {
            0 => RetCode::Success,
            1 => RetCode::Failure,
            v => RetCode::Unknown(v),
        }
    }
}

impl From<RetCode> for u8 {
    fn from(r: RetCode) -> u8 {
        match r {
            RetCode::Success => 0,
            RetCode::Failure => 1,
            RetCode::Unknown(v) => v,
        }
    }
}

/// Heartbeat ACK `work_state` (livox_def.h `LidarState`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WorkState {
    /// Starting up; the status word is then an init progress, not a status code.
    Initializing,
    Normal,
    PowerSaving,
    Standby,
    Error,
    Unknown(u8),
}

impl From<u8> for WorkState {
    fn from(v: u8) -> Self {
        match v {
            0 => WorkState::Initializing,
            1 => WorkState::Normal,
            2 => WorkState::PowerSaving,
            3 => WorkState::Standby,
            4 => WorkState::Error,
            v => WorkState::Unknown(v),
        }
    }
}

impl From<WorkState> for u8 {
    fn from(w: WorkState) -> u8 {
        match w {
            WorkState::Initializing => 0,
            WorkState::Normal => 1,
            WorkState::PowerSaving => 2,
            WorkState::Standby => 3,
            WorkState::Error => 4,
            WorkState::Unknown(v) => v,
        }
    }
}

/// Coordinate system of the point data (command 0/0x05).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Coordinate {
    Cartesian,
    Spherical,
    Unknown(u8),
}

impl From<u8> for Coordinate {
    fn from(v: u8) -> Self {
        match v {
            0 => Coordinate::Cartesian,
            1 => Coordinate::Spherical,
            v => Coordinate::Unknown(v),
        }
    }
}

impl From<Coordinate> for u8 {
    fn from(c: Coordinate) -> u8 {
        match c {
            Coordinate::Cartesian => 0,
            Coordinate::Spherical => 1,
            Coordinate::Unknown(v) => v,
        }
    }
}

/// Return mode (commands 1/0x06, 1/0x07).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ReturnMode {
    First,
    Strongest,
    Dual,
    Triple,
    Unknown(u8),
}

impl From<u8> for ReturnMode {
    fn from(v: u8) -> Self {
        match v {
            0 => ReturnMode::First,
            1 => ReturnMode::Strongest,
            2 => ReturnMode::Dual,
            3 => ReturnMode::Triple,
            v => ReturnMode::Unknown(v),
        }
    }
}

impl From<ReturnMode> for u8 {
    fn from(m: ReturnMode) -> u8 {
        match m {
            ReturnMode::First => 0,
            ReturnMode::Strongest => 1,
            ReturnMode::Dual => 2,
            ReturnMode::Triple => 3,
            ReturnMode::Unknown(v) => v,
        }
    }
}

/// IMU push frequency (commands 1/0x08, 1/0x09).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ImuRate {
    Off,
    Hz200,
    Unknown(u8),
}

impl From<u8> for ImuRate {
    fn from(v: u8) -> Self {
        match v {
            0 => ImuRate::Off,
            1 => ImuRate::Hz200,
            v => ImuRate::Unknown(v),
        }
    }
}

impl From<ImuRate> for u8 {
    fn from(r: ImuRate) -> u8 {
        match r {
            ImuRate::Off => 0,
            ImuRate::Hz200 => 1,
            ImuRate::Unknown(v) => v,
        }
    }
}

/// Mounting pose the device applies to its points (command unit: degrees and mm).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Extrinsic {
    pub roll_deg: f32,
    pub pitch_deg: f32,
    pub yaw_deg: f32,
    pub x_mm: i32,
    pub y_mm: i32,
    pub z_mm: i32,
}

impl Extrinsic {
    pub const LEN: usize = 24;

    pub(crate) fn read(b: &[u8; 24]) -> Extrinsic {
        let f = |i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let n = |i: usize| i32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        Extrinsic {
            roll_deg: f(0),
            pitch_deg: f(4),
            yaw_deg: f(8),
            x_mm: n(12),
            y_mm: n(16),
            z_mm: n(20),
        }
    }

    pub(crate) fn write(&self) -> [u8; 24] {
        let mut b = [0u8; 24];
        b[0..4].copy_from_slice(&self.roll_deg.to_le_bytes());
        b[4..8].copy_from_slice(&self.pitch_deg.to_le_bytes());
        b[8..12].copy_from_slice(&self.yaw_deg.to_le_bytes());
        b[12..16].copy_from_slice(&self.x_mm.to_le_bytes());
        b[16..20].copy_from_slice(&self.y_mm.to_le_bytes());
        b[20..24].copy_from_slice(&self.z_mm.to_le_bytes());
        b
    }
}

/// The 15-character broadcast code (serial) a device announces, NUL-padded to 16 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BroadcastCode(pub [u8; 16]);

impl BroadcastCode {
    /// From text; `None` if longer than 15 bytes or not ASCII.
    pub fn new(code: &str) -> Option<BroadcastCode> {
        let b = code.as_bytes();
        if b.len() > 15 || !code.is_ascii() {
            return None;
        }
        let mut out = [0u8; 16];
        out[..b.len()].copy_from_slice(b);
        Some(BroadcastCode(out))
    }

    /// The code up to the first NUL; `None` if those bytes are not UTF-8.
    pub fn as_str(&self) -> Option<&str> {
        let end = self.0.iter().position(|&c| c == 0).unwrap_or(16);
        core::str::from_utf8(&self.0[..end]).ok()
    }
}

/// Payload of the device's broadcast (0/0x00 MSG to host port 55000).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BroadcastInfo {
    pub code: BroadcastCode,
    pub device_type: DeviceType,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip() {
        for s in 0..=2u8 {
            for i in 0..=0x10u8 {
                assert_eq!(CommandId::from_set_id(s, i).set_id(), (s, i));
            }
        }
        assert_eq!(CommandId::from_set_id(1, 0x0A), CommandId::SetUtcTime);
    }

    #[test]
    fn codes_round_trip() {
        for v in 0..=255u8 {
            assert_eq!(u8::from(RetCode::from(v)), v);
            assert_eq!(u8::from(WorkState::from(v)), v);
            assert_eq!(u8::from(Coordinate::from(v)), v);
            assert_eq!(u8::from(ReturnMode::from(v)), v);
            assert_eq!(u8::from(ImuRate::from(v)), v);
        }
    }

    #[test]
    fn broadcast_code() {
        let c = BroadcastCode::new("3WEDH7600101621").unwrap();
        assert_eq!(c.as_str(), Some("3WEDH7600101621"));
        assert_eq!(c.0[15], 0);
        assert!(BroadcastCode::new("0123456789abcdef").is_none());
    }

    #[test]
    fn extrinsic_bytes() {
        let e = Extrinsic {
            roll_deg: 1.5,
            pitch_deg: -2.0,
            yaw_deg: 90.0,
            x_mm: 100,
            y_mm: -200,
            z_mm: 1500,
        };
        assert_eq!(Extrinsic::read(&e.write()), e);
    }
}
