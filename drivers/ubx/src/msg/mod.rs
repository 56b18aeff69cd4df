//! Typed UBX messages. A checked frame from the demultiplexer goes to the `ublox` crate
//! (protocol 27) for the payload; the fields are then copied into this crate's own small
//! `Copy` structs, which fix the crate's known unit and layout bugs and can emit bytes back.

mod codes;
mod hpposllh;
mod le;
mod pvt;
mod relative;
mod timing;

use ublox::ParserError;
use ublox::UbxProtocol;
use ublox::proto27::{PacketRef, Proto27};

pub use codes::{CarrierSolution, FixType, LeapSecondSource, Raim, TimeRefGnss, UtcStandard};
pub use hpposllh::{NAV_HPPOSLLH_LEN, NavHpPosLlh};
pub use pvt::{NAV_PVT_LEN, NavPvt};
pub use relative::{NAV_COV_LEN, NAV_RELPOSNED_LEN, NavCov, NavRelPosNed};
pub use timing::{
    NAV_EOE_LEN, NAV_TIMEGPS_LEN, NAV_TIMELS_LEN, NAV_TIMEUTC_LEN, NavEoe, NavTimeGps, NavTimeLs,
    NavTimeUtc, TIM_TP_LEN, TimTp,
};

use crate::demux::UbxFrame;
use crate::error::DecodeError;

/// Class and id of the messages this crate types or configures.
pub mod id {
    pub const NAV_PVT: (u8, u8) = (0x01, 0x07);
    pub const NAV_HPPOSLLH: (u8, u8) = (0x01, 0x14);
    pub const NAV_TIMEGPS: (u8, u8) = (0x01, 0x20);
    pub const NAV_TIMEUTC: (u8, u8) = (0x01, 0x21);
    pub const NAV_TIMELS: (u8, u8) = (0x01, 0x26);
    pub const NAV_COV: (u8, u8) = (0x01, 0x36);
    pub const NAV_RELPOSNED: (u8, u8) = (0x01, 0x3C);
    pub const NAV_EOE: (u8, u8) = (0x01, 0x61);
    pub const ACK_NAK: (u8, u8) = (0x05, 0x00);
    pub const ACK_ACK: (u8, u8) = (0x05, 0x01);
    pub const CFG_VALSET: (u8, u8) = (0x06, 0x8A);
    pub const TIM_TP: (u8, u8) = (0x0D, 0x01);
}

/// The class and id an ACK-ACK / ACK-NAK answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ack {
    pub class: u8,
    pub id: u8,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    NavPvt(NavPvt),
    NavHpPosLlh(NavHpPosLlh),
    NavTimeUtc(NavTimeUtc),
    NavTimeGps(NavTimeGps),
    NavTimeLs(NavTimeLs),
    NavCov(NavCov),
    NavRelPosNed(NavRelPosNed),
    NavEoe(NavEoe),
    TimTp(TimTp),
    AckAck(Ack),
    AckNak(Ack),
    /// Any other message: valid frame, payload not typed here (see the raw frame).
    Other {
        class: u8,
        id: u8,
    },
}

impl Message {
    /// iTOW of the navigation epoch the message belongs to, for messages that carry one.
    pub fn itow_ms(&self) -> Option<u32> {
        match self {
            Message::NavPvt(m) => Some(m.itow_ms),
            Message::NavHpPosLlh(m) => Some(m.itow_ms),
            Message::NavTimeUtc(m) => Some(m.itow_ms),
            Message::NavTimeGps(m) => Some(m.itow_ms),
            Message::NavTimeLs(m) => Some(m.itow_ms),
            Message::NavCov(m) => Some(m.itow_ms),
            Message::NavRelPosNed(m) => Some(m.itow_ms),
            Message::NavEoe(m) => Some(m.itow_ms),
            _ => None,
        }
    }

