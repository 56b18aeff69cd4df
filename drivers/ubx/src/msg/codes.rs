//! Code fields of the typed messages: each an enum with `Unknown(raw)`, so a value a newer
//! firmware sends is counted by the decoder instead of failing the message.

/// NAV-PVT fixType.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FixType {
    NoFix,
    DeadReckoningOnly,
    Fix2D,
    Fix3D,
    GnssDeadReckoning,
    TimeOnly,
    Unknown(u8),
}

impl FixType {
    pub fn from_raw(raw: u8) -> Self {
        match raw {
            0 => Self::NoFix,
            1 => Self::DeadReckoningOnly,
            2 => Self::Fix2D,
            3 => Self::Fix3D,
            4 => Self::GnssDeadReckoning,
            5 => Self::TimeOnly,
            x => Self::Unknown(x),
        }
    }
    pub fn raw(self) -> u8 {
        match self {
            Self::NoFix => 0,
            Self::DeadReckoningOnly => 1,
            Self::Fix2D => 2,
            Self::Fix3D => 3,
            Self::GnssDeadReckoning => 4,
            Self::TimeOnly => 5,
            Self::Unknown(x) => x,
        }
    }
}

/// Carrier-phase (RTK) solution state, NAV-PVT flags bits 6-7 and NAV-RELPOSNED bits 3-4.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CarrierSolution {
    None,
    /// RTK float: ambiguities not fixed.
    Float,
    /// RTK fixed.
    Fixed,
    Unknown(u8),
}

impl CarrierSolution {
    pub fn from_raw(raw: u8) -> Self {
        match raw {
            0 => Self::None,
            1 => Self::Float,
            2 => Self::Fixed,
            x => Self::Unknown(x),
        }
    }
    pub fn raw(self) -> u8 {
        match self {
            Self::None => 0,
            Self::Float => 1,
            Self::Fixed => 2,
            Self::Unknown(x) => x,
        }
    }
}

/// UTC standard of NAV-TIMEUTC valid bits 4-7 and TIM-TP refInfo bits 4-7.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UtcStandard {
    NotAvailable,
    Crl,
    Nist,
    Usno,
    Bipm,
    Eu,
    Su,
    Ntsc,
    Npli,
    /// Code 15: the receiver does not know.
    UnknownSource,
    Unknown(u8),
}

impl UtcStandard {
    pub fn from_raw(raw: u8) -> Self {
        match raw {
            0 => Self::NotAvailable,
            1 => Self::Crl,
            2 => Self::Nist,
            3 => Self::Usno,
            4 => Self::Bipm,
            5 => Self::Eu,
            6 => Self::Su,
            7 => Self::Ntsc,
            8 => Self::Npli,
            15 => Self::UnknownSource,
            x => Self::Unknown(x),
        }
    }
    pub fn raw(self) -> u8 {
        match self {
            Self::NotAvailable => 0,
            Self::Crl => 1,
            Self::Nist => 2,
            Self::Usno => 3,
            Self::Bipm => 4,
            Self::Eu => 5,
            Self::Su => 6,
            Self::Ntsc => 7,
            Self::Npli => 8,
            Self::UnknownSource => 15,
            Self::Unknown(x) => x,
        }
    }
}

/// GNSS a time reference belongs to (TIM-TP refInfo bits 0-3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TimeRefGnss {
    Gps,
    Glonass,
    BeiDou,
    Galileo,
    NavIc,
    /// Code 15: no GNSS reference.
    UnknownSource,
    Unknown(u8),
}

impl TimeRefGnss {
    pub fn from_raw(raw: u8) -> Self {
        match raw {
            0 => Self::Gps,
            1 => Self::Glonass,
            2 => Self::BeiDou,
            3 => Self::Galileo,
            4 => Self::NavIc,
            15 => Self::UnknownSource,
            x => Self::Unknown(x),
        }
    }
    pub fn raw(self) -> u8 {
        match self {
            Self::Gps => 0,
            Self::Glonass => 1,
            Self::BeiDou => 2,
            Self::Galileo => 3,
            Self::NavIc => 4,
            Self::UnknownSource => 15,
            Self::Unknown(x) => x,
        }
    }
}

/// TIM-TP RAIM state (flags bits 2-3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Raim {
    NotAvailable,
    Inactive,
    Active,
    Unknown(u8),
}

impl Raim {
    pub fn from_raw(raw: u8) -> Self {
        match raw {
            0 => Self::NotAvailable,
            1 => Self::Inactive,
            2 => Self::Active,
            x => Self::Unknown(x),
        }
    }
    pub fn raw(self) -> u8 {
        match self {
            Self::NotAvailable => 0,
            Self::Inactive => 1,
            Self::Active => 2,
            Self::Unknown(x) => x,
        }
    }
}

/// NAV-TIMELS srcOfCurrLs / srcOfLsChange.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LeapSecondSource {
    /// Firmware default (current leap seconds) or "no source" (upcoming change).
    Default,
    GpsGlonassDifference,
    Gps,
    Sbas,
    BeiDou,
    Galileo,
    AidedData,
    Configured,
    NavIc,
    UnknownSource,
    Unknown(u8),
}

impl LeapSecondSource {
    pub fn from_raw(raw: u8) -> Self {
        match raw {
            0 => Self::Default,
            1 => Self::GpsGlonassDifference,
            2 => Self::Gps,
            3 => Self::Sbas,
            4 => Self::BeiDou,
            5 => Self::Galileo,
            6 => Self::AidedData,
            7 => Self::Configured,
            8 => Self::NavIc,
            255 => Self::UnknownSource,
            x => Self::Unknown(x),
        }
    }
    pub fn raw(self) -> u8 {
        match self {
            Self::Default => 0,
            Self::GpsGlonassDifference => 1,
            Self::Gps => 2,
            Self::Sbas => 3,
            Self::BeiDou => 4,
            Self::Galileo => 5,
            Self::AidedData => 6,
            Self::Configured => 7,
            Self::NavIc => 8,
            Self::UnknownSource => 255,
            Self::Unknown(x) => x,
        }
    }
}

/// Counts the `Unknown(raw)` values among a message's code fields.
pub(crate) fn unknown(flags: &[bool]) -> u32 {
    flags.iter().filter(|&&u| u).count() as u32
}
