//! The einride/xsens-go golden decodes (`einrideN.output.golden.txt`, an independent Go
//! decoder) against ours: per message the same outputs in the same order, the same
//! precision and frame label, and every value bit for bit as f64 (the README allows 1e-9
//! relative; none is needed). GnssSatInfo: header only, as the golden files leave the
//! satellites out (the expected CSV has them, see `expected.rs`).

mod common;

use common::{read, run, shared};
use twinfuse_xsens::{CoordinateFrame, DataType, Precision, Sample, UtcTime};

/// One output of one golden message: "Name(label)" and its value lines.
#[derive(Debug)]
struct Entry {
    name: String,
    label: Option<String>,
    values: Vec<(Option<String>, String)>,
}

fn parse_golden(text: &str) -> Vec<Vec<Entry>> {
    let mut messages = Vec::new();
    let mut current: Vec<Entry> = Vec::new();
    for line in text.lines() {
        if line.is_empty() {
            if !current.is_empty() {
                messages.push(std::mem::take(&mut current));
            }
        } else if let Some(v) = line.strip_prefix("  ") {
            let entry = current.last_mut().expect("value before any output name");
            // UTC text contains ':' too; only "Key:value" lines with a short key are keyed.
            match v.split_once(':') {
                Some((k, val)) if !k.contains('-') && k.chars().all(|c| c.is_alphanumeric()) => {
                    entry.values.push((Some(k.to_string()), val.to_string()))
                }
                _ => entry.values.push((None, v.to_string())),
            }
        } else {
            let head = line.trim_end_matches(':');
            let (name, label) = match head.split_once('(') {
                Some((n, l)) => (n.to_string(), Some(l.trim_end_matches(')').to_string())),
                None => (head.to_string(), None),
            };
            current.push(Entry {
                name,
                label,
                values: Vec::new(),
            });
        }
    }
    if !current.is_empty() {
        messages.push(current);
    }
    messages
}

fn precision_label(p: Precision) -> &'static str {
    match p {
        Precision::Float32 => "Float32",
        Precision::Fp1220 => "FP1220",
        Precision::Fp1632 => "FP1632",
        Precision::Float64 => "Float64",
    }
}

fn frame_label(f: CoordinateFrame) -> &'static str {
    match f {
        CoordinateFrame::Enu => "EastNorthUp",
        CoordinateFrame::Ned => "NorthEastDown",
        CoordinateFrame::Nwu => "NorthWestUp",
        CoordinateFrame::Unknown(_) => "?",
    }
}

/// Go's RFC 3339 with nanoseconds, trailing zeros of the fraction dropped.
fn rfc3339(t: &UtcTime) -> String {
    let mut s = format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}",
        t.year, t.month, t.day, t.hour, t.minute, t.second
    );
    if t.ns != 0 {
        let frac = format!("{:09}", t.ns);
        s.push('.');
        s.push_str(frac.trim_end_matches('0'));
    }
    s.push('Z');
    s
}

