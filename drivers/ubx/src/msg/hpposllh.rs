//! NAV-HPPOSLLH (0x01 0x14, 36 bytes): position to 1e-9 deg and 0.1 mm. The standard and
//! high-precision parts are combined as integers here, from the raw fields: the `ublox`
//! crate's scaled HP heights are in mm while named metres.

use super::le::Writer;

pub const NAV_HPPOSLLH_LEN: usize = 36;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NavHpPosLlh {
    pub version: u8,
    pub reserved: [u8; 2],
    /// bit0 invalidLlh.
    pub flags: u8,
    pub itow_ms: u32,
    pub lon_e7deg: i32,
    pub lat_e7deg: i32,
    pub height_ellipsoid_mm: i32,
    pub height_msl_mm: i32,
    /// High-precision parts: 1e-9 deg (-99..99) and 0.1 mm (-9..9).
    pub lon_hp_e9deg: i8,
    pub lat_hp_e9deg: i8,
    pub height_ellipsoid_hp_e4m: i8,
    pub height_msl_hp_e4m: i8,
    pub h_acc_e4m: u32,
    pub v_acc_e4m: u32,
}

impl NavHpPosLlh {
    pub(crate) fn from_ref(p: &ublox::nav_hp_pos_llh::NavHpPosLlhRef<'_>) -> Self {
        NavHpPosLlh {
            version: p.version(),
            reserved: p.reserved1(),
            flags: p.flags_raw(),
            itow_ms: p.itow(),
            lon_e7deg: p.lon_degrees_raw(),
            lat_e7deg: p.lat_degrees_raw(),
            height_ellipsoid_mm: p.height_meters_raw(),
            height_msl_mm: p.height_msl_raw(),
            lon_hp_e9deg: p.lon_hp_degrees_raw(),
            lat_hp_e9deg: p.lat_hp_degrees_raw(),
            height_ellipsoid_hp_e4m: p.height_hp_meters_raw(),
            height_msl_hp_e4m: p.height_hp_msl_raw(),
            h_acc_e4m: p.horizontal_accuracy_raw(),
            v_acc_e4m: p.vertical_accuracy_raw(),
        }
    }

    pub fn invalid_llh(&self) -> bool {
        self.flags & 0x01 != 0
    }
    /// Latitude in 1e-9 deg: `lat * 100 + latHp`.
    pub fn lat_e9deg(&self) -> i64 {
        i64::from(self.lat_e7deg) * 100 + i64::from(self.lat_hp_e9deg)
    }
    pub fn lon_e9deg(&self) -> i64 {
        i64::from(self.lon_e7deg) * 100 + i64::from(self.lon_hp_e9deg)
    }
    /// Ellipsoidal height in 0.1 mm: `height * 10 + heightHp`. The height fusion uses.
    pub fn height_ellipsoid_e4m(&self) -> i64 {
        i64::from(self.height_ellipsoid_mm) * 10 + i64::from(self.height_ellipsoid_hp_e4m)
    }
    /// Height above mean sea level in 0.1 mm, for display.
    pub fn height_msl_e4m(&self) -> i64 {
        i64::from(self.height_msl_mm) * 10 + i64::from(self.height_msl_hp_e4m)
    }
    pub fn lat_deg(&self) -> f64 {
        self.lat_e9deg() as f64 * 1e-9
    }
    pub fn lon_deg(&self) -> f64 {
        self.lon_e9deg() as f64 * 1e-9
    }
    pub fn height_ellipsoid_m(&self) -> f64 {
        self.height_ellipsoid_e4m() as f64 * 1e-4
    }

    pub fn emit(&self) -> [u8; NAV_HPPOSLLH_LEN] {
        let mut w = Writer::<NAV_HPPOSLLH_LEN>::new();
        w.put(
            0,
            &[self.version, self.reserved[0], self.reserved[1], self.flags],
        )
        .put(4, &self.itow_ms.to_le_bytes())
        .put(8, &self.lon_e7deg.to_le_bytes())
        .put(12, &self.lat_e7deg.to_le_bytes())
        .put(16, &self.height_ellipsoid_mm.to_le_bytes())
        .put(20, &self.height_msl_mm.to_le_bytes())
        .put(
            24,
            &[
                self.lon_hp_e9deg as u8,
                self.lat_hp_e9deg as u8,
                self.height_ellipsoid_hp_e4m as u8,
                self.height_msl_hp_e4m as u8,
            ],
        )
        .put(28, &self.h_acc_e4m.to_le_bytes())
        .put(32, &self.v_acc_e4m.to_le_bytes());
        w.0
    }
}
