//! Capture replay through `twinfuse::ingest`: real Ouster captures (TWINFUSE_SHARED_DATA) for
//! counts and sizes per port, IP reassembly and truncation; captures the tests write
//! themselves (pcap and pcapng, several link types, fragments, garbage) for the rest.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use std::time::Duration;

use etherparse::{
    EtherType, Ethernet2Header, IpFragOffset, IpNumber, Ipv4Header, Ipv6FragmentHeader, Ipv6Header,
    LinuxSllPacketType, PacketBuilder, UdpHeader,
};
use pcap_file::DataLink;
use pcap_file::pcap::{PcapHeader, PcapPacket, PcapWriter};
use pcap_file::pcapng::PcapNgWriter;
use pcap_file::pcapng::blocks::enhanced_packet::EnhancedPacketBlock;
use pcap_file::pcapng::blocks::interface_description::{
    InterfaceDescriptionBlock, InterfaceDescriptionOption,
};
use pcap_file::pcapng::blocks::simple_packet::SimplePacketBlock;
use twinfuse::ingest::records::RecordError;
use twinfuse::ingest::{CaptureReader, Datagram, DatagramOrigin, ReassemblyConfig};
use twinfuse::time::Timestamp;

mod common;

/// `Some(path)` of a shared Ouster capture; `None` (skip) when the variable is unset.
fn shared(file: &str) -> Option<PathBuf> {
    common::shared_data(&format!("ouster/{file}"))
}

/// ((destination port, datagram size), count) per port of one capture.
type PortCounts<'a> = &'a [((u16, usize), usize)];

fn read_all(path: &Path) -> (Vec<Datagram>, CaptureReader) {
    let mut r = CaptureReader::open(path).unwrap();
    let mut out = Vec::new();
    while let Some(d) = r.next_datagram() {
        out.push(d.unwrap_or_else(|e| panic!("{e}")));
    }
    (out, r)
}

/// (destination port, payload bytes) -> datagram count.
fn per_port(datagrams: &[Datagram]) -> BTreeMap<(u16, usize), usize> {
    let mut m = BTreeMap::new();
    for d in datagrams {
        *m.entry((d.dst.port(), d.payload.len())).or_default() += 1;
    }
    m
}

#[test]
fn real_captures_counts_and_sizes_per_port() {
    // From the data README: lidar packets / IMU packets, lidar packet bytes, ports from
    // the metadata (IMU packets are 48 bytes, LEGACY).
    let cases: &[(&str, PortCounts)] = &[
        ("OS-1-32-G_v2.1.1_1024x10.pcap", &[((7502, 6464), 64)]),
        (
            "OS-1-64_1024x10_fw20.pcap",
            &[((7502, 12608), 64), ((7503, 48), 11)],
        ),
        (
            "OS-2-128-U1_v2.3.0_1024x10.pcap",
            &[((7502, 24832), 64), ((7503, 48), 10)],
        ),
        (
            "OS-0-32-U1_v2.2.0_1024x10.pcap",
            &[((7502, 8448), 64), ((7503, 48), 10)],
        ),
        ("crc_test.pcap", &[((7502, 8448), 34), ((7503, 48), 10)]),
        (
            "OS-1-128_767798045_1024x10_20230712_120049.pcap",
            &[((7502, 16640), 8), ((7503, 48), 2)],
        ),
        ("shot_limiting_test.pcap", &[((7702, 24832), 1)]),
        (
            "windowed_frame2.pcap",
            &[((7503, 48), 10), ((53750, 8448), 15)],
        ),
        (
            "imu_zm_no_lidar.pcap",
            &[((7513, 452), 8), ((7514, 680), 1)],
        ),
        (
            "same_ports_legacy.pcap",
            &[((7502, 12608), 1), ((7502, 24896), 1)],
        ),
        ("duplicate_id.pcap", &[((34636, 8448), 1)]),
    ];
    for (file, expected) in cases {
        let Some(path) = shared(file) else { return };
        let (datagrams, reader) = read_all(&path);
        let expected: BTreeMap<(u16, usize), usize> = expected.iter().copied().collect();
        assert_eq!(per_port(&datagrams), expected, "{file}");
        let s = reader.stats();
        assert_eq!((s.malformed, s.not_udp, s.snapped), (0, 0, 0), "{file}");
        assert_eq!(reader.bytes_read(), reader.total_bytes().unwrap(), "{file}");
    }
}

