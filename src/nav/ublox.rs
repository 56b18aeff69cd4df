//! u-blox navigation epochs to [`GnssFix`] records. NAV-PVT opens an epoch (its iTOW +
//! nano + week give the time, on GPS time: TAI = GPS + 19 s); a NAV-HPPOSLLH of the same
//! iTOW refines position and accuracies to 0.1 mm / 1e-9 deg; NAV-EOE of that iTOW, the
//! next NAV-PVT, or the end of input releases the fix.

use std::sync::Arc;

use twinfuse_ubx::{CarrierSolution, GpsTime, Message, NavPvt, NavTimeLs};

use crate::time::{
    ClockSource, LeapUpdate, ReceiverLeapInfo, Stamp, Timestamp, apply_receiver_active,
};

use super::{GnssFix, LeverArmStatus, NavData, NavRecord, NavStats, RtkSolution};

/// 1980-01-06T00:00:00 UTC, the GPS epoch, in Unix seconds.
const GPS_EPOCH_UNIX_S: i64 = 315_964_800;

/// The daemon's TAI timestamp of a GPS time. GPS runs 19 s behind TAI by definition, so
/// no leap-second table is involved: Unix UTC + 37 s (the daemon's TAI) = GPS epoch + GPS
/// time + 19 s for every date since 2017.
pub fn tai_of_gps(t: GpsTime) -> Timestamp {
    Timestamp::from_ns(GPS_EPOCH_UNIX_S * 1_000_000_000 + t.tai_ns())
}

pub struct UbloxNav {
    device: Arc<str>,
    pending: Option<(u32, Stamp, GnssFix)>,
    stats: NavStats,
}

fn fix_of(p: &NavPvt) -> GnssFix {
    GnssFix {
        lat_deg: p.lat_deg(),
        lon_deg: p.lon_deg(),
        height_m: p.height_ellipsoid_m(),
        h_msl_m: Some(f64::from(p.height_msl_mm) * 1e-3),
        fix_type: p.fix_type.raw(),
        usable: p.position_usable(),
        rtk: match p.carrier_solution() {
            CarrierSolution::None => RtkSolution::None,
            CarrierSolution::Float => RtkSolution::Float,
            CarrierSolution::Fixed => RtkSolution::Fixed,
            CarrierSolution::Unknown(_) => RtkSolution::Unknown,
        },
        h_acc_m: f64::from(p.h_acc_mm) * 1e-3,
        v_acc_m: f64::from(p.v_acc_mm) * 1e-3,
        num_sv: p.num_sv,
        itow_ms: p.itow_ms,
        lever_arm: LeverArmStatus::NotConfigured,
        antenna: None,
    }
}

impl UbloxNav {
    pub fn new(device: &str) -> Self {
        Self {
            device: device.into(),
            pending: None,
            stats: NavStats::default(),
        }
    }

    pub fn stats(&self) -> NavStats {
        self.stats
    }

    /// One decoded message with its epoch time (from the driver).
    pub fn message(
        &mut self,
        msg: &Message,
        epoch: Option<GpsTime>,
        out: &mut impl FnMut(NavRecord),
    ) {
        match msg {
            Message::NavPvt(p) => {
                self.flush(out);
                self.stats.samples += 1;
                let Some(t) = epoch else {
                    self.stats.unstamped += 1;
                    return;
                };
                self.stats.stamped_gnss_time += 1;
                // tAcc is the receiver's own one-sigma estimate of its time error.
                let stamp = Stamp::new(tai_of_gps(t), i64::from(p.t_acc_ns), ClockSource::Gnss);
                self.pending = Some((p.itow_ms, stamp, fix_of(p)));
            }
            Message::NavHpPosLlh(h) => {
                if let Some((itow, _, fix)) = &mut self.pending
                    && *itow == h.itow_ms
                    && !h.invalid_llh()
                {
                    self.stats.high_precision += 1;
                    fix.lat_deg = h.lat_deg();
                    fix.lon_deg = h.lon_deg();
                    fix.height_m = h.height_ellipsoid_m();
                    fix.h_msl_m = Some(h.height_msl_e4m() as f64 * 1e-4);
                    fix.h_acc_m = f64::from(h.h_acc_e4m) * 1e-4;
                    fix.v_acc_m = f64::from(h.v_acc_e4m) * 1e-4;
                }
            }
            Message::NavEoe(e)
                if self
                    .pending
                    .as_ref()
                    .is_some_and(|(i, _, _)| *i == e.itow_ms) =>
            {
                self.flush(out);
            }
            Message::NavTimeLs(l) => self.leap_report(l, epoch),
            _ => {}
        }
    }

    /// NAV-TIMELS into the daemon's leap-second table: a step the receiver announces is in
    /// force for every stream's UTC conversions from its midnight on.
    fn leap_report(&mut self, l: &NavTimeLs, epoch: Option<GpsTime>) {
        let (Some(t), true) = (epoch, l.valid_curr_ls()) else {
            return;
        };
        self.stats.leap_reports += 1;
        let info = ReceiverLeapInfo {
            current_gps_minus_utc_s: i32::from(l.curr_ls),
            change_s: i32::from(l.ls_change),
            time_to_event_s: l
                .valid_time_to_ls_event()
                .then_some(i64::from(l.time_to_ls_event_s)),
        };
        match apply_receiver_active(tai_of_gps(t), info) {
            Ok(LeapUpdate::Unchanged) => {}
            Ok(LeapUpdate::Added {
                utc,
                tai_minus_utc_s,
            }) => {
                self.stats.leap_updates += 1;
                tracing::warn!(device = %self.device, %utc, tai_minus_utc_s, "leap-second table updated from NAV-TIMELS");
            }
            Err(e) => {
                self.stats.leap_refused += 1;
                tracing::warn!(device = %self.device, "NAV-TIMELS refused: {e}");
            }
        }
    }

    /// Releases the epoch in progress (next epoch, end of input, reconnect).
    pub fn flush(&mut self, out: &mut impl FnMut(NavRecord)) {
        if let Some((_, stamp, fix)) = self.pending.take() {
            self.stats.fixes += 1;
            out(NavRecord {
                device: self.device.clone(),
                stamp,
                data: NavData::GnssFix(fix),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gps_time_to_tai() {
        // GPS week 2050, TOW 0 = 2019-04-21T00:00:00 GPS = 2019-04-20T23:59:42 UTC.
        let t = GpsTime::from_week_tow_ns(2050, 0);
        let unix_utc_s = 1_555_804_782;
        assert_eq!(
            tai_of_gps(t),
            Timestamp::from_unix_utc_ns(unix_utc_s * 1_000_000_000)
        );
    }
}
