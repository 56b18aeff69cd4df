//! The probe's MTi-G-710: MTData2 at 100 Hz with PacketCounter, SampleTimeFine, UtcTime
//! (true), the orientation quaternion (sensor to ENU) with attitude errors made of a slowly
//! varying bias and white noise, specific force and rate of turn, as a raw Xbus log.

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, Normal};
use twinfuse_xsens::{Reals, Sample, UtcTime, emit_mtdata2, xdi::DataId};

use super::clock::civil_of_tai;
use super::timeline::SerialTimeline;
use super::vehicle::Probe;
use crate::SimError;
use crate::sensor::mix_seed;

pub const SAMPLE_PERIOD_NS: i64 = 10_000_000;
/// A sample leaves the MTi about this long after its sample time (filter and framing).
const OUTPUT_LATENCY_NS: i64 = 2_000_000;
/// Total one-sigma attitude error (bias and white together), degrees: roll, pitch, yaw.
pub const ATTITUDE_SIGMA_DEG: [f64; 3] = [0.2, 0.2, 0.8];
/// Share of the variance in the bias: 0.8^2 + 0.6^2 = 1.
const BIAS_SHARE: f64 = 0.8;
const WHITE_SHARE: f64 = 0.6;
/// Correlation time of the bias (first-order Gauss-Markov), seconds.
const BIAS_TAU_S: f64 = 30.0;
const ACC_SIGMA: f64 = 0.01;
const GYRO_SIGMA: f64 = 0.002;
/// Local gravity on a Tokyo roof, m/s^2.
const GRAVITY: f64 = 9.798;
const TICK_NS: i64 = 100_000;

const XDI_PACKET_COUNTER: DataId = DataId(0x1020);
const XDI_SAMPLE_TIME_FINE: DataId = DataId(0x1060);
const XDI_UTC_TIME: DataId = DataId(0x1010);
/// Float32, ENU.
const XDI_QUATERNION: DataId = DataId(0x2010);
const XDI_ACCELERATION: DataId = DataId(0x4020);
const XDI_RATE_OF_TURN: DataId = DataId(0x8020);

fn noise_err(e: rand_distr::NormalError) -> SimError {
    SimError::Config {
        key: "ahrs noise".into(),
        reason: e.to_string(),
    }
}

/// Writes `seconds` of samples; returns when each is due on the wire.
pub fn write_ahrs(
    probe: &Probe,
    start_tai_ns: i64,
    seconds: f64,
    seed: u64,
    path: &Path,
) -> Result<SerialTimeline, SimError> {
    let mut rng = StdRng::seed_from_u64(mix_seed(seed, 0x4148_5253, 0));
    let unit = Normal::new(0.0, 1.0).map_err(noise_err)?;
    let sigma = ATTITUDE_SIGMA_DEG.map(f64::to_radians);
    let dt = SAMPLE_PERIOD_NS as f64 * 1e-9;
    let a = (-dt / BIAS_TAU_S).exp();
    let step = (1.0 - a * a).sqrt();
    let mut bias = sigma.map(|s| BIAS_SHARE * s * unit.sample(&mut rng));
    let first_tick: u32 = rng.random_range(10_000_000..400_000_000);
    let first_counter: u16 = rng.random();
    let ahrs_arm = probe.ahrs_to_vehicle.translation.vector;
    let vehicle_r_ahrs = probe.ahrs_to_vehicle.rotation;
    let (mut out, mut scratch, mut msg) = (Vec::new(), Vec::new(), Vec::new());
    let mut s = Sample::default();
    let n = (seconds.max(0.0) * 1e9 / SAMPLE_PERIOD_NS as f64).ceil() as i64;
    let mut timeline = SerialTimeline::default();
    for k in 0..n {
        let t_ns = k * SAMPLE_PERIOD_NS;
        let t_s = t_ns as f64 * 1e-9;
        let world_r_ahrs = probe.vehicle_pose(t_s).rotation * vehicle_r_ahrs;
        let err: [f64; 3] =
            std::array::from_fn(|i| bias[i] + WHITE_SHARE * sigma[i] * unit.sample(&mut rng));
        let q = world_r_ahrs * UnitQuaternion::from_euler_angles(err[0], err[1], err[2]);
        for (b, s) in bias.iter_mut().zip(sigma) {
            *b = a * *b + step * BIAS_SHARE * s * unit.sample(&mut rng);
        }
        let acc_world = probe.acceleration(t_s, &ahrs_arm) + Vector3::new(0.0, 0.0, GRAVITY);
        let acc = world_r_ahrs.inverse() * acc_world;
        let gyro = world_r_ahrs.inverse() * Vector3::new(0.0, 0.0, probe.yaw_rate(t_s));
        let mut noisy =
            |v: Vector3<f64>, sd: f64| [0, 1, 2].map(|i| v[i] + sd * unit.sample(&mut rng));
        let c = civil_of_tai(start_tai_ns + t_ns).ok_or_else(|| SimError::Emit {
            sensor: "ahrs".into(),
            reason: "instant has no UTC date".into(),
        })?;
        s.clear();
        s.packet_counter = Some(first_counter.wrapping_add(k as u16));
        s.sample_time_fine = Some(first_tick.wrapping_add((t_ns / TICK_NS) as u32));
        s.utc_time = Some(UtcTime {
            ns: c.nano,
            year: c.year,
            month: c.month,
            day: c.day,
            hour: c.hour,
            minute: c.minute,
            second: c.second,
            flags: UtcTime::VALID_TOW | UtcTime::VALID_WEEK | UtcTime::VALID_UTC,
        });
        s.quaternion = Some(Reals {
            values: [q.w, q.i, q.j, q.k],
            id: XDI_QUATERNION,
        });
        s.acceleration = Some(Reals {
            values: noisy(acc, ACC_SIGMA),
            id: XDI_ACCELERATION,
        });
        s.rate_of_turn = Some(Reals {
            values: noisy(gyro, GYRO_SIGMA),
            id: XDI_RATE_OF_TURN,
        });
        s.set_order(&[
            XDI_PACKET_COUNTER,
            XDI_SAMPLE_TIME_FINE,
            XDI_UTC_TIME,
            XDI_QUATERNION,
            XDI_ACCELERATION,
            XDI_RATE_OF_TURN,
        ]);
        msg.clear();
        emit_mtdata2(&s, &mut scratch, &mut msg).map_err(|e| SimError::Emit {
            sensor: "ahrs".into(),
            reason: e.to_string(),
        })?;
        out.extend_from_slice(&msg);
        timeline.push(start_tai_ns + t_ns + OUTPUT_LATENCY_NS, out.len());
    }
    std::fs::write(path, &out).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(timeline)
}
