//! Link layers of captured frames, down to the IP packet: Ethernet (with VLAN tags), Linux
//! cooked capture SLL and SLL2, raw IP and BSD loopback. etherparse slices the headers; only
//! SLL2 (which etherparse lacks) and the loopback family word are read here.

use std::net::IpAddr;

use etherparse::{EtherType, IpFragOffset, Ipv6ExtensionSlice, NetSlice, SlicedPacket};

/// The link types a capture may use (LINKTYPE_* numbers from tcpdump.org/linktypes.html).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkType {
    /// 1: Ethernet II, optionally VLAN-tagged (802.1Q / QinQ).
    Ethernet,
    /// 113: Linux cooked capture v1 (`tcpdump -i any`).
    LinuxSll,
    /// 276: Linux cooked capture v2.
    LinuxSll2,
    /// 101, and the DLT_RAW values 12 / 14 that old writers put in files: IPv4 or IPv6.
    RawIp,
    /// 228: raw IPv4. 229: raw IPv6. Both start with the IP header like `RawIp`.
    RawIpv4,
    RawIpv6,
    /// 0: BSD loopback, a 4-byte address family in the writer's byte order.
    /// 108: OpenBSD loopback, the same in network byte order.
    Loopback,
}

impl LinkType {
    pub fn from_linktype(value: u32) -> Option<Self> {
        Some(match value {
            1 => Self::Ethernet,
            113 => Self::LinuxSll,
            276 => Self::LinuxSll2,
            101 | 12 | 14 => Self::RawIp,
            228 => Self::RawIpv4,
            229 => Self::RawIpv6,
            0 | 108 => Self::Loopback,
            _ => return None,
        })
    }
}

/// Where an IP packet sits in its datagram, when it is one fragment of it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fragment {
    /// IPv4 identification (16 bits) or IPv6 fragment-header identification.
    pub id: u32,
    pub offset: IpFragOffset,
    pub more: bool,
}

/// The IP layer of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IpPacket<'a> {
    pub src: IpAddr,
    pub dst: IpAddr,
    /// Protocol of the (possibly fragmented) payload; 17 = UDP.
    pub protocol: u8,
    /// Outermost VLAN id, so that equal IP ids on two VLANs do not mix in reassembly.
    pub vlan: Option<u16>,
    pub fragment: Option<Fragment>,
    /// The IP payload (header and padding removed), or this fragment's part of it.
    pub payload: &'a [u8],
}

/// A frame whose headers do not parse.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Malformed;

const SLL2_HEADER: usize = 20;
const LOOPBACK_HEADER: usize = 4;

/// The IP packet in `frame`; `Ok(None)` for frames that carry something else (ARP, ...).
pub fn ip_packet(link: LinkType, frame: &[u8]) -> Result<Option<IpPacket<'_>>, Malformed> {
    let sliced = match link {
        LinkType::Ethernet => SlicedPacket::from_ethernet(frame),
        LinkType::LinuxSll => SlicedPacket::from_linux_sll(frame),
        LinkType::LinuxSll2 => {
            // SLL2: protocol type (u16 BE), reserved, if_index, ARPHRD, packet type,
            // address length, 8 address bytes; the payload follows at byte 20.
            let head = frame.get(..SLL2_HEADER).ok_or(Malformed)?;
            let ether_type = EtherType(u16::from_be_bytes([head[0], head[1]]));
            SlicedPacket::from_ether_type(ether_type, &frame[SLL2_HEADER..])
        }
        LinkType::RawIp | LinkType::RawIpv4 | LinkType::RawIpv6 => SlicedPacket::from_ip(frame),
        LinkType::Loopback => {
            let head = frame.get(..LOOPBACK_HEADER).ok_or(Malformed)?;
            let le = u32::from_le_bytes([head[0], head[1], head[2], head[3]]);
            let be = u32::from_be_bytes([head[0], head[1], head[2], head[3]]);
            // AF_INET is 2 everywhere; AF_INET6 is 24, 28 or 30 depending on the BSD.
            if ![2, 24, 28, 30].contains(&le.min(be)) {
                return Ok(None);
            }
            SlicedPacket::from_ip(&frame[LOOPBACK_HEADER..])
        }
    }
    .map_err(|_| Malformed)?;
    let vlan = sliced.vlan_ids().first().map(|v| v.value());
    let packet = match &sliced.net {
        Some(NetSlice::Ipv4(v4)) => {
            let h = v4.header();
            let p = v4.payload();
            IpPacket {
                src: h.source_addr().into(),
                dst: h.destination_addr().into(),
                protocol: p.ip_number.0,
                vlan,
                fragment: h.is_fragmenting_payload().then(|| Fragment {
                    id: u32::from(h.identification()),
                    offset: h.fragments_offset(),
                    more: h.more_fragments(),
                }),
                payload: p.payload,
            }
        }
        Some(NetSlice::Ipv6(v6)) => {
            let h = v6.header();
            let p = v6.payload();
            let fragment = v6
                .extensions()
                .clone()
                .into_iter()
                .find_map(|ext| match ext {
                    Ipv6ExtensionSlice::Fragment(f) if f.is_fragmenting_payload() => {
                        Some(Fragment {
                            id: f.identification(),
                            offset: f.fragment_offset(),
                            more: f.more_fragments(),
                        })
                    }
                    _ => None,
                });
            IpPacket {
                src: h.source_addr().into(),
                dst: h.destination_addr().into(),
                protocol: p.ip_number.0,
                vlan,
                fragment,
                payload: p.payload,
            }
        }
        Some(NetSlice::Arp(_)) | None => return Ok(None),
    };
    Ok(Some(packet))
}

