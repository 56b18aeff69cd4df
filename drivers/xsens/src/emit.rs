//! Writing MTData2 messages, the inverse of `decode_mtdata2`: a `Sample` is written packet
//! by packet in its `order()`, each real in the precision of its XDI. Tests use it to build
//! streams and round-trip real messages byte for byte; the simulator to play a device.

use crate::error::EmitError;
use crate::frame::{FrameRepr, MAX_PAYLOAD};
use crate::mid::MessageId;
use crate::sample::{GnssPvtData, GnssSatInfo, Reals, Sample, UtcTime};
use crate::xdi::{DataId, DataType, Precision};

const TWO_POW_20: f64 = (1u64 << 20) as f64;
const TWO_POW_32: f64 = (1u64 << 32) as f64;

/// Appends one value in `prec` (fixed point rounds to nearest and saturates at its range).
pub fn write_real(out: &mut Vec<u8>, v: f64, prec: Precision) {
    match prec {
        Precision::Float32 => out.extend_from_slice(&(v as f32).to_be_bytes()),
        Precision::Fp1220 => {
            out.extend_from_slice(&((v * TWO_POW_20).round() as i32).to_be_bytes())
        }
        Precision::Fp1632 => {
            const MAX: i64 = (1 << 47) - 1;
            let raw = ((v * TWO_POW_32).round() as i64).clamp(-MAX - 1, MAX);
            out.extend_from_slice(&(raw as u32).to_be_bytes());
            out.extend_from_slice(&((raw >> 32) as i16).to_be_bytes());
        }
        Precision::Float64 => out.extend_from_slice(&v.to_be_bytes()),
    }
}

/// Appends one packet header and the bytes `body` writes; fails if they exceed 255.
pub fn write_packet(
    out: &mut Vec<u8>,
    id: DataId,
    body: impl FnOnce(&mut Vec<u8>),
) -> Result<(), EmitError> {
    let start = out.len();
    out.extend_from_slice(&id.raw().to_be_bytes());
    out.push(0);
    body(out);
    let len = out.len() - start - 3;
    match u8::try_from(len) {
        Ok(size) => {
            out[start + 2] = size;
            Ok(())
        }
        Err(_) => {
            out.truncate(start);
            Err(EmitError::PacketTooLong { xdi: id.raw(), len })
        }
    }
}

fn write_reals<const N: usize>(out: &mut Vec<u8>, r: &Reals<N>) -> Result<(), EmitError> {
    write_packet(out, r.id, |o| {
        for &v in &r.values {
            write_real(o, v, r.id.precision());
        }
    })
}

fn write_utc(o: &mut Vec<u8>, t: &UtcTime) {
    o.extend_from_slice(&t.ns.to_be_bytes());
    o.extend_from_slice(&t.year.to_be_bytes());
    o.extend_from_slice(&[t.month, t.day, t.hour, t.minute, t.second, t.flags]);
}

fn write_pvt(o: &mut Vec<u8>, p: &GnssPvtData) {
    o.extend_from_slice(&p.itow.to_be_bytes());
    o.extend_from_slice(&p.year.to_be_bytes());
    o.extend_from_slice(&[p.month, p.day, p.hour, p.min, p.sec, p.valid]);
    o.extend_from_slice(&p.t_acc.to_be_bytes());
    o.extend_from_slice(&p.nano.to_be_bytes());
    o.extend_from_slice(&[p.fix_type, p.flags, p.num_sv, p.reserved1]);
    for v in [p.lon, p.lat, p.height, p.h_msl] {
        o.extend_from_slice(&v.to_be_bytes());
    }
    for v in [p.h_acc, p.v_acc] {
        o.extend_from_slice(&v.to_be_bytes());
    }
    for v in [p.vel_n, p.vel_e, p.vel_d, p.g_speed, p.head_mot] {
        o.extend_from_slice(&v.to_be_bytes());
    }
    for v in [p.s_acc, p.head_acc] {
        o.extend_from_slice(&v.to_be_bytes());
    }
    o.extend_from_slice(&p.head_veh.to_be_bytes());
    for v in [p.gdop, p.pdop, p.tdop, p.vdop, p.hdop, p.ndop, p.edop] {
        o.extend_from_slice(&v.to_be_bytes());
    }
}

fn write_sat_info(o: &mut Vec<u8>, s: &GnssSatInfo) {
    o.extend_from_slice(&s.itow.to_be_bytes());
    o.push(s.num_svs);
    o.extend_from_slice(&s.reserved);
    for sat in s.satellites() {
        o.extend_from_slice(&[sat.gnss_id, sat.sv_id, sat.cno, sat.flags]);
    }
}

