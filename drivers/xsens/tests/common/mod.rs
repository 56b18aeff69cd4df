//! Shared helpers of the integration tests: locate `TWINFUSE_SHARED_DATA/xsens/<file>`
//! (None = skip), run a byte stream through the `Decoder` in chunks of a given size, and
//! flatten a `Sample` into the `<DataName>.<field>` columns of the `expected/` CSVs.
#![allow(dead_code)]

use std::path::PathBuf;

use twinfuse_xsens::{
    Decoder, FramingError, Output, Reply, Sample,
    xdi::{DataId, DataType},
};

pub fn shared(file: &str) -> Option<PathBuf> {
    twinfuse_testdata::shared_data(&format!("xsens/{file}"))
}

pub fn read(file: &str) -> Option<Vec<u8>> {
    let p = shared(file)?;
    Some(std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
}

pub const CAPTURES: [&str; 6] = [
    "einride1.output.bin",
    "einride2.output.bin",
    "einride3.output.bin",
    "einride4.output.bin",
    "einride5.output.bin",
    "markvilar_mti-g-700_quat_20260412.bin",
];

/// Everything a run of the decoder produced, in order.
#[derive(Debug, Default, PartialEq)]
pub struct Run {
    /// (stream offset, decoded sample) of every MTData2 message, partial ones included.
    pub data: Vec<(u64, Sample)>,
    pub partial: Vec<(u64, twinfuse_xsens::DataError)>,
    pub replies: Vec<(u64, Reply)>,
    pub other: Vec<(u64, u8)>,
    pub framing: Vec<FramingError>,
}

/// Decodes `bytes` fed in chunks of `chunk` bytes, then finishes the stream.
pub fn run(bytes: &[u8], chunk: usize) -> (Run, Decoder) {
    let mut dec = Decoder::new();
    let mut out = Run::default();
    let mut on = |o: Output<'_>| match o {
        Output::Data { offset, sample } => out.data.push((offset, sample.clone())),
        Output::PartialData {
            offset,
            sample,
            error,
            ..
        } => {
            out.data.push((offset, sample.clone()));
            out.partial.push((offset, error));
        }
        Output::Reply { offset, reply } => out.replies.push((offset, reply)),
        Output::Other { offset, frame, .. } => out.other.push((offset, frame.mid().raw())),
        Output::Framing(e) => out.framing.push(e),
    };
    for (i, c) in bytes.chunks(chunk.max(1)).enumerate() {
        dec.push(c, i as i64, &mut on);
    }
    dec.finish(-1, &mut on);
    (out, dec)
}

/// A cell value: integers stay integers, reals are f64.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Int(i64),
    Real(f64),
    Text(String),
}

fn reals<const N: usize>(
    cols: &mut Vec<(String, Cell)>,
    name: &str,
    fields: [&str; N],
    r: &Option<twinfuse_xsens::Reals<N>>,
) {
    if let Some(r) = r {
        for (f, v) in fields.iter().zip(r.values) {
            cols.push((format!("{name}.{f}"), Cell::Real(v)));
        }
    }
}