/// Golden name, label and values of one of our decoded outputs.
fn ours(s: &Sample, ty: DataType) -> (String, Option<String>, Vec<String>) {
    fn r<const N: usize>(
        name: &str,
        with_frame: bool,
        x: &Option<twinfuse_xsens::Reals<N>>,
    ) -> (String, Option<String>, Vec<String>) {
        let x = x.as_ref().unwrap();
        let label = if with_frame {
            format!(
                "{},{}",
                frame_label(x.frame()),
                precision_label(x.precision())
            )
        } else {
            precision_label(x.precision()).to_string()
        };
        (
            name.to_string(),
            Some(label),
            x.values.iter().map(|v| v.to_string()).collect(),
        )
    }
    let plain = |name: &str, v: String| (name.to_string(), None, vec![v]);
    match ty {
        DataType::PacketCounter => plain("PacketCounter", s.packet_counter.unwrap().to_string()),
        DataType::SampleTimeFine => {
            plain("SampleTimeFine", s.sample_time_fine.unwrap().to_string())
        }
        DataType::SampleTimeCoarse => plain(
            "SampleTimeCoarse",
            s.sample_time_coarse.unwrap().to_string(),
        ),
        DataType::UtcTime => plain("UTCTime", rfc3339(&s.utc_time.unwrap())),
        DataType::StatusWord => plain("StatusWord", format!("{:032b}", s.status_word.unwrap().0)),
        DataType::StatusByte => plain("StatusByte", format!("{:08b}", s.status_byte.unwrap())),
        DataType::BaroPressure => plain("BaroPressure", s.baro_pressure.unwrap().to_string()),
        DataType::GnssPvtData => {
            let p = s.gnss_pvt.unwrap();
            let v = [
                i64::from(p.itow),
                p.year.into(),
                p.month.into(),
                p.day.into(),
                p.hour.into(),
                p.min.into(),
                p.sec.into(),
                p.valid.into(),
                p.t_acc.into(),
                p.nano.into(),
                p.fix_type.into(),
                p.flags.into(),
                p.num_sv.into(),
                p.reserved1.into(),
                p.lon.into(),
                p.lat.into(),
                p.height.into(),
                p.h_msl.into(),
                p.h_acc.into(),
                p.v_acc.into(),
                p.vel_n.into(),
                p.vel_e.into(),
                p.vel_d.into(),
                p.g_speed.into(),
                p.head_mot.into(),
                p.s_acc.into(),
                p.head_acc.into(),
                p.head_veh.into(),
                p.gdop.into(),
                p.pdop.into(),
                p.tdop.into(),
                p.vdop.into(),
                p.hdop.into(),
                p.ndop.into(),
                p.edop.into(),
            ];
            (
                "GNSSPVTData".into(),
                None,
                v.iter().map(i64::to_string).collect(),
            )
        }
        DataType::GnssSatInfo => {
            let g = s.gnss_sat_info.as_ref().unwrap();
            let v = [
                g.itow.to_string(),
                g.num_svs.to_string(),
                g.reserved[0].to_string(),
                g.reserved[1].to_string(),
                g.reserved[2].to_string(),
            ];
            ("GNSSSatInfo".into(), None, v.to_vec())
        }
        DataType::Quaternion => r("Quaternion", true, &s.quaternion),
        DataType::RotationMatrix => r("RotationMatrix", true, &s.rotation_matrix),
        DataType::EulerAngles => r("EulerAngles", true, &s.euler_angles),
        DataType::VelocityXyz => r("VelocityXYZ", true, &s.velocity),
        DataType::DeltaV => r("DeltaV", false, &s.delta_v),
        DataType::DeltaQ => r("DeltaQ", false, &s.delta_q),
        DataType::Acceleration => r("Acceleration", false, &s.acceleration),
        DataType::FreeAcceleration => r("FreeAcceleration", false, &s.free_acceleration),
        DataType::RateOfTurn => r("RateOfTurn", false, &s.rate_of_turn),
        DataType::MagneticField => r("MagneticField", false, &s.magnetic_field),
        DataType::Temperature => r("Temperature", false, &s.temperature),
        DataType::AltitudeEllipsoid => r("AltitudeEllipsoid", false, &s.altitude_ellipsoid),
        DataType::LatLon => r("LatLon", false, &s.lat_lon),
        DataType::PositionEcef => r("PositionECEF", false, &s.position_ecef),
        DataType::Unknown(code) => panic!("unknown output {code:#06x} in a golden capture"),
    }
}

/// Equal as text, or as the same f64 (Go and Rust print some values differently).
fn assert_same_value(golden: &str, mine: &str, ctx: &str) {
    if golden == mine {
        return;
    }
    let (Ok(g), Ok(m)) = (golden.parse::<f64>(), mine.parse::<f64>()) else {
        panic!("{ctx}: golden {golden:?}, ours {mine:?}");
    };
    assert_eq!(g.to_bits(), m.to_bits(), "{ctx}: golden {g}, ours {m}");
}

#[test]
fn every_golden_file_matches() {
    for n in 1..=5 {
        let capture = format!("einride{n}.output.bin");
        let Some(bytes) = read(&capture) else { return };
        let path = shared(&format!("einride{n}.output.golden.txt")).unwrap();
        let golden = parse_golden(&std::fs::read_to_string(path).unwrap());
        let (out, _) = run(&bytes, 4096);
        assert_eq!(out.data.len(), golden.len(), "{capture}: messages");
        let mut values = 0;
        for (i, ((_, sample), g)) in out.data.iter().zip(&golden).enumerate() {
            let order = sample.order();
            assert_eq!(order.len(), g.len(), "{capture} msg {i}: outputs");
            for (id, entry) in order.iter().zip(g) {
                let (name, label, vals) = ours(sample, id.data_type());
                let ctx = format!("{capture} msg {i} {name}");
                assert_eq!(name, entry.name, "{ctx}");
                assert_eq!(label, entry.label, "{ctx}");
                assert_eq!(vals.len(), entry.values.len(), "{ctx}: value count");
                for (mine, (_, gv)) in vals.iter().zip(&entry.values) {
                    values += 1;
                    assert_same_value(gv, mine, &ctx);
                }
            }
        }
        println!("{capture}: {values} values, all exact");
    }
}
