//! When configuration runs: at each port open, once per connection, with no byte from the
//! device needed (the fault that kept a replugged, waiting MTi from ever measuring).

use std::time::Duration;

use twinfuse_xsens::{Command, Frame, Reply};

use super::SerialInput;
use crate::config::Config;
use crate::ingest::SerialChunk;

fn input() -> SerialInput {
    let text = r#"
[[serial]]
name = "ahrs"
kind = "xsens"
path = "/dev/ttyAHRS"
baud = 921600
configure = { outputs = [[0x2010, 100]] }
"#;
    let cfg = Config::parse(text, "t.toml".as_ref(), "".as_ref()).unwrap();
    SerialInput::from_config(&cfg).unwrap()
}

/// The commands waiting to be written, parsed back.
fn sent(input: &mut SerialInput) -> Vec<Command> {
    std::iter::from_fn(|| input.poll_transmit())
        .map(|(device, bytes)| {
            assert_eq!(device, 0);
            Command::parse(&Frame::new_checked(&bytes[..]).unwrap())
                .unwrap()
                .unwrap()
        })
        .collect()
}

fn chunk(session: u32, offset: u64, bytes: Vec<u8>) -> SerialChunk {
    SerialChunk {
        host_rx: None,
        offset,
        session,
        bytes,
    }
}

#[test]
fn configuration_starts_when_the_port_opens_once_per_connection() {
    let mut input = input();
    let t = Duration::from_secs(1);
    // Nothing before the port is open: no command is queued for a port that is not there.
    assert!(sent(&mut input).is_empty());
    input.port_opened(0, 1, t);
    assert_eq!(sent(&mut input), [Command::GoToConfig]);
    // The same connection noticed again, or its first bytes: nothing starts over.
    input.port_opened(0, 1, t);
    let mut ack = Vec::new();
    Reply::GoToConfigAck.emit(&mut ack).unwrap();
    input.handle(0, &chunk(1, 0, ack.clone()), t);
    assert_eq!(sent(&mut input), [Command::ReqDid]);

    // Replugged, and the device says nothing until commanded: the open alone starts it.
    input.port_opened(0, 2, t);
    assert_eq!(sent(&mut input), [Command::GoToConfig]);
    input.handle(0, &chunk(2, 5, ack), t);
    assert_eq!(sent(&mut input), [Command::ReqDid]);

    // Bytes of a third connection before its open was noticed start it; the open later
    // does not start it twice.
    input.handle(0, &chunk(3, 10, vec![0x00]), t);
    assert_eq!(sent(&mut input), [Command::GoToConfig]);
    input.port_opened(0, 3, t);
    assert!(sent(&mut input).is_empty());
    // The runs cut short by each new connection are counted, by name and step.
    let stats = &input.finish()[0].stats;
    assert_eq!((stats.configured_ok, stats.configured_failed), (0, 2));
    assert_eq!(
        stats.config_errors,
        ["ahrs: Xsens start-up interrupted at ReqDid by a new connection"; 2]
    );
}

#[test]
fn replay_never_configures() {
    let mut input = input();
    let mut ack = Vec::new();
    Reply::GoToConfigAck.emit(&mut ack).unwrap();
    input.handle(0, &chunk(1, 0, ack), Duration::ZERO);
    assert!(sent(&mut input).is_empty());
}
