//! MTData2 payload (MID 0x36) decoding: `Packets` walks the `XDI u16 | size u8 | data`
//! sequence with every length checked first; `decode_mtdata2` fills a reused `Sample`.
//! Unknown XDIs are skipped by their size and counted, never fatal.

use crate::error::DataError;
use crate::sample::{GnssPvtData, GnssSatInfo, MAX_SATELLITES, Reals, Sample, Satellite};
use crate::xdi::{DataId, DataType, Precision};

/// One packet of an MTData2 payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Packet<'a> {
    /// Payload byte offset of the packet's XDI.
    pub offset: usize,
    pub id: DataId,
    pub data: &'a [u8],
}

/// Iterator over the packets of one MTData2 payload; stops after the first error.
#[derive(Clone, Debug)]
pub struct Packets<'a> {
    payload: &'a [u8],
    pos: usize,
    failed: bool,
}

impl<'a> Packets<'a> {
    pub fn new(payload: &'a [u8]) -> Self {
        Packets {
            payload,
            pos: 0,
            failed: false,
        }
    }
}

impl<'a> Iterator for Packets<'a> {
    type Item = Result<Packet<'a>, DataError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.pos >= self.payload.len() {
            return None;
        }
        let offset = self.pos;
        let rest = &self.payload[offset..];
        let Some(&[hi, lo, size]) = rest.get(..3) else {
            self.failed = true;
            return Some(Err(DataError::Header {
                offset,
                left: rest.len(),
            }));
        };
        let xdi = u16::from_be_bytes([hi, lo]);
        let size = usize::from(size);
        let Some(data) = rest.get(3..3 + size) else {
            self.failed = true;
            return Some(Err(DataError::Overrun {
                offset,
                xdi,
                size,
                left: rest.len() - 3,
            }));
        };
        self.pos += 3 + size;
        Some(Ok(Packet {
            offset,
            id: DataId(xdi),
            data,
        }))
    }
}

/// Decodes one MTData2 payload into `sample` (cleared first). On error the packets before
/// the faulty one stay decoded in `sample`.
pub fn decode_mtdata2(payload: &[u8], sample: &mut Sample) -> Result<(), DataError> {
    sample.clear();
    for packet in Packets::new(payload) {
        decode_packet(packet?, sample)?;
    }
    Ok(())
}

