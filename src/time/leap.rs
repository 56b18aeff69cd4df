//! The leap-second table: TAI - UTC since 1972 (IERS Bulletin C history), conversions
//! between TAI and UTC (POSIX nanoseconds or calendar fields with second 60), and updates
//! from a GNSS receiver's leap-second report (u-blox NAV-TIMELS, given as plain numbers).

use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{PoisonError, RwLock};

use super::Timestamp;
use super::civil::{NS_PER_S, S_PER_DAY, UtcDateTime, days_from_civil};
use super::gps::TAI_MINUS_GPS_S;

/// From `utc_s` (POSIX seconds, a UTC midnight) on, TAI - UTC is `tai_minus_utc_s`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LeapEntry {
    pub utc_s: i64,
    pub tai_minus_utc_s: i32,
}

impl LeapEntry {
    const fn at(year: i32, month: u8, tai_minus_utc_s: i32) -> Self {
        Self {
            utc_s: days_from_civil(year, month, 1) * S_PER_DAY,
            tai_minus_utc_s,
        }
    }
    /// The TAI second at which this offset starts.
    fn tai_start_s(&self) -> i64 {
        self.utc_s + i64::from(self.tai_minus_utc_s)
    }
}

/// Every step of TAI - UTC since UTC took whole seconds (1972-01-01, 10 s) to the last one
/// (2017-01-01, 37 s). Before 1972 the table answers 10 s (UTC then had fractional, drifting
/// offsets, which no sensor here can have recorded).
const BUILTIN: [LeapEntry; 28] = [
    LeapEntry::at(1972, 1, 10),
    LeapEntry::at(1972, 7, 11),
    LeapEntry::at(1973, 1, 12),
    LeapEntry::at(1974, 1, 13),
    LeapEntry::at(1975, 1, 14),
    LeapEntry::at(1976, 1, 15),
    LeapEntry::at(1977, 1, 16),
    LeapEntry::at(1978, 1, 17),
    LeapEntry::at(1979, 1, 18),
    LeapEntry::at(1980, 1, 19),
    LeapEntry::at(1981, 7, 20),
    LeapEntry::at(1982, 7, 21),
    LeapEntry::at(1983, 7, 22),
    LeapEntry::at(1985, 7, 23),
    LeapEntry::at(1988, 1, 24),
    LeapEntry::at(1990, 1, 25),
    LeapEntry::at(1991, 1, 26),
    LeapEntry::at(1992, 7, 27),
    LeapEntry::at(1993, 7, 28),
    LeapEntry::at(1994, 7, 29),
    LeapEntry::at(1996, 1, 30),
    LeapEntry::at(1997, 7, 31),
    LeapEntry::at(1999, 1, 32),
    LeapEntry::at(2006, 1, 33),
    LeapEntry::at(2009, 1, 34),
    LeapEntry::at(2012, 7, 35),
    LeapEntry::at(2015, 7, 36),
    LeapEntry::at(2017, 1, 37),
];

static BUILTIN_TABLE: LeapTable = LeapTable {
    entries: Cow::Borrowed(&BUILTIN),
};

/// The table the daemon converts with: the built-in history, extended at run time from the
/// receivers' reports. It is process-wide, like the kernel's own TAI offset: a leap second
/// is one fact for every stream, and the conversion sites (capture times, receive times,
/// device UTC) read it without a table handed to each. `EXTENDED` keeps the common case (no
/// report ever changed anything) free of the lock.
static ACTIVE: RwLock<Option<LeapTable>> = RwLock::new(None);
static EXTENDED: AtomicBool = AtomicBool::new(false);

/// Runs `f` with the daemon's current table.
pub fn with_active<R>(f: impl FnOnce(&LeapTable) -> R) -> R {
    if !EXTENDED.load(Ordering::Acquire) {
        return f(&BUILTIN_TABLE);
    }
    let guard = ACTIVE.read().unwrap_or_else(PoisonError::into_inner);
    f(guard.as_ref().unwrap_or(&BUILTIN_TABLE))
}

