//! The probe's ZED-F9P: one RTK-fixed epoch every 100 ms of GPS time (NAV-PVT,
//! NAV-HPPOSLLH, NAV-EOE) locating the antenna phase centre, which the vehicle's yaw
//! carries round the LiDAR, with RTK-fixed noise, written as a raw UBX log.

use std::path::Path;

use nalgebra::Vector3;
use rand::{SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, Normal};
use twinfuse_ubx::msg::id;
use twinfuse_ubx::{FixType, NavEoe, NavHpPosLlh, NavPvt, UtcFields, write_ubx_frame};

use super::clock::{civil_of_tai, itow_ms_of_tai};
use super::site::{GEOID_UNDULATION_M, Site};
use super::timeline::SerialTimeline;
use super::vehicle::Probe;
use crate::SimError;
use crate::sensor::mix_seed;

pub const EPOCH_PERIOD_NS: i64 = 100_000_000;
/// An epoch's solution leaves the receiver this long after the epoch (the F9P's navigation
/// latency at 10 Hz is a few tens of ms).
const OUTPUT_LATENCY_NS: i64 = 30_000_000;
/// One-sigma RTK-fixed noise, metres (F9P datasheet class: 1 cm + 1 ppm horizontal).
pub const H_SIGMA_M: f64 = 0.01;
pub const V_SIGMA_M: f64 = 0.02;
/// gnssFixOK | diffSoln | carrSoln = fixed (2 << 6).
const FLAGS_RTK_FIXED: u8 = 0x01 | 0x02 | 0x80;
/// validDate | validTime | fullyResolved.
const VALID_ALL: u8 = 0x07;
/// confirmedAvai | confirmedDate | confirmedTime.
const FLAGS2_CONFIRMED: u8 = 0xE0;

fn emit_err(reason: &str) -> SimError {
    SimError::Emit {
        sensor: "gnss".into(),
        reason: reason.into(),
    }
}

fn frame(class_id: (u8, u8), payload: &[u8], out: &mut Vec<u8>) -> Result<(), SimError> {
    write_ubx_frame(class_id.0, class_id.1, payload, out)
        .map(|_| ())
        .ok_or_else(|| emit_err("payload too long for a UBX frame"))
}

/// Degrees to the 1e-7 deg field and its 1e-9 deg high-precision remainder (-99..=99).
fn split_e9(deg: f64) -> (i32, i8) {
    let e9 = (deg * 1e9).round() as i64;
    let e7 = (e9 as f64 / 100.0).round() as i64;
    (e7 as i32, (e9 - e7 * 100) as i8)
}

/// Metres to the mm field and its 0.1 mm remainder (-9..=9).
fn split_e4(m: f64) -> (i32, i8) {
    let e4 = (m * 1e4).round() as i64;
    let mm = (e4 as f64 / 10.0).round() as i64;
    (mm as i32, (e4 - mm * 10) as i8)
}

