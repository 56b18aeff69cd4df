//! Xsens MTData2 samples to nav records. Time of validity: UtcTime when its valid-UTC flag
//! (0x04) is set (GNSS-disciplined, 0.1 ms resolution); otherwise SampleTimeFine, unwrapped
//! and mapped to the host clock by the free-running [`SensorClock`] (live only: raw logs
//! carry no receive times, so such samples stay unstamped and are counted).

use std::sync::Arc;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use twinfuse_xsens::{CoordinateFrame, Reals, Sample};

use crate::time::{ClockSource, SensorClock, SensorTimebase, Stamp, Timestamp};

use super::{
    Attitude, GnssFix, ImuSample, LeverArmStatus, NavData, NavRecord, NavStats, RtkSolution,
};

/// UtcTime counts 0.1 ms: a uniform quantisation of 100 us has a sigma of 100/sqrt(12) us.
const UTC_SIGMA_NS: i64 = 28_868;
const NS_PER_TICK: u64 = 100_000;
/// SampleTimeFine wraps after one day on MTi 10/100-series devices (MT0101P).
const TICKS_PER_DAY: i64 = 864_000_000;

/// Unwraps the daily SampleTimeFine wrap; small backward steps (GNSS messages are stamped
/// before the IMU message sent ahead of them) are not wraps.
#[derive(Clone, Copy, Debug, Default)]
struct TickUnwrap {
    last: Option<u32>,
    base: i64,
}

impl TickUnwrap {
    fn unwrap(&mut self, ticks: u32) -> i64 {
        if let Some(last) = self.last {
            let step = i64::from(ticks) - i64::from(last);
            if step < -TICKS_PER_DAY / 2 {
                self.base += TICKS_PER_DAY;
            } else if step > TICKS_PER_DAY / 2 {
                self.base -= TICKS_PER_DAY;
            }
        }
        self.last = Some(ticks);
        self.base + i64::from(ticks)
    }
}

pub struct XsensNav {
    device: Arc<str>,
    /// Inverse of the mounting rotation: AHRS frame <- vehicle frame.
    ahrs_r_vehicle: UnitQuaternion<f64>,
    clock: SensorClock,
    ticks: TickUnwrap,
    stats: NavStats,
}

impl XsensNav {
    /// `vehicle_r_ahrs` is the rotation part of the AHRS extrinsic (vehicle_T_ahrs).
    pub fn new(device: &str, vehicle_r_ahrs: UnitQuaternion<f64>, host_sigma_ns: i64) -> Self {
        Self {
            device: device.into(),
            ahrs_r_vehicle: vehicle_r_ahrs.inverse(),
            clock: SensorClock::new(
                SensorTimebase::FreeRunning,
                crate::time::HostClock::configured(host_sigma_ns),
            ),
            ticks: TickUnwrap::default(),
            stats: NavStats::default(),
        }
    }

    pub fn stats(&self) -> NavStats {
        self.stats
    }

    pub fn clock(&self) -> &SensorClock {
        &self.clock
    }

    /// A new connection: the device may have rebooted, so its counter starts afresh.
    pub fn reset_clock(&mut self, host_sigma_ns: i64) {
        self.clock = SensorClock::new(
            SensorTimebase::FreeRunning,
            crate::time::HostClock::configured(host_sigma_ns),
        );
        self.ticks = TickUnwrap::default();
    }

    /// The records one sample yields (attitude, IMU, GNSS fix), all with its stamp.
    pub fn records(
        &mut self,
        s: &Sample,
        host_rx: Option<Timestamp>,
        out: &mut impl FnMut(NavRecord),
    ) {
        self.stats.samples += 1;
        let Some(stamp) = self.stamp(s, host_rx) else {
            self.stats.unstamped += 1;
            return;
        };
        let mut emit = |data| {
            out(NavRecord {
                device: self.device.clone(),
                stamp,
                data,
            })
        };
        match attitude(s, self.ahrs_r_vehicle) {
            Some(Ok(a)) => {
                self.stats.attitudes += 1;
                emit(NavData::Attitude(a));
            }
            Some(Err(())) => self.stats.invalid_orientation += 1,
            None => {}
        }
        let v3 = |r: &Option<Reals<3>>| r.map(|r| r.values);
        let imu = ImuSample {
            acc_mps2: v3(&s.acceleration),
            gyro_radps: v3(&s.rate_of_turn),
            free_acc_mps2: v3(&s.free_acceleration),
            packet_counter: s.packet_counter,
        };
        if imu.acc_mps2.is_some() || imu.gyro_radps.is_some() || imu.free_acc_mps2.is_some() {
            self.stats.imu_samples += 1;
            emit(NavData::Imu(imu));
        }
        if let Some(p) = &s.gnss_pvt {
            self.stats.fixes += 1;
            emit(NavData::GnssFix(GnssFix {
                lat_deg: f64::from(p.lat) * 1e-7,
                lon_deg: f64::from(p.lon) * 1e-7,
                height_m: f64::from(p.height) * 1e-3,
                h_msl_m: Some(f64::from(p.h_msl) * 1e-3),
                fix_type: p.fix_type,
                usable: p.is_usable(),
                rtk: RtkSolution::from_carr_soln(p.flags >> 6 & 3),
                h_acc_m: f64::from(p.h_acc) * 1e-3,
                v_acc_m: f64::from(p.v_acc) * 1e-3,
                num_sv: p.num_sv,
                itow_ms: p.itow,
                // The AHRS's own receiver: its antenna offset is not configured.
                lever_arm: LeverArmStatus::NotConfigured,
                antenna: None,
            }));
        }
    }