/// A receiver's report (NAV-TIMELS) applied to the daemon's current table; see
/// [`LeapTable::apply_receiver`].
pub fn apply_receiver_active(
    at: Timestamp,
    info: ReceiverLeapInfo,
) -> Result<LeapUpdate, LeapError> {
    let mut guard = ACTIVE.write().unwrap_or_else(PoisonError::into_inner);
    let mut table = guard.clone().unwrap_or_else(|| BUILTIN_TABLE.clone());
    let update = table.apply_receiver(at, info)?;
    if update != LeapUpdate::Unchanged {
        *guard = Some(table);
        EXTENDED.store(true, Ordering::Release);
    }
    Ok(update)
}

/// What a receiver says about leap seconds, as plain numbers (u-blox NAV-TIMELS
/// `currLs`, `lsChange`, `timeToLsEvent`, or NAV-TIMEGPS `leapS` with no event).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReceiverLeapInfo {
    /// GPS - UTC now, seconds (18 since 2017).
    pub current_gps_minus_utc_s: i32,
    /// Change at the announced event: -1, 0 or +1.
    pub change_s: i32,
    /// Seconds from the report's time to the event; negative: the last event, in the past.
    pub time_to_event_s: Option<i64>,
}

/// What [`LeapTable::apply_receiver`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LeapUpdate {
    /// The table already said so.
    Unchanged,
    /// A step of TAI - UTC was added (or a future one replaced) at this UTC midnight.
    Added {
        utc: UtcDateTime,
        tai_minus_utc_s: i32,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LeapError {
    #[error("{utc} is not a leap second in the table")]
    NotALeapSecond { utc: UtcDateTime },
    #[error("{utc} was removed by a negative leap second")]
    Deleted { utc: UtcDateTime },
    #[error("time out of the i64 nanosecond range")]
    OutOfRange,
    #[error("receiver leap-second report: {field} = {value} is implausible")]
    Implausible { field: &'static str, value: i64 },
    #[error(
        "receiver says TAI - UTC = {receiver_s} s at {at}, the table's history says {table_s} s"
    )]
    Conflict {
        at: Timestamp,
        table_s: i32,
        receiver_s: i32,
    },
}

/// TAI - UTC over time; the built-in history, extendable at run time from a receiver.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LeapTable {
    /// Sorted by `utc_s`, each step +-1 s.
    entries: Cow<'static, [LeapEntry]>,
}

impl Default for LeapTable {
    fn default() -> Self {
        Self::builtin().clone()
    }
}