/// Decodes one packet into its field of `sample`.
pub fn decode_packet(p: Packet<'_>, sample: &mut Sample) -> Result<(), DataError> {
    let ty = p.id.data_type();
    let d = p.data;
    let size_error = |expected: usize| DataError::Size {
        offset: p.offset,
        xdi: p.id.raw(),
        size: d.len(),
        expected,
    };
    let repeated = match ty {
        DataType::Unknown(_) => {
            sample.unknown_packets = sample.unknown_packets.saturating_add(1);
            return Ok(());
        }
        DataType::PacketCounter => put(&mut sample.packet_counter, be_u16(d).ok_or(size_error(2))?),
        DataType::SampleTimeFine => put(
            &mut sample.sample_time_fine,
            be_u32(d).ok_or(size_error(4))?,
        ),
        DataType::SampleTimeCoarse => put(
            &mut sample.sample_time_coarse,
            be_u32(d).ok_or(size_error(4))?,
        ),
        DataType::BaroPressure => put(&mut sample.baro_pressure, be_u32(d).ok_or(size_error(4))?),
        DataType::StatusWord => put(
            &mut sample.status_word,
            crate::sample::StatusWord(be_u32(d).ok_or(size_error(4))?),
        ),
        DataType::StatusByte => match d {
            &[b] => put(&mut sample.status_byte, b),
            _ => return Err(size_error(1)),
        },
        DataType::UtcTime => put(&mut sample.utc_time, utc_time(d).ok_or(size_error(12))?),
        DataType::GnssPvtData => put(
            &mut sample.gnss_pvt,
            gnss_pvt(d).ok_or(size_error(GnssPvtData::SIZE))?,
        ),
        DataType::GnssSatInfo => {
            let was = sample.gnss_sat_info.is_some();
            let info = sample
                .gnss_sat_info
                .get_or_insert_with(GnssSatInfo::default);
            if let Err(expected) = gnss_sat_info(d, info) {
                sample.gnss_sat_info = None;
                return Err(size_error(expected));
            }
            was
        }
        _ => {
            let id = p.id;
            let prec = id.precision();
            let check = |n: usize| {
                if d.len() == n * prec.size() {
                    Ok(())
                } else {
                    Err(size_error(n * prec.size()))
                }
            };
            match ty {
                DataType::Temperature => {
                    check(1)?;
                    put(&mut sample.temperature, reals(d, id))
                }
                DataType::AltitudeEllipsoid => {
                    check(1)?;
                    put(&mut sample.altitude_ellipsoid, reals(d, id))
                }
                DataType::LatLon => {
                    check(2)?;
                    put(&mut sample.lat_lon, reals(d, id))
                }
                DataType::EulerAngles => {
                    check(3)?;
                    put(&mut sample.euler_angles, reals(d, id))
                }
                DataType::DeltaV => {
                    check(3)?;
                    put(&mut sample.delta_v, reals(d, id))
                }
                DataType::Acceleration => {
                    check(3)?;
                    put(&mut sample.acceleration, reals(d, id))
                }
                DataType::FreeAcceleration => {
                    check(3)?;
                    put(&mut sample.free_acceleration, reals(d, id))
                }
                DataType::PositionEcef => {
                    check(3)?;
                    put(&mut sample.position_ecef, reals(d, id))
                }
                DataType::RateOfTurn => {
                    check(3)?;
                    put(&mut sample.rate_of_turn, reals(d, id))
                }
                DataType::MagneticField => {
                    check(3)?;
                    put(&mut sample.magnetic_field, reals(d, id))
                }
                DataType::VelocityXyz => {
                    check(3)?;
                    put(&mut sample.velocity, reals(d, id))
                }
                DataType::Quaternion => {
                    check(4)?;
                    put(&mut sample.quaternion, reals(d, id))
                }
                DataType::DeltaQ => {
                    check(4)?;
                    put(&mut sample.delta_q, reals(d, id))
                }
                DataType::RotationMatrix => {
                    check(9)?;
                    put(&mut sample.rotation_matrix, reals(d, id))
                }
                // Every other type was matched above.
                _ => {
                    sample.unknown_packets = sample.unknown_packets.saturating_add(1);
                    return Ok(());
                }
            }
        }
    };
    if repeated {
        sample.repeated_packets = sample.repeated_packets.saturating_add(1);
    }
    sample.note(p.id);
    Ok(())
}

/// Stores `v`; true when the field was already set by this message.
fn put<T>(slot: &mut Option<T>, v: T) -> bool {
    slot.replace(v).is_some()
}

fn be_u16(d: &[u8]) -> Option<u16> {
    Some(u16::from_be_bytes(d.try_into().ok()?))
}

fn be_u32(d: &[u8]) -> Option<u32> {
    Some(u32::from_be_bytes(d.try_into().ok()?))
}

/// Reads N values of `id`'s precision; the caller checked `d.len() == N * size`.
fn reals<const N: usize>(d: &[u8], id: DataId) -> Reals<N> {
    let prec = id.precision();
    let mut values = [0.0; N];
    for (v, chunk) in values.iter_mut().zip(d.chunks_exact(prec.size())) {
        *v = real(chunk, prec);
    }
    Reals { values, id }
}

const TWO_POW_20: f64 = (1u64 << 20) as f64;
const TWO_POW_32: f64 = (1u64 << 32) as f64;

