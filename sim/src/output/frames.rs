//! Ethernet II / IPv4 / UDP framing of simulated datagrams for captures, unfragmented
//! (as on loopback or jumbo-frame links) or split into IPv4 fragments at a given MTU.

use etherparse::{EtherType, Ethernet2Header, IpFragOffset, IpNumber, Ipv4Header, UdpHeader};

use crate::SimError;

/// Addresses of one datagram on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Endpoints {
    pub src_mac: [u8; 6],
    pub dst_mac: [u8; 6],
    pub src_ip: [u8; 4],
    pub dst_ip: [u8; 4],
    pub src_port: u16,
    pub dst_port: u16,
}

/// Locally administered MAC derived from an IPv4 address (02:00:a.b.c.d).
pub fn mac_for(ip: [u8; 4]) -> [u8; 6] {
    [0x02, 0x00, ip[0], ip[1], ip[2], ip[3]]
}

const TTL: u8 = 64;

/// Builds the Ethernet frames carrying `payload`: one frame, or IPv4 fragments whose IP
/// packets are at most `mtu` bytes. `ip_id` is the IPv4 identification shared by the
/// fragments. Frames are appended to `out`.
pub fn build_frames(
    ep: &Endpoints,
    ip_id: u16,
    payload: &[u8],
    mtu: Option<usize>,
    out: &mut Vec<Vec<u8>>,
) -> Result<(), SimError> {
    let err = |reason: String| SimError::Frame {
        len: payload.len(),
        reason,
    };
    let udp_len = UdpHeader::LEN + payload.len();
    let mut ip = Ipv4Header::new(
        u16::try_from(udp_len).map_err(|_| err("UDP datagram over 65535 bytes".into()))?,
        TTL,
        IpNumber::UDP,
        ep.src_ip,
        ep.dst_ip,
    )
    .map_err(|e| err(e.to_string()))?;
    ip.identification = ip_id;
    let udp = UdpHeader::with_ipv4_checksum(ep.src_port, ep.dst_port, &ip, payload)
        .map_err(|e| err(e.to_string()))?;
    let eth = Ethernet2Header {
        source: ep.src_mac,
        destination: ep.dst_mac,
        ether_type: EtherType::IPV4,
    };
    let max_ip_payload = mtu.map(|m| m.saturating_sub(Ipv4Header::MIN_LEN) & !7);
    match max_ip_payload {
        Some(chunk) if udp_len > chunk => {
            if chunk == 0 {
                return Err(err(format!("MTU {mtu:?} leaves no room for a fragment")));
            }
            // The fragmented unit is the whole UDP datagram (header + payload).
            let mut datagram = Vec::with_capacity(udp_len);
            datagram.extend_from_slice(&udp.to_bytes());
            datagram.extend_from_slice(payload);
            for (i, part) in datagram.chunks(chunk).enumerate() {
                let offset = i * chunk;
                let mut h = ip.clone();
                h.dont_fragment = false;
                h.more_fragments = offset + part.len() < udp_len;
                h.fragment_offset =
                    IpFragOffset::try_new((offset / 8) as u16).map_err(|e| err(e.to_string()))?;
                h.set_payload_len(part.len())
                    .map_err(|e| err(e.to_string()))?;
                let mut frame =
                    Vec::with_capacity(Ethernet2Header::LEN + h.header_len() + part.len());
                frame.extend_from_slice(&eth.to_bytes());
                h.write(&mut frame).map_err(|e| err(e.to_string()))?;
                frame.extend_from_slice(part);
                out.push(frame);
            }
        }
        _ => {
            let mut frame = Vec::with_capacity(Ethernet2Header::LEN + ip.header_len() + udp_len);
            frame.extend_from_slice(&eth.to_bytes());
            ip.write(&mut frame).map_err(|e| err(e.to_string()))?;
            frame.extend_from_slice(&udp.to_bytes());
            frame.extend_from_slice(payload);
            out.push(frame);
        }
    }
    Ok(())
}