#[test]
fn same_port_sensors_differ_by_source() {
    let Some(path) = shared("same_ports_nonlegacy.pcap") else {
        return;
    };
    let (datagrams, _) = read_all(&path);
    let mut by_source: BTreeMap<(IpAddr, usize), usize> = BTreeMap::new();
    for d in &datagrams {
        assert_eq!(d.dst.port(), 7502);
        *by_source.entry((d.src.ip(), d.payload.len())).or_default() += 1;
    }
    let a: IpAddr = Ipv4Addr::new(169, 254, 92, 158).into();
    let b: IpAddr = Ipv4Addr::new(169, 254, 238, 111).into();
    let expected = BTreeMap::from([((a, 48), 1), ((a, 16640), 1), ((b, 48), 1), ((b, 16640), 1)]);
    assert_eq!(by_source, expected);
}

#[test]
fn duplicate_id_reassembles_the_real_datagram() {
    let Some(path) = shared("duplicate_id.pcap") else {
        return;
    };
    let (datagrams, reader) = read_all(&path);
    assert_eq!(datagrams.len(), 1);
    let d = &datagrams[0];
    assert_eq!((d.dst.port(), d.payload.len()), (34636, 8448));
    let r = reader.stats().reassembly;
    assert_eq!((r.fragments, r.reassembled, r.timed_out), (7, 1, 1));
    assert_eq!((r.overlaps, r.incomplete_at_end), (0, 0));

    // Decode it: first and last column (first and last fragment) match the golden values.
    let meta = std::fs::read_to_string(path.with_extension("json")).unwrap();
    let info = twinfuse_ouster::SensorInfo::from_json(&meta).unwrap();
    let fmt = twinfuse_ouster::PacketFormat::new(&info).unwrap();
    let p = twinfuse_ouster::packet::LidarPacket::new_checked(&d.payload[..], &fmt).unwrap();
    assert_eq!(p.frame_id(), 1778);
    assert_eq!(p.column_measurement_id(0), 432);
    assert_eq!(p.column_measurement_id(15), 447);
    assert_eq!(p.column_timestamp(0), 1_697_084_629_342_350_336);
    assert_eq!(p.column_timestamp(15), 1_697_084_629_343_806_208);
    let (mut cols, mut px) = (Vec::new(), Vec::new());
    p.parse_into(&mut cols, &mut px);
    let range_sum: u64 = px.iter().map(|x| u64::from(x.range_mm)).sum();
    assert_eq!(range_sum, 68_317_528);
}

#[test]
fn fragmented_capture_equals_the_unfragmented_one() {
    let Some(plain) = shared("OS-1-32-G_v2.1.1_1024x10.pcap") else {
        return;
    };
    let Some(frag) = shared("derived_OS-1-32-G_v2.1.1_1024x10_mtu1500_fragmented.pcap") else {
        return;
    };
    let (a, _) = read_all(&plain);
    let (b, rb) = read_all(&frag);
    assert_eq!(a.len(), 64);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.src, x.dst), (y.src, y.dst));
        assert!(x.payload == y.payload, "payloads differ");
    }
    let r = rb.stats().reassembly;
    let lost = r.timed_out + r.pool_evicted + r.incomplete_at_end + r.overlaps;
    assert_eq!((r.fragments, r.reassembled, lost), (320, 64, 0));
}

#[test]
fn truncated_capture_yields_all_datagrams_then_names_the_cut() {
    let Some(path) = shared("OS-1-32-G_v2.1.1_1024x10.pcap") else {
        return;
    };
    let (full, mut reader) = read_all(&path);
    let Some(DatagramOrigin::Capture { offset: last, .. }) = reader.origin().cloned() else {
        panic!("no origin");
    };
    assert!(reader.next_datagram().is_none());
    let bytes = std::fs::read(&path).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cut = dir.path().join("cut.pcap");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();

    let mut r = CaptureReader::open(&cut).unwrap();
    let mut got = Vec::new();
    let err = loop {
        match r.next_datagram() {
            Some(Ok(d)) => got.push(d),
            Some(Err(e)) => break e,
            None => panic!("no truncation error"),
        }
    };
    assert_eq!(got.len(), full.len() - 1);
    assert!(got.iter().zip(&full).all(|(a, b)| a == b));
    assert_eq!(err.offset(), last);
    let msg = err.to_string();
    assert!(
        msg.contains("cut.pcap") && msg.contains(&last.to_string()),
        "{msg}"
    );
    assert!(
        r.next_datagram().is_none(),
        "reader finished after the error"
    );
}

