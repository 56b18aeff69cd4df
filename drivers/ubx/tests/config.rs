//! CFG-VALSET bytes against the documented layout and a real ZED-F9P's configuration
//! database, and the configurator stepped through scripted receiver replies on a virtual
//! clock (ACK, NAK, silence, ACKs for other messages).

mod common;

use std::time::Duration;

use common::capture;
use twinfuse_ubx::{
    CfgVal, Configurator, Demuxer, Event, FailReason, Frame, GnssDecoder, Layers, Outcome, Output,
    Port, RoverConfig, key_id, valset_frame, write_ubx_frame,
};

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

#[test]
fn valset_matches_the_documented_example() {
    // gnss_imu.md a.2, built with pyubx2 and checksum-verified there: RAM, 10 Hz, PVT,
    // HPPOSLLH and EOE on UART1, NMEA output off.
    let want = hex(
        "b5 62 06 8a 24 00 00 01 00 00 01 00 21 30 64 00 02 00 21 30 01 00 07 00 91 20 01 \
         34 00 91 20 01 60 01 91 20 01 02 00 74 10 00 f7 20",
    );
    let items = [
        CfgVal::RateMeas(100),
        CfgVal::RateNav(1),
        CfgVal::MsgOutUbxNavPvtUart1(1),
        CfgVal::MsgOutUbxNavHpPosLlhUart1(1),
        CfgVal::MsgOutUbxNavEoeUart1(1),
        CfgVal::Uart1OutProtNmea(false),
    ];
    assert_eq!(valset_frame(Layers::RAM, &items).unwrap(), want);
}

/// key id -> value size in bytes, from every CFG-VALGET response in the u-center log.
fn receiver_keys() -> Option<std::collections::BTreeMap<u32, usize>> {
    let bytes = capture("pyubx2_zed-f9p_ucenter_config.ubx")?;
    let mut d = Demuxer::new();
    d.push(&bytes);
    d.finish();
    let mut keys = std::collections::BTreeMap::new();
    while let Some(ev) = d.next() {
        let Event::Frame(Frame::Ubx(f)) = ev else {
            continue;
        };
        // Responses are version 1; payload: version, layer, position u16, key/value pairs.
        if (f.class, f.id) != (0x06, 0x8B) || f.payload.first() != Some(&1) {
            continue;
        }
        let mut p = &f.payload[4..];
        while p.len() >= 4 {
            let key = u32::from_le_bytes(p[..4].try_into().unwrap());
            let size = match (key >> 28) & 7 {
                1 | 2 => 1,
                3 => 2,
                4 => 4,
                5 => 8,
                _ => break,
            };
            keys.insert(key, size);
            p = p.get(4 + size..).unwrap_or_default();
        }
    }
    Some(keys)
}

#[test]
fn every_rover_key_exists_in_a_real_f9p_with_the_same_size() {
    let Some(keys) = receiver_keys() else { return };
    assert!(keys.len() > 1000, "{} keys", keys.len());
    for port in [Port::Uart1, Port::Uart2, Port::Usb] {
        let cfg = RoverConfig::zed_f9p_rover(port);
        let items = cfg.items().unwrap();
        assert_eq!(items.len(), 6 + 3 + cfg.messages.len());
        for item in &items {
            let id = key_id(item);
            let frame = valset_frame(cfg.layers, std::slice::from_ref(item)).unwrap();
            // One pair after the 4-byte VALSET header: key LE, then the value.
            let value_len = frame.len() - 8 - 4 - 4;
            assert_eq!(u32::from_le_bytes(frame[10..14].try_into().unwrap()), id);
            assert_eq!(
                keys.get(&id),
                Some(&value_len),
                "{port:?} key {id:#010x} ({:?})",
                item.key()
            );
        }
    }
}

#[test]
fn config_limits() {
    let mut cfg = RoverConfig::zed_f9p_rover(Port::Uart1);
    cfg.meas_period_ms = 10;
    assert!(cfg.items().is_err());
    let many = vec![CfgVal::RateNav(1); 65];
    assert!(valset_frame(Layers::RAM, &many).is_err());
}

/// Receiver side of the harness: the reply bytes go through the real decoder.
fn reply(dec: &mut GnssDecoder, conf: &mut Configurator, id: (u8, u8), acked: (u8, u8)) {
    let mut bytes = Vec::new();
    write_ubx_frame(id.0, id.1, &[acked.0, acked.1], &mut bytes).unwrap();
    dec.push(&bytes);
    while let Some(out) = dec.next() {
        if let Output::Ubx(m) = out {
            conf.handle_message(&m.message);
        }
    }
}

