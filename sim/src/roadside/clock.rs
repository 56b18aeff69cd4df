//! True instants of the scenario on the time scales its devices report: TAI (the daemon's
//! count, Unix-like with TAI seconds), UTC calendar fields, and GPS week / time of week.

use chrono::{DateTime, Datelike, Timelike};

use super::site::{GPS_EPOCH_UNIX_S, TAI_MINUS_GPS_NS, TAI_MINUS_UTC_NS};

const NS_PER_S: i64 = 1_000_000_000;
pub const NS_PER_WEEK: i64 = 604_800 * NS_PER_S;

/// UTC calendar fields of an instant, with the nanoseconds into the second.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Civil {
    pub year: u16,
    pub month: u8,
    pub day: u8,
    pub hour: u8,
    pub minute: u8,
    pub second: u8,
    pub nano: u32,
}

/// The UTC calendar of TAI instant `tai_ns` (no leap second inside the scenario's dates).
pub fn civil_of_tai(tai_ns: i64) -> Option<Civil> {
    let unix = tai_ns - TAI_MINUS_UTC_NS;
    let t = DateTime::from_timestamp(unix.div_euclid(NS_PER_S), unix.rem_euclid(NS_PER_S) as u32)?;
    Some(Civil {
        year: u16::try_from(t.year()).ok()?,
        month: t.month() as u8,
        day: t.day() as u8,
        hour: t.hour() as u8,
        minute: t.minute() as u8,
        second: t.second() as u8,
        nano: t.nanosecond(),
    })
}

/// GPS nanoseconds since the GPS epoch of TAI instant `tai_ns`.
pub fn gps_of_tai(tai_ns: i64) -> i64 {
    tai_ns - TAI_MINUS_GPS_NS - GPS_EPOCH_UNIX_S * NS_PER_S
}

/// GPS time of week in milliseconds (instant on a whole millisecond).
pub fn itow_ms_of_tai(tai_ns: i64) -> u32 {
    (gps_of_tai(tai_ns).rem_euclid(NS_PER_WEEK) / 1_000_000) as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::roadside::site::START_TAI_NS;

    #[test]
    fn the_start_is_0300_utc_on_the_13th_and_its_gps_time_of_week() {
        let c = civil_of_tai(START_TAI_NS).unwrap();
        assert_eq!(
            (c.year, c.month, c.day, c.hour, c.minute, c.second, c.nano),
            (2026, 12, 13, 3, 0, 0, 0)
        );
        // Sunday 2026-12-13 starts a GPS week; GPS is 18 s ahead of UTC: 3 h + 18 s.
        assert_eq!(itow_ms_of_tai(START_TAI_NS), (3 * 3600 + 18) * 1000);
        assert_eq!(
            itow_ms_of_tai(START_TAI_NS + 100_000_000),
            (3 * 3600 + 18) * 1000 + 100
        );
    }
}
