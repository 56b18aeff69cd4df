//! parse -> emit on real bytes: every typed message of every capture emits back to the
//! exact payload it was decoded from, and re-framed it demultiplexes and decodes to the
//! same value.

mod common;

use common::{Rec, capture, run};
use twinfuse_ubx::{Demuxer, Event, Frame, Message, decode, write_ubx_frame};

fn emit(m: &Message) -> Option<Vec<u8>> {
    Some(match m {
        Message::NavPvt(x) => x.emit().to_vec(),
        Message::NavHpPosLlh(x) => x.emit().to_vec(),
        Message::NavTimeUtc(x) => x.emit().to_vec(),
        Message::NavTimeLs(x) => x.emit().to_vec(),
        Message::NavCov(x) => x.emit().to_vec(),
        Message::NavRelPosNed(x) => x.emit().to_vec(),
        Message::NavEoe(x) => x.emit().to_vec(),
        Message::TimTp(x) => x.emit().to_vec(),
        _ => return None,
    })
}

#[test]
fn typed_messages_emit_their_original_payload() {
    let files = [
        "gpsd_neo-m8t_timing_timtp.ubx",
        "gpsd_zed-f9p_hpg111_hp.ubx",
        "pyubx2_zed-x20p_nav_all.ubx",
        "pyubx2_zed-f9p_ucenter_config.ubx",
        "pyubx2_mixed_nmea_ubx_epoch.ubx",
        "pygpsclient_m8_cartrip.ubx",
    ];
    let mut checked = 0;
    for name in files {
        let Some(bytes) = capture(name) else { return };
        let (recs, _) = run(&bytes, 4096);
        for r in &recs {
            let Rec::Ubx {
                offset,
                class,
                id,
                message,
                ..
            } = r
            else {
                continue;
            };
            let Some(payload) = emit(message) else {
                continue;
            };
            let o = *offset as usize;
            let len = usize::from(u16::from_le_bytes([bytes[o + 4], bytes[o + 5]]));
            assert_eq!(payload, bytes[o + 6..o + 6 + len], "{name} at {offset}");

            let mut frame = Vec::new();
            write_ubx_frame(*class, *id, &payload, &mut frame).unwrap();
            assert_eq!(frame, bytes[o..o + 8 + len], "{name} at {offset}: frame");
            let mut d = Demuxer::new();
            d.push(&frame);
            let Some(Event::Frame(Frame::Ubx(f))) = d.next() else {
                panic!("no frame")
            };
            assert_eq!(decode(&f).as_ref(), Ok(message));
            checked += 1;
        }
    }
    // Per summary.json: M8T TIMEUTC/TIMELS 151 each + TIM-TP 152; F9P HP PVT/HPPOSLLH/
    // TIMEUTC/TIMELS/EOE 29 each; X20P 7 types x 2; u-center PVT + RELPOSNED x 2; MIXED2
    // PVT/TIMEUTC/TIMELS/COV/EOE x 1; car trip PVT 850 + TIMEUTC 871 + EOE 218.
    assert_eq!(checked, 454 + 145 + 14 + 4 + 5 + 1939);
}
