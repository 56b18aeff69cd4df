//! UDP payloads of an unfragmented Ethernet/IPv4 capture, read into memory for the decode
//! benches (the Ouster one and drivers/livox's, which includes this file by path).

use std::path::Path;

use pcap_file::pcap::PcapReader;

/// Every UDP payload of `path` in capture order; empty when the file cannot be read.
pub fn udp_payloads(path: &Path) -> Vec<Vec<u8>> {
    let Ok(file) = std::fs::File::open(path) else {
        return Vec::new();
    };
    let Ok(mut reader) = PcapReader::new(file) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    while let Some(Ok(pkt)) = reader.next_packet() {
        let d = &pkt.data;
        if d.len() < 42 || d[12..14] != [0x08, 0x00] || d[23] != 17 {
            continue;
        }
        let ihl = usize::from(d[14] & 0x0F) * 4;
        let total = usize::from(u16::from_be_bytes([d[16], d[17]]));
        if let Some(udp) = d.get(14 + ihl..14 + total) {
            out.push(udp[8..].to_vec());
        }
    }
    out
}
