//! UTC as a calendar date and time of day, where second 60 exists (the leap second
//! 23:59:60), and the day-count arithmetic between dates and POSIX days. Only the edges
//! (NMEA/UBX UTC fields, display, export) use it; inside, time is [`super::Timestamp`].

use std::fmt;
use std::str::FromStr;

pub const NS_PER_S: i64 = 1_000_000_000;
pub const S_PER_DAY: i64 = 86_400;

/// A UTC date and time of day; `second` is 0..=60 (60 only inside a leap second).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct UtcDateTime {
    pub year: i32,
    pub month: u8,
    pub day: u8,
    pub hour: u8,
    pub minute: u8,
    pub second: u8,
    pub nanosecond: u32,
}

/// A field out of range or text that is not `YYYY-MM-DDTHH:MM:SS[.f]Z`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CivilError {
    #[error("UTC {field} out of range: {value}")]
    Range { field: &'static str, value: i64 },
    #[error("UTC text: expected YYYY-MM-DDTHH:MM:SS[.fffffffff]Z, bad at byte {offset}")]
    Syntax { offset: usize },
}

impl UtcDateTime {
    /// Checks every field's range (second 60 is allowed here; whether that minute had a
    /// leap second is for the [`super::LeapTable`] to say).
    pub fn new(
        year: i32,
        month: u8,
        day: u8,
        hour: u8,
        minute: u8,
        second: u8,
        nanosecond: u32,
    ) -> Result<Self, CivilError> {
        let range = |field, value: i64, lo: i64, hi: i64| {
            if (lo..=hi).contains(&value) {
                Ok(())
            } else {
                Err(CivilError::Range { field, value })
            }
        };
        range("year", year.into(), -9999, 9999)?;
        range("month", month.into(), 1, 12)?;
        range("day", day.into(), 1, days_in_month(year, month).into())?;
        range("hour", hour.into(), 0, 23)?;
        range("minute", minute.into(), 0, 59)?;
        range("second", second.into(), 0, 60)?;
        range("nanosecond", nanosecond.into(), 0, NS_PER_S - 1)?;
        Ok(Self {
            year,
            month,
            day,
            hour,
            minute,
            second,
            nanosecond,
        })
    }

    /// Days since 1970-01-01 of this date.
    pub fn days(&self) -> i64 {
        days_from_civil(self.year, self.month, self.day)
    }

    /// POSIX seconds of this instant's second, 23:59:60 counted as 23:59:59 (POSIX has no
    /// leap seconds).
    pub fn posix_seconds(&self) -> i64 {
        self.days() * S_PER_DAY
            + i64::from(self.hour) * 3600
            + i64::from(self.minute) * 60
            + i64::from(self.second.min(59))
    }

    /// The date and time of a POSIX second (never second 60) plus nanoseconds.
    pub fn from_posix(seconds: i64, nanosecond: u32) -> Self {
        let days = seconds.div_euclid(S_PER_DAY);
        let sod = seconds.rem_euclid(S_PER_DAY);
        let (year, month, day) = civil_from_days(days);
        Self {
            year,
            month,
            day,
            hour: (sod / 3600) as u8,
            minute: (sod / 60 % 60) as u8,
            second: (sod % 60) as u8,
            nanosecond,
        }
    }
}

pub fn is_leap_year(y: i32) -> bool {
    y % 4 == 0 && (y % 100 != 0 || y % 400 == 0)
}

pub fn days_in_month(y: i32, m: u8) -> u8 {
    match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if is_leap_year(y) => 29,
        2 => 28,
        _ => 0,
    }
}

/// Days since 1970-01-01 of a proleptic Gregorian date. Written here (a few lines) rather
/// than pulled from chrono/time: those reject second 60, and only this arithmetic is needed.
/// The count runs in 400-year eras from 0000-03-01 so February's length is the last thing.
pub const fn days_from_civil(y: i32, m: u8, d: u8) -> i64 {
    let y = if m <= 2 { y as i64 - 1 } else { y as i64 };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m as i64 + 9) % 12; // March = 0
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The date of a day count since 1970-01-01 (inverse of [`days_from_civil`]).
pub const fn civil_from_days(z: i64) -> (i32, u8, u8) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    (y as i32, m, d)
}