// ---- captures written by the tests ----

const SRC: [u8; 4] = [10, 5, 6, 101];
const DST: [u8; 4] = [10, 5, 6, 1];

fn eth_udp(src_port: u16, dst_port: u16, payload: &[u8]) -> Vec<u8> {
    let b = PacketBuilder::ethernet2([2; 6], [4; 6])
        .ipv4(SRC, DST, 64)
        .udp(src_port, dst_port);
    let mut out = Vec::new();
    b.write(&mut out, payload).unwrap();
    out
}

/// Ethernet frames of one UDP datagram cut into IPv4 fragments of at most `mtu` bytes.
fn eth_fragments(id: u16, dst_port: u16, payload: &[u8], mtu: usize) -> Vec<Vec<u8>> {
    let mut segment = UdpHeader::without_ipv4_checksum(40000, dst_port, payload.len())
        .unwrap()
        .to_bytes()
        .to_vec();
    segment.extend_from_slice(payload);
    let step = (mtu - Ipv4Header::MIN_LEN) / 8 * 8;
    let eth = Ethernet2Header {
        source: [2; 6],
        destination: [4; 6],
        ether_type: EtherType::IPV4,
    };
    segment
        .chunks(step)
        .enumerate()
        .map(|(i, chunk)| {
            let mut ip = Ipv4Header::new(chunk.len() as u16, 64, IpNumber::UDP, SRC, DST).unwrap();
            ip.identification = id;
            ip.more_fragments = (i + 1) * step < segment.len();
            ip.fragment_offset = IpFragOffset::try_new((i * step / 8) as u16).unwrap();
            ip.header_checksum = ip.calc_header_checksum();
            let mut frame = eth.to_bytes().to_vec();
            frame.extend_from_slice(&ip.to_bytes());
            frame.extend_from_slice(chunk);
            frame
        })
        .collect()
}

fn pcap_bytes(datalink: DataLink, frames: &[(Duration, Vec<u8>)]) -> Vec<u8> {
    let header = PcapHeader {
        datalink,
        ..Default::default()
    };
    let mut w = PcapWriter::with_header(Vec::new(), header).unwrap();
    for (t, f) in frames {
        w.write_packet(&PcapPacket::new(*t, f.len() as u32, f))
            .unwrap();
    }
    w.into_writer()
}

fn read_bytes(bytes: Vec<u8>) -> (Vec<Datagram>, CaptureReader<Cursor<Vec<u8>>>) {
    let n = bytes.len() as u64;
    let mut r = CaptureReader::from_reader(
        Cursor::new(bytes),
        "mem.pcap",
        Some(n),
        ReassemblyConfig::default(),
    )
    .unwrap();
    let mut out = Vec::new();
    while let Some(d) = r.next_datagram() {
        out.push(d.unwrap());
    }
    (out, r)
}

fn payload(n: usize, seed: u8) -> Vec<u8> {
    (0..n).map(|i| (i as u8).wrapping_mul(7) ^ seed).collect()
}

#[test]
fn interleaved_out_of_order_fragments_of_large_datagrams() {
    let big = payload(33_000, 1);
    let other = payload(8448, 2);
    let mut a = eth_fragments(0x1234, 7502, &big, 1500);
    let b = eth_fragments(0x1235, 7503, &other, 1500);
    a.swap(0, 5);
    let dup = a[3].clone();
    a.insert(7, dup);
    let mut frames = Vec::new();
    for (i, f) in a.into_iter().enumerate() {
        frames.push(f);
        if let Some(g) = b.get(i) {
            frames.push(g.clone());
        }
    }
    let t0 = Duration::from_secs(1_700_000_000);
    let timed: Vec<(Duration, Vec<u8>)> = frames
        .into_iter()
        .enumerate()
        .map(|(i, f)| (t0 + Duration::from_micros(i as u64 * 10), f))
        .collect();
    let (got, r) = read_bytes(pcap_bytes(DataLink::ETHERNET, &timed));
    assert_eq!(got.len(), 2);
    let (d_other, d_big) = (&got[0], &got[1]);
    assert!(d_big.payload == big && d_other.payload == other);
    assert_eq!(d_big.dst, SocketAddr::from((DST, 7502)));
    assert_eq!(d_big.src, SocketAddr::from((SRC, 40000)));
    let r = r.stats().reassembly;
    assert_eq!((r.reassembled, r.duplicates), (2, 1));
}