#[cfg(test)]
mod tests {
    use super::*;
    use etherparse::{LinuxSllPacketType, PacketBuilder};

    const PAYLOAD: &[u8] = b"ouster-lidar-packet";

    fn udp_v4(builder: etherparse::PacketBuilderStep<etherparse::IpHeaders>) -> Vec<u8> {
        let b = builder.udp(40000, 7502);
        let mut out = Vec::with_capacity(b.size(PAYLOAD.len()));
        b.write(&mut out, PAYLOAD).unwrap();
        out
    }

    fn check_v4(p: IpPacket<'_>) {
        assert_eq!(p.src, IpAddr::from([10, 5, 6, 2]));
        assert_eq!(p.dst, IpAddr::from([10, 5, 6, 1]));
        assert_eq!(p.protocol, 17);
        assert_eq!(p.fragment, None);
        assert_eq!(&p.payload[8..], PAYLOAD);
    }

    #[test]
    fn ethernet_with_and_without_vlan() {
        let plain =
            udp_v4(PacketBuilder::ethernet2([1; 6], [2; 6]).ipv4([10, 5, 6, 2], [10, 5, 6, 1], 64));
        let p = ip_packet(LinkType::Ethernet, &plain).unwrap().unwrap();
        assert_eq!(p.vlan, None);
        check_v4(p);

        let tagged = udp_v4(
            PacketBuilder::ethernet2([1; 6], [2; 6])
                .single_vlan(etherparse::VlanId::try_new(42).unwrap())
                .ipv4([10, 5, 6, 2], [10, 5, 6, 1], 64),
        );
        let p = ip_packet(LinkType::Ethernet, &tagged).unwrap().unwrap();
        assert_eq!(p.vlan, Some(42));
        check_v4(p);
    }

    #[test]
    fn linux_cooked_v1_and_v2_raw_and_loopback() {
        let sll =
            udp_v4(
                PacketBuilder::linux_sll(LinuxSllPacketType::HOST, 6, [1, 2, 3, 4, 5, 6, 0, 0])
                    .ipv4([10, 5, 6, 2], [10, 5, 6, 1], 64),
            );
        check_v4(ip_packet(LinkType::LinuxSll, &sll).unwrap().unwrap());

        let raw = udp_v4(PacketBuilder::ipv4([10, 5, 6, 2], [10, 5, 6, 1], 64));
        check_v4(ip_packet(LinkType::RawIp, &raw).unwrap().unwrap());
        check_v4(ip_packet(LinkType::RawIpv4, &raw).unwrap().unwrap());

        let mut sll2 = vec![0x08, 0x00, 0, 0, 0, 0, 0, 3, 0, 1, 0, 6];
        sll2.extend_from_slice(&[1, 2, 3, 4, 5, 6, 0, 0]);
        sll2.extend_from_slice(&raw);
        check_v4(ip_packet(LinkType::LinuxSll2, &sll2).unwrap().unwrap());

        for family in [[2, 0, 0, 0], [0, 0, 0, 2]] {
            let mut lo = family.to_vec();
            lo.extend_from_slice(&raw);
            check_v4(ip_packet(LinkType::Loopback, &lo).unwrap().unwrap());
        }
        let mut other = vec![0, 0, 0, 7];
        other.extend_from_slice(&raw);
        assert_eq!(ip_packet(LinkType::Loopback, &other), Ok(None));
    }

    #[test]
    fn ipv6_udp() {
        let b = PacketBuilder::ethernet2([1; 6], [2; 6])
            .ipv6([0xfe; 16], [0xfd; 16], 64)
            .udp(1, 7513);
        let mut out = Vec::new();
        b.write(&mut out, PAYLOAD).unwrap();
        let p = ip_packet(LinkType::Ethernet, &out).unwrap().unwrap();
        assert_eq!(p.src, IpAddr::from([0xfe; 16]));
        assert_eq!(p.protocol, 17);
        assert_eq!(&p.payload[8..], PAYLOAD);
    }

    #[test]
    fn garbage_and_non_ip() {
        assert_eq!(ip_packet(LinkType::Ethernet, &[0u8; 5]), Err(Malformed));
        assert_eq!(ip_packet(LinkType::LinuxSll2, &[0u8; 19]), Err(Malformed));
        assert_eq!(ip_packet(LinkType::RawIp, &[0x45, 0, 0]), Err(Malformed));
        // An Ethernet frame with an unknown ether type carries no IP packet.
        let mut frame = vec![0u8; 12];
        frame.extend_from_slice(&[0x88, 0xb5, 1, 2, 3]);
        assert_eq!(ip_packet(LinkType::Ethernet, &frame), Ok(None));
        assert_eq!(LinkType::from_linktype(105), None);
        assert_eq!(LinkType::from_linktype(276), Some(LinkType::LinuxSll2));
    }
}
