//! pcap output (parsable frames, metadata and truth beside it, byte-identical reruns,
//! optional IPv4 fragmentation) and live UDP streaming over loopback.

mod common;

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use common::*;
use etherparse::{NetSlice, SlicedPacket, TransportSlice};
use pcap_file::pcap::PcapReader;
use twinfuse_sim::output::{PcapOptions, write_pcap_with};
use twinfuse_sim::{SimConfig, Simulation, Truth, stream_live, write_pcap};

struct Record {
    ts_ns: u128,
    data: Vec<u8>,
}

fn read_pcap(path: &std::path::Path) -> Vec<Record> {
    let mut r = PcapReader::new(std::fs::File::open(path).unwrap()).unwrap();
    let mut out = Vec::new();
    while let Some(p) = r.next_packet() {
        let p = p.unwrap();
        out.push(Record {
            ts_ns: p.timestamp.as_nanos(),
            data: p.data.into_owned(),
        });
    }
    out
}

#[test]
fn pcap_holds_every_packet_with_addresses_ports_and_host_times() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("demo.pcap");
    let truth = write_pcap(SimConfig::dual_os1_32_demo(), 0.12, &path).unwrap();
    let sim = Simulation::new(SimConfig::dual_os1_32_demo(), 0.12).unwrap();
    let packets = collect(&sim);
    let records = read_pcap(&path);
    assert_eq!(records.len(), packets.len());
    for (rec, pkt) in records.iter().zip(&packets) {
        let sliced = SlicedPacket::from_ethernet(&rec.data).unwrap();
        let Some(NetSlice::Ipv4(ip)) = &sliced.net else {
            panic!("not IPv4")
        };
        let Some(TransportSlice::Udp(udp)) = &sliced.transport else {
            panic!("not UDP")
        };
        let src = ip.header().source();
        assert_eq!(src, [10, 5, 0, 11 + pkt.sensor as u8]);
        assert_eq!(ip.header().destination(), [10, 5, 0, 1]);
        assert_eq!(udp.destination_port(), [7502, 7504][pkt.sensor]);
        assert_eq!(udp.payload(), &pkt.payload[..]);
        assert_eq!(rec.ts_ns, pkt.host_time_ns as u128);
    }
    // Metadata and truth beside the capture, cross-referenced.
    for (i, name) in ["os1_left", "os1_right"].iter().enumerate() {
        let meta = dir.path().join(format!("demo.{name}.json"));
        let info = twinfuse_ouster::SensorInfo::from_json(&std::fs::read_to_string(&meta).unwrap())
            .unwrap();
        assert_eq!(info.udp_port_lidar, [7502, 7504][i]);
        assert_eq!(
            truth.sensors[i].metadata_file.as_deref(),
            Some(format!("demo.{name}.json").as_str())
        );
    }
    let on_disk: Truth =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("demo.truth.json")).unwrap())
            .unwrap();
    // serde_json's default float parser may differ in the last ulp; compare structure exactly
    // and values to 1e-12.
    assert_eq!(on_disk.sensors.len(), 2);
    for (a, b) in on_disk.sensors.iter().zip(&truth.sensors) {
        assert_eq!(
            (
                &a.name,
                a.metadata_file.as_ref(),
                a.packets_sent,
                a.frames.len()
            ),
            (
                &b.name,
                b.metadata_file.as_ref(),
                b.packets_sent,
                b.frames.len()
            )
        );
        for (fa, fb) in a.frames.iter().zip(&b.frames) {
            assert_eq!(
                (fa.frame_id, fa.sensor_start_ns, fa.packets_sent),
                (fb.frame_id, fb.sensor_start_ns, fb.packets_sent)
            );
            assert!(
                (fa.true_start_s - fb.true_start_s).abs() < 1e-12
                    && (fa.vehicle_pose.x - fb.vehicle_pose.x).abs() < 1e-12
            );
        }
        assert_eq!(a.clock, b.clock);
        assert_eq!(a.vehicle_t_sensor, b.vehicle_t_sensor);
    }
    assert!(!on_disk.vehicle.is_empty() && !on_disk.objects.is_empty());
}

#[test]
fn two_runs_write_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = SimConfig::dual_os1_32_demo();
    ouster_mut(&mut cfg, 0).loss.probability = 0.05;
    let a = dir.path().join("a.pcap");
    let b = dir.path().join("b.pcap");
    write_pcap(cfg.clone(), 0.3, &a).unwrap();
    write_pcap(cfg.clone(), 0.3, &b).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let truth_text = |name: &str| {
        std::fs::read_to_string(dir.path().join(name))
            .unwrap()
            .replace("\"a.os1", "\"x.os1")
            .replace("\"b.os1", "\"x.os1")
    };
    assert_eq!(truth_text("a.truth.json"), truth_text("b.truth.json"));
    assert_eq!(
        std::fs::read(dir.path().join("a.os1_right.json")).unwrap(),
        std::fs::read(dir.path().join("b.os1_right.json")).unwrap()
    );
    // A different seed changes the noise.
    cfg.seed ^= 1;
    let c = dir.path().join("c.pcap");
    write_pcap(cfg, 0.3, &c).unwrap();
    assert_ne!(std::fs::read(&a).unwrap(), std::fs::read(&c).unwrap());
}

