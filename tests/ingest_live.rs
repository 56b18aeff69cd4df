//! Live ingest on loopback with ephemeral ports: kernel receive timestamps, source
//! filtering, large datagrams, the run loop feeding routed queues; and the Ouster HTTP
//! client against the simulator's fake sensor API.

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use twinfuse::ingest::{
    Datagram, OusterConfigRequest, OusterHttp, QueueSink, StreamMatch, StreamRouter,
    StreamSelector, UdpError, UdpReceiver, UdpStreamConfig,
};
use twinfuse::time::Timestamp;
use twinfuse_ouster::{LidarMode, LidarProfile, SensorInfo};
use twinfuse_sim::http_sensor::FakeOusterHttp;

const WAIT: Duration = Duration::from_secs(5);
const LO1: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 1);
const LO2: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 2);

fn loopback_config() -> UdpStreamConfig {
    UdpStreamConfig::new(SocketAddr::from((LO1, 0)))
}

fn host_now() -> Timestamp {
    let d = SystemTime::now().duration_since(UNIX_EPOCH).unwrap();
    Timestamp::from_unix_utc_ns(d.as_nanos() as i64)
}

async fn recv(rx: &mut UdpReceiver) -> Datagram {
    tokio::time::timeout(WAIT, rx.recv())
        .await
        .expect("no datagram within 5 s")
        .unwrap()
}

#[tokio::test]
async fn kernel_timestamps_are_present_and_close_to_the_host_clock() {
    let mut rx = UdpReceiver::bind(&loopback_config()).unwrap();
    let tx = UdpSocket::bind((LO1, 0)).unwrap();
    let before = host_now();
    tx.send_to(b"lidar", rx.local_addr()).unwrap();
    let d = recv(&mut rx).await;
    let after = host_now();
    assert_eq!(d.payload, b"lidar");
    assert_eq!(d.src, tx.local_addr().unwrap());
    assert_eq!(d.dst, rx.local_addr());
    // The kernel stamps on arrival, between the two host readings (same CLOCK_REALTIME).
    assert!(
        d.host_rx >= before && d.host_rx <= after,
        "{before} {} {after}",
        d.host_rx
    );
    let s = rx.stats().snapshot();
    assert_eq!((s.received, s.bytes, s.no_kernel_timestamp), (1, 5, 0));
}

#[tokio::test]
async fn unknown_sources_are_dropped_and_counted() {
    let cfg = UdpStreamConfig {
        allowed_sources: vec![IpAddr::V4(LO1)],
        ..loopback_config()
    };
    let mut rx = UdpReceiver::bind(&cfg).unwrap();
    let stranger = UdpSocket::bind((LO2, 0)).unwrap();
    let sensor = UdpSocket::bind((LO1, 0)).unwrap();
    stranger.send_to(b"foreign", rx.local_addr()).unwrap();
    sensor.send_to(b"ours", rx.local_addr()).unwrap();
    let d = recv(&mut rx).await;
    assert_eq!(d.payload, b"ours");
    let s = rx.stats().snapshot();
    assert_eq!((s.received, s.dropped_unknown_source), (2, 1));
}

#[tokio::test]
async fn large_datagram_arrives_intact() {
    let mut rx = UdpReceiver::bind(&loopback_config()).unwrap();
    let tx = UdpSocket::bind((LO1, 0)).unwrap();
    let payload: Vec<u8> = (0..33_000u32).map(|i| (i * 7 % 251) as u8).collect();
    tx.send_to(&payload, rx.local_addr()).unwrap();
    let d = recv(&mut rx).await;
    assert!(d.payload == payload, "payload differs");
    assert_eq!(rx.stats().snapshot().truncated, 0);
}

#[tokio::test]
async fn receive_buffer_is_read_back() {
    let cfg = UdpStreamConfig {
        rcvbuf_bytes: 256 * 1024,
        ..loopback_config()
    };
    let rx = UdpReceiver::bind(&cfg).unwrap();
    // Granted as asked (Linux reports twice the request) or capped at rmem_max (warned).
    assert!(rx.rcvbuf_bytes() > 0);
    let big = UdpReceiver::bind(&loopback_config()).unwrap();
    assert!(big.rcvbuf_bytes() >= rx.rcvbuf_bytes());
}