impl LeapTable {
    pub fn builtin() -> &'static LeapTable {
        &BUILTIN_TABLE
    }

    pub fn entries(&self) -> &[LeapEntry] {
        &self.entries
    }

    /// Index of the entry in force at POSIX second `s` (the first one before 1972).
    fn index_at_posix(&self, s: i64) -> usize {
        self.entries
            .partition_point(|e| e.utc_s <= s)
            .saturating_sub(1)
    }

    fn offset_at_posix(&self, s: i64) -> i32 {
        self.entries
            .get(self.index_at_posix(s))
            .map_or(10, |e| e.tai_minus_utc_s)
    }

    /// TAI - UTC at a TAI instant (during 23:59:60 the old value).
    pub fn tai_minus_utc_s(&self, t: Timestamp) -> i32 {
        let tai_s = t.ns().div_euclid(NS_PER_S);
        let i = self
            .entries
            .partition_point(|e| e.tai_start_s() <= tai_s)
            .saturating_sub(1);
        self.entries.get(i).map_or(10, |e| e.tai_minus_utc_s)
    }

    /// GPS - UTC at a TAI instant (the receivers' `leapS`).
    pub fn gps_minus_utc_s(&self, t: Timestamp) -> i32 {
        self.tai_minus_utc_s(t) - TAI_MINUS_GPS_S as i32
    }

    /// POSIX UTC nanoseconds (a `CLOCK_REALTIME` reading) on TAI. The kernel repeats
    /// 23:59:59 for a leap second; both readings map to the first, leap-free second.
    pub fn tai_from_unix_ns(&self, ns: i64) -> Timestamp {
        let off = i64::from(self.offset_at_posix(ns.div_euclid(NS_PER_S)));
        Timestamp::from_ns(ns.saturating_add(off * NS_PER_S))
    }

    /// POSIX UTC nanoseconds of a TAI instant; 23:59:60.x reads 23:59:59.x.
    pub fn unix_ns_from_tai(&self, t: Timestamp) -> i64 {
        let u = self.utc_from_tai(t);
        u.posix_seconds()
            .saturating_mul(NS_PER_S)
            .saturating_add(i64::from(u.nanosecond))
    }

    /// A UTC date and time (second 60 allowed where the table has a leap second) on TAI.
    pub fn tai_from_utc(&self, utc: &UtcDateTime) -> Result<Timestamp, LeapError> {
        let posix = utc.posix_seconds();
        let step_after = |s: i64| {
            let next = self.entries.iter().find(|e| e.utc_s == s + 1)?;
            Some(next.tai_minus_utc_s - self.offset_at_posix(s))
        };
        let last_second_of_day = utc.hour == 23 && utc.minute == 59;
        let tai_s = if utc.second == 60 {
            if !(last_second_of_day && step_after(posix) == Some(1)) {
                return Err(LeapError::NotALeapSecond { utc: *utc });
            }
            posix + i64::from(self.offset_at_posix(posix)) + 1
        } else {
            if utc.second == 59 && last_second_of_day && step_after(posix) == Some(-1) {
                return Err(LeapError::Deleted { utc: *utc });
            }
            posix + i64::from(self.offset_at_posix(posix))
        };
        tai_s
            .checked_mul(NS_PER_S)
            .and_then(|n| n.checked_add(i64::from(utc.nanosecond)))
            .map(Timestamp::from_ns)
            .ok_or(LeapError::OutOfRange)
    }

    /// The UTC date and time of a TAI instant; inside a leap second, second 60.
    pub fn utc_from_tai(&self, t: Timestamp) -> UtcDateTime {
        let tai_s = t.ns().div_euclid(NS_PER_S);
        let nanos = t.ns().rem_euclid(NS_PER_S) as u32;
        let next = self.entries.partition_point(|e| e.tai_start_s() <= tai_s);
        let prev_off = match next.checked_sub(1).and_then(|i| self.entries.get(i)) {
            Some(e) => e.tai_minus_utc_s,
            None => self.entries.first().map_or(10, |e| e.tai_minus_utc_s),
        };
        if let Some(e) = self.entries.get(next)
            && e.tai_minus_utc_s == prev_off + 1
            && tai_s == e.tai_start_s() - 1
        {
            let mut u = UtcDateTime::from_posix(e.utc_s - 1, nanos);
            u.second = 60;
            return u;
        }
        UtcDateTime::from_posix(tai_s - i64::from(prev_off), nanos)
    }

    /// Takes a receiver's report at TAI instant `at`. An announced future step is added (or
    /// replaces a different future one); a current value the table lacks is added at the
    /// past event's midnight (or the last midnight if the receiver gives none). A report
    /// that contradicts the table's history (before its last entry) is refused.
    pub fn apply_receiver(
        &mut self,
        at: Timestamp,
        info: ReceiverLeapInfo,
    ) -> Result<LeapUpdate, LeapError> {
        if !(-20..=100).contains(&info.current_gps_minus_utc_s) {
            return Err(LeapError::Implausible {
                field: "current GPS - UTC",
                value: info.current_gps_minus_utc_s.into(),
            });
        }
        if !(-1..=1).contains(&info.change_s) {
            return Err(LeapError::Implausible {
                field: "leap second change",
                value: info.change_s.into(),
            });
        }
        let now = info.current_gps_minus_utc_s + TAI_MINUS_GPS_S as i32;
        let at_s = at.ns().div_euclid(NS_PER_S);
        let event_posix = |dt: i64| nearest_midnight(at_s.saturating_add(dt) - i64::from(now));
        let table_now = self.tai_minus_utc_s(at);
        let mut update = LeapUpdate::Unchanged;
        if table_now != now {
            let last = self.entries.last().map_or(i64::MIN, |e| e.utc_s);
            let when = match info.time_to_event_s {
                Some(dt) if dt <= 0 && info.change_s != 0 => event_posix(dt),
                _ => (at_s - i64::from(now)).div_euclid(S_PER_DAY) * S_PER_DAY,
            };
            if (now - table_now).abs() != 1 || when <= last {
                return Err(LeapError::Conflict {
                    at,
                    table_s: table_now,
                    receiver_s: now,
                });
            }
            update = self.set_from(when, now);
        }
        if let Some(dt) = info.time_to_event_s
            && dt > 0
            && info.change_s != 0
        {
            let when = event_posix(dt);
            let exists = self
                .entries
                .iter()
                .any(|e| e.utc_s == when && e.tai_minus_utc_s == now + info.change_s);
            if !exists {
                update = self.set_from(when, now + info.change_s);
            }
        }
        Ok(update)
    }

    /// Makes `tai_minus_utc_s` the value from POSIX second `utc_s` on, dropping later entries.
    fn set_from(&mut self, utc_s: i64, tai_minus_utc_s: i32) -> LeapUpdate {
        let entries = self.entries.to_mut();
        entries.retain(|e| e.utc_s < utc_s);
        entries.push(LeapEntry {
            utc_s,
            tai_minus_utc_s,
        });
        LeapUpdate::Added {
            utc: UtcDateTime::from_posix(utc_s, 0),
            tai_minus_utc_s,
        }
    }
}