/// Writes `seconds` of epochs; returns when each epoch's messages are due on the wire.
pub fn write_gnss(
    probe: &Probe,
    site: &Site,
    start_tai_ns: i64,
    seconds: f64,
    seed: u64,
    path: &Path,
) -> Result<SerialTimeline, SimError> {
    let mut rng = StdRng::seed_from_u64(mix_seed(seed, 0x474e_5353, 0));
    let normal = |s: f64| {
        Normal::new(0.0, s).map_err(|e| SimError::Config {
            key: "gnss noise".into(),
            reason: e.to_string(),
        })
    };
    let (nh, nv) = (normal(H_SIGMA_M)?, normal(V_SIGMA_M)?);
    let mut out = Vec::new();
    let mut timeline = SerialTimeline::default();
    let n = (seconds.max(0.0) * 1e9 / EPOCH_PERIOD_NS as f64).ceil() as i64;
    for k in 0..n {
        let t_ns = k * EPOCH_PERIOD_NS;
        let tai = start_tai_ns + t_ns;
        let t_s = t_ns as f64 * 1e-9;
        let truth = probe.antenna_world(t_s);
        let noisy = truth
            + Vector3::new(
                nh.sample(&mut rng),
                nh.sample(&mut rng),
                nv.sample(&mut rng),
            );
        let g = site.to_geodetic(&noisy)?;
        let v = probe.velocity(t_s, &probe.antenna_in_vehicle);
        let heading = |e: f64, n: f64| (e.atan2(n).to_degrees().rem_euclid(360.0) * 1e5) as i32;
        let yaw_q = probe.vehicle_pose(t_s).rotation;
        let [veh_heading, _, _] = site.heading_pitch_roll(&g, &yaw_q)?;
        let c = civil_of_tai(tai).ok_or_else(|| emit_err("instant has no UTC date"))?;
        let itow_ms = itow_ms_of_tai(tai);
        let (lon_e7, lon_hp) = split_e9(g.lon_deg);
        let (lat_e7, lat_hp) = split_e9(g.lat_deg);
        let (h_mm, h_hp) = split_e4(g.h_m);
        let (msl_mm, msl_hp) = split_e4(g.h_m - GEOID_UNDULATION_M);
        let mm = |m: f64| (m * 1000.0).round() as i32;
        let pvt = NavPvt {
            itow_ms,
            utc: UtcFields {
                year: c.year,
                month: c.month,
                day: c.day,
                hour: c.hour,
                min: c.minute,
                sec: c.second,
                nano: c.nano as i32,
            },
            valid: VALID_ALL,
            t_acc_ns: 20,
            fix_type: FixType::Fix3D,
            flags: FLAGS_RTK_FIXED,
            flags2: FLAGS2_CONFIRMED,
            num_sv: 26,
            lon_e7deg: lon_e7,
            lat_e7deg: lat_e7,
            height_ellipsoid_mm: h_mm,
            height_msl_mm: msl_mm,
            h_acc_mm: 14,
            v_acc_mm: 20,
            vel_ned_mm_s: [mm(v.y), mm(v.x), mm(-v.z)],
            ground_speed_mm_s: mm(v.x.hypot(v.y)),
            head_motion_e5deg: heading(v.x, v.y),
            s_acc_mm_s: 20,
            head_acc_e5deg: 50_000,
            p_dop_e2: 110,
            flags3: 0,
            reserved: [0; 4],
            head_vehicle_e5deg: (veh_heading * 1e5) as i32,
            mag_dec_e2deg: 0,
            mag_acc_e2deg: 0,
        };
        let hp = NavHpPosLlh {
            version: 0,
            reserved: [0; 2],
            flags: 0,
            itow_ms,
            lon_e7deg: lon_e7,
            lat_e7deg: lat_e7,
            height_ellipsoid_mm: h_mm,
            height_msl_mm: msl_mm,
            lon_hp_e9deg: lon_hp,
            lat_hp_e9deg: lat_hp,
            height_ellipsoid_hp_e4m: h_hp,
            height_msl_hp_e4m: msl_hp,
            h_acc_e4m: 140,
            v_acc_e4m: 200,
        };
        frame(id::NAV_PVT, &pvt.emit(), &mut out)?;
        frame(id::NAV_HPPOSLLH, &hp.emit(), &mut out)?;
        frame(id::NAV_EOE, &NavEoe { itow_ms }.emit(), &mut out)?;
        timeline.push(tai + OUTPUT_LATENCY_NS, out.len());
    }
    std::fs::write(path, &out).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(timeline)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn high_precision_parts_add_up_and_stay_in_range() {
        for deg in [35.681_236_123_4, 139.767_125_987_6, -0.000_000_049, 35.0] {
            let (e7, hp) = split_e9(deg);
            assert!((-99..=99).contains(&hp));
            let back = f64::from(e7) * 1e-7 + f64::from(hp) * 1e-9;
            assert!((back - deg).abs() < 0.6e-9, "{deg} -> {back}");
        }
        for m in [78.35, -3.21987, 0.00004] {
            let (mm, hp) = split_e4(m);
            assert!((-9..=9).contains(&hp));
            let back = f64::from(mm) * 1e-3 + f64::from(hp) * 1e-4;
            assert!((back - m).abs() < 0.6e-4, "{m} -> {back}");
        }
    }
}
