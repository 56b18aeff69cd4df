//! Time messages: NAV-TIMEUTC, NAV-TIMEGPS, NAV-TIMELS, NAV-EOE and TIM-TP (the time of the
//! next time pulse). Epoch times are built in `crate::time`, never through chrono.

use super::codes::{LeapSecondSource, Raim, TimeRefGnss, UtcStandard, unknown};
use super::le::{Writer, bytes_at};
use crate::time::{GpsTime, NS_PER_MS, UtcFields, epoch_from_utc};

pub const NAV_TIMEUTC_LEN: usize = 20;
pub const NAV_TIMEGPS_LEN: usize = 16;
pub const NAV_TIMELS_LEN: usize = 24;
pub const NAV_EOE_LEN: usize = 4;
pub const TIM_TP_LEN: usize = 16;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NavTimeUtc {
    pub itow_ms: u32,
    pub t_acc_ns: u32,
    pub utc: UtcFields,
    /// bit0 validTOW, bit1 validWKN, bit2 validUTC, bit3 authStatus, bits4-7 utcStandard.
    pub valid: u8,
}

impl NavTimeUtc {
    pub(crate) fn from_ref(p: &ublox::nav_time_utc::NavTimeUTCRef<'_>) -> Self {
        NavTimeUtc {
            itow_ms: p.itow(),
            t_acc_ns: p.time_accuracy_estimate_ns(),
            utc: UtcFields {
                year: p.year(),
                month: p.month(),
                day: p.day(),
                hour: p.hour(),
                min: p.min(),
                sec: p.sec(),
                nano: p.nanos(),
            },
            valid: p.valid_raw(),
        }
    }
    pub fn valid_tow(&self) -> bool {
        self.valid & 0x01 != 0
    }
    pub fn valid_wkn(&self) -> bool {
        self.valid & 0x02 != 0
    }
    pub fn valid_utc(&self) -> bool {
        self.valid & 0x04 != 0
    }
    pub fn auth_status(&self) -> bool {
        self.valid & 0x08 != 0
    }
    pub fn utc_standard(&self) -> UtcStandard {
        UtcStandard::from_raw(self.valid >> 4)
    }
    /// Epoch time from iTOW + nano, the week from the UTC date (needs validTOW and validUTC).
    pub fn epoch(&self) -> Option<GpsTime> {
        if !(self.valid_tow() && self.valid_utc()) {
            return None;
        }
        epoch_from_utc(self.itow_ms, &self.utc)
    }
    pub(crate) fn unknown_codes(&self) -> u32 {
        unknown(&[matches!(self.utc_standard(), UtcStandard::Unknown(_))])
    }
    pub fn emit(&self) -> [u8; NAV_TIMEUTC_LEN] {
        let u = &self.utc;
        let mut w = Writer::<NAV_TIMEUTC_LEN>::new();
        w.put(0, &self.itow_ms.to_le_bytes())
            .put(4, &self.t_acc_ns.to_le_bytes())
            .put(8, &u.nano.to_le_bytes())
            .put(12, &u.year.to_le_bytes())
            .put(14, &[u.month, u.day, u.hour, u.min, u.sec, self.valid]);
        w.0
    }
}

/// NAV-TIMEGPS: GPS week and the precise time of week (iTOW + fTOW).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NavTimeGps {
    pub itow_ms: u32,
    pub ftow_ns: i32,
    pub week: i16,
    pub leap_s: i8,
    /// bit0 towValid, bit1 weekValid, bit2 leapSValid.
    pub valid: u8,
    pub t_acc_ns: u32,
}

