//! Raw serial logs through the daemon's serial path: `inspect` counts against the shared
//! data's `expected/` summaries, replayed fixes against the expected NAV-HPPOSLLH rows and
//! Xsens GNSS PVT, sample-time order, the same output at any chunk size, and the lever arm
//! end to end with a synthetic AHRS log of known attitude.

use std::path::Path;
use std::sync::{Arc, Mutex};

use twinfuse::config::{Config, SerialKind};
use twinfuse::nav::{LeverArmStatus, NavData, NavRecord};
use twinfuse::pipeline::ProcessorSummary;
use twinfuse::pipeline::build_processor;
use twinfuse::pipeline::serial_inspect::inspect_serial_log;
use twinfuse::pipeline::serial_replay::{SerialLog, detect_serial_log, feed_serial_logs};
use twinfuse_testdata::shared_data;

const TWO_DEVICES: &str = r#"
[[serial]]
name = "gnss"
kind = "ublox"
path = "/dev/null"
baud = 460800
lever_arm = [1.0, 0.0, 0.29]

[[serial]]
name = "ahrs"
kind = "xsens"
path = "/dev/null"
baud = 921600
"#;

fn config(text: &str) -> Config {
    Config::parse(text, "serial.toml".as_ref(), "".as_ref()).unwrap()
}

/// Replays `logs` (device index, file) through a processor built from `cfg`.
fn replay(
    cfg: &Config,
    logs: &[(usize, &Path)],
    chunk: usize,
) -> (Vec<NavRecord>, ProcessorSummary) {
    let mut p = build_processor(cfg, &[]).unwrap();
    let got = Arc::new(Mutex::new(Vec::new()));
    let g = got.clone();
    p.on_nav(move |r| g.lock().unwrap().push(r.clone()));
    let logs: Vec<SerialLog> = logs
        .iter()
        .map(|(d, p)| SerialLog {
            device: *d,
            path: p.to_path_buf(),
        })
        .collect();
    feed_serial_logs(&mut p, &logs, chunk).unwrap();
    let summary = p.finish(Default::default());
    let records = std::mem::take(&mut *got.lock().unwrap());
    (records, summary)
}

fn expected(folder: &str) -> Option<serde_json::Value> {
    let path = shared_data(&format!("{folder}/expected/summary.json"))?;
    Some(serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap())
}

#[test]
fn xsens_inspect_matches_the_expected_summary() {
    let Some(summary) = expected("xsens") else {
        return;
    };
    for entry in summary.as_array().unwrap() {
        let file = entry["file"].as_str().unwrap();
        let path = shared_data(&format!("xsens/{file}")).unwrap();
        assert_eq!(detect_serial_log(&path), Some(SerialKind::Xsens), "{file}");
        let r = inspect_serial_log(&path, SerialKind::Xsens).unwrap();
        assert_eq!(r.bytes, entry["bytes"].as_u64().unwrap(), "{file}");
        let mtdata2 = r.messages.iter().find(|m| m.id == "0x36").unwrap();
        assert_eq!(mtdata2.count, entry["mtdata2_messages"].as_u64().unwrap());
        let ids = entry["data_ids"].as_object().unwrap();
        assert_eq!(r.data_ids.len(), ids.len(), "{file}");
        for (key, n) in ids {
            let hex = key.split_whitespace().next().unwrap();
            let got = r
                .data_ids
                .iter()
                .find(|d| d.id.eq_ignore_ascii_case(hex))
                .unwrap_or_else(|| panic!("{file}: {key} missing"));
            assert_eq!(got.count, n.as_u64().unwrap(), "{file} {key}");
        }
        let skipped = entry["framing"]["skipped_bytes"].as_u64().unwrap();
        assert_eq!(r.errors.skipped_bytes, skipped, "{file}");
        assert_eq!(r.errors.checksum + r.errors.data + r.errors.truncated, 0);
        if skipped > 0 {
            assert_eq!(r.error_list[0].offset, 0);
        }
    }
}

