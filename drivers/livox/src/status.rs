//! The 32-bit status code (livox_def.h `LidarErrorCode`) carried by every data packet, the
//! heartbeat ACK and the abnormal-status push, split into its named fields.

/// Raw status word with one accessor per bit field.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct StatusCode(pub u32);

/// Two-bit health level used by the temperature, voltage and motor fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Normal,
    /// Temperature/voltage "high or low", motor "warning".
    Warning,
    /// Temperature/voltage "extremely high or low", motor "error".
    Error,
    Unknown(u8),
}

impl From<u8> for Level {
    fn from(v: u8) -> Self {
        match v {
            0 => Level::Normal,
            1 => Level::Warning,
            2 => Level::Error,
            v => Level::Unknown(v),
        }
    }
}

/// Bits 16:14: which source the device's clock is synchronised to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeSyncStatus {
    None,
    Ptp,
    Gps,
    Pps,
    /// The device reports an abnormal synchronisation.
    Abnormal,
    Unknown(u8),
}

impl From<u8> for TimeSyncStatus {
    fn from(v: u8) -> Self {
        match v {
            0 => TimeSyncStatus::None,
            1 => TimeSyncStatus::Ptp,
            2 => TimeSyncStatus::Gps,
            3 => TimeSyncStatus::Pps,
            4 => TimeSyncStatus::Abnormal,
            v => TimeSyncStatus::Unknown(v),
        }
    }
}

impl StatusCode {
    fn bits(self, shift: u32, width: u32) -> u8 {
        ((self.0 >> shift) & ((1 << width) - 1)) as u8
    }

    pub fn temperature(self) -> Level {
        self.bits(0, 2).into()
    }
    pub fn voltage(self) -> Level {
        self.bits(2, 2).into()
    }
    pub fn motor(self) -> Level {
        self.bits(4, 2).into()
    }
    /// Window dirty or blocked (bits 7:6, 1 = warning).
    pub fn dirty(self) -> Level {
        self.bits(6, 2).into()
    }
    pub fn firmware_error(self) -> bool {
        self.bits(8, 1) == 1
    }
    /// A PPS signal is detected.
    pub fn pps_ok(self) -> bool {
        self.bits(9, 1) == 1
    }
    pub fn end_of_life_warning(self) -> bool {
        self.bits(10, 1) == 1
    }
    pub fn fan_warning(self) -> bool {
        self.bits(11, 1) == 1
    }
    pub fn self_heating(self) -> bool {
        self.bits(12, 1) == 1
    }
    /// An IEEE 1588 master is being followed.
    pub fn ptp_ok(self) -> bool {
        self.bits(13, 1) == 1
    }
    pub fn time_sync(self) -> TimeSyncStatus {
        self.bits(14, 3).into()
    }
    /// Bits 31:30: overall state, 0 normal, 1 warning, 2 error.
    pub fn system(self) -> Level {
        self.bits(30, 2).into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tele15_capture_status() {
        // livox.md: 0x40006840 -> dirty=1, fan=1, ptp=1, time_sync=PTP, system=warning.
        let s = StatusCode(0x4000_6840);
        assert_eq!(s.dirty(), Level::Warning);
        assert!(s.fan_warning());
        assert!(s.ptp_ok());
        assert_eq!(s.time_sync(), TimeSyncStatus::Ptp);
        assert_eq!(s.system(), Level::Warning);
        assert_eq!(s.temperature(), Level::Normal);
        assert!(!s.pps_ok() && !s.firmware_error() && !s.self_heating());
    }

    #[test]
    fn unknown_values_are_kept() {
        let s = StatusCode(0b11 | (7 << 14) | (3 << 30));
        assert_eq!(s.temperature(), Level::Unknown(3));
        assert_eq!(s.time_sync(), TimeSyncStatus::Unknown(7));
        assert_eq!(s.system(), Level::Unknown(3));
    }
}
