//! Typed values against the independent decoder's CSVs in ../shared/data/gnss/expected:
//! every listed row, at the same position in the stream (1-based frame index over UBX,
//! NMEA and RTCM3), exact integers and exact decimal strings computed from them.

mod common;

use common::{Rec, Row, capture, expected_csv, fixed, frames, run};
use twinfuse_ubx::{Message, NavPvt};

/// The typed message at 1-based frame `index` of the stream.
fn message_at<'a>(fr: &[&'a Rec], index: i64) -> &'a Message {
    match fr.get(index as usize - 1) {
        Some(Rec::Ubx { message, .. }) => message,
        other => panic!("frame {index} is not UBX: {other:?}"),
    }
}

fn check_pvt(r: &Row, p: &NavPvt) {
    assert_eq!(i64::from(p.itow_ms), r.int("iTOW"));
    assert_eq!(i64::from(p.lat_e7deg), r.int("lat_raw"));
    assert_eq!(i64::from(p.lon_e7deg), r.int("lon_raw"));
    assert_eq!(i64::from(p.height_ellipsoid_mm), r.int("height_raw_mm"));
    assert_eq!(i64::from(p.height_msl_mm), r.int("hmsl_raw_mm"));
    assert_eq!(fixed(p.lat_e7deg.into(), 7), r.get("lat_deg"));
    assert_eq!(fixed(p.lon_e7deg.into(), 7), r.get("lon_deg"));
    assert_eq!(fixed(p.height_ellipsoid_mm.into(), 3), r.get("height_m"));
    assert_eq!(fixed(p.height_msl_mm.into(), 3), r.get("hmsl_m"));
    assert_eq!(fixed(p.h_acc_mm.into(), 3), r.get("hacc_m"));
    assert_eq!(fixed(p.v_acc_mm.into(), 3), r.get("vacc_m"));
    assert_eq!(i64::from(p.fix_type.raw()), r.int("fixType"));
    assert_eq!(i64::from(p.gnss_fix_ok()), r.int("gnssFixOK"));
    assert_eq!(i64::from(p.carrier_solution().raw()), r.int("carrSoln"));
    assert_eq!(i64::from(p.num_sv), r.int("numSV"));
    assert_eq!(i64::from(p.invalid_llh()), r.int("invalidLlh"));
    let u = &p.utc;
    let utc = format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02} nano={} valid=0x{:02X}",
        u.year, u.month, u.day, u.hour, u.min, u.sec, u.nano, p.valid
    );
    assert_eq!(utc, r.get("utc"));
}

