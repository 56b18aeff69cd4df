//! `twinfuse run` with serial devices over pseudo-terminal pairs: the daemon opens the
//! slave end behind a symlink (a stable device path) while the test plays a log into the
//! master end, unplugs the device (the pty and its path vanish) and plugs it back in.
//! The AHRS log is generated with the Xsens emit side, so this always runs; the u-blox
//! part plays the real F9P log from the shared data when it is there.

use std::io::Write;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serialport::TTYPort;
use twinfuse::config::Config;
use twinfuse::nav::{NavData, NavRecord};
use twinfuse::pipeline::live::start_live_with;
use twinfuse_xsens::{Reals, Sample, UtcTime, emit_mtdata2, xdi::DataId};

#[path = "common/pty.rs"]
mod pty;
use pty::{plug, wait_for};

/// An MTData2 log of `n` samples 10 ms apart starting at `t0_unix_s` (UTC valid, quaternion).
fn ahrs_log(t0_unix_s: u64, first_counter: u16, n: u16) -> Vec<u8> {
    let (mut out, mut scratch, mut msg) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..n {
        let ms = u64::from(k) * 10;
        let secs = t0_unix_s + ms / 1000;
        let sod = secs % 86_400;
        let mut s = Sample::default();
        s.utc_time = Some(UtcTime {
            ns: (ms % 1000) as u32 * 1_000_000,
            // The date is fixed: only the time of day moves in these few seconds.
            year: 2026,
            month: 12,
            day: 13,
            hour: (sod / 3600) as u8,
            minute: (sod / 60 % 60) as u8,
            second: (sod % 60) as u8,
            flags: UtcTime::VALID_UTC,
        });
        s.quaternion = Some(Reals {
            values: [1.0, 0.0, 0.0, 0.0],
            id: DataId(0x2010),
        });
        s.packet_counter = Some(first_counter.wrapping_add(k));
        s.set_order(&[DataId(0x1020), DataId(0x1010), DataId(0x2010)]);
        msg.clear();
        emit_mtdata2(&s, &mut scratch, &mut msg).unwrap();
        out.extend_from_slice(&msg);
    }
    out
}

/// Plays `log` into the master end in odd-sized pieces, so messages span reads.
fn play(master: &mut TTYPort, log: &[u8]) {
    for piece in log.chunks(77) {
        master.write_all(piece).unwrap();
        std::thread::sleep(Duration::from_micros(300));
    }
    master.flush().unwrap();
}

fn config(dir: &Path, with_gnss: bool) -> Config {
    let gnss = if with_gnss {
        format!(
            "[[serial]]\nname = \"gnss\"\nkind = \"ublox\"\npath = \"{}\"\nbaud = 460800\n",
            dir.join("ttyGNSS").display()
        )
    } else {
        String::new()
    };
    let text = format!(
        r#"
[daemon]
rate_hz = 200

[[serial]]
name = "ahrs"
kind = "xsens"
path = "{}"
baud = 921600

{gnss}

[[sink]]
path = "{}"
input = "nav"
formats = ["jsonl"]
queue = 4096
"#,
        dir.join("ttyAHRS").display(),
        dir.join("nav").display()
    );
    Config::parse(&text, "live.toml".as_ref(), "".as_ref()).unwrap()
}

#[test]
fn serial_logs_played_into_ptys_are_read_and_survive_an_unplug() {
    let gnss_log = twinfuse_testdata::shared_data("gnss/gpsd_zed-f9p_hpg111_hp.ubx")
        .map(|p| std::fs::read(p).unwrap());
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), gnss_log.is_some());
    let ahrs_link = dir.path().join("ttyAHRS");
    let (mut ahrs, ahrs_slave) = plug(&ahrs_link, Duration::from_millis(20));
    let gnss = gnss_log
        .as_ref()
        .map(|_| plug(&dir.path().join("ttyGNSS"), Duration::from_millis(20)));

    let records: Arc<Mutex<Vec<NavRecord>>> = Arc::default();
    let r = records.clone();
    let live = start_live_with(&cfg, Vec::new(), move |p| {
        p.on_nav(move |rec| r.lock().unwrap().push(rec.clone()))
    })
    .unwrap();
    let count = |kind: fn(&NavData) -> bool| {
        records
            .lock()
            .unwrap()
            .iter()
            .filter(|r| kind(&r.data))
            .count()
    };
    let attitudes = || count(|d| matches!(d, NavData::Attitude(_)));
    let fixes = || count(|d| matches!(d, NavData::GnssFix(_)));

    // Give the reader a moment to open the port before the first bytes arrive.
    std::thread::sleep(Duration::from_millis(200));
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs();
    play(&mut ahrs, &ahrs_log(now, 0, 60));
    if let (Some((master, _)), Some(log)) = (&gnss, &gnss_log) {
        let mut m = master.try_clone_native().unwrap();
        play(&mut m, log);
    }
    // Released once the order window (0.5 s of sample time) or the 2 s live bound passes.
    wait_for("attitudes from the first session", 20, || attitudes() == 60);
    if gnss_log.is_some() {
        wait_for("fixes from the F9P log", 20, || fixes() >= 29);
    }

    // Unplugged: the pty goes away and its path with it; then it comes back elsewhere.
    drop(ahrs);
    drop(ahrs_slave);
    std::fs::remove_file(&ahrs_link).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let (mut ahrs, _ahrs_slave) = plug(&ahrs_link, Duration::from_millis(20));
    std::thread::sleep(Duration::from_millis(400));
    play(&mut ahrs, &ahrs_log(now + 1, 60, 60));
    wait_for("attitudes after the reconnect", 20, || attitudes() >= 120);

    let summary = live.stop();
    let a = &summary.processor.serial[0].stats;
    assert_eq!(a.sessions, 2, "one session per plug-in");
    assert_eq!(a.nav.attitudes, 120);
    assert_eq!(a.framing_errors + a.data_errors, 0);
    let port = &summary.serial[0];
    use std::sync::atomic::Ordering::Relaxed;
    assert!(port.stats.opens.load(Relaxed) >= 2);
    assert!(port.stats.disconnects.load(Relaxed) >= 1);
    // Stamped by the device's UTC time; the nav sink wrote every record.
    let recs = records.lock().unwrap();
    let ahrs_recs: Vec<&NavRecord> = recs
        .iter()
        .filter(|r| matches!(r.data, NavData::Attitude(_)))
        .collect();
    assert!(
        ahrs_recs
            .iter()
            .all(|r| r.stamp.source == twinfuse::time::ClockSource::Gnss)
    );
    assert!(ahrs_recs.windows(2).all(|w| w[0].stamp.t < w[1].stamp.t));
    let lines = std::fs::read_to_string(dir.path().join("nav/nav.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), recs.len());
}
