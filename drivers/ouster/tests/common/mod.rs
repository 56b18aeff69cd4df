//! Shared-data helpers for the integration tests: locate `TWINFUSE_SHARED_DATA/ouster/<file>`,
//! skip (return None, with a message) when the variable is unset, fail when a file is missing;
//! and strip Ethernet/IPv4/UDP headers from unfragmented pcap records.
#![allow(dead_code)]

use std::path::PathBuf;

use pcap_file::pcap::PcapReader;

/// `Some(path)` of a shared Ouster data file, `None` (test skipped) if the env var is unset.
pub fn shared(file: &str) -> Option<PathBuf> {
    let Some(root) = std::env::var_os("TWINFUSE_SHARED_DATA") else {
        eprintln!("TWINFUSE_SHARED_DATA unset: skipping test that needs {file}");
        return None;
    };
    let path = PathBuf::from(root).join("ouster").join(file);
    assert!(
        path.is_file(),
        "shared data file missing: {}",
        path.display()
    );
    Some(path)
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

/// All UDP datagrams of an unfragmented IPv4 capture (Ethernet link type), in file order.
/// Panics on fragments: those captures are another component's job (IP reassembly).
pub fn udp_datagrams(path: &PathBuf) -> Vec<Datagram> {
    let file = std::fs::File::open(path).unwrap();
    let mut reader = PcapReader::new(file).unwrap();
    let mut out = Vec::new();
    while let Some(pkt) = reader.next_packet() {
        let pkt = pkt.unwrap();
        let d = &pkt.data;
        if d.len() < 14 {
            continue;
        }
        let mut off = 12;
        let mut ethertype = u16::from_be_bytes([d[off], d[off + 1]]);
        off += 2;
        if ethertype == 0x8100 {
            ethertype = u16::from_be_bytes([d[off + 2], d[off + 3]]);
            off += 4;
        }
        if ethertype != 0x0800 {
            continue;
        }
        let ip = &d[off..];
        let ihl = usize::from(ip[0] & 0x0F) * 4;
        if ip[9] != 17 {
            continue;
        }
        let flags_frag = u16::from_be_bytes([ip[6], ip[7]]);
        assert!(
            flags_frag & 0x3FFF == 0,
            "{}: IPv4 fragment; use a reassembling reader",
            path.display()
        );
        let total = usize::from(u16::from_be_bytes([ip[2], ip[3]]));
        let udp = &ip[ihl..total];
        let dst_port = u16::from_be_bytes([udp[2], udp[3]]);
        out.push(Datagram {
            src: [ip[12], ip[13], ip[14], ip[15]],
            dst_port,
            payload: udp[8..].to_vec(),
        });
    }
    out
}