#[test]
fn nav_pvt_and_hpposllh_rows() {
    let files = [
        "gpsd_zed-f9p_hpg111_hp",
        "gpsd_zed-f9p_hpg113_ubx_rtcm3",
        "gpsd_zed-f9p_hpg132_rtkfloat",
        "gpsd_zed-f9t_tim225_ubx_nmea",
        "pygpsclient_m8_cartrip",
        "pyubx2_mixed_nmea_ubx_epoch",
        "pyubx2_zed-f9p_ucenter_config",
        "pyubx2_zed-x20p_nav_all",
    ];
    for name in files {
        let Some((header, rows)) = expected_csv(&format!("{name}.pvt_hpposllh.csv")) else {
            return;
        };
        let bytes = capture(&format!("{name}.ubx")).expect("capture");
        let (recs, _) = run(&bytes, 4096);
        let fr = frames(&recs);
        let (mut pvt, mut hp) = (0, 0);
        for fields in &rows {
            let r = Row {
                header: &header,
                fields,
            };
            match (r.get("msg"), message_at(&fr, r.int("index"))) {
                ("NAV-PVT", Message::NavPvt(p)) => {
                    check_pvt(&r, p);
                    pvt += 1;
                }
                ("NAV-HPPOSLLH", Message::NavHpPosLlh(h)) => {
                    assert_eq!(i64::from(h.itow_ms), r.int("iTOW"));
                    assert_eq!(i64::from(h.lat_e7deg), r.int("lat_raw"));
                    assert_eq!(i64::from(h.lat_hp_e9deg), r.int("latHp"));
                    assert_eq!(i64::from(h.lon_hp_e9deg), r.int("lonHp"));
                    assert_eq!(i64::from(h.height_ellipsoid_hp_e4m), r.int("heightHp"));
                    assert_eq!(i64::from(h.height_msl_hp_e4m), r.int("hmslHp"));
                    assert_eq!(fixed(h.lat_e9deg(), 9), r.get("lat_deg"));
                    assert_eq!(fixed(h.lon_e9deg(), 9), r.get("lon_deg"));
                    assert_eq!(fixed(h.height_ellipsoid_e4m(), 4), r.get("height_m"));
                    assert_eq!(fixed(h.height_msl_e4m(), 4), r.get("hmsl_m"));
                    assert_eq!(fixed(h.h_acc_e4m.into(), 4), r.get("hacc_m"));
                    assert_eq!(fixed(h.v_acc_e4m.into(), 4), r.get("vacc_m"));
                    assert_eq!(i64::from(h.invalid_llh()), r.int("invalidLlh"));
                    hp += 1;
                }
                (want, got) => panic!(
                    "{name} row {:?}: expected {want}, got {got:?}",
                    r.get("index")
                ),
            }
        }
        assert_eq!(pvt + hp, rows.len(), "{name}");
        eprintln!("{name}: {pvt} NAV-PVT and {hp} NAV-HPPOSLLH rows equal");
    }
}

#[test]
fn nav_timeutc_timels_eoe_rows() {
    let Some(bytes) = capture("gpsd_zed-f9p_hpg111_hp.ubx") else {
        return;
    };
    let (recs, _) = run(&bytes, 4096);
    let fr = frames(&recs);

    let (h, rows) = expected_csv("gpsd_zed-f9p_hpg111_hp.nav-timeutc.csv").expect("csv");
    assert_eq!(rows.len(), 29);
    for fields in &rows {
        let r = Row { header: &h, fields };
        let Message::NavTimeUtc(m) = message_at(&fr, r.int("index")) else {
            panic!("not TIMEUTC")
        };
        assert_eq!(i64::from(m.itow_ms), r.int("iTOW"));
        assert_eq!(i64::from(m.t_acc_ns), r.int("tAcc"));
        assert_eq!(i64::from(m.utc.nano), r.int("nano"));
        assert_eq!(i64::from(m.utc.year), r.int("year"));
        assert_eq!(i64::from(m.utc.month), r.int("month"));
        assert_eq!(i64::from(m.utc.day), r.int("day"));
        assert_eq!(i64::from(m.utc.hour), r.int("hour"));
        assert_eq!(i64::from(m.utc.min), r.int("min"));
        assert_eq!(i64::from(m.utc.sec), r.int("sec"));
        assert_eq!(i64::from(m.valid_tow()), r.int("validTOW"));
        assert_eq!(i64::from(m.valid_wkn()), r.int("validWKN"));
        assert_eq!(i64::from(m.valid_utc()), r.int("validUTC"));
        assert_eq!(i64::from(m.auth_status()), r.int("authStatus"));
        assert_eq!(i64::from(m.utc_standard().raw()), r.int("utcStandard"));
    }

    let (h, rows) = expected_csv("gpsd_zed-f9p_hpg111_hp.nav-timels.csv").expect("csv");
    assert_eq!(rows.len(), 29);
    for fields in &rows {
        let r = Row { header: &h, fields };
        let Message::NavTimeLs(m) = message_at(&fr, r.int("index")) else {
            panic!("not TIMELS")
        };
        assert_eq!(i64::from(m.itow_ms), r.int("iTOW"));
        assert_eq!(i64::from(m.version), r.int("version"));
        assert_eq!(i64::from(m.src_of_curr_ls.raw()), r.int("srcOfCurrLs"));
        assert_eq!(i64::from(m.curr_ls), r.int("currLs"));
        assert_eq!(i64::from(m.src_of_ls_change.raw()), r.int("srcOfLsChange"));
        assert_eq!(i64::from(m.ls_change), r.int("lsChange"));
        assert_eq!(i64::from(m.time_to_ls_event_s), r.int("timeToLsEvent"));
        assert_eq!(i64::from(m.date_of_ls_gps_wn), r.int("dateOfLsGpsWn"));
        assert_eq!(i64::from(m.date_of_ls_gps_dn), r.int("dateOfLsGpsDn"));
        assert_eq!(i64::from(m.valid_curr_ls()), r.int("validCurrLs"));
        assert_eq!(
            i64::from(m.valid_time_to_ls_event()),
            r.int("validTimeToLsEvent")
        );
        // pyubx2 prints multi-byte reserved fields as one little-endian integer.
        let le = |b: &[u8]| b.iter().rev().fold(0i64, |acc, &x| acc << 8 | i64::from(x));
        assert_eq!(le(&m.reserved0), r.int("reserved0"));
        assert_eq!(le(&m.reserved1), r.int("reserved1"));
    }

    let (h, rows) = expected_csv("gpsd_zed-f9p_hpg111_hp.nav-eoe.csv").expect("csv");
    assert_eq!(rows.len(), 29);
    for fields in &rows {
        let r = Row { header: &h, fields };
        let Message::NavEoe(m) = message_at(&fr, r.int("index")) else {
            panic!("not EOE")
        };
        assert_eq!(i64::from(m.itow_ms), r.int("iTOW"));
    }
}