impl NavTimeGps {
    pub(crate) fn from_ref(p: &ublox::nav_time_gps::NavTimeGpsRef<'_>) -> Self {
        let raw = p.as_bytes();
        NavTimeGps {
            itow_ms: u32::from_le_bytes(bytes_at(raw, 0)),
            ftow_ns: i32::from_le_bytes(bytes_at(raw, 4)),
            week: i16::from_le_bytes(bytes_at(raw, 8)),
            leap_s: i8::from_le_bytes(bytes_at(raw, 10)),
            valid: raw.get(11).copied().unwrap_or_default(),
            t_acc_ns: u32::from_le_bytes(bytes_at(raw, 12)),
        }
    }
    /// Week and time of week valid: the epoch time.
    pub fn epoch(&self) -> Option<GpsTime> {
        let week = u16::try_from(self.week).ok()?;
        (self.valid & 0x03 == 0x03).then(|| {
            GpsTime::from_week_tow_ns(
                week,
                i64::from(self.itow_ms) * NS_PER_MS + i64::from(self.ftow_ns),
            )
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NavTimeLs {
    pub itow_ms: u32,
    pub version: u8,
    pub reserved0: [u8; 3],
    pub src_of_curr_ls: LeapSecondSource,
    /// GPS - UTC in seconds.
    pub curr_ls: i8,
    pub src_of_ls_change: LeapSecondSource,
    pub ls_change: i8,
    /// Seconds to the next (or since the last, if negative) leap second event.
    pub time_to_ls_event_s: i32,
    pub date_of_ls_gps_wn: u16,
    pub date_of_ls_gps_dn: u16,
    pub reserved1: [u8; 3],
    /// bit0 validCurrLs, bit1 validTimeToLsEvent.
    pub valid: u8,
}

impl NavTimeLs {
    pub(crate) fn from_ref(p: &ublox::nav_time_ls::NavTimeLsRef<'_>) -> Self {
        NavTimeLs {
            itow_ms: p.itow(),
            version: p.version(),
            reserved0: p.reserved_1(),
            src_of_curr_ls: LeapSecondSource::from_raw(p.src_of_curr_ls()),
            curr_ls: p.current_ls(),
            src_of_ls_change: LeapSecondSource::from_raw(p.src_of_ls_change()),
            ls_change: p.ls_change(),
            time_to_ls_event_s: p.time_to_ls_event(),
            date_of_ls_gps_wn: p.date_of_ls_gps_wn(),
            date_of_ls_gps_dn: p.date_of_ls_gps_dn(),
            reserved1: p.reserved_2(),
            valid: p.valid_raw(),
        }
    }
    pub fn valid_curr_ls(&self) -> bool {
        self.valid & 0x01 != 0
    }
    pub fn valid_time_to_ls_event(&self) -> bool {
        self.valid & 0x02 != 0
    }
    pub(crate) fn unknown_codes(&self) -> u32 {
        unknown(&[
            matches!(self.src_of_curr_ls, LeapSecondSource::Unknown(_)),
            matches!(self.src_of_ls_change, LeapSecondSource::Unknown(_)),
        ])
    }
    pub fn emit(&self) -> [u8; NAV_TIMELS_LEN] {
        let mut w = Writer::<NAV_TIMELS_LEN>::new();
        w.put(0, &self.itow_ms.to_le_bytes())
            .put(4, &[self.version])
            .put(5, &self.reserved0)
            .put(
                8,
                &[
                    self.src_of_curr_ls.raw(),
                    self.curr_ls as u8,
                    self.src_of_ls_change.raw(),
                    self.ls_change as u8,
                ],
            )
            .put(12, &self.time_to_ls_event_s.to_le_bytes())
            .put(16, &self.date_of_ls_gps_wn.to_le_bytes())
            .put(18, &self.date_of_ls_gps_dn.to_le_bytes())
            .put(20, &self.reserved1)
            .put(23, &[self.valid]);
        w.0
    }
}

/// NAV-EOE: all NAV messages of epoch `itow_ms` have been sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NavEoe {
    pub itow_ms: u32,
}

impl NavEoe {
    pub fn emit(&self) -> [u8; NAV_EOE_LEN] {
        self.itow_ms.to_le_bytes()
    }
}

/// TIM-TP: the time of the NEXT time pulse, sent before it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TimTp {
    pub tow_ms: u32,
    /// Sub-millisecond part in ms * 2^-32.
    pub tow_sub_ms: u32,
    /// Quantisation error of the pulse, picoseconds.
    pub q_err_ps: i32,
    pub week: u16,
    /// bit0 timeBase (0 GNSS, 1 UTC), bit1 utc, bits2-3 raim, bit4 qErrInvalid,
    /// bit5 TpNotLocked.
    pub flags: u8,
    /// bits0-3 timeRefGnss, bits4-7 utcStandard.
    pub ref_info: u8,
}

impl TimTp {
    pub(crate) fn from_ref(p: &ublox::tim_tp::TimTpRef<'_>) -> Self {
        TimTp {
            tow_ms: p.tow_ms(),
            tow_sub_ms: p.tow_sub_ms(),
            q_err_ps: p.q_err(),
            week: p.week(),
            flags: p.flags_raw(),
            ref_info: p.ref_info_raw(),
        }
    }
    /// True when week and time of week are UTC based, false for the GNSS time base.
    pub fn time_base_utc(&self) -> bool {
        self.flags & 0x01 != 0
    }
    pub fn utc_available(&self) -> bool {
        self.flags & 0x02 != 0
    }
    pub fn raim(&self) -> Raim {
        Raim::from_raw((self.flags >> 2) & 0x03)
    }
    pub fn q_err_invalid(&self) -> bool {
        self.flags & 0x10 != 0
    }
    pub fn tp_not_locked(&self) -> bool {
        self.flags & 0x20 != 0
    }
    pub fn time_ref_gnss(&self) -> TimeRefGnss {
        TimeRefGnss::from_raw(self.ref_info & 0x0F)
    }
    pub fn utc_standard(&self) -> UtcStandard {
        UtcStandard::from_raw(self.ref_info >> 4)
    }
    /// Time of week of the pulse in ns on the message's own time base.
    pub fn tow_ns(&self) -> i64 {
        i64::from(self.tow_ms) * NS_PER_MS + ((u64::from(self.tow_sub_ms) * 1_000_000) >> 32) as i64
    }
    /// GPS time of the next pulse: directly for a GPS time base; for a UTC base, with the
    /// current GPS - UTC leap seconds (from NAV-TIMELS). Other GNSS time bases: None.
    pub fn pulse_time(&self, gps_minus_utc_s: Option<i8>) -> Option<GpsTime> {
        let t = GpsTime::from_week_tow_ns(self.week, self.tow_ns());
        if self.time_base_utc() {
            let leap = i64::from(gps_minus_utc_s?);
            Some(GpsTime(t.0 + leap * crate::time::NS_PER_S))
        } else if self.time_ref_gnss() == TimeRefGnss::Gps {
            Some(t)
        } else {
            None
        }
    }
    pub(crate) fn unknown_codes(&self) -> u32 {
        unknown(&[
            matches!(self.raim(), Raim::Unknown(_)),
            matches!(self.time_ref_gnss(), TimeRefGnss::Unknown(_)),
            matches!(self.utc_standard(), UtcStandard::Unknown(_)),
        ])
    }
    pub fn emit(&self) -> [u8; TIM_TP_LEN] {
        let mut w = Writer::<TIM_TP_LEN>::new();
        w.put(0, &self.tow_ms.to_le_bytes())
            .put(4, &self.tow_sub_ms.to_le_bytes())
            .put(8, &self.q_err_ps.to_le_bytes())
            .put(12, &self.week.to_le_bytes())
            .put(14, &[self.flags, self.ref_info]);
        w.0
    }
}
