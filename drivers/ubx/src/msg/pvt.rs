//! NAV-PVT (0x01 0x07, 92 bytes): the navigation solution. Values are kept as the wire's
//! integers with their unit in the name; flags3 is read from the raw bytes because the
//! `ublox` crate reads it as one byte (its issue #236).

use super::codes::{CarrierSolution, FixType, unknown};
use super::le::{Writer, bytes_at, u16_at};
use crate::time::{GpsTime, UtcFields, epoch_from_utc};

pub const NAV_PVT_LEN: usize = 92;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NavPvt {
    pub itow_ms: u32,
    /// UTC calendar fields (sec may be 60) and the signed fraction `nano`.
    pub utc: UtcFields,
    /// bit0 validDate, bit1 validTime, bit2 fullyResolved, bit3 validMag.
    pub valid: u8,
    pub t_acc_ns: u32,
    pub fix_type: FixType,
    /// bit0 gnssFixOK, bit1 diffSoln, bits2-4 psmState, bit5 headVehValid, bits6-7 carrSoln.
    pub flags: u8,
    pub flags2: u8,
    pub num_sv: u8,
    pub lon_e7deg: i32,
    pub lat_e7deg: i32,
    /// Height above the WGS-84 ellipsoid: the height fusion uses.
    pub height_ellipsoid_mm: i32,
    /// Height above mean sea level (geoid model of the receiver): for display only.
    pub height_msl_mm: i32,
    pub h_acc_mm: u32,
    pub v_acc_mm: u32,
    /// Velocity north, east, down (NED, not ENU).
    pub vel_ned_mm_s: [i32; 3],
    pub ground_speed_mm_s: i32,
    pub head_motion_e5deg: i32,
    pub s_acc_mm_s: u32,
    pub head_acc_e5deg: u32,
    pub p_dop_e2: u16,
    /// bit0 invalidLlh, bits1-4 lastCorrectionAge (X2 on protocol 27.31+, X1 before).
    pub flags3: u16,
    pub reserved: [u8; 4],
    pub head_vehicle_e5deg: i32,
    pub mag_dec_e2deg: i16,
    pub mag_acc_e2deg: u16,
}

impl NavPvt {
    pub(crate) fn from_ref(p: &ublox::nav_pvt::proto27::NavPvtRef<'_>) -> Self {
        let raw = p.as_bytes();
        NavPvt {
            itow_ms: p.itow(),
            utc: UtcFields {
                year: p.year(),
                month: p.month(),
                day: p.day(),
                hour: p.hour(),
                min: p.min(),
                sec: p.sec(),
                nano: p.nanosec(),
            },
            valid: p.valid_raw(),
            t_acc_ns: p.time_accuracy(),
            fix_type: FixType::from_raw(p.fix_type_raw()),
            flags: p.flags_raw(),
            flags2: p.flags2_raw(),
            num_sv: p.num_satellites(),
            lon_e7deg: p.longitude_raw(),
            lat_e7deg: p.latitude_raw(),
            height_ellipsoid_mm: p.height_above_ellipsoid_raw(),
            height_msl_mm: p.height_msl_raw(),
            h_acc_mm: p.horizontal_accuracy_raw(),
            v_acc_mm: p.vertical_accuracy_raw(),
            vel_ned_mm_s: [p.vel_north_raw(), p.vel_east_raw(), p.vel_down_raw()],
            ground_speed_mm_s: p.ground_speed_2d_raw(),
            head_motion_e5deg: p.heading_motion_raw(),
            s_acc_mm_s: p.speed_accuracy_raw(),
            head_acc_e5deg: p.heading_accuracy_raw(),
            p_dop_e2: p.pdop_raw(),
            flags3: u16_at(raw, 78),
            reserved: bytes_at(raw, 80),
            head_vehicle_e5deg: p.heading_vehicle_raw(),
            mag_dec_e2deg: p.magnetic_declination_raw(),
            mag_acc_e2deg: p.magnetic_declination_accuracy_raw(),
        }
    }