#[test]
fn tim_tp_rows() {
    let Some(bytes) = capture("gpsd_neo-m8t_timing_timtp.ubx") else {
        return;
    };
    let (recs, _) = run(&bytes, 4096);
    let fr = frames(&recs);
    let (h, rows) = expected_csv("gpsd_neo-m8t_timing_timtp.tim-tp.csv").expect("csv");
    assert_eq!(rows.len(), 152);
    for fields in &rows {
        let r = Row { header: &h, fields };
        let Message::TimTp(m) = message_at(&fr, r.int("index")) else {
            panic!("not TIM-TP")
        };
        assert_eq!(i64::from(m.tow_ms), r.int("towMS"));
        // pyubx2 scales towSubMS by 2^-32 ms.
        assert_eq!(
            f64::from(m.tow_sub_ms) * 2f64.powi(-32),
            r.float("towSubMS")
        );
        assert_eq!(i64::from(m.q_err_ps), r.int("qErr"));
        assert_eq!(i64::from(m.week), r.int("week"));
        assert_eq!(i64::from(m.time_base_utc()), r.int("timeBase"));
        assert_eq!(i64::from(m.utc_available()), r.int("utc"));
        assert_eq!(i64::from(m.raim().raw()), r.int("raim"));
        assert_eq!(i64::from(m.q_err_invalid()), r.int("qErrInvalid"));
        assert_eq!(i64::from(m.tp_not_locked()), r.int("TpNotLocked"));
        assert_eq!(i64::from(m.time_ref_gnss().raw()), r.int("timeRefGnss"));
        assert_eq!(i64::from(m.utc_standard().raw()), r.int("utcStandard"));
    }
}

