//! The connection state machine on a virtual clock with a scripted device: handshake,
//! 1 Hz heartbeats, start sampling, heartbeat loss -> disconnect -> re-handshake with doubling
//! back-off, device restart, a refused handshake, command retries and the device filter.

use core::net::Ipv4Addr;
use core::time::Duration;

use twinfuse_livox::{
    BroadcastCode, BroadcastInfo, CommandId, Connection, ConnectionConfig, DeviceType,
    DisconnectReason, Event, HeartbeatAck, Message, Push, Reply, Request, RetCode, ReturnMode,
    State, WorkState,
};

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

/// The device side of the script: answers what it is told to, records what it received.
struct Device {
    code: BroadcastCode,
}

impl Device {
    fn new() -> Device {
        Device {
            code: BroadcastCode::new("1PQDH5B00100041").unwrap(),
        }
    }

    fn broadcast(&self) -> Vec<u8> {
        frame(
            0,
            Message::Push(Push::Broadcast(BroadcastInfo {
                code: self.code,
                device_type: DeviceType::Horizon,
            })),
        )
    }

    /// The ACK for `req` with `ret`.
    fn ack(&self, seq: u16, req: &Request, ret: RetCode) -> Vec<u8> {
        let reply = match req {
            Request::Handshake(_) => Reply::Handshake(ret),
            Request::Heartbeat => Reply::Heartbeat(HeartbeatAck {
                ret,
                work_state: WorkState::Normal,
                feature: 0,
                status: 0,
            }),
            Request::SampleControl(_) => Reply::SampleControl(ret),
            Request::SetReturnMode(_) => Reply::SetReturnMode(ret),
            r => panic!("script does not answer {r:?}"),
        };
        frame(seq, Message::Reply(reply))
    }
}