#[test]
fn ipv6_fragments_on_a_raw_ip_link() {
    let src = [0xfe, 0x80, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x11];
    let dst = [0xfe, 0x80, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x22];
    let data = payload(5000, 3);
    let mut segment = UdpHeader::without_ipv4_checksum(7000, 7513, data.len())
        .unwrap()
        .to_bytes()
        .to_vec();
    segment.extend_from_slice(&data);
    let step = 1232; // multiple of 8
    let t = Duration::from_secs(1_700_000_000);
    let frames: Vec<(Duration, Vec<u8>)> = segment
        .chunks(step)
        .enumerate()
        .rev()
        .map(|(i, chunk)| {
            let frag = Ipv6FragmentHeader::new(
                IpNumber::UDP,
                IpFragOffset::try_new((i * step / 8) as u16).unwrap(),
                (i + 1) * step < segment.len(),
                0xdead_beef,
            );
            let ip = Ipv6Header {
                payload_length: (Ipv6FragmentHeader::LEN + chunk.len()) as u16,
                next_header: IpNumber::IPV6_FRAGMENTATION_HEADER,
                hop_limit: 64,
                source: src,
                destination: dst,
                ..Default::default()
            };
            let mut f = ip.to_bytes().to_vec();
            f.extend_from_slice(&frag.to_bytes());
            f.extend_from_slice(chunk);
            (t, f)
        })
        .collect();
    let (got, r) = read_bytes(pcap_bytes(DataLink::RAW, &frames));
    assert_eq!(got.len(), 1);
    assert!(got[0].payload == data);
    assert_eq!(got[0].src, SocketAddr::from((src, 7000)));
    assert_eq!(got[0].dst, SocketAddr::from((dst, 7513)));
    assert_eq!(r.stats().reassembly.reassembled, 1);
}

#[test]
fn garbage_and_foreign_frames_are_counted_not_fatal() {
    let t = Duration::from_secs(1_700_000_000);
    let tcp = {
        let b = PacketBuilder::ethernet2([2; 6], [4; 6])
            .ipv4(SRC, DST, 64)
            .tcp(1, 2, 3, 4);
        let mut out = Vec::new();
        b.write(&mut out, b"x").unwrap();
        out
    };
    let mut arp = vec![0xff; 12];
    arp.extend_from_slice(&[0x08, 0x06]);
    arp.extend_from_slice(&[0; 28]);
    let mut cut_udp = eth_udp(1, 7502, &payload(100, 0));
    cut_udp.truncate(60); // IP total length says more than the frame holds
    let frames = vec![
        (t, eth_udp(1, 7502, b"first")),
        (t, b"\x01\x02garbage".to_vec()),
        (t, tcp),
        (t, arp),
        (t, cut_udp),
        (t + Duration::from_nanos(1000), eth_udp(1, 7503, b"last")),
    ];
    let (got, r) = read_bytes(pcap_bytes(DataLink::ETHERNET, &frames));
    let payloads: Vec<&[u8]> = got.iter().map(|d| &d.payload[..]).collect();
    assert_eq!(payloads, [&b"first"[..], &b"last"[..]]);
    let s = r.stats();
    assert_eq!(
        (s.records, s.datagrams, s.malformed, s.not_udp),
        (6, 2, 2, 2)
    );
    // pcap record time, UTC -> TAI
    let utc_ns = 1_700_000_000 * 1_000_000_000 + 1000;
    assert_eq!(got[1].host_rx, Timestamp::from_unix_utc_ns(utc_ns));
    let Some(DatagramOrigin::Capture { record, offset, .. }) = r.origin() else {
        panic!("no origin")
    };
    assert_eq!(*record, 6);
    assert_eq!(*offset, r.bytes_read() - 16 - frames[5].1.len() as u64);
}

#[test]
fn unsupported_link_type_is_counted() {
    let t = Duration::from_secs(1);
    let (got, r) = read_bytes(pcap_bytes(DataLink::IEEE802_11, &[(t, vec![0; 40])]));
    assert!(got.is_empty());
    assert_eq!(r.stats().unsupported_link, 1);
}