/// One value of `prec` from exactly `prec.size()` bytes (0.0 if the slice is shorter).
pub(crate) fn real(b: &[u8], prec: Precision) -> f64 {
    match (prec, b) {
        (Precision::Float32, &[a, b, c, d]) => f64::from(f32::from_be_bytes([a, b, c, d])),
        (Precision::Fp1220, &[a, b, c, d]) => {
            f64::from(i32::from_be_bytes([a, b, c, d])) / TWO_POW_20
        }
        // 48-bit two's complement: 32-bit fraction first, then the signed 16-bit integer part.
        (Precision::Fp1632, &[f0, f1, f2, f3, i0, i1]) => {
            let frac = u32::from_be_bytes([f0, f1, f2, f3]);
            let int = i16::from_be_bytes([i0, i1]);
            ((i64::from(int) << 32) | i64::from(frac)) as f64 / TWO_POW_32
        }
        (Precision::Float64, &[a, b, c, d, e, f, g, h]) => {
            f64::from_be_bytes([a, b, c, d, e, f, g, h])
        }
        _ => 0.0,
    }
}

fn utc_time(d: &[u8]) -> Option<crate::sample::UtcTime> {
    let &[
        n0,
        n1,
        n2,
        n3,
        y0,
        y1,
        month,
        day,
        hour,
        minute,
        second,
        flags,
    ] = d
    else {
        return None;
    };
    Some(crate::sample::UtcTime {
        ns: u32::from_be_bytes([n0, n1, n2, n3]),
        year: u16::from_be_bytes([y0, y1]),
        month,
        day,
        hour,
        minute,
        second,
        flags,
    })
}

/// Big-endian field reader over a slice whose length was checked.
struct Be<'a>(&'a [u8]);

impl Be<'_> {
    fn u8(&mut self) -> u8 {
        let (v, rest) = self.0.split_first().map_or((0, &[][..]), |(v, r)| (*v, r));
        self.0 = rest;
        v
    }
    fn u16(&mut self) -> u16 {
        u16::from_be_bytes([self.u8(), self.u8()])
    }
    fn u32(&mut self) -> u32 {
        u32::from_be_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    fn i32(&mut self) -> i32 {
        self.u32() as i32
    }
}

fn gnss_pvt(d: &[u8]) -> Option<GnssPvtData> {
    if d.len() != GnssPvtData::SIZE {
        return None;
    }
    let mut r = Be(d);
    Some(GnssPvtData {
        itow: r.u32(),
        year: r.u16(),
        month: r.u8(),
        day: r.u8(),
        hour: r.u8(),
        min: r.u8(),
        sec: r.u8(),
        valid: r.u8(),
        t_acc: r.u32(),
        nano: r.i32(),
        fix_type: r.u8(),
        flags: r.u8(),
        num_sv: r.u8(),
        reserved1: r.u8(),
        lon: r.i32(),
        lat: r.i32(),
        height: r.i32(),
        h_msl: r.i32(),
        h_acc: r.u32(),
        v_acc: r.u32(),
        vel_n: r.i32(),
        vel_e: r.i32(),
        vel_d: r.i32(),
        g_speed: r.i32(),
        head_mot: r.i32(),
        s_acc: r.u32(),
        head_acc: r.u32(),
        head_veh: r.i32(),
        gdop: r.u16(),
        pdop: r.u16(),
        tdop: r.u16(),
        vdop: r.u16(),
        hdop: r.u16(),
        ndop: r.u16(),
        edop: r.u16(),
    })
}

/// Fills `info`; on a size mismatch returns the size the header implies.
fn gnss_sat_info(d: &[u8], info: &mut GnssSatInfo) -> Result<(), usize> {
    let Some(&[i0, i1, i2, i3, num_svs, r0, r1, r2]) = d.get(..GnssSatInfo::HEADER) else {
        return Err(GnssSatInfo::HEADER);
    };
    let expected = GnssSatInfo::HEADER + 4 * usize::from(num_svs);
    if d.len() != expected {
        return Err(expected);
    }
    info.itow = u32::from_be_bytes([i0, i1, i2, i3]);
    info.num_svs = num_svs;
    info.reserved = [r0, r1, r2];
    let sats = info.satellites_mut();
    for (sat, b) in sats
        .iter_mut()
        .take(MAX_SATELLITES)
        .zip(d[GnssSatInfo::HEADER..].chunks_exact(4))
    {
        *sat = Satellite {
            gnss_id: b[0],
            sv_id: b[1],
            cno: b[2],
            flags: b[3],
        };
    }
    Ok(())
}
