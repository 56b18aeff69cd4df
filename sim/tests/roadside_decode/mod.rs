//! Reads a generated roadside scenario back with the drivers, as the daemon would, for
//! the scenario tests: Livox captures to packets and points, UBX and Xbus logs to values.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use etherparse::{SlicedPacket, TransportSlice};
use pcap_file::pcap::PcapReader;
use twinfuse_livox::{Decoded, DeviceType, IntervalSource, PointBuffer, PointDecoder};
use twinfuse_sim::roadside::{RoadsideOptions, ScenarioFacts, generate};

/// One decoded Livox packet: its stamp, its capture time, its source and its points.
pub struct LivoxPacket {
    pub stamp_ns: u64,
    pub capture_ns: i64,
    pub src_ip: [u8; 4],
    pub dst_port: u16,
    /// Sensor-frame points (m) with their per-point stamps; no-return samples left out.
    pub points: Vec<([f64; 3], u64)>,
}

pub fn read_livox(path: &Path, device: DeviceType) -> (Vec<LivoxPacket>, u64) {
    let file = std::fs::File::open(path).unwrap();
    let mut reader = PcapReader::new(file).unwrap();
    let mut dec = PointDecoder::new(device, IntervalSource::Nominal);
    let mut buf = PointBuffer::new();
    let mut out = Vec::new();
    while let Some(pkt) = reader.next_packet() {
        let pkt = pkt.unwrap();
        let sliced = SlicedPacket::from_ethernet(&pkt.data).unwrap();
        let Some(etherparse::NetSlice::Ipv4(ip)) = &sliced.net else {
            panic!("not IPv4")
        };
        let src_ip = ip.header().source();
        let Some(TransportSlice::Udp(udp)) = &sliced.transport else {
            panic!("not UDP")
        };
        buf.clear();
        let Ok(Decoded::Points(p)) = dec.decode(udp.payload(), &mut buf) else {
            panic!("not a point packet")
        };
        let points = (p.first..p.first + p.returns)
            .filter(|&i| !buf.is_empty_return(i))
            .map(|i| {
                (
                    [buf.x_mm[i], buf.y_mm[i], buf.z_mm[i]].map(|v| f64::from(v) * 1e-3),
                    buf.time_ns(i).expect("decoded return has a time"),
                )
            })
            .collect();
        out.push(LivoxPacket {
            stamp_ns: p.time.ns,
            capture_ns: pkt.timestamp.as_nanos() as i64,
            src_ip,
            dst_port: udp.destination_port(),
            points,
        });
    }
    (out, dec.stats().errors.total())
}

/// A scenario generated once per test binary into the target's scratch space.
pub fn scenario(name: &str, opts: RoadsideOptions) -> (PathBuf, ScenarioFacts) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("roadside-{name}"));
    let facts = generate(&opts, &dir).unwrap();
    (dir, facts)
}

pub fn garden() -> &'static (PathBuf, ScenarioFacts) {
    static S: OnceLock<(PathBuf, ScenarioFacts)> = OnceLock::new();
    S.get_or_init(|| {
        let mut o = RoadsideOptions::new(7, 3.0);
        o.clock_offset_ns = Some(-63_250_117);
        scenario("garden", o)
    })
}

pub fn open_roof() -> &'static (PathBuf, ScenarioFacts) {
    static S: OnceLock<(PathBuf, ScenarioFacts)> = OnceLock::new();
    S.get_or_init(|| {
        let mut o = RoadsideOptions::new(11, 2.0);
        o.feature_poor = true;
        scenario("open-roof", o)
    })
}
