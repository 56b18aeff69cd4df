//! Packet timestamps as (raw sensor time in ns, clock kind): the daemon's time stage maps each
//! kind onto its TAI timebase (PTP and GPS directly, PPS by anchoring the second, no-sync by
//! an estimator). Decoding is exact; nothing here reads a clock.

use super::TimestampType;
use crate::error::PacketError;
use crate::utc::UtcHour;

/// Which clock a stamp was taken on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ClockKind {
    /// No sync: the device's free-running clock since power-on.
    FreeRunning,
    /// PTP master's time (its epoch; in the real capture about Unix UTC).
    Ptp,
    /// PPS + GPRMC: ns since the Unix epoch, UTC (leap seconds not counted).
    GpsUtc,
    /// PPS only: ns since the last PPS edge; the whole seconds come from elsewhere.
    PpsSubsecond,
    /// Reserved or unknown timestamp type: the 8 bytes read as u64 ns, not trusted.
    Unknown(u8),
}

/// A decoded packet or point time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SensorTime {
    pub ns: u64,
    pub clock: ClockKind,
}

impl SensorTime {
    /// Decodes the 8 timestamp bytes of a packet of `kind`. Fails only for a UTC-format
    /// stamp that is not a calendar hour.
    #[inline]
    pub fn decode(kind: TimestampType, raw: [u8; 8]) -> Result<SensorTime, PacketError> {
        let le = u64::from_le_bytes(raw);
        let (ns, clock) = match kind {
            TimestampType::NoSync => (le, ClockKind::FreeRunning),
            TimestampType::Ptp => (le, ClockKind::Ptp),
            TimestampType::Pps => (le, ClockKind::PpsSubsecond),
            TimestampType::Unknown(v) => (le, ClockKind::Unknown(v)),
            TimestampType::GpsUtc => (utc_ns(raw)?, ClockKind::GpsUtc),
        };
        Ok(SensorTime { ns, clock })
    }

    /// The 8 bytes that `decode` turns into `self` under `kind` (UTC: truncated to the
    /// microsecond); `None` if a UTC time is outside 2000..=2255.
    pub fn encode(&self, kind: TimestampType) -> Option<[u8; 8]> {
        match kind {
            TimestampType::GpsUtc => {
                UtcHour::from_unix_ns(i64::try_from(self.ns).ok()?).map(|u| u.to_bytes())
            }
            _ => Some(self.ns.to_le_bytes()),
        }
    }
}

/// The UTC format, out of line: inlined, its byte-wise unpacking made the decoder handle
/// the 8 stamp bytes one by one on every packet, whatever the timestamp type.
#[cold]
#[inline(never)]
fn utc_ns(raw: [u8; 8]) -> Result<u64, PacketError> {
    UtcHour::from_bytes(raw)
        .to_unix_ns()
        .and_then(|ns| u64::try_from(ns).ok())
        .ok_or(PacketError::UtcTimestamp { raw })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tele15_ptp_stamp() {
        let raw = [0x8b, 0x06, 0xae, 0xe5, 0xb4, 0x12, 0xf6, 0x17];
        let t = SensorTime::decode(TimestampType::Ptp, raw).unwrap();
        assert_eq!(t.ns, 1_726_588_075_299_964_555);
        assert_eq!(t.clock, ClockKind::Ptp);
        assert_eq!(t.encode(TimestampType::Ptp), Some(raw));
    }

    #[test]
    fn utc_across_year_boundary() {
        // Synthetic capture, data type 0 / 1 with timestamp type 3.
        let last_2023 = [0x17, 0x0c, 0x1f, 0x17, 0x38, 0xa3, 0x93, 0xd6];
        let first_2024 = [0x18, 0x01, 0x01, 0x00, 0x78, 0x05, 0x00, 0x00];
        let a = SensorTime::decode(TimestampType::GpsUtc, last_2023).unwrap();
        let b = SensorTime::decode(TimestampType::GpsUtc, first_2024).unwrap();
        assert_eq!(a.ns, 1_704_067_199_999_800_000);
        assert_eq!(b.ns, 1_704_067_200_001_400_000);
        assert_eq!(b.clock, ClockKind::GpsUtc);
        assert_eq!(a.encode(TimestampType::GpsUtc), Some(last_2023));
    }

    #[test]
    fn bad_utc_and_unknown_kind() {
        let raw = [0x17, 13, 1, 0, 0, 0, 0, 0];
        assert_eq!(
            SensorTime::decode(TimestampType::GpsUtc, raw),
            Err(PacketError::UtcTimestamp { raw })
        );
        let t = SensorTime::decode(TimestampType::Unknown(2), 7u64.to_le_bytes()).unwrap();
        assert_eq!(t.clock, ClockKind::Unknown(2));
        let pps = SensorTime::decode(TimestampType::Pps, 200_000u64.to_le_bytes()).unwrap();
        assert_eq!((pps.ns, pps.clock), (200_000, ClockKind::PpsSubsecond));
    }
}