#[test]
fn nav_cov_rows() {
    let Some(bytes) = capture("pyubx2_zed-x20p_nav_all.ubx") else {
        return;
    };
    let (recs, _) = run(&bytes, 4096);
    let fr = frames(&recs);
    let (h, rows) = expected_csv("pyubx2_zed-x20p_nav_all.nav-cov.csv").expect("csv");
    assert_eq!(rows.len(), 2);
    let names = ["NN", "NE", "ND", "EE", "ED", "DD"];
    for fields in &rows {
        let r = Row { header: &h, fields };
        let Message::NavCov(m) = message_at(&fr, r.int("index")) else {
            panic!("not COV")
        };
        assert_eq!(i64::from(m.itow_ms), r.int("iTOW"));
        assert_eq!(i64::from(m.version), r.int("version"));
        assert_eq!(i64::from(m.pos_cov_valid), r.int("posCovValid"));
        assert_eq!(i64::from(m.vel_cov_valid), r.int("velCovValid"));
        let le = m
            .reserved
            .iter()
            .rev()
            .fold(0u128, |acc, &x| acc << 8 | u128::from(x));
        assert_eq!(le.to_string(), r.get("reserved0"));
        for (i, n) in names.iter().enumerate() {
            // pyubx2 prints the f32 widened to f64 with the shortest round-trip repr.
            assert_eq!(
                f64::from(m.pos_cov_ned_m2[i]),
                r.float(&format!("posCov{n}"))
            );
            assert_eq!(
                f64::from(m.vel_cov_ned_m2_s2[i]),
                r.float(&format!("velCov{n}"))
            );
        }
    }
}

#[test]
fn nav_relposned_rows() {
    for name in ["pyubx2_zed-x20p_nav_all", "pyubx2_zed-f9p_ucenter_config"] {
        let Some(bytes) = capture(&format!("{name}.ubx")) else {
            return;
        };
        let (recs, _) = run(&bytes, 4096);
        let fr = frames(&recs);
        let (h, rows) = expected_csv(&format!("{name}.nav-relposned.csv")).expect("csv");
        assert_eq!(rows.len(), 2);
        for fields in &rows {
            let r = Row { header: &h, fields };
            let Message::NavRelPosNed(m) = message_at(&fr, r.int("index")) else {
                panic!("not RELPOSNED")
            };
            assert_eq!(i64::from(m.version), r.int("version"));
            assert_eq!(i64::from(m.ref_station_id), r.int("refStationID"));
            assert_eq!(i64::from(m.itow_ms), r.int("iTOW"));
            // pyubx2: relPos in cm with the 0.1 mm part added; acc in mm.
            let [n, e, d] = m.rel_pos_ned_e4m();
            assert_eq!(n as f64 / 100.0, r.float("relPosN"));
            assert_eq!(e as f64 / 100.0, r.float("relPosE"));
            assert_eq!(d as f64 / 100.0, r.float("relPosD"));
            assert_eq!(
                m.rel_pos_length_e4m() as f64 / 100.0,
                r.float("relPosLength")
            );
            assert_eq!(
                f64::from(m.rel_pos_heading_e5deg) * 1e-5,
                r.float("relPosHeading")
            );
            assert_eq!(f64::from(m.acc_e4m[0]) / 10.0, r.float("accN"));
            assert_eq!(f64::from(m.acc_e4m[1]) / 10.0, r.float("accE"));
            assert_eq!(f64::from(m.acc_e4m[2]) / 10.0, r.float("accD"));
            assert_eq!(f64::from(m.acc_e4m[3]) / 10.0, r.float("accLength"));
            assert_eq!(f64::from(m.acc_heading_e5deg) * 1e-5, r.float("accHeading"));
            assert_eq!(i64::from(m.gnss_fix_ok()), r.int("gnssFixOK"));
            assert_eq!(i64::from(m.diff_soln()), r.int("diffSoln"));
            assert_eq!(i64::from(m.rel_pos_valid()), r.int("relPosValid"));
            assert_eq!(i64::from(m.carrier_solution().raw()), r.int("carrSoln"));
            assert_eq!(i64::from(m.is_moving()), r.int("isMoving"));
            assert_eq!(i64::from(m.ref_pos_miss()), r.int("refPosMiss"));
            assert_eq!(i64::from(m.ref_obs_miss()), r.int("refObsMiss"));
            assert_eq!(
                i64::from(m.rel_pos_heading_valid()),
                r.int("relPosHeadingValid")
            );
            assert_eq!(i64::from(m.rel_pos_normalized()), r.int("relPosNormalized"));
        }
    }
}
