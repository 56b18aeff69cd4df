//! Configuration against the real output configurations of the einride captures (bare
//! SetOutputConfiguration payloads): parse, emit back byte for byte, frame and re-read, and
//! every XDI of capture N listed in configuration N. Then the start-up state machine
//! stepped against an emulated device on a virtual clock: success, lost acks, Error replies,
//! a device that applies other outputs, and MTData2 streaming throughout.

mod common;

use std::time::Duration;

use common::{read, run};
use twinfuse_xsens::{
    Command, Deframer, ErrorCode, Event, Frame, MessageId, OutputConfiguration, OutputSetting,
    RATE_MAX, Reply, Startup, StartupError, StartupPolicy, Step, xdi::DataId,
};

#[test]
fn real_output_configurations_round_trip() {
    for n in 1..=5 {
        let Some(raw) = read(&format!("einride{n}.outputconfig.bin")) else {
            return;
        };
        let cfg = OutputConfiguration::parse(&raw).unwrap();
        assert_eq!(cfg.settings().len(), raw.len() / 4);
        let mut back = Vec::new();
        cfg.emit_payload(&mut back);
        assert_eq!(back, raw, "einride{n}");

        let cmd = Command::SetOutputConfiguration(cfg);
        let mut wire = Vec::new();
        cmd.emit(&mut wire).unwrap();
        assert_eq!(&wire[..4], &[0xFA, 0xFF, 0xC0, raw.len() as u8]);
        let frame = Frame::new_checked(&wire[..]).unwrap();
        assert_eq!(frame.payload(), &raw[..]);
        assert_eq!(Command::parse(&frame).unwrap(), Some(cmd));

        // The device acks with the applied configuration: same bytes under MID 0xC1.
        let mut ack = Vec::new();
        Reply::OutputConfiguration(cfg).emit(&mut ack).unwrap();
        assert_eq!(ack[2], 0xC1);
        assert_eq!(&ack[4..ack.len() - 1], &raw[..]);

        // Rates as documented: timestamps/status at max, IMU 100 Hz, GNSS PVT 4 Hz.
        for s in cfg.settings() {
            let expected = match s.id.raw() & 0xFF00 {
                0x1000 | 0xE000 => RATE_MAX,
                0x7000 => 4,
                _ => 100,
            };
            assert_eq!(s.rate_hz, expected, "einride{n} {:#06x}", s.id.raw());
        }

        // Each XDI the capture carries was asked for by this configuration.
        let bytes = read(&format!("einride{n}.output.bin")).unwrap();
        let (_, dec) = run(&bytes, 4096);
        for (id, _) in dec.inventory().data_ids() {
            assert!(
                cfg.settings().iter().any(|s| s.id == *id),
                "einride{n}: {:#06x} not configured",
                id.raw()
            );
        }
    }
}

/// A device emulator: answers each command, optionally dropping or rejecting some, and
/// streams an MTData2 message before every answer.
struct Device {
    deframer: Deframer,
    drop_first: u32,
    reject_first: Option<(MessageId, u32)>,
    applied: Option<OutputConfiguration>,
    seen: Vec<Command>,
}

impl Device {
    fn new() -> Self {
        Device {
            deframer: Deframer::new(),
            drop_first: 0,
            reject_first: None,
            applied: None,
            seen: Vec::new(),
        }
    }

    fn receive(&mut self, bytes: &[u8]) -> Vec<u8> {
        let mut commands = Vec::new();
        let mut m = self.deframer.push(bytes);
        while let Some(ev) = m.next() {
            if let Event::Message { frame, .. } = ev {
                commands.push(Command::parse(&frame).unwrap().unwrap());
            }
        }
        drop(m);
        let mut out = Vec::new();
        for cmd in commands {
            self.seen.push(cmd);
            // Streaming data that start-up must ignore.
            out.extend_from_slice(&[0xFA, 0xFF, 0x36, 0x05, 0x10, 0x20, 0x02, 0x00, 0x01]);
            let sum: u8 = out[out.len() - 8..]
                .iter()
                .fold(0u8, |a, b| a.wrapping_add(*b));
            out.push(sum.wrapping_neg());
            if self.drop_first > 0 {
                self.drop_first -= 1;
                continue;
            }
            if let Some((mid, n)) = self.reject_first
                && mid == cmd.mid()
                && n > 0
            {
                self.reject_first = Some((mid, n - 1));
                Reply::Error(ErrorCode::InvalidMessage)
                    .emit(&mut out)
                    .unwrap();
                continue;
            }
            let reply = match cmd {
                Command::GoToConfig => Reply::GoToConfigAck,
                Command::ReqDid => Reply::DeviceId(0x0360_1234),
                Command::SetOutputConfiguration(c) => {
                    Reply::OutputConfiguration(self.applied.unwrap_or(c))
                }
                Command::GoToMeasurement => Reply::GoToMeasurementAck,
                other => panic!("unexpected {other:?}"),
            };
            reply.emit(&mut out).unwrap();
        }
        out
    }
}

