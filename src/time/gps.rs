//! GPS time against TAI: a constant 19 s, weeks of 604 800 s from 1980-01-06, and the time
//! of a u-blox TIM-TP pulse (GNSS or UTC time base) from its plain fields.

use super::Timestamp;
use super::civil::NS_PER_S;
use super::leap::LeapTable;

/// TAI - GPS, seconds: fixed since GPS began (TAI - UTC was 19 s on 1980-01-06).
pub const TAI_MINUS_GPS_S: i64 = 19;
/// 1980-01-06T00:00:00 UTC in POSIX seconds.
pub const GPS_EPOCH_POSIX_S: i64 = 315_964_800;
/// The GPS epoch on the daemon's TAI nanoseconds.
pub const GPS_EPOCH_TAI_NS: i64 = (GPS_EPOCH_POSIX_S + TAI_MINUS_GPS_S) * NS_PER_S;
pub const NS_PER_WEEK: i64 = 604_800 * NS_PER_S;

#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum GpsError {
    #[error("GPS {field} out of range: {value}")]
    Range { field: &'static str, value: i64 },
}

/// Nanoseconds since the GPS epoch on TAI.
pub fn tai_from_gps_ns(gps_ns: i64) -> Timestamp {
    Timestamp::from_ns(gps_ns.saturating_add(GPS_EPOCH_TAI_NS))
}

pub fn gps_ns_from_tai(t: Timestamp) -> i64 {
    t.ns().saturating_sub(GPS_EPOCH_TAI_NS)
}

/// A full GPS week number and time of week (ns) on TAI.
pub fn tai_from_week_tow(week: i64, tow_ns: i64) -> Result<Timestamp, GpsError> {
    if !(0..=20_000).contains(&week) {
        return Err(GpsError::Range {
            field: "week",
            value: week,
        });
    }
    if !(0..NS_PER_WEEK).contains(&tow_ns) {
        return Err(GpsError::Range {
            field: "time of week",
            value: tow_ns,
        });
    }
    Ok(tai_from_gps_ns(week * NS_PER_WEEK + tow_ns))
}

/// (week, time of week in ns) of a TAI instant.
pub fn week_tow_from_tai(t: Timestamp) -> (i64, i64) {
    let g = gps_ns_from_tai(t);
    (g.div_euclid(NS_PER_WEEK), g.rem_euclid(NS_PER_WEEK))
}

/// The time of the pulse a TIM-TP message announces: `tow_ms` + `tow_sub_ms` x 2^-32 ms of
/// `week`, counted on GPS time or (`utc_base`, flags bit 0) on UTC, whose weeks start at the
/// GPS epoch but lag by the leap seconds in force.
pub fn tim_tp_pulse(
    week: u16,
    tow_ms: u32,
    tow_sub_ms: u32,
    utc_base: bool,
    leap: &LeapTable,
) -> Result<Timestamp, GpsError> {
    let sub_ns = ((u64::from(tow_sub_ms) * 1_000_000) >> 32) as i64;
    let tow_ns = i64::from(tow_ms) * 1_000_000 + sub_ns;
    let t = tai_from_week_tow(week.into(), tow_ns)?;
    if !utc_base {
        return Ok(t);
    }
    let posix_ns = gps_ns_from_tai(t) + GPS_EPOCH_POSIX_S * NS_PER_S;
    Ok(leap.tai_from_unix_ns(posix_ns))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::UtcDateTime;

    #[test]
    fn gps_epoch_and_weeks() {
        let leap = LeapTable::builtin();
        let epoch: UtcDateTime = "1980-01-06T00:00:00Z".parse().unwrap();
        assert_eq!(leap.tai_from_utc(&epoch).unwrap(), tai_from_gps_ns(0));
        // The F9P capture's week 2050 (from Sunday 2019-04-21), GPS - UTC 18 s.
        let t = tai_from_week_tow(2050, 86_400 * NS_PER_S).unwrap();
        assert_eq!(week_tow_from_tai(t), (2050, 86_400 * NS_PER_S));
        assert_eq!(
            leap.utc_from_tai(t).to_string(),
            "2019-04-21T23:59:42.000000000Z"
        );
        assert_eq!(leap.gps_minus_utc_s(t), 18);
        assert!(tai_from_week_tow(2050, NS_PER_WEEK).is_err());
        assert!(tai_from_week_tow(-1, 0).is_err());
    }

    #[test]
    fn tim_tp_on_gps_and_utc_bases() {
        let leap = LeapTable::builtin();
        let gps = tim_tp_pulse(2050, 86_400_000, 1 << 31, false, leap).unwrap();
        assert_eq!(gps, tai_from_week_tow(2050, 86_400_000_500_000).unwrap());
        // Same numbers on a UTC base: 18 s later in TAI.
        let utc = tim_tp_pulse(2050, 86_400_000, 1 << 31, true, leap).unwrap();
        assert_eq!(utc.diff_ns(gps), 18 * NS_PER_S);
        assert_eq!(
            leap.utc_from_tai(utc).to_string(),
            "2019-04-22T00:00:00.000500000Z"
        );
    }
}