#[test]
fn ublox_inspect_matches_the_expected_summary() {
    let Some(summary) = expected("gnss") else {
        return;
    };
    for entry in summary.as_array().unwrap() {
        let file = entry["file"].as_str().unwrap();
        let path = shared_data(&format!("gnss/{file}")).unwrap();
        if detect_serial_log(&path) != Some(SerialKind::Ublox) {
            // The NMEA-only log has no UBX frame to recognise it by.
            assert!(file.ends_with(".nmea"), "{file} not detected");
            continue;
        }
        let r = inspect_serial_log(&path, SerialKind::Ublox).unwrap();
        let ubx = entry["ubx"].as_object().unwrap();
        let got: Vec<_> = r.messages.iter().filter(|m| m.protocol == "ubx").collect();
        assert_eq!(got.len(), ubx.len(), "{file}");
        for (key, n) in ubx {
            let id = key.splitn(3, ' ').take(2).collect::<Vec<_>>().join(" ");
            let m = got
                .iter()
                .find(|m| m.id == id)
                .unwrap_or_else(|| panic!("{file}: {key} missing"));
            assert_eq!(m.count, n.as_u64().unwrap(), "{file} {key}");
        }
        let rtcm: u64 = r
            .messages
            .iter()
            .filter(|m| m.protocol == "rtcm3")
            .map(|m| m.count)
            .sum();
        assert_eq!(rtcm, entry["rtcm3_total"].as_u64().unwrap(), "{file}");
        let nmea: u64 = r
            .messages
            .iter()
            .filter(|m| m.protocol == "nmea")
            .map(|m| m.count)
            .sum();
        // pyubx2 counts the cut-off last sentence of the mixed file as an error.
        assert_eq!(nmea, entry["nmea_total"].as_u64().unwrap(), "{file}");
        let bad = usize::from(file == "pyubx2_nav_badchecksum.ubx");
        assert_eq!(r.errors.checksum, bad as u64, "{file}");
    }
}

fn fixes(records: &[NavRecord]) -> Vec<(&twinfuse::nav::GnssFix, i64)> {
    records
        .iter()
        .filter_map(|r| match &r.data {
            NavData::GnssFix(f) => Some((f, r.stamp.t.ns())),
            _ => None,
        })
        .collect()
}

#[test]
fn replayed_fixes_equal_the_expected_hpposllh_rows() {
    let (Some(log), Some(csv)) = (
        shared_data("gnss/gpsd_zed-f9p_hpg111_hp.ubx"),
        shared_data("gnss/expected/gpsd_zed-f9p_hpg111_hp.pvt_hpposllh.csv"),
    ) else {
        return;
    };
    let cfg = config(&TWO_DEVICES.replace("lever_arm = [1.0, 0.0, 0.29]\n", ""));
    let (records, summary) = replay(&cfg, &[(0, &log)], 4096);
    let text = std::fs::read_to_string(csv).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let hp: Vec<&Vec<&str>> = rows.iter().filter(|r| r[2] == "NAV-HPPOSLLH").collect();
    let pvt: Vec<&Vec<&str>> = rows.iter().filter(|r| r[2] == "NAV-PVT").collect();
    let f = fixes(&records);
    assert_eq!(f.len(), 29);
    assert_eq!(hp.len(), 29);
    for (((fix, _), h), p) in f.iter().zip(&hp).zip(&pvt) {
        assert_eq!(fix.itow_ms.to_string(), h[3]);
        let num = |s: &str| s.parse::<f64>().unwrap();
        assert!(
            (fix.lat_deg - num(h[4])).abs() < 1e-12,
            "{} {}",
            fix.lat_deg,
            h[4]
        );
        assert!((fix.lon_deg - num(h[5])).abs() < 1e-12);
        // Ellipsoidal height is the fused one; hMSL is kept beside it.
        assert!((fix.height_m - num(h[6])).abs() < 1e-9);
        assert!((fix.h_msl_m.unwrap() - num(h[7])).abs() < 1e-9);
        assert!((fix.h_acc_m - num(h[8])).abs() < 1e-9);
        assert_eq!(fix.fix_type.to_string(), p[10]);
        assert_eq!(fix.num_sv.to_string(), p[13]);
        assert_eq!(fix.lever_arm, LeverArmStatus::NotConfigured);
    }
    // Epochs a second apart, on TAI (the first: 2019-04-22T21:19:20 UTC - 127.759 us).
    let t0 = f[0].1;
    let utc = 1_555_967_960_000_000_000i64 - 127_759;
    assert_eq!(t0, utc + 37_000_000_000);
    assert!(
        f.windows(2)
            .all(|w| (w[1].1 - w[0].1 - 1_000_000_000).abs() < 10_000)
    );
    assert_eq!(summary.serial[0].stats.nav.high_precision, 29);
    // 29 NAV-TIMELS, each saying GPS - UTC = 18 s as the table does: nothing to change.
    let nav = summary.serial[0].stats.nav;
    assert_eq!(
        (nav.leap_reports, nav.leap_updates, nav.leap_refused),
        (29, 0, 0)
    );
}