/// The sample as `expected/*.wide.csv` columns, in the order of the message's packets.
pub fn columns(s: &Sample) -> Vec<(String, Cell)> {
    let mut c: Vec<(String, Cell)> = Vec::new();
    let int = |c: &mut Vec<(String, Cell)>, k: &str, v: i64| c.push((k.to_string(), Cell::Int(v)));
    for id in s.order() {
        match id.data_type() {
            DataType::PacketCounter => int(
                &mut c,
                "PacketCounter.counter",
                s.packet_counter.unwrap().into(),
            ),
            DataType::SampleTimeFine => int(
                &mut c,
                "SampleTimeFine.ticks",
                s.sample_time_fine.unwrap().into(),
            ),
            DataType::SampleTimeCoarse => int(
                &mut c,
                "SampleTimeCoarse.seconds",
                s.sample_time_coarse.unwrap().into(),
            ),
            DataType::UtcTime => {
                let t = s.utc_time.unwrap();
                for (k, v) in [
                    ("ns", i64::from(t.ns)),
                    ("year", t.year.into()),
                    ("month", t.month.into()),
                    ("day", t.day.into()),
                    ("hour", t.hour.into()),
                    ("minute", t.minute.into()),
                    ("second", t.second.into()),
                    ("flags", t.flags.into()),
                ] {
                    int(&mut c, &format!("UtcTime.{k}"), v);
                }
            }
            DataType::StatusWord => {
                int(&mut c, "StatusWord.status", s.status_word.unwrap().0.into())
            }
            DataType::StatusByte => int(&mut c, "StatusByte.status", s.status_byte.unwrap().into()),
            DataType::BaroPressure => {
                int(&mut c, "BaroPressure.pa", s.baro_pressure.unwrap().into())
            }
            DataType::GnssPvtData => {
                let p = s.gnss_pvt.unwrap();
                for (k, v) in [
                    ("itow", i64::from(p.itow)),
                    ("year", p.year.into()),
                    ("month", p.month.into()),
                    ("day", p.day.into()),
                    ("hour", p.hour.into()),
                    ("min", p.min.into()),
                    ("sec", p.sec.into()),
                    ("valid", p.valid.into()),
                    ("tAcc", p.t_acc.into()),
                    ("nano", p.nano.into()),
                    ("fixType", p.fix_type.into()),
                    ("flags", p.flags.into()),
                    ("numSV", p.num_sv.into()),
                    ("reserved1", p.reserved1.into()),
                    ("lon", p.lon.into()),
                    ("lat", p.lat.into()),
                    ("height", p.height.into()),
                    ("hMSL", p.h_msl.into()),
                    ("hAcc", p.h_acc.into()),
                    ("vAcc", p.v_acc.into()),
                    ("velN", p.vel_n.into()),
                    ("velE", p.vel_e.into()),
                    ("velD", p.vel_d.into()),
                    ("gSpeed", p.g_speed.into()),
                    ("headMot", p.head_mot.into()),
                    ("sAcc", p.s_acc.into()),
                    ("headAcc", p.head_acc.into()),
                    ("headVeh", p.head_veh.into()),
                    ("gdop", p.gdop.into()),
                    ("pdop", p.pdop.into()),
                    ("tdop", p.tdop.into()),
                    ("vdop", p.vdop.into()),
                    ("hdop", p.hdop.into()),
                    ("ndop", p.ndop.into()),
                    ("edop", p.edop.into()),
                ] {
                    int(&mut c, &format!("GnssPvtData.{k}"), v);
                }
            }
            DataType::GnssSatInfo => {
                let g = s.gnss_sat_info.as_ref().unwrap();
                int(&mut c, "GnssSatInfo.itow", g.itow.into());
                int(&mut c, "GnssSatInfo.numSvs", g.num_svs.into());
                for (i, sat) in g.satellites().iter().enumerate() {
                    c.push((
                        format!("GnssSatInfo.sv{i}"),
                        Cell::Text(format!(
                            "{}:{}:{}:0x{:02X}",
                            sat.gnss_id, sat.sv_id, sat.cno, sat.flags
                        )),
                    ));
                }
            }
            DataType::Quaternion => reals(
                &mut c,
                "Quaternion",
                ["q0", "q1", "q2", "q3"],
                &s.quaternion,
            ),
            DataType::DeltaQ => reals(&mut c, "DeltaQ", ["q0", "q1", "q2", "q3"], &s.delta_q),
            DataType::RotationMatrix => reals(
                &mut c,
                "RotationMatrix",
                ["a", "b", "c", "d", "e", "f", "g", "h", "i"],
                &s.rotation_matrix,
            ),
            DataType::EulerAngles => reals(
                &mut c,
                "EulerAngles",
                ["roll", "pitch", "yaw"],
                &s.euler_angles,
            ),
            DataType::DeltaV => reals(&mut c, "DeltaV", ["x", "y", "z"], &s.delta_v),
            DataType::Acceleration => {
                reals(&mut c, "Acceleration", ["x", "y", "z"], &s.acceleration)
            }
            DataType::FreeAcceleration => reals(
                &mut c,
                "FreeAcceleration",
                ["x", "y", "z"],
                &s.free_acceleration,
            ),
            DataType::RateOfTurn => reals(&mut c, "RateOfTurn", ["x", "y", "z"], &s.rate_of_turn),
            DataType::MagneticField => {
                reals(&mut c, "MagneticField", ["x", "y", "z"], &s.magnetic_field)
            }
            DataType::PositionEcef => {
                reals(&mut c, "PositionEcef", ["x", "y", "z"], &s.position_ecef)
            }
            DataType::VelocityXyz => reals(&mut c, "VelocityXYZ", ["x", "y", "z"], &s.velocity),
            DataType::Temperature => reals(&mut c, "Temperature", ["temp"], &s.temperature),
            DataType::AltitudeEllipsoid => {
                reals(&mut c, "AltitudeEllipsoid", ["alt"], &s.altitude_ellipsoid)
            }
            DataType::LatLon => reals(&mut c, "LatLon", ["lat", "lon"], &s.lat_lon),
            DataType::Unknown(_) => {}
        }
    }
    c
}

/// Parses a CSV cell the way `columns` would have produced it.
pub fn parse_cell(text: &str, like: &Cell) -> Cell {
    match like {
        Cell::Int(_) => Cell::Int(
            text.parse()
                .unwrap_or_else(|_| panic!("not an int: {text}")),
        ),
        Cell::Real(_) => Cell::Real(
            text.parse()
                .unwrap_or_else(|_| panic!("not a real: {text}")),
        ),
        Cell::Text(_) => Cell::Text(text.to_string()),
    }
}

/// Minimal CSV reader for the expected files (no quoted fields in them).
pub fn read_csv(file: &str) -> Option<(Vec<String>, Vec<Vec<String>>)> {
    let p = shared(file)?;
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next()?.split(',').map(str::to_string).collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    Some((header, rows))
}

/// XDI as printed in `summary.json` keys ("0x4020 ...").
pub fn xdi_hex(id: DataId) -> String {
    format!("0x{:04X}", id.raw())
}
