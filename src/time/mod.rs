//! The common timebase: every sample in the daemon carries a [`Stamp`] on TAI
//! nanoseconds with an uncertainty, the clock source it was derived from and the clock
//! faults that touched it. UTC and GPS time exist only at the edges (display, export, GNSS).
//!
//! Layers: the timebase ([`leap`], [`civil`], [`gps`]); the host clock's discipline state
//! ([`host`], whose `probe` is the only I/O here); per-sensor models fed with plain numbers
//! ([`SensorClock`] over the [`EnvelopeEstimator`] and [`StepDetector`], [`PpsClock`]).

use std::fmt;

/// Nanoseconds on the TAI timescale (since 1970-01-01T00:00:00 TAI, the PTP epoch).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Timestamp(pub i64);

impl Timestamp {
    /// TAI - UTC since 2017-01-01, the newest entry of the built-in leap-second table.
    pub const TAI_MINUS_UTC_NS: i64 = 37_000_000_000;

    pub const fn from_ns(ns: i64) -> Self {
        Self(ns)
    }
    pub const fn ns(self) -> i64 {
        self.0
    }
    /// A host `CLOCK_REALTIME` reading (POSIX UTC nanoseconds) on TAI, through the daemon's
    /// leap-second table (history since 1972 plus what a receiver announced), so a capture
    /// from before 2017 lands on the right second.
    pub fn from_unix_utc_ns(ns: i64) -> Self {
        leap::with_active(|t| t.tai_from_unix_ns(ns))
    }
    /// POSIX UTC nanoseconds (23:59:60 reads as a repeated 23:59:59, as the kernel does).
    pub fn to_unix_utc_ns(self) -> i64 {
        leap::with_active(|t| t.unix_ns_from_tai(self))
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

impl ClockSource {
    /// The name used in file headers and JSON (the serde name).
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Ptp => "ptp",
            Self::Gnss => "gnss",
            Self::Pps => "pps",
            Self::Host => "host",
            Self::FreeRunning => "free_running",
        }
    }
}

/// A time with its one-sigma uncertainty, its source and the clock faults that touched it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stamp {
    pub t: Timestamp,
    pub sigma_ns: i64,
    pub source: ClockSource,
    pub flags: ClockFlags,
}

impl Stamp {
    /// A stamp no fault touched.
    pub const fn new(t: Timestamp, sigma_ns: i64, source: ClockSource) -> Self {
        Self {
            t,
            sigma_ns,
            source,
            flags: ClockFlags::empty(),
        }
    }

    pub const fn with_flags(mut self, flags: ClockFlags) -> Self {
        self.flags = flags;
        self
    }
}

pub mod civil;
mod envelope;
mod faults;
mod flags;
pub mod gps;
pub mod host;
pub mod leap;
mod pairs;
mod pps;
mod sensor_clock;

pub use civil::UtcDateTime;
pub use envelope::{ClockFit, EnvelopeEstimator};
pub use faults::{FaultEvent, StepDetector};
pub use flags::ClockFlags;
pub use host::{HostClock, HostSync};
pub use leap::{
    LeapError, LeapTable, LeapUpdate, ReceiverLeapInfo, apply_receiver_active, with_active,
};
pub use pairs::{PairCheck, check_pairs};
pub use pps::{PpsClock, PpsError, PulseLabel, PulseLabels};
pub use sensor_clock::{ClockFaultCounts, SensorClock, SensorTimebase};
