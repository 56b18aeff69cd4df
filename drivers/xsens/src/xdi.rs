//! MTData2 data identifiers (XDI, MT0101P 5.3.6): a u16 whose bits 15..4 name the output
//! and bits 3..0 give its number format (precision, bits 1..0) and coordinate frame
//! (bits 3..2). `DataId` keeps the raw value so an unknown output round-trips unchanged.

/// The output an XDI names (its bits 15..4), for the outputs an MTi-G-710 emits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DataType {
    Temperature,
    UtcTime,
    PacketCounter,
    SampleTimeFine,
    SampleTimeCoarse,
    Quaternion,
    RotationMatrix,
    EulerAngles,
    BaroPressure,
    DeltaV,
    Acceleration,
    FreeAcceleration,
    AltitudeEllipsoid,
    PositionEcef,
    LatLon,
    GnssPvtData,
    GnssSatInfo,
    RateOfTurn,
    DeltaQ,
    MagneticField,
    VelocityXyz,
    StatusByte,
    StatusWord,
    /// Any other output, with the XDI masked to 0xFFF0.
    Unknown(u16),
}

impl DataType {
    pub fn from_code(code: u16) -> Self {
        match code & 0xFFF0 {
            0x0810 => DataType::Temperature,
            0x1010 => DataType::UtcTime,
            0x1020 => DataType::PacketCounter,
            0x1060 => DataType::SampleTimeFine,
            0x1070 => DataType::SampleTimeCoarse,
            0x2010 => DataType::Quaternion,
            0x2020 => DataType::RotationMatrix,
            0x2030 => DataType::EulerAngles,
            0x3010 => DataType::BaroPressure,
            0x4010 => DataType::DeltaV,
            0x4020 => DataType::Acceleration,
            0x4030 => DataType::FreeAcceleration,
            0x5020 => DataType::AltitudeEllipsoid,
            0x5030 => DataType::PositionEcef,
            0x5040 => DataType::LatLon,
            0x7010 => DataType::GnssPvtData,
            0x7020 => DataType::GnssSatInfo,
            0x8020 => DataType::RateOfTurn,
            0x8030 => DataType::DeltaQ,
            0xC020 => DataType::MagneticField,
            0xD010 => DataType::VelocityXyz,
            0xE010 => DataType::StatusByte,
            0xE020 => DataType::StatusWord,
            other => DataType::Unknown(other),
        }
    }

    /// Bits 15..4 of the XDI (low nibble 0).
    pub fn code(self) -> u16 {
        match self {
            DataType::Temperature => 0x0810,
            DataType::UtcTime => 0x1010,
            DataType::PacketCounter => 0x1020,
            DataType::SampleTimeFine => 0x1060,
            DataType::SampleTimeCoarse => 0x1070,
            DataType::Quaternion => 0x2010,
            DataType::RotationMatrix => 0x2020,
            DataType::EulerAngles => 0x2030,
            DataType::BaroPressure => 0x3010,
            DataType::DeltaV => 0x4010,
            DataType::Acceleration => 0x4020,
            DataType::FreeAcceleration => 0x4030,
            DataType::AltitudeEllipsoid => 0x5020,
            DataType::PositionEcef => 0x5030,
            DataType::LatLon => 0x5040,
            DataType::GnssPvtData => 0x7010,
            DataType::GnssSatInfo => 0x7020,
            DataType::RateOfTurn => 0x8020,
            DataType::DeltaQ => 0x8030,
            DataType::MagneticField => 0xC020,
            DataType::VelocityXyz => 0xD010,
            DataType::StatusByte => 0xE010,
            DataType::StatusWord => 0xE020,
            DataType::Unknown(code) => code & 0xFFF0,
        }
    }

    /// Number of real values for outputs whose format bits choose a precision; `None` for
    /// integer and struct outputs (and unknown ones).
    pub fn real_count(self) -> Option<usize> {
        match self {
            DataType::Temperature | DataType::AltitudeEllipsoid => Some(1),
            DataType::LatLon => Some(2),
            DataType::EulerAngles
            | DataType::DeltaV
            | DataType::Acceleration
            | DataType::FreeAcceleration
            | DataType::PositionEcef
            | DataType::RateOfTurn
            | DataType::MagneticField
            | DataType::VelocityXyz => Some(3),
            DataType::Quaternion | DataType::DeltaQ => Some(4),
            DataType::RotationMatrix => Some(9),
            _ => None,
        }
    }

