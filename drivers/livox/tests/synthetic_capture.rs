//! The synthetic all-types capture (control frames + data types 0-8 x timestamp types
//! 0/1/3/4, Avia timing) against the reference decoder's expected decode; every frame and
//! packet re-emitted byte for byte; the connection state machine reproduces the capture's
//! host frames when fed the capture's device frames.

mod common;

use core::net::Ipv4Addr;
use core::time::Duration;

use serde_json::Value;
use twinfuse_livox::{
    ClockKind, CmdType, Connection, ConnectionConfig, DataPacket, Decoded, DeviceType, Event,
    FrameRepr, IntervalSource, Message, PointBuffer, PointDecoder, Push, RawReturn, Reply, Request,
    State, emit_imu, emit_points,
};

fn load() -> Option<(Vec<common::Datagram>, Vec<Value>)> {
    let pcap = common::shared(common::SYNTH_PCAP)?;
    let exp = common::shared(common::SYNTH_EXPECTED)?;
    let d = common::udp_datagrams(&pcap);
    let e = common::expected(&exp);
    assert_eq!((d.len(), e.len()), (46, 46));
    Some((d, e))
}

fn check_control(e: &Value, bytes: &[u8], ctx: &str) {
    let frame = FrameRepr::parse_bytes(bytes).unwrap();
    assert_eq!(
        u64::from(u8::from(frame.cmd_type)),
        common::u64_of(e, "cmd_type"),
        "{ctx}"
    );
    assert_eq!(u64::from(frame.seq), common::u64_of(e, "seq"), "{ctx}");
    assert_eq!(
        u64::from(frame.cmd_set),
        common::u64_of(e, "cmd_set"),
        "{ctx}"
    );
    assert_eq!(
        u64::from(frame.cmd_id),
        common::u64_of(e, "cmd_id"),
        "{ctx}"
    );
    assert_eq!(bytes.len() as u64, common::u64_of(e, "length"), "{ctx}");
    assert_eq!(
        common::hex(frame.payload),
        e["data_hex"].as_str().unwrap(),
        "{ctx}"
    );
    let msg = Message::parse(&frame).unwrap();
    match e["cmd_name"].as_str().unwrap() {
        "broadcast" => {
            let Message::Push(Push::Broadcast(b)) = msg else {
                panic!("{ctx}: {msg:?}")
            };
            assert_eq!(b.code.as_str(), e["broadcast_code"].as_str(), "{ctx}");
            assert_eq!(
                u64::from(u8::from(b.device_type)),
                common::u64_of(e, "dev_type")
            );
            assert_eq!(b.device_type, DeviceType::Avia);
        }
        "handshake" if frame.cmd_type == CmdType::Cmd => {
            let Message::Request(Request::Handshake(h)) = msg else {
                panic!("{ctx}: {msg:?}")
            };
            assert_eq!(
                h.host_ip.to_string(),
                e["host_ip"].as_str().unwrap(),
                "{ctx}"
            );
            assert_eq!(u64::from(h.data_port), common::u64_of(e, "data_port"));
            assert_eq!(u64::from(h.cmd_port), common::u64_of(e, "cmd_port"));
            assert_eq!(u64::from(h.imu_port), common::u64_of(e, "imu_port"));
        }
        "heartbeat" if frame.cmd_type == CmdType::Ack => {
            let Message::Reply(Reply::Heartbeat(h)) = msg else {
                panic!("{ctx}: {msg:?}")
            };
            assert_eq!(u64::from(u8::from(h.ret)), common::u64_of(e, "ret_code"));
            assert_eq!(
                u64::from(u8::from(h.work_state)),
                common::u64_of(e, "work_state")
            );
            assert_eq!(u64::from(h.feature), common::u64_of(e, "feature"));
            assert_eq!(
                h.status_code().map(|s| u64::from(s.0)),
                Some(common::u64_of(e, "status_code"))
            );
        }
        "lidar_set_utc_sync" if frame.cmd_type == CmdType::Cmd => {
            let Message::Request(Request::SetUtcTime(u)) = msg else {
                panic!("{ctx}: {msg:?}")
            };
            let utc = &e["utc"];
            assert_eq!(u64::from(u.year) + 2000, common::u64_of(utc, "year"));
            assert_eq!(u64::from(u.month), common::u64_of(utc, "month"));
            assert_eq!(u64::from(u.day), common::u64_of(utc, "day"));
            assert_eq!(u64::from(u.hour), common::u64_of(utc, "hour"));
            assert_eq!(u64::from(u.us_in_hour), common::u64_of(utc, "us_in_hour"));
        }
        "abnormal_push" => {
            let Message::Push(Push::AbnormalStatus(s)) = msg else {
                panic!("{ctx}: {msg:?}")
            };
            assert_eq!(s.0, 0x4000_0200);
            assert!(s.pps_ok());
        }
        _ => assert!(!matches!(msg, Message::Unknown { .. }), "{ctx}: {msg:?}"),
    }
}

