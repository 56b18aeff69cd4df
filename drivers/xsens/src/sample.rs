//! The typed content of one MTData2 message: `Sample` has one optional field per output,
//! is filled in place by `decode_mtdata2` and reused message after message (no allocation).
//! Units are the device's: m/s^2, rad/s, deg, m, m/s, degC, Pa; GNSS structs stay raw.

use crate::xdi::{CoordinateFrame, DataId, Precision};

/// Most satellites one GnssSatInfo can list (its count is a u8).
pub const MAX_SATELLITES: usize = u8::MAX as usize;
/// Packets whose order `Sample::order` remembers (more is a malformed message).
pub const MAX_ORDERED: usize = 64;

/// N real values with the XDI they came in (precision and frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reals<const N: usize> {
    pub values: [f64; N],
    pub id: DataId,
}

impl<const N: usize> Reals<N> {
    pub fn precision(&self) -> Precision {
        self.id.precision()
    }

    pub fn frame(&self) -> CoordinateFrame {
        self.id.frame()
    }
}

/// UtcTime (0x1010): the UTC of the sample instant, 0.1 ms resolution on the MTi-G-710.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UtcTime {
    /// Nanoseconds into the second.
    pub ns: u32,
    pub year: u16,
    pub month: u8,
    pub day: u8,
    pub hour: u8,
    pub minute: u8,
    pub second: u8,
    /// 0x01 valid time of week, 0x02 valid week number, 0x04 valid UTC (others undocumented).
    pub flags: u8,
}

impl UtcTime {
    pub const VALID_TOW: u8 = 0x01;
    pub const VALID_WEEK: u8 = 0x02;
    pub const VALID_UTC: u8 = 0x04;

    /// Only then is the time usable for synchronisation (can take 12.5 min after a fix).
    pub fn is_valid_utc(&self) -> bool {
        self.flags & Self::VALID_UTC != 0
    }

    /// Nanoseconds since 1970-01-01 UTC (not counting leap seconds), or `None` for a field out
    /// of range. The conversion to TAI belongs to the time layer, which knows the leap seconds.
    pub fn unix_nanos(&self) -> Option<i64> {
        if !(1..=12).contains(&self.month)
            || !(1..=31).contains(&self.day)
            || self.hour > 23
            || self.minute > 59
            || self.second > 60
            || self.ns >= 1_000_000_000
        {
            return None;
        }
        let days = days_from_civil(
            i64::from(self.year),
            i64::from(self.month),
            i64::from(self.day),
        );
        let secs = days * 86_400
            + i64::from(self.hour) * 3600
            + i64::from(self.minute) * 60
            + i64::from(self.second);
        Some(secs * 1_000_000_000 + i64::from(self.ns))
    }
}

/// Days from 1970-01-01 to a proleptic Gregorian date (H. Hinnant's civil-date algorithm;
/// written out here because the crate keeps no date dependency for one conversion).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Filter mode bits 23..25 of the StatusWord.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterMode {
    WithoutGnss,
    /// GNSS lost for less than 60 s.
    Coasting,
    WithGnss,
    Unknown(u8),
}

/// RTK status bits 27..28 of the StatusWord (RTK-capable devices only).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtkStatus {
    None,
    Float,
    Fixed,
    Unknown(u8),
}

/// StatusWord (0xE020), or a StatusByte (0xE010) widened: its bits are bits 0..7 of it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StatusWord(pub u32);

impl StatusWord {
    fn bit(self, n: u32) -> bool {
        self.0 >> n & 1 != 0
    }
    pub fn self_test(self) -> bool {
        self.bit(0)
    }
    pub fn filter_valid(self) -> bool {
        self.bit(1)
    }
    pub fn gnss_fix(self) -> bool {
        self.bit(2)
    }
    /// No-rotation update status, bits 3..4.
    pub fn no_rotation(self) -> u8 {
        (self.0 >> 3 & 0x3) as u8
    }
    pub fn representative_motion(self) -> bool {
        self.bit(5)
    }
    /// Clock bias estimation from GNSS time pulses is active.
    pub fn clock_sync(self) -> bool {
        self.bit(6)
    }
    /// Clip flags acc X/Y/Z, gyr X/Y/Z, mag X/Y/Z in bits 0..8 (from bits 8..16).
    pub fn clip_flags(self) -> u16 {
        (self.0 >> 8 & 0x1FF) as u16
    }
    pub fn clipping(self) -> bool {
        self.bit(19)
    }
    pub fn sync_in(self) -> bool {
        self.bit(21)
    }
    pub fn sync_out(self) -> bool {
        self.bit(22)
    }
    pub fn filter_mode(self) -> FilterMode {
        match (self.0 >> 23 & 0x7) as u8 {
            0 => FilterMode::WithoutGnss,
            1 => FilterMode::Coasting,
            3 => FilterMode::WithGnss,
            other => FilterMode::Unknown(other),
        }
    }
    pub fn have_gnss_time_pulse(self) -> bool {
        self.bit(26)
    }
    pub fn rtk_status(self) -> RtkStatus {
        match (self.0 >> 27 & 0x3) as u8 {
            0 => RtkStatus::None,
            1 => RtkStatus::Float,
            2 => RtkStatus::Fixed,
            other => RtkStatus::Unknown(other),
        }
    }
}