/// Leap seconds take effect at a UTC midnight; a receiver's "seconds to the event" may count
/// to the start or the end of the inserted second, so the nearest midnight is the event.
fn nearest_midnight(posix_s: i64) -> i64 {
    (posix_s + S_PER_DAY / 2).div_euclid(S_PER_DAY) * S_PER_DAY
}

#[cfg(test)]
mod tests {
    use super::*;

    fn utc(s: &str) -> UtcDateTime {
        s.parse().unwrap()
    }

    #[test]
    fn builtin_history_and_current_value() {
        let t = LeapTable::builtin();
        assert_eq!(t.entries().len(), 28);
        assert_eq!(t.entries()[0].utc_s, 63_072_000); // 1972-01-01
        assert_eq!(t.entries()[27].utc_s, 1_483_228_800); // 2017-01-01
        assert!(
            t.entries()
                .windows(2)
                .all(|w| w[1].tai_minus_utc_s == w[0].tai_minus_utc_s + 1)
        );
        let now = t.tai_from_utc(&utc("2024-05-01T12:00:00Z")).unwrap();
        assert_eq!(t.tai_minus_utc_s(now), 37);
        assert_eq!(t.gps_minus_utc_s(now), 18);
        let y2000 = t.tai_from_utc(&utc("2000-01-01T00:00:00Z")).unwrap();
        assert_eq!(t.tai_minus_utc_s(y2000), 32);
        let y1970 = t.tai_from_unix_ns(0);
        assert_eq!(y1970.ns(), 10 * NS_PER_S);
    }

    /// 2016-12-31T23:59:59 -> 23:59:60 -> 2017-01-01T00:00:00, one TAI second apart each,
    /// in and out, and through POSIX nanoseconds.
    #[test]
    fn leap_second_crossing_2016() {
        let t = LeapTable::builtin();
        let names = [
            "2016-12-31T23:59:58.500000000Z",
            "2016-12-31T23:59:59.500000000Z",
            "2016-12-31T23:59:60.500000000Z",
            "2017-01-01T00:00:00.500000000Z",
        ];
        let tai: Vec<Timestamp> = names
            .iter()
            .map(|s| t.tai_from_utc(&utc(s)).unwrap())
            .collect();
        for w in tai.windows(2) {
            assert_eq!(w[1].diff_ns(w[0]), NS_PER_S);
        }
        for (s, &x) in names.iter().zip(&tai) {
            assert_eq!(t.utc_from_tai(x).to_string(), *s);
        }
        // 2017-01-01T00:00:00.5 UTC = 1483228800.5 POSIX, TAI = +37 s.
        assert_eq!(tai[3].ns(), 1_483_228_837_500_000_000);
        assert_eq!(t.tai_minus_utc_s(tai[2]), 36);
        assert_eq!(t.tai_minus_utc_s(tai[3]), 37);
        // POSIX: 23:59:60.5 reads as a second 23:59:59.5.
        assert_eq!(t.unix_ns_from_tai(tai[2]), t.unix_ns_from_tai(tai[1]));
        assert_eq!(t.unix_ns_from_tai(tai[3]), 1_483_228_800_500_000_000);
        assert_eq!(t.tai_from_unix_ns(1_483_228_800_500_000_000), tai[3]);
        assert_eq!(t.tai_from_unix_ns(1_483_228_799_500_000_000), tai[1]);
        // A stream of TAI stamps every 100 ms through the leap second never goes back in
        // UTC order and shows second 60 exactly ten times.
        let mut prev = t.utc_from_tai(tai[0]);
        let mut sixties = 0;
        for k in 1..40 {
            let u = t.utc_from_tai(tai[0].saturating_add_ns(k * 100_000_000));
            assert!(u > prev, "{u} after {prev}");
            sixties += usize::from(u.second == 60);
            prev = u;
        }
        assert_eq!(sixties, 10);
    }