/// A receiver announcing a leap second the built-in table cannot know (one at the end of
/// 2030, a day ahead) extends the daemon's table: every later UTC conversion in the process
/// (capture times, device UTC) takes TAI - UTC = 38 s from 2031-01-01 on. A report that
/// contradicts the history (GPS - UTC = 17 s in 2030) is refused and counted.
#[test]
fn an_announced_leap_second_reaches_the_daemons_table() {
    use twinfuse::time::Timestamp;
    use twinfuse_ubx::msg::LeapSecondSource;
    use twinfuse_ubx::{NavTimeLs, NavTimeUtc, UtcFields, write_ubx_frame};

    let (utc_s, new_year_s) = (1_924_905_600i64, 1_924_992_000i64); // 2030-12-31, 2031-01-01
    let gps_s = utc_s - 315_964_800 + 18;
    let itow_ms = u32::try_from(gps_s.rem_euclid(604_800) * 1000).unwrap();
    let mut log = Vec::new();
    let epoch = NavTimeUtc {
        itow_ms,
        t_acc_ns: 20,
        utc: UtcFields {
            year: 2030,
            month: 12,
            day: 31,
            hour: 0,
            min: 0,
            sec: 0,
            nano: 0,
        },
        valid: 0x37,
    };
    let report = |curr_ls: i8, itow_ms: u32| NavTimeLs {
        itow_ms,
        version: 0,
        reserved0: [0; 3],
        src_of_curr_ls: LeapSecondSource::Gps,
        curr_ls,
        src_of_ls_change: LeapSecondSource::Gps,
        ls_change: 1,
        time_to_ls_event_s: 86_400,
        date_of_ls_gps_wn: 0,
        date_of_ls_gps_dn: 0,
        reserved1: [0; 3],
        valid: 0x03,
    };
    write_ubx_frame(0x01, 0x21, &epoch.emit(), &mut log).unwrap();
    write_ubx_frame(0x01, 0x26, &report(18, itow_ms).emit(), &mut log).unwrap();
    write_ubx_frame(0x01, 0x26, &report(17, itow_ms).emit(), &mut log).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("leap.ubx");
    std::fs::write(&path, &log).unwrap();

    let before = |s: i64| Timestamp::from_unix_utc_ns(s * 1_000_000_000).ns() / 1_000_000_000 - s;
    assert_eq!(before(new_year_s + 10), 37);
    let cfg = config(TWO_DEVICES);
    let (_, summary) = replay(&cfg, &[(0, &path)], 7);
    let nav = summary.serial[0].stats.nav;
    assert_eq!(
        (nav.leap_reports, nav.leap_updates, nav.leap_refused),
        (2, 1, 1)
    );
    assert_eq!(before(new_year_s - 10), 37);
    assert_eq!(before(new_year_s + 10), 38);
}

#[test]
fn xsens_replay_stamps_by_utc_and_keeps_gnss_pvt() {
    let (Some(log), Some(csv)) = (
        shared_data("xsens/einride1.output.bin"),
        shared_data("xsens/expected/einride1.output.wide.csv"),
    ) else {
        return;
    };
    let cfg = config(TWO_DEVICES);
    let (records, summary) = replay(&cfg, &[(1, &log)], 4096);
    let nav = summary.serial[1].stats.nav;
    assert_eq!(
        (nav.samples, nav.stamped_gnss_time, nav.unstamped),
        (100, 100, 0)
    );
    assert_eq!((nav.attitudes, nav.imu_samples, nav.fixes), (95, 96, 4));
    assert_eq!(records.len(), 95 + 96 + 4);
    // Sample-time order, although GNSS messages arrive after later IMU messages.
    assert!(records.windows(2).all(|w| w[0].stamp.t <= w[1].stamp.t));
    assert_eq!(summary.nav_order.late, 0);
    // 2019-01-20T13:47:24.1219 UTC is the first message's UtcTime.
    assert_eq!(
        records[0].stamp.t.ns(),
        1_547_992_044_121_900_000 + 37_000_000_000
    );

    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (lat, lon, height) = (
        col("GnssPvtData.lat"),
        col("GnssPvtData.lon"),
        col("GnssPvtData.height"),
    );
    let expected: Vec<(f64, f64, f64)> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| !r[lat].is_empty())
        .map(|r| {
            let v = |i: usize| r[i].parse::<f64>().unwrap();
            (v(lat) * 1e-7, v(lon) * 1e-7, v(height) * 1e-3)
        })
        .collect();
    let f = fixes(&records);
    assert_eq!(f.len(), expected.len());
    for ((fix, _), e) in f.iter().zip(&expected) {
        assert_eq!((fix.lat_deg, fix.lon_deg, fix.height_m), *e);
    }
}