/// Appends the packet for `id` from `sample`'s field of that type; nothing when the field
/// is empty or the type is unknown. The XDI written is `id` (format bits included).
pub fn write_field(out: &mut Vec<u8>, sample: &Sample, id: DataId) -> Result<(), EmitError> {
    match id.data_type() {
        DataType::PacketCounter => opt(sample.packet_counter, |v| {
            write_packet(out, id, |o| o.extend_from_slice(&v.to_be_bytes()))
        }),
        DataType::SampleTimeFine => opt(sample.sample_time_fine, |v| {
            write_packet(out, id, |o| o.extend_from_slice(&v.to_be_bytes()))
        }),
        DataType::SampleTimeCoarse => opt(sample.sample_time_coarse, |v| {
            write_packet(out, id, |o| o.extend_from_slice(&v.to_be_bytes()))
        }),
        DataType::BaroPressure => opt(sample.baro_pressure, |v| {
            write_packet(out, id, |o| o.extend_from_slice(&v.to_be_bytes()))
        }),
        DataType::StatusWord => opt(sample.status_word, |v| {
            write_packet(out, id, |o| o.extend_from_slice(&v.0.to_be_bytes()))
        }),
        DataType::StatusByte => opt(sample.status_byte, |v| write_packet(out, id, |o| o.push(v))),
        DataType::UtcTime => opt(sample.utc_time, |v| {
            write_packet(out, id, |o| write_utc(o, &v))
        }),
        DataType::GnssPvtData => opt(sample.gnss_pvt, |v| {
            write_packet(out, id, |o| write_pvt(o, &v))
        }),
        DataType::GnssSatInfo => match &sample.gnss_sat_info {
            Some(s) => write_packet(out, id, |o| write_sat_info(o, s)),
            None => Ok(()),
        },
        DataType::Quaternion => reals_as(out, sample.quaternion, id),
        DataType::DeltaQ => reals_as(out, sample.delta_q, id),
        DataType::RotationMatrix => reals_as(out, sample.rotation_matrix, id),
        DataType::Temperature => reals_as(out, sample.temperature, id),
        DataType::AltitudeEllipsoid => reals_as(out, sample.altitude_ellipsoid, id),
        DataType::LatLon => reals_as(out, sample.lat_lon, id),
        DataType::EulerAngles => reals_as(out, sample.euler_angles, id),
        DataType::DeltaV => reals_as(out, sample.delta_v, id),
        DataType::Acceleration => reals_as(out, sample.acceleration, id),
        DataType::FreeAcceleration => reals_as(out, sample.free_acceleration, id),
        DataType::PositionEcef => reals_as(out, sample.position_ecef, id),
        DataType::RateOfTurn => reals_as(out, sample.rate_of_turn, id),
        DataType::MagneticField => reals_as(out, sample.magnetic_field, id),
        DataType::VelocityXyz => reals_as(out, sample.velocity, id),
        DataType::Unknown(_) => Ok(()),
    }
}

fn opt<T>(v: Option<T>, f: impl FnOnce(T) -> Result<(), EmitError>) -> Result<(), EmitError> {
    v.map_or(Ok(()), f)
}

/// Writes `r`'s values under `id` (whose precision may differ from the one they came in).
fn reals_as<const N: usize>(
    out: &mut Vec<u8>,
    r: Option<Reals<N>>,
    id: DataId,
) -> Result<(), EmitError> {
    opt(r, |r| {
        write_reals(
            out,
            &Reals {
                values: r.values,
                id,
            },
        )
    })
}

/// Appends the MTData2 payload of `sample`: one packet per XDI of `sample.order()`.
pub fn emit_payload(sample: &Sample, out: &mut Vec<u8>) -> Result<(), EmitError> {
    for &id in sample.order() {
        write_field(out, sample, id)?;
    }
    Ok(())
}

/// Appends a whole MTData2 message for `sample`, using `scratch` for the payload (reuse both
/// buffers and nothing is allocated once they have grown).
pub fn emit_mtdata2(
    sample: &Sample,
    scratch: &mut Vec<u8>,
    out: &mut Vec<u8>,
) -> Result<usize, EmitError> {
    scratch.clear();
    emit_payload(sample, scratch)?;
    if scratch.len() > MAX_PAYLOAD {
        return Err(EmitError::Length {
            len: scratch.len(),
            max: MAX_PAYLOAD,
        });
    }
    FrameRepr::new(MessageId::MtData2, scratch).emit_vec(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mtdata2::real;

    #[test]
    fn reals_round_trip_in_every_precision() {
        for prec in [
            Precision::Float32,
            Precision::Fp1220,
            Precision::Fp1632,
            Precision::Float64,
        ] {
            for v in [
                0.0,
                1.0,
                -1.0,
                57.679442145396024,
                -99.76415252685547,
                -2047.5,
            ] {
                let mut b = Vec::new();
                write_real(&mut b, v, prec);
                assert_eq!(b.len(), prec.size());
                let back = real(&b, prec);
                let tol = match prec {
                    Precision::Float32 => v.abs() * 1e-7,
                    Precision::Fp1220 => 0.5 / TWO_POW_20,
                    Precision::Fp1632 => 0.5 / TWO_POW_32,
                    Precision::Float64 => 0.0,
                };
                assert!((back - v).abs() <= tol, "{prec:?} {v} -> {back}");
            }
        }
        // Fp16.32 of -1.5: integer part -2, fraction 0x8000_0000, fraction sent first.
        let mut b = Vec::new();
        write_real(&mut b, -1.5, Precision::Fp1632);
        assert_eq!(b, [0x80, 0, 0, 0, 0xFF, 0xFE]);
    }

    #[test]
    fn oversized_packet_is_refused() {
        let mut out = vec![1, 2];
        let e = write_packet(&mut out, DataId(0x1234), |o| o.resize(o.len() + 256, 0));
        assert_eq!(
            e,
            Err(EmitError::PacketTooLong {
                xdi: 0x1234,
                len: 256
            })
        );
        assert_eq!(out, [1, 2]);
    }
}
