//! Xbus message identifiers (MT0101P section 5.3): the ones start-up and measurement use
//! are named, every other byte is kept as `Unknown(raw)` so a log inventory can count it.

/// The MID byte of an Xbus message. A reply to a request uses the request's MID + 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MessageId {
    ReqDid,
    DeviceId,
    GoToMeasurement,
    GoToMeasurementAck,
    ReqFirmwareRev,
    FirmwareRev,
    ReqProductCode,
    ProductCode,
    GoToConfig,
    GoToConfigAck,
    ReqData,
    MtData2,
    WakeUp,
    WakeUpAck,
    Reset,
    ResetAck,
    Error,
    Warning,
    /// Req/SetOutputConfiguration (the payload decides which).
    OutputConfiguration,
    OutputConfigurationAck,
    Unknown(u8),
}

impl MessageId {
    pub fn from_raw(raw: u8) -> Self {
        match raw {
            0x00 => MessageId::ReqDid,
            0x01 => MessageId::DeviceId,
            0x10 => MessageId::GoToMeasurement,
            0x11 => MessageId::GoToMeasurementAck,
            0x12 => MessageId::ReqFirmwareRev,
            0x13 => MessageId::FirmwareRev,
            0x1C => MessageId::ReqProductCode,
            0x1D => MessageId::ProductCode,
            0x30 => MessageId::GoToConfig,
            0x31 => MessageId::GoToConfigAck,
            0x34 => MessageId::ReqData,
            0x36 => MessageId::MtData2,
            0x3E => MessageId::WakeUp,
            0x3F => MessageId::WakeUpAck,
            0x40 => MessageId::Reset,
            0x41 => MessageId::ResetAck,
            0x42 => MessageId::Error,
            0x43 => MessageId::Warning,
            0xC0 => MessageId::OutputConfiguration,
            0xC1 => MessageId::OutputConfigurationAck,
            other => MessageId::Unknown(other),
        }
    }

    pub fn raw(self) -> u8 {
        match self {
            MessageId::ReqDid => 0x00,
            MessageId::DeviceId => 0x01,
            MessageId::GoToMeasurement => 0x10,
            MessageId::GoToMeasurementAck => 0x11,
            MessageId::ReqFirmwareRev => 0x12,
            MessageId::FirmwareRev => 0x13,
            MessageId::ReqProductCode => 0x1C,
            MessageId::ProductCode => 0x1D,
            MessageId::GoToConfig => 0x30,
            MessageId::GoToConfigAck => 0x31,
            MessageId::ReqData => 0x34,
            MessageId::MtData2 => 0x36,
            MessageId::WakeUp => 0x3E,
            MessageId::WakeUpAck => 0x3F,
            MessageId::Reset => 0x40,
            MessageId::ResetAck => 0x41,
            MessageId::Error => 0x42,
            MessageId::Warning => 0x43,
            MessageId::OutputConfiguration => 0xC0,
            MessageId::OutputConfigurationAck => 0xC1,
            MessageId::Unknown(raw) => raw,
        }
    }

    /// Protocol name for reports (`"Unknown"` for unnamed ids; print `raw()` beside it).
    pub fn name(self) -> &'static str {
        match self {
            MessageId::ReqDid => "ReqDID",
            MessageId::DeviceId => "DeviceID",
            MessageId::GoToMeasurement => "GoToMeasurement",
            MessageId::GoToMeasurementAck => "GoToMeasurementAck",
            MessageId::ReqFirmwareRev => "ReqFWRev",
            MessageId::FirmwareRev => "FirmwareRev",
            MessageId::ReqProductCode => "ReqProductCode",
            MessageId::ProductCode => "ProductCode",
            MessageId::GoToConfig => "GoToConfig",
            MessageId::GoToConfigAck => "GoToConfigAck",
            MessageId::ReqData => "ReqData",
            MessageId::MtData2 => "MTData2",
            MessageId::WakeUp => "WakeUp",
            MessageId::WakeUpAck => "WakeUpAck",
            MessageId::Reset => "Reset",
            MessageId::ResetAck => "ResetAck",
            MessageId::Error => "Error",
            MessageId::Warning => "Warning",
            MessageId::OutputConfiguration => "OutputConfiguration",
            MessageId::OutputConfigurationAck => "OutputConfigurationAck",
            MessageId::Unknown(_) => "Unknown",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_round_trips_for_every_byte() {
        for raw in 0..=u8::MAX {
            assert_eq!(MessageId::from_raw(raw).raw(), raw);
        }
        assert_eq!(MessageId::from_raw(0x36), MessageId::MtData2);
        assert_eq!(MessageId::from_raw(0x77), MessageId::Unknown(0x77));
    }
}