impl fmt::Display for UtcDateTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:09}Z",
            self.year, self.month, self.day, self.hour, self.minute, self.second, self.nanosecond
        )
    }
}

impl FromStr for UtcDateTime {
    type Err = CivilError;

    /// `YYYY-MM-DDTHH:MM:SS[.f{1,9}]Z`, second 60 allowed.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let b = s.as_bytes();
        let num = |from: usize, len: usize| -> Result<i64, CivilError> {
            let digits = b
                .get(from..from + len)
                .ok_or(CivilError::Syntax { offset: from })?;
            digits.iter().enumerate().try_fold(0i64, |acc, (i, &c)| {
                if c.is_ascii_digit() {
                    Ok(acc * 10 + i64::from(c - b'0'))
                } else {
                    Err(CivilError::Syntax { offset: from + i })
                }
            })
        };
        let sep = |at: usize, want: u8| {
            if b.get(at) == Some(&want) {
                Ok(())
            } else {
                Err(CivilError::Syntax { offset: at })
            }
        };
        let year = num(0, 4)?;
        sep(4, b'-')?;
        let month = num(5, 2)?;
        sep(7, b'-')?;
        let day = num(8, 2)?;
        sep(10, b'T')?;
        let hour = num(11, 2)?;
        sep(13, b':')?;
        let minute = num(14, 2)?;
        sep(16, b':')?;
        let second = num(17, 2)?;
        let mut at = 19;
        let mut nanos = 0i64;
        if b.get(at) == Some(&b'.') {
            at += 1;
            let start = at;
            while at < b.len() && b[at].is_ascii_digit() {
                at += 1;
            }
            let n = at - start;
            if n == 0 || n > 9 {
                return Err(CivilError::Syntax { offset: start });
            }
            nanos = num(start, n)? * 10i64.pow((9 - n) as u32);
        }
        sep(at, b'Z')?;
        if at + 1 != b.len() {
            return Err(CivilError::Syntax { offset: at + 1 });
        }
        // Every value has at most four digits, so the narrowing casts cannot truncate.
        Self::new(
            year as i32,
            month as u8,
            day as u8,
            hour as u8,
            minute as u8,
            second as u8,
            nanos as u32,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn day_counts_round_trip_over_centuries() {
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        assert_eq!(days_from_civil(1980, 1, 6), 3_657);
        for z in (-800_000..800_000).step_by(97) {
            let (y, m, d) = civil_from_days(z);
            assert_eq!(days_from_civil(y, m, d), z, "{y}-{m}-{d}");
            assert!((1..=days_in_month(y, m)).contains(&d));
        }
    }

    #[test]
    fn parse_and_print_with_second_60() {
        let t: UtcDateTime = "2016-12-31T23:59:60.25Z".parse().unwrap();
        assert_eq!((t.second, t.nanosecond), (60, 250_000_000));
        assert_eq!(t.to_string(), "2016-12-31T23:59:60.250000000Z");
        assert_eq!(t.to_string().parse::<UtcDateTime>(), Ok(t));
        assert_eq!(t.posix_seconds(), 1_483_228_799);
    }

    #[test]
    fn bad_text_names_the_place() {
        assert_eq!(
            "2016-13-01T00:00:00Z".parse::<UtcDateTime>(),
            Err(CivilError::Range {
                field: "month",
                value: 13
            })
        );
        assert_eq!(
            "2016-02-30T00:00:00Z".parse::<UtcDateTime>(),
            Err(CivilError::Range {
                field: "day",
                value: 30
            })
        );
        assert_eq!(
            "2016-12-31 23:59:60Z".parse::<UtcDateTime>(),
            Err(CivilError::Syntax { offset: 10 })
        );
        assert_eq!(
            "2016-12-31T23:59:6".parse::<UtcDateTime>(),
            Err(CivilError::Syntax { offset: 17 })
        );
        assert_eq!(
            "2016-12-31T23:59:59.Z".parse::<UtcDateTime>(),
            Err(CivilError::Syntax { offset: 20 })
        );
        assert_eq!(
            "2016-12-31T23:59:59Zx".parse::<UtcDateTime>(),
            Err(CivilError::Syntax { offset: 20 })
        );
    }
}
