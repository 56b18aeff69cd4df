//! A simulated sensor's own clock: what its timestamps read at a given true time, with
//! a constant offset and a rate error (drift), quantised like the sensor's timer.

use serde::{Deserialize, Serialize};

/// Which timescale the sensor counts on (Ouster `timestamp_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ClockMode {
    /// Free-running counter since power-on: reads `offset_ns` at true time 0.
    #[serde(rename = "TIME_FROM_INTERNAL_OSC")]
    InternalOsc,
    /// Disciplined to a PTP grandmaster on TAI: reads TAI + `offset_ns` at true time 0.
    #[serde(rename = "TIME_FROM_PTP_1588")]
    Ptp1588,
}

/// `sensor_ns(t) = base + offset_ns + t * 1e9 * (1 + drift_ppm * 1e-6)`, rounded down to
/// `resolution_ns`, where `base` is 0 (internal oscillator) or the TAI ns of true time 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClockModel {
    pub mode: ClockMode,
    pub offset_ns: i64,
    pub drift_ppm: f64,
    /// Timer granularity; Ouster documents 10 ns.
    #[serde(default = "default_resolution")]
    pub resolution_ns: u64,
}

fn default_resolution() -> u64 {
    10
}

impl ClockModel {
    /// A free-running sensor that booted `uptime_s` before the simulation started.
    pub fn internal_osc(uptime_s: f64, drift_ppm: f64) -> Self {
        Self {
            mode: ClockMode::InternalOsc,
            offset_ns: (uptime_s * 1e9).round() as i64,
            drift_ppm,
            resolution_ns: default_resolution(),
        }
    }

    /// A PTP-locked sensor with a residual offset from TAI and residual drift.
    pub fn ptp(offset_ns: i64, drift_ppm: f64) -> Self {
        Self {
            mode: ClockMode::Ptp1588,
            offset_ns,
            drift_ppm,
            resolution_ns: default_resolution(),
        }
    }

    /// Rate of the sensor clock relative to true time (1 + drift).
    pub fn rate(&self) -> f64 {
        1.0 + self.drift_ppm * 1e-6
    }

    fn base_ns(&self, start_tai_ns: i64) -> i64 {
        match self.mode {
            ClockMode::InternalOsc => self.offset_ns,
            ClockMode::Ptp1588 => start_tai_ns.saturating_add(self.offset_ns),
        }
    }

    /// Unquantised sensor reading at true time `t_s`, in ns (f64 keeps sub-ns for tests).
    pub fn reading_exact_ns(&self, t_s: f64, start_tai_ns: i64) -> f64 {
        self.base_ns(start_tai_ns) as f64 + t_s * 1e9 * self.rate()
    }

    /// The timestamp the sensor writes for an event at true time `t_s`. Readings before the
    /// counter's zero saturate at 0 (the u64 field cannot go negative).
    pub fn reading_ns(&self, t_s: f64, start_tai_ns: i64) -> u64 {
        // Split into integer base and fractional elapsed part so that TAI epoch values
        // (~1.8e18 ns) keep their last digits: f64 alone has only ~16 significant digits.
        let elapsed = t_s * 1e9 * self.rate();
        let whole = elapsed.floor();
        let ns = self.base_ns(start_tai_ns) as i128 + whole as i128;
        let res = self.resolution_ns.max(1) as i128;
        let q = ns.div_euclid(res) * res;
        q.clamp(0, u64::MAX as i128) as u64
    }

    /// True time at which the sensor clock reads `reading_ns` (inverse, unquantised).
    pub fn true_time_s(&self, reading_ns: f64, start_tai_ns: i64) -> f64 {
        (reading_ns - self.base_ns(start_tai_ns) as f64) / (1e9 * self.rate())
    }
}

/// A spinning head regulated by the sensor's own oscillator: it turns at exactly `fps`
/// revolutions per second of sensor time, i.e. `fps * rate` per true second.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Motor {
    pub fps: f64,
    /// Encoder angle at true time 0, degrees in [0, 360).
    pub phase_deg: f64,
    pub rate: f64,
}

impl Motor {
    /// Revolutions since the start of revolution 0 (the one in progress at true time 0).
    pub fn revolutions_at(&self, t_s: f64) -> f64 {
        self.phase_deg.rem_euclid(360.0) / 360.0 + self.fps * self.rate * t_s
    }

    /// True time of fraction `frac` (0..1) into revolution `rev`.
    pub fn time_of(&self, rev: i64, frac: f64) -> f64 {
        (rev as f64 + frac - self.phase_deg.rem_euclid(360.0) / 360.0) / (self.fps * self.rate)
    }
}