    /// Name as in the Xsens documents (and the `expected/` CSV column prefixes).
    pub fn name(self) -> &'static str {
        match self {
            DataType::Temperature => "Temperature",
            DataType::UtcTime => "UtcTime",
            DataType::PacketCounter => "PacketCounter",
            DataType::SampleTimeFine => "SampleTimeFine",
            DataType::SampleTimeCoarse => "SampleTimeCoarse",
            DataType::Quaternion => "Quaternion",
            DataType::RotationMatrix => "RotationMatrix",
            DataType::EulerAngles => "EulerAngles",
            DataType::BaroPressure => "BaroPressure",
            DataType::DeltaV => "DeltaV",
            DataType::Acceleration => "Acceleration",
            DataType::FreeAcceleration => "FreeAcceleration",
            DataType::AltitudeEllipsoid => "AltitudeEllipsoid",
            DataType::PositionEcef => "PositionEcef",
            DataType::LatLon => "LatLon",
            DataType::GnssPvtData => "GnssPvtData",
            DataType::GnssSatInfo => "GnssSatInfo",
            DataType::RateOfTurn => "RateOfTurn",
            DataType::DeltaQ => "DeltaQ",
            DataType::MagneticField => "MagneticField",
            DataType::VelocityXyz => "VelocityXYZ",
            DataType::StatusByte => "StatusByte",
            DataType::StatusWord => "StatusWord",
            DataType::Unknown(_) => "Unknown",
        }
    }
}

/// Number format of real outputs (XDI bits 1..0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Precision {
    Float32,
    /// Signed 12.20 fixed point in 4 bytes.
    Fp1220,
    /// Signed 16.32 fixed point in 6 bytes (fraction first).
    Fp1632,
    Float64,
}

impl Precision {
    pub fn from_bits(bits: u16) -> Self {
        match bits & 0x3 {
            0 => Precision::Float32,
            1 => Precision::Fp1220,
            2 => Precision::Fp1632,
            _ => Precision::Float64,
        }
    }

    pub fn bits(self) -> u16 {
        match self {
            Precision::Float32 => 0,
            Precision::Fp1220 => 1,
            Precision::Fp1632 => 2,
            Precision::Float64 => 3,
        }
    }

    /// Bytes per value on the wire.
    pub fn size(self) -> usize {
        match self {
            Precision::Float32 | Precision::Fp1220 => 4,
            Precision::Fp1632 => 6,
            Precision::Float64 => 8,
        }
    }
}

/// Local frame of orientation and velocity outputs (XDI bits 3..2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CoordinateFrame {
    /// East-North-Up, the device default.
    Enu,
    /// North-East-Down.
    Ned,
    /// North-West-Up.
    Nwu,
    /// The reserved value 0b11, kept as received.
    Unknown(u8),
}

impl CoordinateFrame {
    pub fn from_bits(bits: u16) -> Self {
        match (bits >> 2) & 0x3 {
            0 => CoordinateFrame::Enu,
            1 => CoordinateFrame::Ned,
            2 => CoordinateFrame::Nwu,
            other => CoordinateFrame::Unknown(other as u8),
        }
    }

    pub fn bits(self) -> u16 {
        match self {
            CoordinateFrame::Enu => 0x0,
            CoordinateFrame::Ned => 0x4,
            CoordinateFrame::Nwu => 0x8,
            CoordinateFrame::Unknown(raw) => (u16::from(raw) & 0x3) << 2,
        }
    }
}

/// One XDI, kept raw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct DataId(pub u16);

impl DataId {
    pub fn new(data_type: DataType, precision: Precision, frame: CoordinateFrame) -> Self {
        DataId(data_type.code() | frame.bits() | precision.bits())
    }

    /// The XDI of an output without number format (counters, times, status, GNSS).
    pub fn plain(data_type: DataType) -> Self {
        DataId(data_type.code())
    }

    pub fn raw(self) -> u16 {
        self.0
    }

    pub fn data_type(self) -> DataType {
        DataType::from_code(self.0)
    }

    pub fn precision(self) -> Precision {
        Precision::from_bits(self.0)
    }

    pub fn frame(self) -> CoordinateFrame {
        CoordinateFrame::from_bits(self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xdi_bits_split_and_join() {
        let id = DataId(0x5042);
        assert_eq!(id.data_type(), DataType::LatLon);
        assert_eq!(id.precision(), Precision::Fp1632);
        assert_eq!(id.frame(), CoordinateFrame::Enu);
        assert_eq!(
            DataId::new(
                DataType::EulerAngles,
                Precision::Float64,
                CoordinateFrame::Ned
            ),
            DataId(0x2037)
        );
        assert_eq!(DataId(0xD019).frame(), CoordinateFrame::Nwu);
        assert_eq!(DataId(0xD01C).frame(), CoordinateFrame::Unknown(3));
        assert_eq!(DataId(0xD01C).frame().bits(), 0xC);
        assert_eq!(DataId(0x4040).data_type(), DataType::Unknown(0x4040));
        for code in (0..=u16::MAX).step_by(16) {
            assert_eq!(DataType::from_code(code).code(), code);
        }
    }
}