/// GNSS fix type of GnssPvtData (u-blox numbering).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FixType {
    NoFix,
    DeadReckoning,
    Fix2D,
    Fix3D,
    GnssDeadReckoning,
    TimeOnly,
    Unknown(u8),
}

impl FixType {
    pub fn from_raw(raw: u8) -> Self {
        match raw {
            0 => FixType::NoFix,
            1 => FixType::DeadReckoning,
            2 => FixType::Fix2D,
            3 => FixType::Fix3D,
            4 => FixType::GnssDeadReckoning,
            5 => FixType::TimeOnly,
            other => FixType::Unknown(other),
        }
    }
}

/// GnssPvtData (0x7010, 94 bytes): the internal receiver's NAV-PVT plus DOPs, big-endian.
/// Raw integers: lat/lon 1e-7 deg, heights mm, velocities mm/s, headings 1e-5 deg, DOPs 0.01.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GnssPvtData {
    pub itow: u32,
    pub year: u16,
    pub month: u8,
    pub day: u8,
    pub hour: u8,
    pub min: u8,
    pub sec: u8,
    pub valid: u8,
    pub t_acc: u32,
    pub nano: i32,
    pub fix_type: u8,
    pub flags: u8,
    pub num_sv: u8,
    pub reserved1: u8,
    pub lon: i32,
    pub lat: i32,
    pub height: i32,
    pub h_msl: i32,
    pub h_acc: u32,
    pub v_acc: u32,
    pub vel_n: i32,
    pub vel_e: i32,
    pub vel_d: i32,
    pub g_speed: i32,
    pub head_mot: i32,
    pub s_acc: u32,
    pub head_acc: u32,
    pub head_veh: i32,
    pub gdop: u16,
    pub pdop: u16,
    pub tdop: u16,
    pub vdop: u16,
    pub hdop: u16,
    pub ndop: u16,
    pub edop: u16,
}

impl GnssPvtData {
    pub const SIZE: usize = 94;

    pub fn fix(&self) -> FixType {
        FixType::from_raw(self.fix_type)
    }

    /// gnssFixOK (flags bit 0) with a 3D or GNSS+DR fix: the position may be used.
    pub fn is_usable(&self) -> bool {
        self.flags & 1 != 0 && matches!(self.fix(), FixType::Fix3D | FixType::GnssDeadReckoning)
    }
}

/// One satellite of GnssSatInfo.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Satellite {
    pub gnss_id: u8,
    pub sv_id: u8,
    /// Carrier to noise, dBHz.
    pub cno: u8,
    pub flags: u8,
}

/// GnssSatInfo (0x7020): header plus one `Satellite` per tracked SV, stored inline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GnssSatInfo {
    pub itow: u32,
    pub num_svs: u8,
    pub reserved: [u8; 3],
    satellites: [Satellite; MAX_SATELLITES],
}

impl Default for GnssSatInfo {
    fn default() -> Self {
        GnssSatInfo {
            itow: 0,
            num_svs: 0,
            reserved: [0; 3],
            satellites: [Satellite::default(); MAX_SATELLITES],
        }
    }
}

impl GnssSatInfo {
    pub const HEADER: usize = 8;

    pub fn satellites(&self) -> &[Satellite] {
        &self.satellites[..usize::from(self.num_svs)]
    }

    /// Sets the satellite list (at most 255; the rest is ignored).
    pub fn set_satellites(&mut self, sats: &[Satellite]) {
        let n = sats.len().min(MAX_SATELLITES);
        self.satellites[..n].copy_from_slice(&sats[..n]);
        self.num_svs = n as u8;
    }

    pub(crate) fn satellites_mut(&mut self) -> &mut [Satellite; MAX_SATELLITES] {
        &mut self.satellites
    }
}

