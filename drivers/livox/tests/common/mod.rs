//! Shared-data helpers for the integration tests: locate `TWINFUSE_SHARED_DATA/livox/<file>`
//! (None = skip when unset), pull UDP payloads with their ports out of an Ethernet/IPv4 pcap,
//! and read the reference decoder's JSON lines.
#![allow(dead_code)]

use std::path::PathBuf;

use pcap_file::pcap::PcapReader;
use serde_json::Value;

pub const TELE15_PCAP: &str = "tele15_ptp_type2_imu_first600.pcap";
pub const TELE15_EXPECTED: &str = "tele15_ptp_type2_imu_first600.expected.jsonl";
pub const SYNTH_PCAP: &str = "synthetic/sdk1_all_types_ctrl_SYNTHETIC.pcap";
pub const SYNTH_EXPECTED: &str = "synthetic/sdk1_all_types_ctrl_SYNTHETIC.expected.jsonl";
pub const LVX: &str = "derived/tele15_first600_repacked_by_livox-lvx.lvx";

pub fn shared(file: &str) -> Option<PathBuf> {
    twinfuse_testdata::shared_data(&format!("livox/{file}"))
}

/// One UDP datagram of a capture.
#[derive(Clone, Debug)]
pub struct Datagram {
    pub src_port: u16,
    pub dst_port: u16,
    pub payload: Vec<u8>,
}

/// Every UDP datagram of an unfragmented Ethernet/IPv4 capture, in file order.
pub fn udp_datagrams(path: &PathBuf) -> Vec<Datagram> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = PcapReader::new(file).unwrap();
    let mut out = Vec::new();
    while let Some(pkt) = reader.next_packet() {
        let pkt = pkt.unwrap();
        let d = &pkt.data;
        assert!(
            d.len() >= 42 && d[12..14] == [0x08, 0x00],
            "not Ethernet/IPv4"
        );
        let ip = &d[14..];
        assert_eq!(ip[9], 17, "not UDP");
        assert_eq!(u16::from_be_bytes([ip[6], ip[7]]) & 0x3FFF, 0, "fragment");
        let ihl = usize::from(ip[0] & 0x0F) * 4;
        let total = usize::from(u16::from_be_bytes([ip[2], ip[3]]));
        let udp = &ip[ihl..total];
        let udp_len = usize::from(u16::from_be_bytes([udp[4], udp[5]]));
        out.push(Datagram {
            src_port: u16::from_be_bytes([udp[0], udp[1]]),
            dst_port: u16::from_be_bytes([udp[2], udp[3]]),
            payload: udp[8..udp_len].to_vec(),
        });
    }
    out
}

pub fn expected(path: &PathBuf) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

