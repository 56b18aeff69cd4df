//! Shared-data helpers for the integration tests: locate `TWINFUSE_SHARED_DATA/ouster/<file>`,
//! skip (return None, with a message) when the variable is unset, fail when a file is missing;
//! and strip Ethernet/IPv4/UDP headers from pcap records, joining in-order IPv4 fragments
//! (enough for the same_ports captures; the daemon's ingest has the real reassembler).
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::PathBuf;

use pcap_file::pcap::PcapReader;

/// `Some(path)` of a shared Ouster data file, `None` (test skipped) if the env var is unset.
pub fn shared(file: &str) -> Option<PathBuf> {
    twinfuse_testdata::shared_data(&format!("ouster/{file}"))
}

pub fn read_text(path: &PathBuf) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// One UDP datagram from a capture.
#[derive(Clone, Debug)]
pub struct Datagram {
    pub src: [u8; 4],
    pub dst_port: u16,
    pub payload: Vec<u8>,
}

/// Bytes so far, which of them arrived, and the total length once the last fragment came.
type Partial = (Vec<u8>, Vec<bool>, Option<usize>);

/// All UDP datagrams of an Ethernet/IPv4 capture, in completion order. Fragments are joined
/// per (source, IP id) once the last one arrives and the pieces cover the datagram.
pub fn udp_datagrams(path: &PathBuf) -> Vec<Datagram> {
    let file = std::fs::File::open(path).unwrap();
    let mut reader = PcapReader::new(file).unwrap();
    let mut out = Vec::new();
    let mut partial: HashMap<([u8; 4], u16), Partial> = HashMap::new();
    while let Some(pkt) = reader.next_packet() {
        let pkt = pkt.unwrap();
        let d = &pkt.data;
        if d.len() < 34 || d[12..14] != [0x08, 0x00] {
            continue;
        }
        let ip = &d[14..];
        let ihl = usize::from(ip[0] & 0x0F) * 4;
        if ip[9] != 17 {
            continue;
        }
        let total = usize::from(u16::from_be_bytes([ip[2], ip[3]]));
        let body = &ip[ihl..total];
        let src = [ip[12], ip[13], ip[14], ip[15]];
        let flags_frag = u16::from_be_bytes([ip[6], ip[7]]);
        let more = flags_frag & 0x2000 != 0;
        let frag_off = usize::from(flags_frag & 0x1FFF) * 8;
        let udp: Vec<u8> = if !more && frag_off == 0 {
            body.to_vec()
        } else {
            let id = u16::from_be_bytes([ip[4], ip[5]]);
            let entry = partial.entry((src, id)).or_default();
            let end = frag_off + body.len();
            if entry.0.len() < end {
                entry.0.resize(end, 0);
                entry.1.resize(end, false);
            }
            entry.0[frag_off..end].copy_from_slice(body);
            entry.1[frag_off..end].fill(true);
            if !more {
                entry.2 = Some(end);
            }
            match entry.2 {
                Some(len) if entry.1.len() == len && entry.1.iter().all(|b| *b) => {
                    partial.remove(&(src, id)).unwrap().0
                }
                _ => continue,
            }
        };
        let dst_port = u16::from_be_bytes([udp[2], udp[3]]);
        out.push(Datagram {
            src,
            dst_port,
            payload: udp[8..].to_vec(),
        });
    }
    out
}

/// (pcap stem, metadata file) of every unfragmented capture with a lidar golden.
pub const GOLDEN_CAPTURES: &[(&str, &str)] = &[
    (
        "OS-0-128-U1_v2.3.0_1024x10",
        "OS-0-128-U1_v2.3.0_1024x10.json",
    ),
    (
        "OS-0-32-U1_v2.2.0_1024x10",
        "OS-0-32-U1_v2.2.0_1024x10.json",
    ),
    (
        "OS-1-128_767798045_1024x10_20230712_120049",
        "OS-1-128_767798045_1024x10_20230712_120049.json",
    ),
    ("OS-1-32-G_v2.1.1_1024x10", "OS-1-32-G_v2.1.1_1024x10.json"),
    ("OS-1-64_1024x10_fw20", "OS-1-64_sensor_config_reduced.json"),
    (
        "OS-2-128-U1_v2.3.0_1024x10",
        "OS-2-128-U1_v2.3.0_1024x10.json",
    ),
    (
        "OS-2-32-U0_v2.0.0_1024x10",
        "OS-2-32-U0_v2.0.0_1024x10.json",
    ),
    ("crc_test", "crc_test.json"),
    ("shot_limiting_test", "shot_limiting_test.json"),
    ("windowed_frame1", "windowed_frame1_0.json"),
    ("windowed_frame2", "windowed_frame2_0.json"),
];