/// Everything one MTData2 message carried. Fields are `None` when the message lacks them.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub packet_counter: Option<u16>,
    /// 10 kHz ticks of the device clock (wraps daily on 100-series devices).
    pub sample_time_fine: Option<u32>,
    /// Whole seconds of the same clock.
    pub sample_time_coarse: Option<u32>,
    pub utc_time: Option<UtcTime>,
    /// q0 (scalar) .. q3, sensor to local frame.
    pub quaternion: Option<Reals<4>>,
    /// a..i in wire order.
    pub rotation_matrix: Option<Reals<9>>,
    /// roll, pitch, yaw in deg.
    pub euler_angles: Option<Reals<3>>,
    /// m/s per SDI interval.
    pub delta_v: Option<Reals<3>>,
    /// q0..q3 per SDI interval.
    pub delta_q: Option<Reals<4>>,
    /// m/s^2, sensor frame.
    pub acceleration: Option<Reals<3>>,
    /// m/s^2, gravity removed.
    pub free_acceleration: Option<Reals<3>>,
    /// rad/s, sensor frame.
    pub rate_of_turn: Option<Reals<3>>,
    /// Arbitrary units (normalised).
    pub magnetic_field: Option<Reals<3>>,
    /// degC.
    pub temperature: Option<Reals<1>>,
    /// Pa.
    pub baro_pressure: Option<u32>,
    /// lat, lon in deg (latitude first).
    pub lat_lon: Option<Reals<2>>,
    /// m above the WGS-84 ellipsoid.
    pub altitude_ellipsoid: Option<Reals<1>>,
    /// m, ECEF x, y, z.
    pub position_ecef: Option<Reals<3>>,
    /// m/s in the local frame of the XDI (ENU by default).
    pub velocity: Option<Reals<3>>,
    pub status_word: Option<StatusWord>,
    pub status_byte: Option<u8>,
    pub gnss_pvt: Option<GnssPvtData>,
    pub gnss_sat_info: Option<GnssSatInfo>,
    /// Packets with an XDI this crate does not decode (skipped by their size).
    pub unknown_packets: u16,
    /// Known packets that repeated an output already in this message (the last one wins).
    pub repeated_packets: u16,
    order: [DataId; MAX_ORDERED],
    ordered: usize,
}

impl Sample {
    /// Empties every field for the next message; nothing is freed or allocated.
    pub fn clear(&mut self) {
        self.packet_counter = None;
        self.sample_time_fine = None;
        self.sample_time_coarse = None;
        self.utc_time = None;
        self.quaternion = None;
        self.rotation_matrix = None;
        self.euler_angles = None;
        self.delta_v = None;
        self.delta_q = None;
        self.acceleration = None;
        self.free_acceleration = None;
        self.rate_of_turn = None;
        self.magnetic_field = None;
        self.temperature = None;
        self.baro_pressure = None;
        self.lat_lon = None;
        self.altitude_ellipsoid = None;
        self.position_ecef = None;
        self.velocity = None;
        self.status_word = None;
        self.status_byte = None;
        self.gnss_pvt = None;
        self.gnss_sat_info = None;
        self.unknown_packets = 0;
        self.repeated_packets = 0;
        self.ordered = 0;
    }

    /// The XDIs of the decoded packets in wire order (the first `MAX_ORDERED`), so a sample
    /// can be written back byte for byte.
    pub fn order(&self) -> &[DataId] {
        &self.order[..self.ordered]
    }

    pub(crate) fn note(&mut self, id: DataId) {
        if let Some(slot) = self.order.get_mut(self.ordered) {
            *slot = id;
            self.ordered += 1;
        }
    }

    /// Sets the wire order `emit_sample` follows (for samples built in code).
    pub fn set_order(&mut self, ids: &[DataId]) {
        let n = ids.len().min(MAX_ORDERED);
        self.order[..n].copy_from_slice(&ids[..n]);
        self.ordered = n;
    }
}

impl Default for Sample {
    fn default() -> Self {
        Sample {
            packet_counter: None,
            sample_time_fine: None,
            sample_time_coarse: None,
            utc_time: None,
            quaternion: None,
            rotation_matrix: None,
            euler_angles: None,
            delta_v: None,
            delta_q: None,
            acceleration: None,
            free_acceleration: None,
            rate_of_turn: None,
            magnetic_field: None,
            temperature: None,
            baro_pressure: None,
            lat_lon: None,
            altitude_ellipsoid: None,
            position_ecef: None,
            velocity: None,
            status_word: None,
            status_byte: None,
            gnss_pvt: None,
            gnss_sat_info: None,
            unknown_packets: 0,
            repeated_packets: 0,
            order: [DataId::default(); MAX_ORDERED],
            ordered: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_to_unix_nanos() {
        let t = UtcTime {
            ns: 121_900_000,
            year: 2019,
            month: 1,
            day: 20,
            hour: 13,
            minute: 47,
            second: 24,
            flags: 0x37,
        };
        // 2019-01-20T13:47:24Z is 1547992044 s after the epoch.
        assert_eq!(t.unix_nanos(), Some(1_547_992_044_121_900_000));
        assert!(t.is_valid_utc());
        assert_eq!(UtcTime { month: 13, ..t }.unix_nanos(), None);
        let epoch = UtcTime {
            year: 1970,
            month: 1,
            day: 1,
            ..UtcTime::default()
        };
        assert_eq!(epoch.unix_nanos(), Some(0));
    }

    #[test]
    fn status_word_bits() {
        let s = StatusWord(0x0180_0007);
        assert!(s.self_test() && s.filter_valid() && s.gnss_fix());
        assert_eq!(s.filter_mode(), FilterMode::WithGnss);
        assert_eq!(s.rtk_status(), RtkStatus::None);
        assert_eq!(StatusWord(2 << 27).rtk_status(), RtkStatus::Fixed);
        assert_eq!(StatusWord(2 << 23).filter_mode(), FilterMode::Unknown(2));
    }
}
