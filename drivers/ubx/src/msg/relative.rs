//! NAV-COV (position and velocity covariance, NED) and NAV-RELPOSNED version 1 (the F9P's
//! 64-byte vector from the RTK base, with its own carrier-solution state).

use super::codes::{CarrierSolution, unknown};
use super::le::Writer;

pub const NAV_COV_LEN: usize = 64;
pub const NAV_RELPOSNED_LEN: usize = 64;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavCov {
    pub itow_ms: u32,
    pub version: u8,
    pub pos_cov_valid: bool,
    pub vel_cov_valid: bool,
    pub reserved: [u8; 9],
    /// NN, NE, ND, EE, ED, DD in m^2.
    pub pos_cov_ned_m2: [f32; 6],
    /// NN, NE, ND, EE, ED, DD in m^2/s^2.
    pub vel_cov_ned_m2_s2: [f32; 6],
}

impl NavCov {
    pub(crate) fn from_ref(p: &ublox::nav_cov::NavCovRef<'_>) -> Self {
        NavCov {
            itow_ms: p.itow(),
            version: p.version(),
            pos_cov_valid: p.pos_cov_valid() != 0,
            vel_cov_valid: p.vel_cov_valid() != 0,
            reserved: p.reserved0(),
            pos_cov_ned_m2: [
                p.pos_cov_nn(),
                p.pos_cov_ne(),
                p.pos_cov_nd(),
                p.pos_cov_ee(),
                p.pos_cov_ed(),
                p.pos_cov_dd(),
            ],
            vel_cov_ned_m2_s2: [
                p.vel_cov_nn(),
                p.vel_cov_ne(),
                p.vel_cov_nd(),
                p.vel_cov_ee(),
                p.vel_cov_ed(),
                p.vel_cov_dd(),
            ],
        }
    }
    pub fn emit(&self) -> [u8; NAV_COV_LEN] {
        let mut w = Writer::<NAV_COV_LEN>::new();
        w.put(0, &self.itow_ms.to_le_bytes()).put(
            4,
            &[
                self.version,
                u8::from(self.pos_cov_valid),
                u8::from(self.vel_cov_valid),
            ],
        );
        w.put(7, &self.reserved);
        for (i, v) in self
            .pos_cov_ned_m2
            .iter()
            .chain(&self.vel_cov_ned_m2_s2)
            .enumerate()
        {
            w.put(16 + 4 * i, &v.to_le_bytes());
        }
        w.0
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NavRelPosNed {
    pub version: u8,
    pub reserved0: u8,
    pub ref_station_id: u16,
    pub itow_ms: u32,
    /// North, east, down from the reference station, cm.
    pub rel_pos_ned_cm: [i32; 3],
    pub rel_pos_length_cm: i32,
    pub rel_pos_heading_e5deg: i32,
    pub reserved1: [u8; 4],
    /// High-precision parts of N, E, D and length, 0.1 mm (-99..99).
    pub rel_pos_hp_e4m: [i8; 4],
    /// Accuracy of N, E, D and length, 0.1 mm.
    pub acc_e4m: [u32; 4],
    pub acc_heading_e5deg: u32,
    pub reserved2: [u8; 4],
    /// bit0 gnssFixOK, bit1 diffSoln, bit2 relPosValid, bits3-4 carrSoln, bit5 isMoving,
    /// bit6 refPosMiss, bit7 refObsMiss, bit8 relPosHeadingValid, bit9 relPosNormalized.
    pub flags: u32,
}

impl NavRelPosNed {
    pub(crate) fn from_ref(p: &ublox::nav_rel_pos_ned::proto27::NavRelPosNedRef<'_>) -> Self {
        let raw = p.as_bytes();
        NavRelPosNed {
            version: p.version(),
            reserved0: raw.get(1).copied().unwrap_or_default(),
            ref_station_id: p.ref_station_id(),
            itow_ms: p.itow(),
            rel_pos_ned_cm: [
                p.rel_pos_n_cm_raw(),
                p.rel_pos_e_cm_raw(),
                p.rel_pos_d_cm_raw(),
            ],
            rel_pos_length_cm: p.rel_pos_length_cm_raw(),
            rel_pos_heading_e5deg: p.rel_pos_heading_degrees_raw(),
            reserved1: super::le::bytes_at(raw, 28),
            rel_pos_hp_e4m: [
                p.rel_pos_hp_n_mm_raw(),
                p.rel_pos_hp_e_mm_raw(),
                p.rel_pos_hp_d_mm_raw(),
                p.rel_pos_hp_length_mm_raw(),
            ],
            acc_e4m: [
                p.acc_n_mm_raw(),
                p.acc_e_mm_raw(),
                p.acc_d_mm_raw(),
                p.acc_length_mm_raw(),
            ],
            acc_heading_e5deg: p.acc_heading_degrees_raw(),
            reserved2: super::le::bytes_at(raw, 56),
            flags: p.flags_raw(),
        }
    }
    /// N, E, D in 0.1 mm: `relPos * 100 + relPosHP`.
    pub fn rel_pos_ned_e4m(&self) -> [i64; 3] {
        let [n, e, d] = self.rel_pos_ned_cm;
        let [hn, he, hd, _] = self.rel_pos_hp_e4m;
        [
            i64::from(n) * 100 + i64::from(hn),
            i64::from(e) * 100 + i64::from(he),
            i64::from(d) * 100 + i64::from(hd),
        ]
    }
    pub fn rel_pos_length_e4m(&self) -> i64 {
        i64::from(self.rel_pos_length_cm) * 100 + i64::from(self.rel_pos_hp_e4m[3])
    }
    fn bit(&self, n: u32) -> bool {
        self.flags & (1 << n) != 0
    }
    pub fn gnss_fix_ok(&self) -> bool {
        self.bit(0)
    }
    pub fn diff_soln(&self) -> bool {
        self.bit(1)
    }
    pub fn rel_pos_valid(&self) -> bool {
        self.bit(2)
    }
    pub fn carrier_solution(&self) -> CarrierSolution {
        CarrierSolution::from_raw(((self.flags >> 3) & 0x03) as u8)
    }
    pub fn is_moving(&self) -> bool {
        self.bit(5)
    }
    pub fn ref_pos_miss(&self) -> bool {
        self.bit(6)
    }
    pub fn ref_obs_miss(&self) -> bool {
        self.bit(7)
    }
    pub fn rel_pos_heading_valid(&self) -> bool {
        self.bit(8)
    }
    pub fn rel_pos_normalized(&self) -> bool {
        self.bit(9)
    }
    pub(crate) fn unknown_codes(&self) -> u32 {
        unknown(&[matches!(
            self.carrier_solution(),
            CarrierSolution::Unknown(_)
        )])
    }
    pub fn emit(&self) -> [u8; NAV_RELPOSNED_LEN] {
        let mut w = Writer::<NAV_RELPOSNED_LEN>::new();
        w.put(0, &[self.version, self.reserved0])
            .put(2, &self.ref_station_id.to_le_bytes())
            .put(4, &self.itow_ms.to_le_bytes())
            .put(8, &self.rel_pos_ned_cm[0].to_le_bytes())
            .put(12, &self.rel_pos_ned_cm[1].to_le_bytes())
            .put(16, &self.rel_pos_ned_cm[2].to_le_bytes())
            .put(20, &self.rel_pos_length_cm.to_le_bytes())
            .put(24, &self.rel_pos_heading_e5deg.to_le_bytes())
            .put(28, &self.reserved1)
            .put(32, &self.rel_pos_hp_e4m.map(|v| v as u8))
            .put(52, &self.acc_heading_e5deg.to_le_bytes())
            .put(56, &self.reserved2)
            .put(60, &self.flags.to_le_bytes());
        for (i, a) in self.acc_e4m.iter().enumerate() {
            w.put(36 + 4 * i, &a.to_le_bytes());
        }
        w.0
    }
}