    fn stamp(&mut self, s: &Sample, host_rx: Option<Timestamp>) -> Option<Stamp> {
        let fine_ns = s.sample_time_fine.map(|t| {
            let ticks = self.ticks.unwrap(t);
            // Offset by a day so an early backward step never goes below zero.
            (ticks + TICKS_PER_DAY).max(0) as u64 * NS_PER_TICK
        });
        if let (Some(ns), Some(rx)) = (fine_ns, host_rx) {
            self.clock.observe(ns, rx);
        }
        if let Some(utc) = s.utc_time.filter(|u| u.is_valid_utc())
            && let Some(unix) = utc.unix_nanos()
        {
            self.stats.stamped_gnss_time += 1;
            return Some(Stamp::new(
                Timestamp::from_unix_utc_ns(unix),
                UTC_SIGMA_NS,
                ClockSource::Gnss,
            ));
        }
        let stamp = self.clock.map(fine_ns?)?;
        self.stats.stamped_sample_time += 1;
        Some(stamp)
    }
}

/// ENU <- the frame an orientation output is expressed in.
fn enu_r_local(frame: CoordinateFrame) -> Option<UnitQuaternion<f64>> {
    let m = match frame {
        CoordinateFrame::Enu => return Some(UnitQuaternion::identity()),
        // x north, y east, z down.
        CoordinateFrame::Ned => Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0),
        // x north, y west, z up.
        CoordinateFrame::Nwu => Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        CoordinateFrame::Unknown(_) => return None,
    };
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(m),
    ))
}

/// How far a RotationMatrix output may be from orthonormal (Float32 and Fp12.20 rounding
/// is ~1e-6; anything near this bound is not a rotation).
const MAX_ORTHONORMAL_ERROR: f64 = 1e-3;

/// local <- AHRS from the RotationMatrix output. Its nine values a..i are the matrix
/// column by column: checked against the Quaternion output of the same messages in the
/// einride5 MTi-G-710 capture (92 messages carry both; they agree to 2e-7 column-major,
/// differ by 1e-2 row-major). `None` for a matrix that is no rotation.
fn from_rotation_matrix(values: &[f64; 9]) -> Option<UnitQuaternion<f64>> {
    let m = Matrix3::from_column_slice(values);
    let off = (m.transpose() * m - Matrix3::identity()).abs().max();
    if !(off < MAX_ORTHONORMAL_ERROR && m.determinant() > 0.0) {
        return None;
    }
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(m),
    ))
}