    /// How many code fields hold a value this crate does not know.
    pub fn unknown_codes(&self) -> u32 {
        match self {
            Message::NavPvt(m) => m.unknown_codes(),
            Message::NavTimeUtc(m) => m.unknown_codes(),
            Message::NavTimeLs(m) => m.unknown_codes(),
            Message::NavRelPosNed(m) => m.unknown_codes(),
            Message::TimTp(m) => m.unknown_codes(),
            _ => 0,
        }
    }
}

/// Payload length of the messages typed here.
fn typed_len(class: u8, msg: u8) -> Option<usize> {
    Some(match (class, msg) {
        id::NAV_PVT => NAV_PVT_LEN,
        id::NAV_HPPOSLLH => NAV_HPPOSLLH_LEN,
        id::NAV_TIMEGPS => NAV_TIMEGPS_LEN,
        id::NAV_TIMEUTC => NAV_TIMEUTC_LEN,
        id::NAV_TIMELS => NAV_TIMELS_LEN,
        id::NAV_COV => NAV_COV_LEN,
        id::NAV_RELPOSNED => NAV_RELPOSNED_LEN,
        id::NAV_EOE => NAV_EOE_LEN,
        id::TIM_TP => TIM_TP_LEN,
        id::ACK_ACK | id::ACK_NAK => 2,
        _ => return None,
    })
}

/// Decodes the payload of a checked UBX frame.
///
/// The `ublox` crate matches exact lengths and silently returns `Unknown` otherwise, so the
/// length of the typed messages is checked here: shorter is an error naming the message;
/// longer is accepted and the known prefix decoded, because u-blox may append fields in
/// later firmware.
pub fn decode(frame: &UbxFrame<'_>) -> Result<Message, DecodeError> {
    let expected = typed_len(frame.class, frame.id);
    let payload = match expected {
        Some(n) if frame.payload.len() < n => {
            return Err(DecodeError::PayloadLength {
                name: ubx_name(frame.class, frame.id).unwrap_or("UBX"),
                class: frame.class,
                id: frame.id,
                offset: frame.offset,
                expected: n,
                got: frame.payload.len(),
            });
        }
        Some(n) => frame.payload.get(..n).unwrap_or_default(),
        None => frame.payload,
    };
    let packet = Proto27::match_packet(frame.class, frame.id, payload).map_err(|e| {
        let name = ubx_name(frame.class, frame.id).unwrap_or("UBX");
        match e {
            ParserError::InvalidPacketLen { expect, got, .. } => DecodeError::PayloadLength {
                name,
                class: frame.class,
                id: frame.id,
                offset: frame.offset,
                expected: expect,
                got,
            },
            ParserError::InvalidField { field, .. } => DecodeError::Field {
                name,
                class: frame.class,
                id: frame.id,
                offset: frame.offset,
                field,
            },
            // The demultiplexer checked sum and length already; the crate's parser-only
            // errors cannot come out of match_packet.
            ParserError::InvalidChecksum { .. } | ParserError::OutOfMemory { .. } => {
                DecodeError::Field {
                    name,
                    class: frame.class,
                    id: frame.id,
                    offset: frame.offset,
                    field: "frame",
                }
            }
        }
    })?;
    Ok(match packet {
        PacketRef::NavPvt(p) => Message::NavPvt(NavPvt::from_ref(&p)),
        PacketRef::NavHpPosLlh(p) => Message::NavHpPosLlh(NavHpPosLlh::from_ref(&p)),
        PacketRef::NavTimeUTC(p) => Message::NavTimeUtc(NavTimeUtc::from_ref(&p)),
        PacketRef::NavTimeGps(p) => Message::NavTimeGps(NavTimeGps::from_ref(&p)),
        PacketRef::NavTimeLs(p) => Message::NavTimeLs(NavTimeLs::from_ref(&p)),
        PacketRef::NavCov(p) => Message::NavCov(NavCov::from_ref(&p)),
        PacketRef::NavRelPosNed(p) => Message::NavRelPosNed(NavRelPosNed::from_ref(&p)),
        PacketRef::NavEoe(p) => Message::NavEoe(NavEoe { itow_ms: p.itow() }),
        PacketRef::TimTp(p) => Message::TimTp(TimTp::from_ref(&p)),
        PacketRef::AckAck(p) => Message::AckAck(Ack {
            class: p.class(),
            id: p.msg_id(),
        }),
        PacketRef::AckNak(p) => Message::AckNak(Ack {
            class: p.class(),
            id: p.msg_id(),
        }),
        _ => Message::Other {
            class: frame.class,
            id: frame.id,
        },
    })
}