#[test]
fn replay_output_is_identical_at_any_chunk_size() {
    let (Some(gnss), Some(ahrs)) = (
        shared_data("gnss/gpsd_zed-f9p_hpg111_hp.ubx"),
        shared_data("xsens/einride4.output.bin"),
    ) else {
        return;
    };
    let cfg = config(TWO_DEVICES);
    let lines = |chunk| {
        let (r, _) = replay(&cfg, &[(0, &gnss), (1, &ahrs)], chunk);
        r.iter().map(|r| r.to_json().unwrap()).collect::<Vec<_>>()
    };
    let reference = lines(4096);
    assert_eq!(reference.len(), 29 + 95 + 96 + 4);
    for chunk in [1, 7, 100, 1 << 20] {
        assert_eq!(lines(chunk), reference, "chunk {chunk}");
    }
}

#[test]
fn raw_log_without_utc_is_unstamped_and_counted() {
    let Some(log) = shared_data("xsens/markvilar_mti-g-700_quat_20260412.bin") else {
        return;
    };
    let cfg = config(TWO_DEVICES);
    let (records, summary) = replay(&cfg, &[(1, &log)], 4096);
    assert!(records.is_empty());
    let st = &summary.serial[1].stats;
    assert_eq!((st.nav.samples, st.nav.unstamped), (8015, 8015));
    assert_eq!(summary.serial[1].xsens_framing.unwrap().skipped_bytes, 32);
}

// ---- lever arm end to end: a synthetic AHRS log at the GNSS epochs of a real .ubx log ----

/// Civil date of days since 1970-01-01 (H. Hinnant's algorithm).
fn civil(days: i64) -> (i64, u8, u8) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

fn ahrs_log_at(tai_ns: &[i64], yaw_deg: f64) -> Vec<u8> {
    use twinfuse_xsens::{Reals, Sample, UtcTime, emit_mtdata2, xdi::DataId};
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_deg.to_radians());
    let (mut out, mut scratch) = (Vec::new(), Vec::new());
    for &t in tai_ns {
        let unix = t - 37_000_000_000;
        let (secs, ns) = (
            unix.div_euclid(1_000_000_000),
            unix.rem_euclid(1_000_000_000),
        );
        let (y, mo, d) = civil(secs.div_euclid(86_400));
        let sod = secs.rem_euclid(86_400);
        let mut s = Sample::default();
        s.utc_time = Some(UtcTime {
            ns: ns as u32,
            year: y as u16,
            month: mo,
            day: d,
            hour: (sod / 3600) as u8,
            minute: (sod / 60 % 60) as u8,
            second: (sod % 60) as u8,
            flags: UtcTime::VALID_UTC,
        });
        s.quaternion = Some(Reals {
            values: [q.w, q.i, q.j, q.k],
            id: DataId(0x2013),
        });
        s.set_order(&[DataId(0x1010), DataId(0x2013)]);
        emit_mtdata2(&s, &mut scratch, &mut out).unwrap();
    }
    out
}