/// The vehicle attitude from the quaternion output, else the rotation matrix, else the
/// Euler angles. `Some(Err)` for an orientation in a reserved frame, a degenerate
/// quaternion or a matrix that is no rotation.
fn attitude(s: &Sample, ahrs_r_vehicle: UnitQuaternion<f64>) -> Option<Result<Attitude, ()>> {
    let (local_r_ahrs, frame) = if let Some(q) = &s.quaternion {
        let [w, x, y, z] = q.values;
        let raw = nalgebra::Quaternion::new(w, x, y, z);
        // A device reports unit quaternions; a degenerate one has no rotation to give.
        if !(raw.norm() > 0.5 && raw.norm() < 2.0) {
            return Some(Err(()));
        }
        (UnitQuaternion::from_quaternion(raw), q.frame())
    } else if let Some(r) = &s.rotation_matrix {
        let Some(q) = from_rotation_matrix(&r.values) else {
            return Some(Err(()));
        };
        (q, r.frame())
    } else {
        let e = s.euler_angles?;
        let [r, p, y] = e.values.map(f64::to_radians);
        (UnitQuaternion::from_euler_angles(r, p, y), e.frame())
    };
    let Some(enu_r_local) = enu_r_local(frame) else {
        return Some(Err(()));
    };
    let q = enu_r_local * local_r_ahrs * ahrs_r_vehicle;
    let (roll, pitch, yaw) = q.euler_angles();
    Some(Ok(Attitude {
        q_enu_vehicle: [q.w, q.i, q.j, q.k],
        rpy_deg: [roll.to_degrees(), pitch.to_degrees(), yaw.to_degrees()],
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinfuse_xsens::{Decoder, Output, xdi::DataId};

    fn angle_between(a: &Attitude, b: &Attitude) -> f64 {
        let q = |v: [f64; 4]| {
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]))
        };
        q(a.q_enu_vehicle).angle_to(&q(b.q_enu_vehicle))
    }

    /// The nine wire values of `q`'s matrix, column by column (a = R11, b = R21, ...).
    fn wire_matrix(q: &UnitQuaternion<f64>) -> [f64; 9] {
        let m = q.to_rotation_matrix().into_inner();
        let mut v = [0.0; 9];
        v.copy_from_slice(m.as_slice());
        v
    }

    #[test]
    fn attitude_comes_from_the_rotation_matrix_without_a_quaternion() {
        let mount = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3);
        let local_r_ahrs = UnitQuaternion::from_euler_angles(0.1, -0.2, 1.3);
        let mut with_q = Sample::default();
        with_q.quaternion = Some(Reals {
            values: [
                local_r_ahrs.w,
                local_r_ahrs.i,
                local_r_ahrs.j,
                local_r_ahrs.k,
            ],
            id: DataId(0x2010),
        });
        let mut with_m = Sample::default();
        with_m.rotation_matrix = Some(Reals {
            values: wire_matrix(&local_r_ahrs),
            id: DataId(0x2020),
        });
        let a = attitude(&with_q, mount.inverse()).unwrap().unwrap();
        let b = attitude(&with_m, mount.inverse()).unwrap().unwrap();
        assert!(angle_between(&a, &b) < 1e-9, "{a:?} vs {b:?}");
        // Read row by row instead, the same values are another rotation.
        let mut transposed = with_m.clone();
        let t = Matrix3::from_column_slice(&wire_matrix(&local_r_ahrs)).transpose();
        transposed.rotation_matrix = Some(Reals {
            values: wire_matrix(&UnitQuaternion::from_matrix(&t)),
            id: DataId(0x2020),
        });
        let c = attitude(&transposed, mount.inverse()).unwrap().unwrap();
        assert!(angle_between(&a, &c) > 0.1);
        // NED output (0x2024): the same physical attitude as its ENU equivalent.
        let mut ned = with_m.clone();
        let enu_r_ned = enu_r_local(CoordinateFrame::Ned).unwrap();
        ned.rotation_matrix = Some(Reals {
            values: wire_matrix(&(enu_r_ned.inverse() * local_r_ahrs)),
            id: DataId(0x2024),
        });
        let d = attitude(&ned, mount.inverse()).unwrap().unwrap();
        assert!(angle_between(&a, &d) < 1e-9);
    }

    #[test]
    fn a_matrix_that_is_no_rotation_is_an_invalid_orientation() {
        let mut s = Sample::default();
        for values in [
            [0.0; 9],
            // A reflection: orthonormal, determinant -1.
            [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0],
            [2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0],
        ] {
            s.rotation_matrix = Some(Reals {
                values,
                id: DataId(0x2020),
            });
            assert_eq!(attitude(&s, UnitQuaternion::identity()), Some(Err(())));
        }
        let mut nav = XsensNav::new("ahrs", UnitQuaternion::identity(), 1_000_000);
        s.utc_time = Some(twinfuse_xsens::UtcTime {
            ns: 0,
            year: 2026,
            month: 12,
            day: 13,
            hour: 12,
            minute: 0,
            second: 0,
            flags: twinfuse_xsens::UtcTime::VALID_UTC,
        });
        let mut records = Vec::new();
        nav.records(&s, None, &mut |r| records.push(r));
        assert!(records.is_empty());
        assert_eq!(nav.stats().invalid_orientation, 1);
    }

    /// einride5 (MTi-G-710) carries Quaternion and RotationMatrix in the same messages:
    /// the attitude from the matrix alone equals the one from the quaternion.
    #[test]
    fn real_rotation_matrices_give_the_quaternion_attitude() {
        let Some(path) = twinfuse_testdata::shared_data("xsens/einride5.output.bin") else {
            return;
        };
        let bytes = std::fs::read(path).unwrap();
        let mount = UnitQuaternion::from_euler_angles(0.02, 0.0, -1.5);
        let (mut compared, mut worst) = (0, 0.0f64);
        Decoder::new().push(&bytes, 0, |out| {
            let Output::Data { sample, .. } = out else {
                return;
            };
            if sample.quaternion.is_none() || sample.rotation_matrix.is_none() {
                return;
            }
            let from_q = attitude(sample, mount.inverse()).unwrap().unwrap();
            let mut matrix_only = sample.clone();
            matrix_only.quaternion = None;
            let from_m = attitude(&matrix_only, mount.inverse()).unwrap().unwrap();
            worst = worst.max(angle_between(&from_q, &from_m));
            compared += 1;
        });
        assert_eq!(compared, 92);
        // Float32 values: agreement to well under a millidegree.
        assert!(worst < 1e-5, "worst angle {worst} rad");
    }
}