#[test]
fn every_datagram_matches_the_reference_decode() {
    let Some((datagrams, expected)) = load() else {
        return;
    };
    let mut dec = PointDecoder::new(DeviceType::Avia, IntervalSource::Nominal);
    let mut points = PointBuffer::new();
    let mut control = 0;
    let mut clocks = Vec::new();
    for (i, (d, e)) in datagrams.iter().zip(&expected).enumerate() {
        let ctx = format!("datagram {i}");
        match e["kind"].as_str().unwrap() {
            "sdk1_ctrl" => {
                control += 1;
                check_control(e, &d.payload, &ctx);
            }
            "sdk1_data" => {
                let decoded = dec.decode(&d.payload, &mut points).unwrap();
                let time = match decoded {
                    Decoded::Points(p) => p.time,
                    Decoded::Imu { time, .. } => time,
                };
                clocks.push(time.clock);
                common::check_data(e, &d.payload, &decoded, &points, &ctx);
            }
            k => panic!("{ctx}: kind {k}"),
        }
    }
    assert_eq!(control, 10);
    let kinds = [
        ClockKind::FreeRunning,
        ClockKind::Ptp,
        ClockKind::GpsUtc,
        ClockKind::PpsSubsecond,
    ];
    for (i, c) in clocks.iter().enumerate() {
        assert_eq!(*c, kinds[i % 4], "data packet {i}");
    }
    let s = dec.stats();
    assert_eq!(s.by_data_type, [4; 9]);
    assert_eq!(s.by_timestamp_type, [9, 9, 0, 9, 9]);
    assert_eq!(s.errors.total(), 0);
}

#[test]
fn parse_then_emit_reproduces_every_datagram() {
    let Some((datagrams, expected)) = load() else {
        return;
    };
    let mut out = vec![0u8; 1500];
    for (i, (d, e)) in datagrams.iter().zip(&expected).enumerate() {
        let n = if e["kind"] == "sdk1_ctrl" {
            let (seq, msg) = Message::parse_bytes(&d.payload).unwrap();
            msg.emit(seq, &mut out).unwrap()
        } else {
            let pkt = DataPacket::new_checked(&d.payload[..]).unwrap();
            let header = pkt.header();
            if header.data_type.is_imu() {
                emit_imu(&header, &pkt.imu().unwrap(), &mut out).unwrap()
            } else {
                let r: Vec<RawReturn> = pkt.raw_returns().unwrap().map(|r| r.ret).collect();
                emit_points(&header, &r, &mut out).unwrap()
            }
        };
        assert_eq!(&out[..n], &d.payload[..], "datagram {i}");
    }
}

/// Feeds the capture's device frames (broadcast, ACKs, push) to a `Connection` configured
/// like the capture's host; the frames it sends are the capture's host frames, byte for byte.
#[test]
fn connection_reproduces_the_host_side() {
    let Some((datagrams, _)) = load() else {
        return;
    };
    let host = |i: usize| &datagrams[i].payload[..];
    let mut conn = Connection::new(ConnectionConfig::new(Ipv4Addr::new(192, 168, 1, 50), 1));
    let mut t = Duration::from_millis(400);
    let step = Duration::from_micros(400);
    let mut sent = Vec::new();
    let mut events = Vec::new();
    let pump = |conn: &mut Connection, sent: &mut Vec<Vec<u8>>, events: &mut Vec<Event>| {
        while let Some(tx) = conn.poll_transmit() {
            sent.push(tx.as_bytes().to_vec());
        }
        while let Some(ev) = conn.poll_event() {
            events.push(ev);
        }
    };
    conn.handle_datagram(t, host(0)).unwrap(); // broadcast
    pump(&mut conn, &mut sent, &mut events);
    assert_eq!(sent, [host(1).to_vec()], "handshake");
    t += step;
    conn.handle_datagram(t, host(2)).unwrap(); // handshake ACK
    pump(&mut conn, &mut sent, &mut events);
    assert_eq!(
        sent[1..],
        [host(3).to_vec(), host(5).to_vec()],
        "heartbeat, start"
    );
    conn.handle_datagram(t, host(4)).unwrap(); // heartbeat ACK
    conn.handle_datagram(t, host(6)).unwrap(); // start ACK
    let utc = match Message::parse_bytes(host(7)).unwrap().1 {
        Message::Request(r) => r,
        m => panic!("{m:?}"),
    };
    assert_eq!(conn.send(t, utc), Ok(5));
    pump(&mut conn, &mut sent, &mut events);
    assert_eq!(sent[3..], [host(7).to_vec()], "UTC sync");
    conn.handle_datagram(t, host(8)).unwrap(); // UTC ACK
    conn.handle_datagram(t, host(9)).unwrap(); // abnormal status push
    pump(&mut conn, &mut sent, &mut events);
    assert_eq!(conn.state(), State::Connected { sampling: true });
    let names: Vec<&str> = events
        .iter()
        .map(|e| match e {
            Event::Discovered(_) => "discovered",
            Event::Connected => "connected",
            Event::Heartbeat(_) => "heartbeat",
            Event::SamplingStarted => "sampling",
            Event::Reply { .. } => "reply",
            Event::AbnormalStatus(_) => "abnormal",
            _ => "other",
        })
        .collect();
    assert_eq!(
        names,
        [
            "discovered",
            "connected",
            "heartbeat",
            "sampling",
            "reply",
            "abnormal"
        ]
    );
    assert_eq!(conn.stats().frame_errors + conn.stats().unexpected_acks, 0);
}
