//! Epoch times: NAV-PVT iTOW + nano + week from the date, checked against the receiver's
//! own NAV-TIMEGPS (week, iTOW, fTOW) on a real F9P log; messages carrying only iTOW get
//! their epoch's time; a synthetic leap second (sec = 60) and an RTK-fixed solution.

mod common;

use common::{Rec, capture, run};
use twinfuse_ubx::time::{NS_PER_S, NS_PER_WEEK, TAI_MINUS_GPS_NS};
use twinfuse_ubx::{
    CarrierSolution, FixType, GnssDecoder, GpsTime, Message, NavPvt, Output, UtcFields,
    write_ubx_frame,
};

#[test]
fn nav_pvt_epoch_agrees_with_nav_timegps_on_a_real_log() {
    let Some(bytes) = capture("gpsd_zed-f9p_hpg111_hp.ubx") else {
        return;
    };
    let (recs, stats) = run(&bytes, 4096);
    let mut pvt_epochs = std::collections::BTreeMap::new();
    let mut checked = 0;
    for r in &recs {
        let Rec::Ubx { message, epoch, .. } = r else {
            continue;
        };
        match message {
            Message::NavPvt(p) => {
                pvt_epochs.insert(p.itow_ms, epoch.expect("valid date and time"));
            }
            Message::NavTimeGps(g) => {
                let pvt = pvt_epochs[&g.itow_ms];
                let own = g.epoch().expect("week and TOW valid");
                // Same week; fTOW and nano describe the same instant to a few ns.
                assert_eq!(pvt.week(), i64::from(g.week));
                assert!((pvt.0 - own.0).abs() <= 5, "{pvt:?} vs {own:?}");
                checked += 1;
            }
            Message::NavHpPosLlh(_)
            | Message::NavTimeUtc(_)
            | Message::NavTimeLs(_)
            | Message::NavEoe(_) => {
                let itow = message.itow_ms().unwrap();
                assert_eq!(*epoch, Some(pvt_epochs[&itow]), "{message:?}");
            }
            _ => {}
        }
    }
    assert_eq!(checked, 29);
    // 2019-04-22T21:19:20 UTC minus 127.759 us, in GPS week 2050 (first and last epochs).
    let first = stats.first_epoch.expect("first epoch");
    assert_eq!(first.week(), 2050);
    assert_eq!(first.tow_ns(), 163_177_999_872_241);
    assert_eq!(
        stats.last_epoch.map(|t| t.0 - first.0 > 27 * NS_PER_S),
        Some(true)
    );
}

fn pvt(itow_ms: u32, utc: UtcFields, flags: u8) -> NavPvt {
    NavPvt {
        itow_ms,
        utc,
        valid: 0x07,
        t_acc_ns: 20,
        fix_type: FixType::Fix3D,
        flags,
        flags2: 0xE0,
        num_sv: 24,
        lon_e7deg: 1_397_670_000,
        lat_e7deg: 356_810_000,
        height_ellipsoid_mm: 80_123,
        height_msl_mm: 40_001,
        h_acc_mm: 14,
        v_acc_mm: 21,
        vel_ned_mm_s: [10, -20, 3],
        ground_speed_mm_s: 22,
        head_motion_e5deg: 1_234_567,
        s_acc_mm_s: 30,
        head_acc_e5deg: 500_000,
        p_dop_e2: 120,
        flags3: 0,
        reserved: [0; 4],
        head_vehicle_e5deg: 0,
        mag_dec_e2deg: 0,
        mag_acc_e2deg: 0,
    }
}

fn decode_all(bytes: &[u8]) -> Vec<(Message, Option<GpsTime>)> {
    let mut dec = GnssDecoder::new();
    dec.push(bytes);
    dec.finish();
    let mut out = Vec::new();
    while let Some(o) = dec.next() {
        match o {
            Output::Ubx(m) => out.push((m.message, m.epoch)),
            other => panic!("{other:?}"),
        }
    }
    out
}

#[test]
fn leap_second_epoch() {
    // 2016-12-31: GPS - UTC was 17 s until the leap second 23:59:60, 18 s after it.
    // GPS week 1930 began 2017-01-01T00:00:00 GPS = 2016-12-31T23:59:43 UTC.
    let utc = |day, h, m, s| UtcFields {
        year: if day == 31 { 2016 } else { 2017 },
        month: if day == 31 { 12 } else { 1 },
        day,
        hour: h,
        min: m,
        sec: s,
        nano: 500_000_000,
    };
    let epochs = [
        (16_500, utc(31, 23, 59, 59)),
        (17_500, utc(31, 23, 59, 60)),
        (18_500, utc(1, 0, 0, 0)),
    ];
    let mut stream = Vec::new();
    for (itow, u) in epochs {
        write_ubx_frame(0x01, 0x07, &pvt(itow, u, 0x01).emit(), &mut stream).unwrap();
    }
    let got = decode_all(&stream);
    let times: Vec<GpsTime> = got.iter().map(|(_, t)| t.expect("epoch")).collect();
    assert_eq!(times[1], GpsTime(1930 * NS_PER_WEEK + 17_500_000_000));
    assert_eq!(times[1].week(), 1930);
    // One second apart across the leap second, as GPS time must be.
    assert_eq!(times[1].0 - times[0].0, NS_PER_S);
    assert_eq!(times[2].0 - times[1].0, NS_PER_S);
    assert_eq!(times[1].tai_ns() - times[1].0, TAI_MINUS_GPS_NS);
    let Message::NavPvt(p) = &got[1].0 else {
        panic!()
    };
    assert_eq!(p.utc.sec, 60);
}