const ACK: (u8, u8) = (0x05, 0x01);
const NAK: (u8, u8) = (0x05, 0x00);
const VALSET: (u8, u8) = (0x06, 0x8A);

fn setup() -> (RoverConfig, Vec<CfgVal>, Configurator) {
    let cfg = RoverConfig::zed_f9p_rover(Port::Uart1);
    let items = cfg.items().unwrap();
    let conf = Configurator::new(cfg.layers, &items, Duration::from_millis(500), 3).unwrap();
    (cfg, items, conf)
}

#[test]
fn all_acked() {
    let (cfg, items, mut conf) = setup();
    let mut dec = GnssDecoder::new();
    let mut now = Duration::ZERO;
    for item in &items {
        let sent = conf.poll_transmit(now).expect("a frame to send").to_vec();
        assert_eq!(
            sent,
            valset_frame(cfg.layers, std::slice::from_ref(item)).unwrap()
        );
        assert!(conf.poll_transmit(now).is_none(), "one frame at a time");
        assert_eq!(conf.poll_timeout(), Some(now + Duration::from_millis(500)));
        assert_eq!(conf.outcome(), Outcome::InProgress);
        now += Duration::from_millis(30);
        reply(&mut dec, &mut conf, ACK, VALSET);
    }
    assert_eq!(conf.outcome(), Outcome::Done { rejected: &[] });
    assert_eq!(conf.poll_timeout(), None);
    assert!(conf.poll_transmit(now).is_none());
}

#[test]
fn nak_names_the_key_and_the_run_goes_on() {
    let (_, items, mut conf) = setup();
    let mut dec = GnssDecoder::new();
    let bad = 7; // a MSGOUT key, say one the firmware lacks
    for i in 0..items.len() {
        conf.poll_transmit(Duration::ZERO).expect("frame");
        // An ACK for another message (e.g. a CFG-VALGET by another tool) changes nothing.
        reply(&mut dec, &mut conf, ACK, (0x06, 0x8B));
        assert_eq!(conf.progress().0, i);
        reply(
            &mut dec,
            &mut conf,
            if i == bad { NAK } else { ACK },
            VALSET,
        );
    }
    let Outcome::Done { rejected } = conf.outcome() else {
        panic!("{:?}", conf.outcome())
    };
    assert_eq!(rejected.len(), 1);
    assert_eq!(rejected[0].key_id, key_id(&items[bad]));
    assert_eq!(rejected[0].key, items[bad].key());
    assert_eq!(rejected[0].reason, FailReason::Nak);
}

#[test]
fn silence_resends_then_aborts_at_the_key() {
    let (_, items, mut conf) = setup();
    let mut dec = GnssDecoder::new();
    let t0 = Duration::from_secs(100);
    let first = conf.poll_transmit(t0).unwrap().to_vec();
    // Early timeouts and stray ACK before the deadline do nothing.
    conf.handle_timeout(t0 + Duration::from_millis(499));
    assert!(conf.poll_transmit(t0).is_none());
    for attempt in 2..=3 {
        let now = conf.poll_timeout().unwrap();
        conf.handle_timeout(now);
        let again = conf.poll_transmit(now).expect("resend");
        assert_eq!(again, first, "attempt {attempt} resends the same key");
    }
    let now = conf.poll_timeout().unwrap();
    conf.handle_timeout(now);
    let Outcome::Aborted { at, rejected } = conf.outcome() else {
        panic!("{:?}", conf.outcome())
    };
    assert_eq!(at.key_id, key_id(&items[0]));
    assert_eq!(at.reason, FailReason::NoReply { attempts: 3 });
    assert!(rejected.is_empty());
    // A late ACK after the abort changes nothing.
    reply(&mut dec, &mut conf, ACK, VALSET);
    assert!(matches!(conf.outcome(), Outcome::Aborted { .. }));
    assert!(conf.poll_transmit(now).is_none());
}

#[test]
fn reply_after_one_resend_is_accepted() {
    let (_, _, mut conf) = setup();
    let mut dec = GnssDecoder::new();
    conf.poll_transmit(Duration::ZERO).unwrap();
    let t = conf.poll_timeout().unwrap();
    conf.handle_timeout(t);
    conf.poll_transmit(t).unwrap();
    reply(&mut dec, &mut conf, ACK, VALSET);
    assert_eq!(conf.progress().0, 1);
    assert_eq!(conf.outcome(), Outcome::InProgress);
}