#[test]
fn corrupt_record_length_is_an_error_at_its_offset() {
    let t = Duration::from_secs(1);
    let mut bytes = pcap_bytes(
        DataLink::ETHERNET,
        &[(t, eth_udp(1, 2, b"a")), (t, eth_udp(1, 2, b"b"))],
    );
    let second = 24 + 16 + eth_udp(1, 2, b"a").len();
    bytes[second + 8..second + 12].copy_from_slice(&[0x7f, 0xff, 0xff, 0x7f]); // huge in either byte order
    let n = bytes.len() as u64;
    let mut r =
        CaptureReader::from_reader(Cursor::new(bytes), "bad.pcap", Some(n), Default::default())
            .unwrap();
    assert_eq!(r.next_datagram().unwrap().unwrap().payload, b"a");
    let e = r.next_datagram().unwrap().unwrap_err();
    assert!(matches!(e.error, RecordError::TooLarge { .. }), "{e}");
    assert_eq!(e.offset(), second as u64);
    assert!(r.next_datagram().is_none());
}

#[test]
fn pcapng_with_ethernet_sll2_and_raw_ip_interfaces() {
    let raw_ip = {
        let b = PacketBuilder::ipv4(SRC, DST, 64).udp(5, 7502);
        let mut out = Vec::new();
        b.write(&mut out, b"raw").unwrap();
        out
    };
    let mut sll2 = vec![
        0x08, 0x00, 0, 0, 0, 0, 0, 2, 0, 1, 0, 6, 2, 2, 2, 2, 2, 2, 0, 0,
    ];
    sll2.extend_from_slice(&raw_ip);
    let sll = {
        let b = PacketBuilder::linux_sll(LinuxSllPacketType::HOST, 6, [0; 8])
            .ipv4(SRC, DST, 64)
            .udp(5, 7502);
        let mut out = Vec::new();
        b.write(&mut out, b"sll").unwrap();
        out
    };
    let mut w = PcapNgWriter::new(Vec::new()).unwrap();
    let mut eth_if = InterfaceDescriptionBlock::new(DataLink::ETHERNET, 0xffff);
    eth_if
        .options
        .push(InterfaceDescriptionOption::IfTsResol(9));
    w.write_pcapng_block(eth_if).unwrap();
    // No if_tsresol: microseconds, the pcapng default.
    w.write_pcapng_block(InterfaceDescriptionBlock::new(DataLink::LINUX_SLL2, 0xffff))
        .unwrap();
    w.write_pcapng_block(InterfaceDescriptionBlock::new(DataLink::RAW, 0xffff))
        .unwrap();
    w.write_pcapng_block(InterfaceDescriptionBlock::new(DataLink::LINUX_SLL, 0xffff))
        .unwrap();
    let epb = |interface_id: u32, ticks: u64, data: &[u8]| EnhancedPacketBlock {
        interface_id,
        timestamp: Duration::from_nanos(ticks),
        original_len: data.len() as u32,
        data: data.to_vec().into(),
        options: vec![],
    };
    let t_ns = 1_700_000_000_123_456_789u64;
    w.write_pcapng_block(epb(0, t_ns, &eth_udp(5, 7502, b"eth")))
        .unwrap();
    w.write_pcapng_block(epb(1, t_ns / 1000, &sll2)).unwrap();
    w.write_pcapng_block(epb(2, t_ns / 1000 + 1, &raw_ip))
        .unwrap();
    w.write_pcapng_block(epb(3, t_ns / 1000 + 2, &sll)).unwrap();
    // A simple packet block: interface 0, no time of its own (takes the previous one's).
    let spb_frame = eth_udp(5, 7502, b"spb");
    let spb = SimplePacketBlock {
        original_len: spb_frame.len() as u32,
        data: spb_frame.into(),
    };
    w.write_pcapng_block(spb).unwrap();
    let bytes = w.into_inner();

    let (got, r) = read_bytes(bytes);
    assert_eq!(r.format(), twinfuse::ingest::records::CaptureFormat::PcapNg);
    let payloads: Vec<&[u8]> = got.iter().map(|d| &d.payload[..]).collect();
    assert_eq!(payloads, [&b"eth"[..], b"raw", b"raw", b"sll", b"spb"]);
    let utc = |ns: u64| Timestamp::from_unix_utc_ns(ns as i64);
    assert_eq!(got[0].host_rx, utc(t_ns));
    assert_eq!(got[1].host_rx, utc(t_ns / 1000 * 1000));
    assert_eq!(got[2].host_rx, utc((t_ns / 1000 + 1) * 1000));
    assert_eq!(got[4].host_rx, got[3].host_rx);
    assert!(got.iter().all(|d| d.dst == SocketAddr::from((DST, 7502))));
    let s = r.stats();
    assert_eq!((s.records, s.malformed), (5, 0));
}