#[test]
fn negative_nano_and_week_rollover() {
    // Saturday 23:59:59.9999 GPS at the end of week 2050: iTOW rounds up to the next week.
    // UTC = GPS - 18 s -> 2019-04-27T23:59:42 minus 100 us, date still valid.
    let u = UtcFields {
        year: 2019,
        month: 4,
        day: 27,
        hour: 23,
        min: 59,
        sec: 42,
        nano: -100_000,
    };
    let mut stream = Vec::new();
    write_ubx_frame(0x01, 0x07, &pvt(0, u, 0x01).emit(), &mut stream).unwrap();
    let got = decode_all(&stream);
    assert_eq!(got[0].1, Some(GpsTime(2051 * NS_PER_WEEK - 100_000)));
}

#[test]
fn rtk_fixed_and_float_flags() {
    let u = UtcFields {
        year: 2026,
        month: 12,
        day: 13,
        hour: 1,
        min: 2,
        sec: 3,
        nano: 0,
    };
    // flags: gnssFixOK | diffSoln | carrSoln << 6.
    let mut stream = Vec::new();
    for carr in 0..4u8 {
        write_ubx_frame(
            0x01,
            0x07,
            &pvt(1000, u, 0x03 | carr << 6).emit(),
            &mut stream,
        )
        .unwrap();
    }
    let got: Vec<CarrierSolution> = decode_all(&stream)
        .iter()
        .map(|(m, _)| match m {
            Message::NavPvt(p) => {
                assert!(p.diff_soln() && p.position_usable());
                p.carrier_solution()
            }
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(
        got,
        [
            CarrierSolution::None,
            CarrierSolution::Float,
            CarrierSolution::Fixed,
            CarrierSolution::Unknown(3)
        ]
    );
    // The reserved code 3 is counted, not an error.
    let mut dec = GnssDecoder::new();
    dec.push(&stream);
    while dec.next().is_some() {}
    assert_eq!(dec.stats().unknown_codes, 1);
    assert_eq!(dec.stats().decode_errors, 0);
}

#[test]
fn invalid_date_gives_no_epoch_until_a_week_is_known() {
    let u = UtcFields::default();
    let mut p = pvt(5000, u, 0);
    p.valid = 0; // no valid date/time (cold start)
    let mut stream = Vec::new();
    write_ubx_frame(0x01, 0x07, &p.emit(), &mut stream).unwrap();
    assert_eq!(decode_all(&stream)[0].1, None);
}

#[test]
fn tim_tp_pulse_time_on_a_utc_time_base() {
    // M8T log: TIM-TP on a UTC time base, so GPS time needs NAV-TIMELS currLs (18 s).
    let Some(bytes) = capture("gpsd_neo-m8t_timing_timtp.ubx") else {
        return;
    };
    let (recs, _) = run(&bytes, 4096);
    let mut leap_seen = false;
    let mut pending: Option<GpsTime> = None;
    let mut checked = 0;
    for r in &recs {
        let Rec::Ubx { message, epoch, .. } = r else {
            continue;
        };
        match message {
            Message::NavTimeLs(m) if m.valid_curr_ls() => {
                assert_eq!(m.curr_ls, 18);
                leap_seen = true;
            }
            Message::NavTimeUtc(_) => {
                // This receiver sends TIM-TP just before the NAV messages of the epoch the
                // pulse follows: the pulse is that epoch's whole second + 1 s.
                if let (Some(tp), Some(nav)) = (pending.take(), epoch) {
                    let whole = (nav.0 + NS_PER_S / 2).div_euclid(NS_PER_S) * NS_PER_S;
                    assert_eq!(tp.0, whole + NS_PER_S, "{tp:?} vs epoch {nav:?}");
                    checked += 1;
                }
            }
            Message::TimTp(tp) => {
                assert!(tp.time_base_utc());
                if !leap_seen {
                    assert_eq!(*epoch, None, "no leap seconds known yet");
                    continue;
                }
                let t = epoch.expect("pulse time");
                let utc = i64::from(tp.week) * NS_PER_WEEK + tp.tow_ns();
                assert_eq!(t.0, utc + 18 * NS_PER_S);
                assert_eq!(t.0 % NS_PER_S, 0, "1 PPS on the whole second");
                pending = Some(t);
            }
            _ => {}
        }
    }
    assert!(checked >= 150, "{checked}");
}
