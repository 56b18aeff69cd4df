//! GPS time as integer nanoseconds, and the epoch time of a navigation solution built from
//! iTOW + nano and the week, never through a UTC calendar type (u-blox reports sec = 60
//! during a leap second, which calendar types reject). The daemon adds 19 s for TAI.

use chrono::{Datelike, NaiveDate};

pub const NS_PER_S: i64 = 1_000_000_000;
pub const NS_PER_MS: i64 = 1_000_000;
pub const S_PER_WEEK: i64 = 604_800;
pub const NS_PER_WEEK: i64 = S_PER_WEEK * NS_PER_S;
/// TAI - GPS, constant by definition of GPS time.
pub const TAI_MINUS_GPS_NS: i64 = 19 * NS_PER_S;

/// Nanoseconds since the GPS epoch 1980-01-06T00:00:00 (GPS time scale, no leap seconds).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct GpsTime(pub i64);

impl GpsTime {
    pub fn from_week_tow_ns(week: u16, tow_ns: i64) -> Self {
        GpsTime(i64::from(week) * NS_PER_WEEK + tow_ns)
    }
    pub fn week(self) -> i64 {
        self.0.div_euclid(NS_PER_WEEK)
    }
    pub fn tow_ns(self) -> i64 {
        self.0.rem_euclid(NS_PER_WEEK)
    }
    /// The same instant on the TAI scale, as nanoseconds since the GPS epoch's TAI reading.
    pub fn tai_ns(self) -> i64 {
        self.0 + TAI_MINUS_GPS_NS
    }
}

/// UTC calendar fields as the receiver sends them (sec may be 60; nano in -1e9..1e9).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UtcFields {
    pub year: u16,
    pub month: u8,
    pub day: u8,
    pub hour: u8,
    pub min: u8,
    pub sec: u8,
    pub nano: i32,
}

impl UtcFields {
    /// Whole UTC seconds counted from 1980-01-06T00:00:00 UTC like a clock without leap
    /// seconds (so 23:59:60 counts as the next day's 00:00:00). None for an impossible date.
    fn seconds_since_gps_epoch(&self) -> Option<i64> {
        let date = NaiveDate::from_ymd_opt(
            i32::from(self.year),
            u32::from(self.month),
            u32::from(self.day),
        )?;
        let epoch = NaiveDate::from_ymd_opt(1980, 1, 6)?;
        if self.hour > 23 || self.min > 59 || self.sec > 60 {
            return None;
        }
        let days = i64::from(date.num_days_from_ce() - epoch.num_days_from_ce());
        Some(
            days * 86_400
                + i64::from(self.hour) * 3600
                + i64::from(self.min) * 60
                + i64::from(self.sec),
        )
    }
}

/// Precise GPS time of week of an epoch: iTOW is rounded to the millisecond, `nano` carries
/// the true fraction of the (UTC) second, and UTC and GPS seconds share their fraction
/// because leap seconds are whole. So the epoch is the instant nearest iTOW whose fraction
/// of a second is `nano`.
pub fn precise_tow_ns(itow_ms: u32, nano: i32) -> i64 {
    let approx = i64::from(itow_ms) * NS_PER_MS;
    let frac = i64::from(nano).rem_euclid(NS_PER_S);
    let mut delta = (frac - approx).rem_euclid(NS_PER_S);
    if delta > NS_PER_S / 2 {
        delta -= NS_PER_S;
    }
    approx + delta
}

/// GPS week of an epoch from its UTC date: the leap-second count is not needed because GPS
/// and UTC differ by far less than the half week the rounding tolerates.
pub fn week_from_utc(utc: &UtcFields, tow_ns: i64) -> Option<u16> {
    let utc_ns = utc.seconds_since_gps_epoch()? * NS_PER_S + i64::from(utc.nano);
    let weeks = (utc_ns - tow_ns + NS_PER_WEEK / 2).div_euclid(NS_PER_WEEK);
    u16::try_from(weeks).ok()
}

/// Epoch time of a message carrying iTOW, nano and a UTC date known to be valid.
pub fn epoch_from_utc(itow_ms: u32, utc: &UtcFields) -> Option<GpsTime> {
    let tow = precise_tow_ns(itow_ms, utc.nano);
    let week = week_from_utc(utc, tow)?;
    Some(GpsTime::from_week_tow_ns(week, tow))
}

/// Gives messages that carry only iTOW (HPPOSLLH, COV, RELPOSNED, EOE) the time of their
/// epoch: the precise time of the NAV-PVT / NAV-TIMEUTC with the same iTOW, or, for an
/// epoch without one, the last known week plus iTOW (millisecond resolution).
#[derive(Clone, Copy, Debug, Default)]
pub struct EpochTracker {
    last: Option<(u32, GpsTime)>,
}

impl EpochTracker {
    /// Records the precise time of the epoch `itow_ms`.
    pub fn set(&mut self, itow_ms: u32, t: GpsTime) {
        self.last = Some((itow_ms, t));
    }

    /// Records the time of epoch `itow_ms` unless that epoch already has one, so one epoch
    /// keeps one time whichever of its messages states it (NAV-TIMEGPS fTOW and NAV-PVT
    /// nano can differ by a few ns).
    pub fn offer(&mut self, itow_ms: u32, t: GpsTime) {
        if self.last.is_none_or(|(i, _)| i != itow_ms) {
            self.last = Some((itow_ms, t));
        }
    }

    /// The time of epoch `itow_ms`, if a week is known.
    pub fn epoch(&self, itow_ms: u32) -> Option<GpsTime> {
        let (last_itow, last) = self.last?;
        if last_itow == itow_ms {
            return Some(last);
        }
        // Pick the week that puts this epoch nearest the last one (iTOW wraps weekly).
        let tow = i64::from(itow_ms) * NS_PER_MS;
        let start = last.week() * NS_PER_WEEK;
        let candidates = [
            start - NS_PER_WEEK + tow,
            start + tow,
            start + NS_PER_WEEK + tow,
        ];
        candidates
            .into_iter()
            .min_by_key(|t| (t - last.0).abs())
            .map(GpsTime)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_nano_lands_before_the_whole_second() {
        // F9P epoch: iTOW 163178000 ms, nano -127759 ns -> 163177.999872241 s.
        assert_eq!(precise_tow_ns(163_178_000, -127_759), 163_177_999_872_241);
        // 10 Hz epoch: iTOW ...100 ms, nano = 0.1 s - 127.759 us.
        assert_eq!(precise_tow_ns(163_178_100, 99_872_241), 163_178_099_872_241);
    }

    #[test]
    fn week_rolls_with_itow() {
        let mut t = EpochTracker::default();
        let end_of_week = 604_799_000;
        t.set(
            end_of_week,
            GpsTime::from_week_tow_ns(2050, i64::from(end_of_week) * NS_PER_MS),
        );
        assert_eq!(t.epoch(0), Some(GpsTime::from_week_tow_ns(2051, 0)));
        assert_eq!(t.epoch(604_798_000).map(GpsTime::week), Some(2050));
    }
}
