//! The common timebase: every sample in the daemon carries a [`Stamp`] on TAI
//! nanoseconds with an uncertainty and the clock source it was derived from.
//! UTC exists only at the edges (display, export).

use std::fmt;

/// Nanoseconds on the TAI timescale (since 1970-01-01T00:00:00 TAI).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Timestamp(pub i64);

impl Timestamp {
    /// TAI - UTC since 2017-01-01; used until a receiver reports a newer value.
    pub const TAI_MINUS_UTC_NS: i64 = 37_000_000_000;

    pub const fn from_ns(ns: i64) -> Self {
        Self(ns)
    }
    pub const fn ns(self) -> i64 {
        self.0
    }
    /// A host `CLOCK_REALTIME` reading (UTC nanoseconds since the Unix epoch) on TAI.
    pub const fn from_unix_utc_ns(ns: i64) -> Self {
        Self(ns + Self::TAI_MINUS_UTC_NS)
    }
    pub const fn to_unix_utc_ns(self) -> i64 {
        self.0 - Self::TAI_MINUS_UTC_NS
    }
    pub const fn saturating_add_ns(self, d: i64) -> Self {
        Self(self.0.saturating_add(d))
    }
    /// Signed difference `self - other` in nanoseconds.
    pub const fn diff_ns(self, other: Self) -> i64 {
        self.0.wrapping_sub(other.0)
    }
}

impl fmt::Display for Timestamp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.0.div_euclid(1_000_000_000);
        let n = self.0.rem_euclid(1_000_000_000);
        write!(f, "{s}.{n:09} TAI")
    }
}

/// Where a time came from; decides how far it can be trusted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockSource {
    /// The sensor's clock is disciplined by IEEE 1588.
    Ptp,
    /// The sensor's clock is set from GNSS time (NMEA / UBX).
    Gnss,
    /// A pulse-per-second edge sets the sensor's seconds.
    Pps,
    /// The host's clock, disciplined by NTP or PTP (kernel receive time).
    Host,
    /// A free-running sensor counter mapped to the host clock by an estimator.
    FreeRunning,
}

/// A time with its one-sigma uncertainty and its source.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stamp {
    pub t: Timestamp,
    pub sigma_ns: i64,
    pub source: ClockSource,
}

impl Stamp {
    pub const fn new(t: Timestamp, sigma_ns: i64, source: ClockSource) -> Self {
        Self {
            t,
            sigma_ns,
            source,
        }
    }
}

mod envelope;
mod sensor_clock;

pub use envelope::{ClockFit, EnvelopeEstimator};
pub use sensor_clock::{SensorClock, SensorTimebase};