#[test]
fn lever_arm_is_applied_with_a_known_attitude() {
    let Some(gnss) = shared_data("gnss/gpsd_zed-f9p_hpg111_hp.ubx") else {
        return;
    };
    let cfg = config(TWO_DEVICES);
    // Without an attitude, every fix says the lever arm was not applied.
    let (alone, _) = replay(&cfg, &[(0, &gnss)], 4096);
    let antenna: Vec<(f64, f64, f64, i64)> = fixes(&alone)
        .iter()
        .map(|(f, t)| {
            assert_eq!(f.lever_arm, LeverArmStatus::NoAttitude);
            (f.lat_deg, f.lon_deg, f.height_m, *t)
        })
        .collect();
    // An AHRS heading north (ENU yaw 90 deg) 10 ms before each fix, all but the last.
    let times: Vec<i64> = antenna[..antenna.len() - 1]
        .iter()
        .map(|a| a.3 - 10_000_000)
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let ahrs = dir.path().join("ahrs.bin");
    std::fs::write(&ahrs, ahrs_log_at(&times, 90.0)).unwrap();
    let (both, _) = replay(&cfg, &[(0, &gnss), (1, &ahrs)], 333);
    let moved = fixes(&both);
    assert_eq!(moved.len(), antenna.len());
    for ((fix, _), a) in moved.iter().zip(&antenna[..antenna.len() - 1]) {
        assert_eq!(fix.lever_arm, LeverArmStatus::Applied);
        assert_eq!(fix.antenna, Some([a.0, a.1, a.2]));
        // Antenna 1 m ahead, 0.29 m up; heading north: the reference is 1 m south, 0.29 m down.
        let enu = twinfuse::geo::LocalEnu::new(twinfuse::geo::Geodetic::new(a.0, a.1, a.2))
            .unwrap()
            .forward(twinfuse::geo::Geodetic::new(
                fix.lat_deg,
                fix.lon_deg,
                fix.height_m,
            ))
            .unwrap();
        assert!(
            (enu - nalgebra::Vector3::new(0.0, -1.0, -0.29)).norm() < 1e-6,
            "{enu}"
        );
    }
    // The last fix's newest attitude is 1 s old: beyond max_attitude_age_ms, flagged.
    assert_eq!(
        moved.last().unwrap().0.lever_arm,
        LeverArmStatus::NoAttitude
    );
}

#[test]
fn bad_serial_config_keys_are_named() {
    let key = |text: &str| match Config::parse(text, "t.toml".as_ref(), "".as_ref()) {
        Err(twinfuse::config::ConfigError::Invalid { key, .. }) => key,
        other => panic!("expected an invalid key, got {other:?}"),
    };
    assert_eq!(
        key(&TWO_DEVICES.replace("baud = 921600", "baud = 12")),
        "serial[1].baud"
    );
    assert_eq!(
        key(&TWO_DEVICES.replace("name = \"ahrs\"", "name = \"gnss\"")),
        "serial[1].name"
    );
    assert_eq!(
        key(&TWO_DEVICES.replace(
            "lever_arm = [1.0, 0.0, 0.29]",
            "lever_arm = [1.0, nan, 0.0]"
        )),
        "serial[0].lever_arm"
    );
    assert_eq!(
        key(&format!("{TWO_DEVICES}lever_arm = [0.0, 0.0, 1.0]\n")),
        "serial[1].lever_arm"
    );
    assert_eq!(
        key(&TWO_DEVICES.replace(
            "baud = 460800",
            "baud = 460800\nconfigure = { messages = [\"nav_pvt\", \"nav_sat\"] }"
        )),
        "serial[0].configure.messages[1]"
    );
    assert_eq!(
        key(&format!(
            "{TWO_DEVICES}configure = {{ outputs = [[0x2010, 100], [0x12345, 1]] }}\n"
        )),
        "serial[1].configure.outputs[1]"
    );
    assert_eq!(
        key(&format!("{TWO_DEVICES}configure = {{ rate_ms = 100 }}\n")),
        "serial[1].configure.outputs"
    );
    assert_eq!(
        key(&format!(
            "{TWO_DEVICES}configure = {{ outputs = [[0x2010, 100]], attempts = 0 }}\n"
        )),
        "serial[1].configure.attempts"
    );
    assert_eq!(
        key(&TWO_DEVICES.replace(
            "baud = 460800",
            "baud = 460800\nconfigure = { timeout_ms = 5 }"
        )),
        "serial[0].configure.timeout_ms"
    );
    let both = format!(
        "{}configure = {{ outputs = [[0x2010, 100]], attempts = 20, timeout_ms = 60000 }}\n",
        TWO_DEVICES.replace(
            "baud = 460800",
            "baud = 460800\nconfigure = { attempts = 1, timeout_ms = 10 }"
        )
    );
    assert!(Config::parse(&both, "t.toml".as_ref(), "".as_ref()).is_ok());
    // Unknown keys and kinds are named by the TOML parser.
    let e = Config::parse(
        &TWO_DEVICES.replace("kind = \"xsens\"", "kind = \"novatel\""),
        "t.toml".as_ref(),
        "".as_ref(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("novatel"), "{e}");
    let e = Config::parse(
        &format!("{TWO_DEVICES}parity = 1\n"),
        "t.toml".as_ref(),
        "".as_ref(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("parity"), "{e}");
    // A nav sink writes JSON lines and only those.
    let sink = "[[sink]]\npath = \"out\"\ninput = \"nav\"\nformats = [\"pcd\"]\n";
    assert_eq!(key(&format!("{TWO_DEVICES}{sink}")), "sink[0].formats");
}