#[tokio::test]
async fn run_loop_routes_two_sensors_on_one_port_into_queues() {
    let rx = UdpReceiver::bind(&loopback_config()).unwrap();
    let port = rx.local_addr().port();
    let stats = rx.stats();
    let selector = StreamSelector::new(vec![
        StreamMatch {
            dst_port: port,
            src_ip: Some(IpAddr::V4(LO1)),
        },
        StreamMatch {
            dst_port: port,
            src_ip: Some(IpAddr::V4(LO2)),
        },
    ])
    .unwrap();
    let sinks = vec![QueueSink::with_capacity(8), QueueSink::with_capacity(8)];
    let queues: Vec<_> = sinks.iter().map(|s| s.queue().clone()).collect();
    let router = StreamRouter::new(selector, sinks).unwrap();
    let task = tokio::spawn(rx.run(router));

    let (a, b) = (
        UdpSocket::bind((LO1, 0)).unwrap(),
        UdpSocket::bind((LO2, 0)).unwrap(),
    );
    for i in 0..3u8 {
        a.send_to(&[b'a', i], (LO1, port)).unwrap();
        b.send_to(&[b'b', i], (LO1, port)).unwrap();
    }
    // Bounded wait for the receiver task to drain the socket.
    let deadline = Instant::now() + WAIT;
    while stats.snapshot().received < 6 && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    task.abort();
    let drain = |i: usize| -> Vec<Vec<u8>> {
        std::iter::from_fn(|| queues[i].pop().map(|d| d.payload)).collect()
    };
    assert_eq!(drain(0), [b"a\0", b"a\x01", b"a\x02"]);
    assert_eq!(drain(1), [b"b\0", b"b\x01", b"b\x02"]);
}

#[test]
fn binding_outside_a_runtime_is_an_error_not_a_panic() {
    let e = UdpReceiver::bind(&loopback_config()).err();
    assert!(matches!(e, Some(UdpError::NoRuntime { .. })));
}

#[test]
fn ouster_http_fetch_configure_refetch() {
    let info = SensorInfo::os1(
        32,
        LidarMode::parse("1024x10").unwrap(),
        LidarProfile::Legacy,
    )
    .build()
    .unwrap();
    let fake = FakeOusterHttp::start(info.to_json()).unwrap();
    let client = OusterHttp::new(&fake.addr().to_string(), Duration::from_secs(5));

    let fetched = SensorInfo::from_json(&client.fetch_metadata().unwrap()).unwrap();
    assert_eq!(fetched.udp_port_lidar, 7502);

    let request = OusterConfigRequest {
        udp_dest: Some("192.168.1.50".into()),
        udp_port_lidar: Some(7702),
        udp_port_imu: Some(7703),
        ..Default::default()
    };
    let after = SensorInfo::from_json(&client.configure(&request).unwrap()).unwrap();
    assert_eq!(
        (
            after.udp_port_lidar,
            after.udp_port_imu,
            after.udp_dest.as_str()
        ),
        (7702, 7703, "192.168.1.50")
    );
    let posts = fake.config_posts();
    assert_eq!(
        posts,
        [
            serde_json::json!({"udp_dest": "192.168.1.50", "udp_port_lidar": 7702, "udp_port_imu": 7703})
        ]
    );
    // An empty request posts nothing and just fetches.
    client.configure(&OusterConfigRequest::default()).unwrap();
    assert_eq!(fake.config_posts().len(), 1);
}

#[test]
fn ouster_http_errors_name_sensor_and_endpoint() {
    let fake = FakeOusterHttp::start("{}".into()).unwrap();
    let addr = fake.addr().to_string();
    let client = OusterHttp::new(&addr, Duration::from_secs(5));
    drop(fake);
    let e = client.fetch_metadata().unwrap_err().to_string();
    assert!(
        e.contains(&addr) && e.contains("/api/v1/sensor/metadata"),
        "{e}"
    );
}