    pub fn gnss_fix_ok(&self) -> bool {
        self.flags & 0x01 != 0
    }
    pub fn diff_soln(&self) -> bool {
        self.flags & 0x02 != 0
    }
    pub fn carrier_solution(&self) -> CarrierSolution {
        CarrierSolution::from_raw(self.flags >> 6)
    }
    pub fn invalid_llh(&self) -> bool {
        self.flags3 & 0x01 != 0
    }
    pub fn valid_date(&self) -> bool {
        self.valid & 0x01 != 0
    }
    pub fn valid_time(&self) -> bool {
        self.valid & 0x02 != 0
    }
    pub fn fully_resolved(&self) -> bool {
        self.valid & 0x04 != 0
    }
    /// The rule of the interface description: a position to use has gnssFixOK, a 3D or
    /// GNSS+DR fix and valid lat/lon/height.
    pub fn position_usable(&self) -> bool {
        self.gnss_fix_ok()
            && matches!(self.fix_type, FixType::Fix3D | FixType::GnssDeadReckoning)
            && !self.invalid_llh()
    }
    pub fn lat_deg(&self) -> f64 {
        f64::from(self.lat_e7deg) * 1e-7
    }
    pub fn lon_deg(&self) -> f64 {
        f64::from(self.lon_e7deg) * 1e-7
    }
    pub fn height_ellipsoid_m(&self) -> f64 {
        f64::from(self.height_ellipsoid_mm) * 1e-3
    }

    /// Epoch time from iTOW + nano, the week from the UTC date; None until the receiver
    /// reports a valid date and time.
    pub fn epoch(&self) -> Option<GpsTime> {
        if !(self.valid_date() && self.valid_time()) {
            return None;
        }
        epoch_from_utc(self.itow_ms, &self.utc)
    }

    pub(crate) fn unknown_codes(&self) -> u32 {
        unknown(&[
            matches!(self.fix_type, FixType::Unknown(_)),
            matches!(self.carrier_solution(), CarrierSolution::Unknown(_)),
        ])
    }

    /// The 92-byte payload.
    pub fn emit(&self) -> [u8; NAV_PVT_LEN] {
        let u = &self.utc;
        let mut w = Writer::<NAV_PVT_LEN>::new();
        w.put(0, &self.itow_ms.to_le_bytes())
            .put(4, &u.year.to_le_bytes())
            .put(6, &[u.month, u.day, u.hour, u.min, u.sec, self.valid])
            .put(12, &self.t_acc_ns.to_le_bytes())
            .put(16, &u.nano.to_le_bytes())
            .put(
                20,
                &[self.fix_type.raw(), self.flags, self.flags2, self.num_sv],
            )
            .put(24, &self.lon_e7deg.to_le_bytes())
            .put(28, &self.lat_e7deg.to_le_bytes())
            .put(32, &self.height_ellipsoid_mm.to_le_bytes())
            .put(36, &self.height_msl_mm.to_le_bytes())
            .put(40, &self.h_acc_mm.to_le_bytes())
            .put(44, &self.v_acc_mm.to_le_bytes())
            .put(48, &self.vel_ned_mm_s[0].to_le_bytes())
            .put(52, &self.vel_ned_mm_s[1].to_le_bytes())
            .put(56, &self.vel_ned_mm_s[2].to_le_bytes())
            .put(60, &self.ground_speed_mm_s.to_le_bytes())
            .put(64, &self.head_motion_e5deg.to_le_bytes())
            .put(68, &self.s_acc_mm_s.to_le_bytes())
            .put(72, &self.head_acc_e5deg.to_le_bytes())
            .put(76, &self.p_dop_e2.to_le_bytes())
            .put(78, &self.flags3.to_le_bytes())
            .put(80, &self.reserved)
            .put(84, &self.head_vehicle_e5deg.to_le_bytes())
            .put(88, &self.mag_dec_e2deg.to_le_bytes())
            .put(90, &self.mag_acc_e2deg.to_le_bytes());
        w.0
    }
}