pub fn u64_of(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

use std::collections::BTreeMap;

use twinfuse_livox::{DataPacket, Decoded, PointBuffer, RawReturn, UtcHour};

/// Spherical points are converted in f64 by the reference and stored in f32 here.
const SPHERICAL_TOL_MM: f64 = 0.01;

fn check_point(exp: &Value, p: &PointBuffer, i: usize, raw: &RawReturn, ctx: &str) {
    let e = exp.as_array().unwrap();
    let xyz = [p.x_mm[i], p.y_mm[i], p.z_mm[i]];
    for k in 0..3 {
        let want = e[k].as_f64().unwrap();
        let got = f64::from(xyz[k]);
        match raw {
            RawReturn::Cartesian { .. } => assert_eq!(got, want, "{ctx}: point {i} coord {k}"),
            RawReturn::Spherical { .. } => assert!(
                (got - want).abs() < SPHERICAL_TOL_MM,
                "{ctx}: point {i} coord {k}: {got} vs {want}"
            ),
        }
    }
    let ints = [
        u64::from(p.reflectivity[i]),
        u64::from(p.tag[i]),
        u64::from(p.echo(i).unwrap()),
        u64::from(p.line(i).unwrap()),
        p.time_ns(i).unwrap(),
    ];
    for (k, got) in ints.iter().enumerate() {
        assert_eq!(
            *got,
            e[3 + k].as_u64().unwrap(),
            "{ctx}: point {i} field {}",
            3 + k
        );
    }
    if let RawReturn::Spherical {
        depth_mm,
        theta_cdeg,
        phi_cdeg,
        ..
    } = raw
    {
        let want: Vec<u64> = e[8..11].iter().map(|v| v.as_u64().unwrap()).collect();
        assert_eq!(
            want,
            [
                u64::from(*depth_mm),
                u64::from(*theta_cdeg),
                u64::from(*phi_cdeg)
            ],
            "{ctx}: point {i} raw spherical"
        );
    }
}

/// Compares one decoded datagram (`decoded`, its points in `points`) with the reference
/// decoder's record `exp`.
pub fn check_data(exp: &Value, bytes: &[u8], decoded: &Decoded, points: &PointBuffer, ctx: &str) {
    let pkt = DataPacket::new_checked(bytes).unwrap();
    let (header, time) = match decoded {
        Decoded::Points(p) => (p.header, p.time),
        Decoded::Imu { header, time, .. } => (*header, *time),
    };
    assert_eq!(u64::from(header.version), u64_of(exp, "version"), "{ctx}");
    assert_eq!(u64::from(header.slot), u64_of(exp, "slot"), "{ctx}");
    assert_eq!(u64::from(header.lidar_id), u64_of(exp, "lidar_id"), "{ctx}");
    assert_eq!(
        u64::from(header.status.0),
        u64_of(exp, "status_code"),
        "{ctx}"
    );
    assert_eq!(
        u64::from(u8::from(header.timestamp_type)),
        u64_of(exp, "timestamp_type"),
        "{ctx}"
    );
    assert_eq!(
        u64::from(u8::from(header.data_type)),
        u64_of(exp, "data_type"),
        "{ctx}"
    );
    assert_eq!(
        hex(&header.timestamp_raw),
        exp["timestamp_raw_hex"].as_str().unwrap(),
        "{ctx}"
    );
    assert_eq!(time.ns, u64_of(exp, "timestamp_ns"), "{ctx}");
    if let Some(utc) = exp.get("utc") {
        let u = UtcHour::from_bytes(header.timestamp_raw);
        assert_eq!(u64::from(u.year) + 2000, u64_of(utc, "year"), "{ctx}");
        assert_eq!(u64::from(u.month), u64_of(utc, "month"), "{ctx}");
        assert_eq!(u64::from(u.day), u64_of(utc, "day"), "{ctx}");
        assert_eq!(u64::from(u.hour), u64_of(utc, "hour"), "{ctx}");
        assert_eq!(u64::from(u.us_in_hour), u64_of(utc, "us_in_hour"), "{ctx}");
    }
    match decoded {
        Decoded::Imu { sample, .. } => {
            let want: Vec<f64> = exp["imu"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let got: Vec<f64> = sample
                .gyro_rad_s
                .iter()
                .chain(&sample.accel_g)
                .map(|&v| f64::from(v))
                .collect();
            assert_eq!(got, want, "{ctx}: IMU");
        }
        Decoded::Points(p) => {
            assert_eq!(p.samples as u64, u64_of(exp, "samples"), "{ctx}");
            assert_eq!(p.returns as u64, u64_of(exp, "n_points"), "{ctx}");
            let raws: Vec<RawReturn> = pkt.raw_returns().unwrap().map(|r| r.ret).collect();
            assert_eq!(raws.len(), p.returns, "{ctx}");
            let range = p.first..p.first + p.returns;
            let zero = range.clone().filter(|&i| points.is_empty_return(i)).count();
            assert_eq!(zero as u64, u64_of(exp, "zero_points"), "{ctx}");
            let mut sums = [0f64; 3];
            let mut refl = 0u64;
            let mut tags: BTreeMap<String, u64> = BTreeMap::new();
            for i in range.clone() {
                sums[0] += f64::from(points.x_mm[i]);
                sums[1] += f64::from(points.y_mm[i]);
                sums[2] += f64::from(points.z_mm[i]);
                refl += u64::from(points.reflectivity[i]);
                *tags.entry(points.tag[i].to_string()).or_default() += 1;
            }
            let want_sums = exp["sum_xyz"].as_array().unwrap();
            let spherical = matches!(raws[0], RawReturn::Spherical { .. });
            for k in 0..3 {
                let want = want_sums[k].as_f64().unwrap();
                if spherical {
                    assert!(
                        (sums[k] - want).abs() < 0.5,
                        "{ctx}: sum {k} {} vs {want}",
                        sums[k]
                    );
                } else {
                    assert_eq!(sums[k], want, "{ctx}: sum {k}");
                }
            }
            assert_eq!(refl, u64_of(exp, "sum_refl"), "{ctx}");
            let want_tags: BTreeMap<String, u64> = exp["tags"]
                .as_object()
                .unwrap()
                .iter()
                .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
                .collect();
            assert_eq!(tags, want_tags, "{ctx}: tag histogram");
            check_point(&exp["first_point"], points, p.first, &raws[0], ctx);
            let last = p.returns - 1;
            check_point(&exp["last_point"], points, p.first + last, &raws[last], ctx);
            if let Some(list) = exp.get("points").and_then(Value::as_array) {
                assert_eq!(list.len(), p.returns, "{ctx}: listed points");
                for (k, e) in list.iter().enumerate() {
                    check_point(e, points, p.first + k, &raws[k], ctx);
                }
            }
        }
    }
}