    #[test]
    fn second_60_only_where_the_table_has_one() {
        let t = LeapTable::builtin();
        let bad = utc("2018-12-31T23:59:60Z");
        assert_eq!(
            t.tai_from_utc(&bad),
            Err(LeapError::NotALeapSecond { utc: bad })
        );
        assert!(t.tai_from_utc(&utc("2015-06-30T23:59:60Z")).is_ok());
        assert!(t.tai_from_utc(&utc("1972-06-30T23:59:60Z")).is_ok());
    }

    fn receiver(curr: i32, change: i32, dt: Option<i64>) -> ReceiverLeapInfo {
        ReceiverLeapInfo {
            current_gps_minus_utc_s: curr,
            change_s: change,
            time_to_event_s: dt,
        }
    }

    #[test]
    fn receiver_confirms_and_announces() {
        let mut t = LeapTable::default();
        let at = t.tai_from_utc(&utc("2024-05-01T12:00:00Z")).unwrap();
        // NAV-TIMELS as in the captures: 18 s, last event 2016-12-31 in the past.
        assert_eq!(
            t.apply_receiver(at, receiver(18, 1, Some(-230_000_000))),
            Ok(LeapUpdate::Unchanged)
        );
        assert_eq!(&t, LeapTable::builtin());
        // An insertion announced for the end of 2024-06-30 (seconds counted to its start).
        let event = t
            .tai_from_utc(&utc("2024-06-30T23:59:59Z"))
            .unwrap()
            .saturating_add_ns(NS_PER_S);
        let dt = event.diff_ns(at) / NS_PER_S;
        let up = t.apply_receiver(at, receiver(18, 1, Some(dt))).unwrap();
        assert_eq!(
            up,
            LeapUpdate::Added {
                utc: utc("2024-07-01T00:00:00Z"),
                tai_minus_utc_s: 38
            }
        );
        // Now 2024-06-30T23:59:60 exists and 2024-07-01 is 38 s behind TAI.
        let leap = t.tai_from_utc(&utc("2024-06-30T23:59:60.5Z")).unwrap();
        assert_eq!(t.utc_from_tai(leap).second, 60);
        let after = t.tai_from_utc(&utc("2024-07-01T00:00:00Z")).unwrap();
        assert_eq!(t.tai_minus_utc_s(after), 38);
        // The same report again changes nothing.
        assert_eq!(
            t.apply_receiver(at, receiver(18, 1, Some(dt))),
            Ok(LeapUpdate::Unchanged)
        );
    }

    #[test]
    fn receiver_knows_a_step_the_table_lacks() {
        let mut t = LeapTable::default();
        let at = t.tai_from_utc(&utc("2031-03-10T08:00:00Z")).unwrap();
        // GPS - UTC = 19: one leap second after 2017 that the built-in table does not have;
        // the last event was 70 days ago.
        let up = t
            .apply_receiver(at, receiver(19, 1, Some(-70 * 86_400 - 28_800 + 38)))
            .unwrap();
        assert_eq!(
            up,
            LeapUpdate::Added {
                utc: utc("2030-12-30T00:00:00Z"),
                tai_minus_utc_s: 38
            }
        );
        assert_eq!(t.tai_minus_utc_s(at), 38);
    }

    #[test]
    fn implausible_or_conflicting_reports_are_refused() {
        let mut t = LeapTable::default();
        let at = t.tai_from_utc(&utc("2024-05-01T12:00:00Z")).unwrap();
        assert_eq!(
            t.apply_receiver(at, receiver(18, 2, Some(100))),
            Err(LeapError::Implausible {
                field: "leap second change",
                value: 2
            })
        );
        assert!(matches!(
            t.apply_receiver(at, receiver(120, 0, None)),
            Err(LeapError::Implausible { .. })
        ));
        // 2010 with a receiver claiming 18 s: history says 15.
        let old = t.tai_from_utc(&utc("2010-05-01T12:00:00Z")).unwrap();
        assert_eq!(
            t.apply_receiver(old, receiver(18, 0, None)),
            Err(LeapError::Conflict {
                at: old,
                table_s: 34,
                receiver_s: 37
            })
        );
        assert_eq!(&t, LeapTable::builtin());
    }
}