fn frame(seq: u16, m: Message) -> Vec<u8> {
    let mut buf = [0u8; 64];
    let n = m.emit(seq, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// Everything the host sent, decoded.
fn sent(conn: &mut Connection) -> Vec<(u16, Request)> {
    std::iter::from_fn(|| conn.poll_transmit())
        .map(|t| match Message::parse_bytes(t.as_bytes()).unwrap() {
            (seq, Message::Request(r)) => (seq, r),
            other => panic!("host sent {other:?}"),
        })
        .collect()
}

fn events(conn: &mut Connection) -> Vec<Event> {
    std::iter::from_fn(|| conn.poll_event()).collect()
}

/// Runs every timer up to `until`, answering heartbeats only if `answer`.
fn run(conn: &mut Connection, dev: &Device, now: &mut Duration, until: Duration, answer: bool) {
    loop {
        for (seq, r) in sent(conn) {
            if answer {
                conn.handle_datagram(*now, &dev.ack(seq, &r, RetCode::Success))
                    .unwrap();
            }
        }
        match conn.poll_timeout() {
            Some(t) if t <= until => {
                *now = t.max(*now);
                conn.handle_timeout(*now);
            }
            _ => break,
        }
    }
    *now = until;
}

fn connect(conn: &mut Connection, dev: &Device, now: Duration) {
    conn.handle_datagram(now, &dev.broadcast()).unwrap();
    let tx = sent(conn);
    let [(seq, req @ Request::Handshake(h))] = tx[..] else {
        panic!("{tx:?}")
    };
    assert_eq!(h.host_ip, Ipv4Addr::new(10, 0, 0, 1));
    assert_eq!((h.data_port, h.cmd_port, h.imu_port), (56002, 55502, 56002));
    conn.handle_datagram(now, &dev.ack(seq, &req, RetCode::Success))
        .unwrap();
}

fn config() -> ConnectionConfig {
    ConnectionConfig::new(Ipv4Addr::new(10, 0, 0, 1), 2)
}

#[test]
fn handshake_heartbeats_and_sampling() {
    let dev = Device::new();
    let mut conn = Connection::new(config());
    assert_eq!(conn.poll_timeout(), None);
    let mut now = ms(100);
    connect(&mut conn, &dev, now);
    assert_eq!(conn.state(), State::Connected { sampling: false });
    let tx = sent(&mut conn);
    assert_eq!(
        tx.iter().map(|t| t.1).collect::<Vec<_>>(),
        [Request::Heartbeat, Request::SampleControl(true)]
    );
    for (seq, r) in &tx {
        conn.handle_datagram(now, &dev.ack(*seq, r, RetCode::Success))
            .unwrap();
    }
    assert_eq!(conn.state(), State::Connected { sampling: true });
    let ev = events(&mut conn);
    assert!(matches!(ev[0], Event::Discovered(b) if b.device_type == DeviceType::Horizon));
    assert_eq!(ev[1], Event::Connected);
    assert!(matches!(ev[2], Event::Heartbeat(_)));
    assert_eq!(ev[3], Event::SamplingStarted);
    // Ten seconds of answered heartbeats: one per second, sequence numbers increasing.
    run(&mut conn, &dev, &mut now, ms(10_100), true);
    assert_eq!(conn.stats().heartbeats_sent, 11);
    assert_eq!(conn.stats().heartbeat_acks, 11);
    assert_eq!(conn.state(), State::Connected { sampling: true });
    assert_eq!(conn.poll_timeout(), Some(ms(11_100)));
}

#[test]
fn lost_heartbeats_disconnect_then_reconnect_with_backoff() {
    let dev = Device::new();
    let mut conn = Connection::new(config());
    let mut now = ms(0);
    connect(&mut conn, &dev, now);
    run(&mut conn, &dev, &mut now, ms(5_000), true);
    // The device stops answering at 5 s; the last ACK was at 5 s (heartbeat sent at 5 s).
    run(&mut conn, &dev, &mut now, ms(7_999), false);
    assert!(matches!(conn.state(), State::Connected { .. }));
    run(&mut conn, &dev, &mut now, ms(8_000), false);
    assert_eq!(conn.state(), State::BackingOff);
    assert!(events(&mut conn).contains(&Event::Disconnected(DisconnectReason::HeartbeatTimeout)));
    // Unanswered handshakes at 9 s, then 9.5 + 2 = 11.5 s, then 12 + 4 = 16 s.
    let mut handshakes = Vec::new();
    while let Some(t) = conn.poll_timeout().filter(|&t| t < ms(17_000)) {
        now = t;
        conn.handle_timeout(now);
        for (_, r) in sent(&mut conn) {
            if let Request::Handshake(_) = r {
                handshakes.push(now);
            }
        }
    }
    assert_eq!(handshakes, [ms(9_000), ms(11_500), ms(16_000)]);
    // The device answers the next one (16.5 s + 8 s): connected again.
    let t = conn.poll_timeout().unwrap();
    assert_eq!(t, ms(24_500));
    conn.handle_timeout(t);
    let tx = sent(&mut conn);
    let (seq, req) = tx
        .iter()
        .find(|(_, r)| matches!(r, Request::Handshake(_)))
        .copied()
        .unwrap();
    conn.handle_datagram(t, &dev.ack(seq, &req, RetCode::Success))
        .unwrap();
    assert!(matches!(conn.state(), State::Connected { .. }));
    assert!(events(&mut conn).contains(&Event::Connected));
    assert_eq!(conn.stats().disconnects, 1);
}

#[test]
fn broadcast_while_connected_means_restart() {
    let dev = Device::new();
    let mut conn = Connection::new(config());
    connect(&mut conn, &dev, ms(0));
    sent(&mut conn);
    events(&mut conn);
    conn.handle_datagram(ms(2_000), &dev.broadcast()).unwrap();
    assert_eq!(
        events(&mut conn),
        [Event::Disconnected(DisconnectReason::DeviceRestarted)]
    );
    assert_eq!(conn.state(), State::Handshaking);
    assert!(matches!(sent(&mut conn)[..], [(_, Request::Handshake(_))]));
}

#[test]
fn refused_handshake_backs_off() {
    let dev = Device::new();
    let mut conn = Connection::new(config());
    conn.handle_datagram(ms(0), &dev.broadcast()).unwrap();
    let [(seq, req)] = sent(&mut conn)[..] else {
        panic!()
    };
    conn.handle_datagram(ms(10), &dev.ack(seq, &req, RetCode::Failure))
        .unwrap();
    assert_eq!(conn.state(), State::BackingOff);
    assert!(events(&mut conn).contains(&Event::CommandFailed {
        id: CommandId::Handshake,
        ret: RetCode::Failure
    }));
    assert_eq!(conn.poll_timeout(), Some(ms(1_010)));
}

#[test]
fn commands_are_retried_then_given_up() {
    let dev = Device::new();
    let mut conn = Connection::new(config());
    let mut now = ms(0);
    assert!(conn.send(now, Request::GetReturnMode).is_err());
    connect(&mut conn, &dev, now);
    sent(&mut conn);
    let seq = conn
        .send(now, Request::SetReturnMode(ReturnMode::Dual))
        .unwrap();
    let mut resent = 0;
    // Heartbeats are answered, the command never: three sends in all, then a timeout event.
    while now < ms(2_900) {
        now = conn.poll_timeout().unwrap();
        conn.handle_timeout(now);
        for (s, r) in sent(&mut conn) {
            match r {
                Request::SetReturnMode(_) => {
                    assert_eq!(s, seq);
                    resent += 1;
                }
                _ => conn
                    .handle_datagram(now, &dev.ack(s, &r, RetCode::Success))
                    .unwrap(),
            }
        }
    }
    assert_eq!(resent, 3);
    assert!(events(&mut conn).contains(&Event::CommandTimedOut {
        id: CommandId::SetReturnMode
    }));
    // An answered command comes back as a reply event with its seq.
    let seq = conn
        .send(now, Request::SetReturnMode(ReturnMode::First))
        .unwrap();
    sent(&mut conn);
    conn.handle_datagram(
        now,
        &dev.ack(
            seq,
            &Request::SetReturnMode(ReturnMode::First),
            RetCode::Success,
        ),
    )
    .unwrap();
    assert!(events(&mut conn).contains(&Event::Reply {
        seq,
        reply: Reply::SetReturnMode(RetCode::Success)
    }));
}

#[test]
fn other_devices_and_garbage_are_counted() {
    let dev = Device::new();
    let mut cfg = config();
    cfg.broadcast_code = BroadcastCode::new("3WEDH7600101621");
    let mut conn = Connection::new(cfg);
    conn.handle_datagram(ms(0), &dev.broadcast()).unwrap();
    assert_eq!(conn.state(), State::Listening);
    assert_eq!(conn.stats().other_devices, 1);
    assert!(conn.handle_datagram(ms(0), &[0xAA, 1, 2]).is_err());
    assert_eq!(conn.stats().frame_errors, 1);
    assert!(sent(&mut conn).is_empty());
}

#[test]
fn close_sends_stop_and_disconnect() {
    let dev = Device::new();
    let mut conn = Connection::new(config());
    connect(&mut conn, &dev, ms(0));
    sent(&mut conn);
    conn.close(ms(100));
    let tx: Vec<Request> = sent(&mut conn).into_iter().map(|t| t.1).collect();
    assert_eq!(tx, [Request::SampleControl(false), Request::Disconnect]);
    assert_eq!(conn.state(), State::Closed);
    assert_eq!(conn.poll_timeout(), None);
}