fn outputs() -> OutputConfiguration {
    OutputConfiguration::new(&[
        OutputSetting {
            id: DataId(0x1020),
            rate_hz: RATE_MAX,
        },
        OutputSetting {
            id: DataId(0x2013),
            rate_hz: 100,
        },
        OutputSetting {
            id: DataId(0x7010),
            rate_hz: 4,
        },
    ])
    .unwrap()
}

/// Steps start-up and device on a virtual clock; a device answer arrives 10 ms after the
/// command. Returns the outcome and the virtual time it took.
fn drive(
    dev: &mut Device,
    policy: StartupPolicy,
) -> (
    Result<twinfuse_xsens::StartupReport, StartupError>,
    Duration,
) {
    let mut now = Duration::ZERO;
    let mut s = Startup::new(outputs(), policy, now);
    let mut host = Deframer::new();
    for _ in 0..1000 {
        if let Some(outcome) = s.outcome() {
            return (*outcome, now);
        }
        if let Some(bytes) = s.poll_transmit() {
            let answer = dev.receive(bytes);
            if !answer.is_empty() {
                now += Duration::from_millis(10);
                let mut m = host.push(&answer);
                while let Some(ev) = m.next() {
                    if let Event::Message { frame, .. } = ev {
                        s.handle_frame(&frame, now);
                    }
                }
                continue;
            }
        }
        let deadline = s.poll_timeout().expect("running start-up has a deadline");
        now = now.max(deadline);
        s.handle_timeout(now);
    }
    panic!("start-up did not finish");
}

#[test]
fn start_up_goes_config_outputs_measurement() {
    let mut dev = Device::new();
    let (outcome, took) = drive(&mut dev, StartupPolicy::default());
    let report = outcome.unwrap();
    assert_eq!(report.device_id, Some(0x0360_1234));
    assert_eq!(report.applied, outputs());
    assert_eq!(report.sends, 4);
    assert_eq!(report.ignored_frames, 4); // one MTData2 before each answer
    assert_eq!(took, Duration::from_millis(40));
    assert_eq!(
        dev.seen,
        vec![
            Command::GoToConfig,
            Command::ReqDid,
            Command::SetOutputConfiguration(outputs()),
            Command::GoToMeasurement
        ]
    );
}

#[test]
fn lost_acks_are_retried_after_the_timeout() {
    let mut dev = Device::new();
    dev.drop_first = 2; // the device misses GoToConfig twice while streaming
    let policy = StartupPolicy {
        timeout: Duration::from_millis(200),
        attempts: 3,
    };
    let (outcome, took) = drive(&mut dev, policy);
    let report = outcome.unwrap();
    assert_eq!(report.sends, 6);
    assert_eq!(&dev.seen[..3], &[Command::GoToConfig; 3]);
    // Resends at the 200 and 400 ms deadlines; the third GoToConfig is acked at 410 ms,
    // the three later steps take 10 ms each.
    assert_eq!(took, Duration::from_millis(440));
}

#[test]
fn a_silent_device_times_out_with_the_step() {
    let mut dev = Device::new();
    dev.drop_first = u32::MAX;
    let policy = StartupPolicy {
        timeout: Duration::from_millis(100),
        attempts: 4,
    };
    let (outcome, _) = drive(&mut dev, policy);
    assert_eq!(
        outcome,
        Err(StartupError::Timeout {
            step: Step::GoToConfig,
            attempts: 4
        })
    );
    assert_eq!(dev.seen.len(), 4);
}

#[test]
fn error_replies_retry_then_fail_with_the_code() {
    let mut dev = Device::new();
    dev.reject_first = Some((MessageId::GoToMeasurement, 1));
    let (outcome, _) = drive(&mut dev, StartupPolicy::default());
    assert_eq!(outcome.unwrap().sends, 5);

    let mut dev = Device::new();
    dev.reject_first = Some((MessageId::OutputConfiguration, u32::MAX));
    let policy = StartupPolicy {
        timeout: Duration::from_millis(100),
        attempts: 2,
    };
    let (outcome, _) = drive(&mut dev, policy);
    assert_eq!(
        outcome,
        Err(StartupError::Rejected {
            step: Step::SetOutputConfiguration,
            code: ErrorCode::InvalidMessage,
            attempts: 2
        })
    );
}

#[test]
fn a_device_applying_other_outputs_fails_start_up() {
    let mut dev = Device::new();
    dev.applied = Some(OutputConfiguration::new(&outputs().settings()[..2]).unwrap());
    let (outcome, _) = drive(&mut dev, StartupPolicy::default());
    assert_eq!(
        outcome,
        Err(StartupError::ConfigMismatch {
            requested: 3,
            applied: 2
        })
    );
}