#[test]
fn fragmented_capture_reassembles_to_the_datagrams() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frag.pcap");
    let sim = Simulation::new(SimConfig::dual_os1_32_demo(), 0.03).unwrap();
    let opts = PcapOptions {
        fragment_mtu: Some(1500),
        ..PcapOptions::default()
    };
    write_pcap_with(&sim, &path, &opts).unwrap();
    let packets = collect(&sim);
    let records = read_pcap(&path);
    // 6400-byte payload + 8-byte UDP header in 1480-byte fragments: 5 per datagram.
    assert_eq!(records.len(), packets.len() * 5);
    for (pkt, group) in packets.iter().zip(records.chunks(5)) {
        let mut datagram = Vec::new();
        let mut id = None;
        for (k, rec) in group.iter().enumerate() {
            assert!(rec.data.len() <= 1500 + 14);
            let (ip, rest) = etherparse::Ipv4Header::from_slice(&rec.data[14..]).unwrap();
            assert_eq!(ip.header_checksum, ip.calc_header_checksum());
            assert_eq!(usize::from(ip.fragment_offset.value()) * 8, datagram.len());
            assert_eq!(ip.more_fragments, k < 4);
            assert_eq!(*id.get_or_insert(ip.identification), ip.identification);
            datagram.extend_from_slice(&rest[..usize::from(ip.total_len) - ip.header_len()]);
        }
        let (udp, payload) = etherparse::UdpHeader::from_slice(&datagram).unwrap();
        assert_eq!(udp.destination_port, pkt.port);
        assert_eq!(payload, &pkt.payload[..]);
    }
}

#[test]
fn live_stream_reaches_one_loopback_port_per_sensor() {
    let socks: Vec<UdpSocket> = (0..2)
        .map(|_| UdpSocket::bind("127.0.0.1:0").unwrap())
        .collect();
    let targets: Vec<SocketAddr> = socks.iter().map(|s| s.local_addr().unwrap()).collect();
    let duration = 0.1;
    let expected = collect(&Simulation::new(SimConfig::dual_os1_32_demo(), duration).unwrap());
    let receivers: Vec<_> = socks
        .into_iter()
        .map(|s| {
            std::thread::spawn(move || {
                s.set_read_timeout(Some(Duration::from_millis(500)))
                    .unwrap();
                let mut buf = vec![0u8; 65536];
                let mut got = Vec::new();
                while let Ok((n, from)) = s.recv_from(&mut buf) {
                    got.push((from, buf[..n].to_vec()));
                }
                got
            })
        })
        .collect();
    let stop = AtomicBool::new(false);
    let report = stream_live(
        SimConfig::dual_os1_32_demo(),
        duration,
        &targets,
        1.0,
        &stop,
    )
    .unwrap();
    assert_eq!(report.packets_sent as usize, expected.len());
    assert!(!report.stopped);
    // Paced at real time: the 0.1 s of packets take about 0.1 s of wall time.
    assert!(report.wall_s > 0.08, "{report:?}");
    for (sensor, rx) in receivers.into_iter().enumerate() {
        let got = rx.join().unwrap();
        let want: Vec<&Vec<u8>> = expected
            .iter()
            .filter(|p| p.sensor == sensor)
            .map(|p| &p.payload)
            .collect();
        // Loopback may drop under load if the receiver is descheduled; what arrives is in
        // order, unaltered, and nearly all of it.
        assert!(
            got.len() * 10 >= want.len() * 9,
            "sensor {sensor}: {} of {}",
            got.len(),
            want.len()
        );
        let mut it = want.iter();
        for (_, payload) in &got {
            assert!(
                it.any(|w| *w == payload),
                "sensor {sensor}: unexpected or reordered datagram"
            );
        }
        let sources: std::collections::HashSet<SocketAddr> = got.iter().map(|(f, _)| *f).collect();
        assert_eq!(sources.len(), 1, "one socket per sensor");
    }
}

#[test]
fn live_stream_stops_when_asked() {
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    let target = sink.local_addr().unwrap();
    let stop = AtomicBool::new(false);
    let report = std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(Duration::from_millis(200));
            stop.store(true, Ordering::Relaxed);
        });
        stream_live(
            SimConfig::dual_os1_32_demo(),
            30.0,
            &[target, target],
            1.0,
            &stop,
        )
        .unwrap()
    });
    assert!(report.stopped);
    assert!(report.wall_s < 5.0, "{report:?}");
    assert!(report.packets_sent > 0 && report.packets_sent < 30 * 2560);
}

#[test]
fn loopback_targets_use_each_sensors_metadata_port() {
    let sim = Simulation::new(SimConfig::dual_os1_32_demo(), 0.1).unwrap();
    let t = twinfuse_sim::output::loopback_targets(&sim);
    assert_eq!(
        t,
        vec![
            "127.0.0.1:7502".parse().unwrap(),
            "127.0.0.1:7504".parse::<SocketAddr>().unwrap()
        ]
    );
}
