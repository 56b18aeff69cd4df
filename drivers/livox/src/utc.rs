//! The packed "UTC format" shared by timestamp type 3 of data packets and the UTC sync
//! command 1/0x0A: year-2000, month, day, hour, then microseconds since the start of that hour.

use time::{Date, Month, OffsetDateTime};

const NS_PER_US: i128 = 1_000;
const US_PER_HOUR: u32 = 3_600_000_000;

/// One instant as the device packs it: a calendar hour plus microseconds into it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct UtcHour {
    /// Years since 2000.
    pub year: u8,
    pub month: u8,
    pub day: u8,
    pub hour: u8,
    /// 0 ..= 3 599 999 999.
    pub us_in_hour: u32,
}

impl UtcHour {
    /// From the 8 wire bytes (b0..b3 date and hour, b4..b8 u32 LE).
    pub fn from_bytes(b: [u8; 8]) -> UtcHour {
        UtcHour {
            year: b[0],
            month: b[1],
            day: b[2],
            hour: b[3],
            us_in_hour: u32::from_le_bytes([b[4], b[5], b[6], b[7]]),
        }
    }

    pub fn to_bytes(&self) -> [u8; 8] {
        let us = self.us_in_hour.to_le_bytes();
        [
            self.year, self.month, self.day, self.hour, us[0], us[1], us[2], us[3],
        ]
    }

    /// Nanoseconds since the Unix epoch (UTC, leap seconds not counted, as `timegm`);
    /// `None` when the date or hour does not exist or `us_in_hour` exceeds an hour.
    pub fn to_unix_ns(&self) -> Option<i64> {
        if self.hour > 23 || self.us_in_hour >= US_PER_HOUR {
            return None;
        }
        let month = Month::try_from(self.month).ok()?;
        let date = Date::from_calendar_date(2000 + i32::from(self.year), month, self.day).ok()?;
        let hour_start = date.with_hms(self.hour, 0, 0).ok()?.assume_utc();
        let ns = hour_start.unix_timestamp_nanos() + i128::from(self.us_in_hour) * NS_PER_US;
        i64::try_from(ns).ok()
    }

    /// The packed form of a Unix-epoch instant (truncated to the microsecond); `None`
    /// outside the years 2000..=2255 the format can hold.
    pub fn from_unix_ns(ns: i64) -> Option<UtcHour> {
        let t = OffsetDateTime::from_unix_timestamp_nanos(i128::from(ns)).ok()?;
        let year = u8::try_from(t.year() - 2000).ok()?;
        let us_in_hour =
            (u32::from(t.minute()) * 60 + u32::from(t.second())) * 1_000_000 + t.microsecond();
        Some(UtcHour {
            year,
            month: u8::from(t.month()),
            day: t.day(),
            hour: t.hour(),
            us_in_hour,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn last_hour_of_2023() {
        // The synthetic capture's UTC sync command: 2023-12-31 23:00 + 3 599 000 000 us.
        let u = UtcHour::from_bytes([0x17, 0x0c, 0x1f, 0x17, 0xc0, 0x61, 0x84, 0xd6]);
        assert_eq!((u.year, u.month, u.day, u.hour), (23, 12, 31, 23));
        assert_eq!(u.us_in_hour, 3_599_000_000);
        assert_eq!(u.to_unix_ns(), Some(1_704_067_199_000_000_000));
        assert_eq!(UtcHour::from_unix_ns(1_704_067_199_000_000_000), Some(u));
    }

    #[test]
    fn rollovers_compare_as_ns() {
        let before = UtcHour::from_unix_ns(1_704_067_199_999_800_000).unwrap();
        let after = UtcHour::from_unix_ns(1_704_067_200_001_400_000).unwrap();
        assert_eq!(
            (after.year, after.month, after.day, after.hour),
            (24, 1, 1, 0)
        );
        assert_eq!(after.us_in_hour, 1400);
        assert_eq!(
            after.to_unix_ns().unwrap() - before.to_unix_ns().unwrap(),
            1_600_000
        );
        // Leap day.
        let leap = UtcHour {
            year: 24,
            month: 2,
            day: 29,
            hour: 12,
            us_in_hour: 0,
        };
        assert_eq!(leap.to_unix_ns(), Some(1_709_208_000_000_000_000));
    }

    #[test]
    fn impossible_values() {
        let ok = UtcHour {
            year: 23,
            month: 2,
            day: 28,
            hour: 0,
            us_in_hour: 0,
        };
        assert!(ok.to_unix_ns().is_some());
        for bad in [
            UtcHour { month: 13, ..ok },
            UtcHour { month: 0, ..ok },
            UtcHour { day: 29, ..ok },
            UtcHour { hour: 24, ..ok },
            UtcHour {
                us_in_hour: 3_600_000_000,
                ..ok
            },
        ] {
            assert_eq!(bad.to_unix_ns(), None, "{bad:?}");
        }
    }
}