/// u-blox name of a message, for reports (`None` for ids not in this table).
pub fn ubx_name(class: u8, id: u8) -> Option<&'static str> {
    Some(match (class, id) {
        (0x01, 0x01) => "NAV-POSECEF",
        (0x01, 0x02) => "NAV-POSLLH",
        (0x01, 0x03) => "NAV-STATUS",
        (0x01, 0x04) => "NAV-DOP",
        (0x01, 0x06) => "NAV-SOL",
        (0x01, 0x07) => "NAV-PVT",
        (0x01, 0x09) => "NAV-ODO",
        (0x01, 0x11) => "NAV-VELECEF",
        (0x01, 0x12) => "NAV-VELNED",
        (0x01, 0x13) => "NAV-HPPOSECEF",
        (0x01, 0x14) => "NAV-HPPOSLLH",
        (0x01, 0x20) => "NAV-TIMEGPS",
        (0x01, 0x21) => "NAV-TIMEUTC",
        (0x01, 0x22) => "NAV-CLOCK",
        (0x01, 0x23) => "NAV-TIMEGLO",
        (0x01, 0x24) => "NAV-TIMEBDS",
        (0x01, 0x25) => "NAV-TIMEGAL",
        (0x01, 0x26) => "NAV-TIMELS",
        (0x01, 0x27) => "NAV-TIMEQZSS",
        (0x01, 0x30) => "NAV-SVINFO",
        (0x01, 0x31) => "NAV-DGPS",
        (0x01, 0x32) => "NAV-SBAS",
        (0x01, 0x34) => "NAV-ORB",
        (0x01, 0x35) => "NAV-SAT",
        (0x01, 0x36) => "NAV-COV",
        (0x01, 0x39) => "NAV-GEOFENCE",
        (0x01, 0x3B) => "NAV-SVIN",
        (0x01, 0x3C) => "NAV-RELPOSNED",
        (0x01, 0x3D) => "NAV-EELL",
        (0x01, 0x42) => "NAV-SLAS",
        (0x01, 0x43) => "NAV-SIG",
        (0x01, 0x60) => "NAV-AOPSTATUS",
        (0x01, 0x61) => "NAV-EOE",
        (0x01, 0x62) => "NAV-PL",
        (0x01, 0x63) => "NAV-TIMENAVIC",
        (0x01, 0x64) => "NAV-TIMETRUSTED",
        (0x02, 0x13) => "RXM-SFRBX",
        (0x02, 0x14) => "RXM-MEASX",
        (0x02, 0x15) => "RXM-RAWX",
        (0x02, 0x32) => "RXM-RTCM",
        (0x05, 0x00) => "ACK-NAK",
        (0x05, 0x01) => "ACK-ACK",
        (0x06, 0x01) => "CFG-MSG",
        (0x06, 0x02) => "CFG-INF",
        (0x06, 0x8A) => "CFG-VALSET",
        (0x06, 0x8B) => "CFG-VALGET",
        (0x0A, 0x02) => "MON-IO",
        (0x0A, 0x04) => "MON-VER",
        (0x0A, 0x06) => "MON-MSGPP",
        (0x0A, 0x09) => "MON-HW",
        (0x0A, 0x36) => "MON-COMMS",
        (0x0A, 0x38) => "MON-RF",
        (0x0D, 0x01) => "TIM-TP",
        (0x0D, 0x03) => "TIM-TM2",
        (0x0D, 0x04) => "TIM-SVIN",
        _ => return None,
    })
}
