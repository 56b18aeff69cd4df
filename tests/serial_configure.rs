//! `twinfuse run` configuring its serial devices at start, over pseudo-terminal pairs: the
//! daemon opens the slave end behind a symlink, the test end plays the device. An emulated
//! MTi-G-710 parses the Xbus commands (driver deframer), answers with the real acknowledge
//! MIDs and streams MTData2 with exactly the outputs it was given, only once measuring; an
//! emulated ZED-F9P parses each CFG-VALSET, answers ACK-ACK (or ACK-NAK for one key) and
//! streams NAV-PVT / NAV-HPPOSLLH / NAV-EOE only once every key is set. Silent devices show
//! the named timeouts; a replug shows configuration running again on the new connection.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use nalgebra::UnitQuaternion;
use serialport::TTYPort;
use twinfuse::config::Config;
use twinfuse::nav::{NavData, NavRecord};
use twinfuse::pipeline::live::start_live_with;
use twinfuse_ubx::{FixType, NavEoe, NavHpPosLlh, NavPvt, UtcFields, write_ubx_frame};
use twinfuse_xsens::{
    Command, Deframer, Event, OutputConfiguration, OutputSetting, Reals, Reply, Sample, UtcTime,
    emit_mtdata2, xdi::DataId,
};

#[path = "common/pty.rs"]
mod pty;
use pty::{plug, wait_for};

const WAIT_S: u64 = 20;

fn unix_now() -> Duration {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap()
}

/// Civil UTC of a Unix time (days since 1970 to a date after H. Hinnant).
fn civil(unix: Duration) -> (u16, u8, u8, u8, u8, u8) {
    let secs = unix.as_secs() as i64;
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    let year = (yoe + era * 400 + i64::from(month <= 2)) as u16;
    let sod = secs.rem_euclid(86_400);
    let (h, m, s) = ((sod / 3600) as u8, (sod / 60 % 60) as u8, (sod % 60) as u8);
    (year, month, day, h, m, s)
}

// ---------------------------------------------------------------------------------------
// The emulated MTi-G-710.

/// The AHRS attitude the emulated MTi reports (local ENU <- sensor).
fn mti_attitude() -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(0.1, -0.2, 1.3)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum MtiMode {
    /// Answers every command like a real MTi; streams only in measurement.
    Answer,
    /// Ignores every command (wrong firmware, bus, baud) and streams UtcTime + Quaternion.
    Silent,
}

#[derive(Default)]
struct MtiSeen {
    /// Every command the daemon sent, in order.
    commands: Vec<Command>,
    /// MTData2 messages written.
    streamed: u32,
}

/// One MTData2 message with exactly `outputs`, in their order.
fn mti_message(outputs: &OutputConfiguration, counter: u16, out: &mut Vec<u8>) {
    let now = unix_now();
    let (year, month, day, hour, minute, second) = civil(now);
    let q = mti_attitude();
    let mut s = Sample::default();
    let mut order = Vec::new();
    for o in outputs.settings() {
        let id = o.id;
        match id.raw() & 0xFFF0 {
            0x1020 => s.packet_counter = Some(counter),
            // 10 kHz ticks of the device clock.
            0x1060 => s.sample_time_fine = Some((now.as_micros() / 100 % 864_000_000) as u32),
            0x1010 => {
                s.utc_time = Some(UtcTime {
                    ns: now.subsec_nanos() / 100_000 * 100_000,
                    year,
                    month,
                    day,
                    hour,
                    minute,
                    second,
                    flags: UtcTime::VALID_UTC,
                })
            }
            0x2010 => {
                s.quaternion = Some(Reals {
                    values: [q.w, q.i, q.j, q.k],
                    id,
                })
            }
            0x2020 => {
                // a..i column by column, as the MTi-G-710 sends it.
                let m = q.to_rotation_matrix().into_inner();
                let mut values = [0.0; 9];
                values.copy_from_slice(m.as_slice());
                s.rotation_matrix = Some(Reals { values, id });
            }
            0x4020 => {
                s.acceleration = Some(Reals {
                    values: [0.1, 0.2, 9.81],
                    id,
                })
            }
            other => panic!("the emulated MTi cannot output {other:#06x}"),
        }
        order.push(id);
    }
    s.set_order(&order);
    let mut scratch = Vec::new();
    out.clear();
    emit_mtdata2(&s, &mut scratch, out).unwrap();
}

/// Runs an MTi on `master` until `stop`; what it saw goes to `seen`.
fn mti(
    mut master: TTYPort,
    mode: MtiMode,
    seen: Arc<Mutex<MtiSeen>>,
    stop: Arc<AtomicBool>,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut deframer = Deframer::new();
        let mut buf = [0u8; 512];
        // A device in Silent mode streams what it was set up with before.
        let default_outputs = OutputConfiguration::new(&[
            setting(0x1020, 0xFFFF),
            setting(0x1010, 0xFFFF),
            setting(0x2010, 100),
        ])
        .unwrap();
        let mut measuring = (mode == MtiMode::Silent).then_some(default_outputs);
        let mut configured = default_outputs;
        let mut next_sample = Instant::now();
        let (mut counter, mut msg) = (0u16, Vec::new());
        while !stop.load(Ordering::Relaxed) {
            if let Ok(n) = master.read(&mut buf) {
                let mut replies = Vec::new();
                let mut events = deframer.push(&buf[..n]);
                while let Some(ev) = events.next() {
                    let Event::Message { frame, .. } = ev else {
                        panic!("the daemon wrote a broken frame: {ev:?}");
                    };
                    let cmd = Command::parse(&frame).unwrap().expect("a command");
                    seen.lock().unwrap().commands.push(cmd);
                    if mode == MtiMode::Silent {
                        continue;
                    }
                    replies.push(match cmd {
                        Command::GoToConfig => {
                            measuring = None;
                            Reply::GoToConfigAck
                        }
                        Command::ReqDid => Reply::DeviceId(0x0371_0042),
                        Command::SetOutputConfiguration(c) => {
                            configured = c;
                            // The ack echoes the configuration as applied.
                            Reply::OutputConfiguration(c)
                        }
                        Command::GoToMeasurement => {
                            measuring = Some(configured);
                            Reply::GoToMeasurementAck
                        }
                        other => panic!("unexpected command {other:?}"),
                    });
                }
                drop(events);
                for r in replies {
                    let mut bytes = Vec::new();
                    r.emit(&mut bytes).unwrap();
                    // In two writes, so that the reply reaches the daemon in two reads.
                    let (a, b) = bytes.split_at(bytes.len() / 2);
                    master.write_all(a).unwrap();
                    master.flush().unwrap();
                    std::thread::sleep(Duration::from_millis(2));
                    master.write_all(b).unwrap();
                }
            }
            if let Some(outputs) = &measuring
                && Instant::now() >= next_sample
            {
                next_sample += Duration::from_millis(10);
                mti_message(outputs, counter, &mut msg);
                counter = counter.wrapping_add(1);
                let (a, b) = msg.split_at(msg.len() / 3);
                master.write_all(a).unwrap();
                master.write_all(b).unwrap();
                seen.lock().unwrap().streamed += 1;
            }
        }
    })
}

fn setting(id: u16, rate_hz: u16) -> OutputSetting {
    OutputSetting {
        id: DataId(id),
        rate_hz,
    }
}

/// The commands with immediate repeats (resends on a slow machine) collapsed.
fn distinct_in_order(cmds: &[Command]) -> Vec<Command> {
    let mut out: Vec<Command> = Vec::new();
    for c in cmds {
        if out.last() != Some(c) {
            out.push(*c);
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// The emulated ZED-F9P.

#[derive(Clone, Copy)]
enum F9pMode {
    /// ACK-ACK for every key except `nak` (ACK-NAK); streams once `keys` keys are set.
    Answer { nak: Option<u32>, keys: usize },
    /// Never answers; streams from the start.
    Silent,
}

#[derive(Default)]
struct F9pSeen {
    /// (layers, key id, value bytes) of every CFG-VALSET, in order.
    valsets: Vec<(u8, u32, Vec<u8>)>,
    epochs: u32,
}

/// One epoch: NAV-PVT, NAV-HPPOSLLH, NAV-EOE at the current time (GPS = UTC + 18 s).
fn f9p_epoch(out: &mut Vec<u8>) {
    let now = unix_now();
    let ms = now.as_millis() as u64 / 100 * 100;
    let unix = Duration::from_millis(ms);
    let (year, month, day, hour, min, sec) = civil(unix);
    let gps_ms = ms - 315_964_800_000 + 18_000;
    let itow_ms = (gps_ms % (604_800 * 1000)) as u32;
    let pvt = NavPvt {
        itow_ms,
        utc: UtcFields {
            year,
            month,
            day,
            hour,
            min,
            sec,
            nano: 0,
        },
        valid: 0x07,
        t_acc_ns: 20,
        fix_type: FixType::Fix3D,
        flags: 0x01 | 0x80,
        flags2: 0xE0,
        num_sv: 24,
        lon_e7deg: 119_770_000,
        lat_e7deg: 577_080_000,
        height_ellipsoid_mm: 80_123,
        height_msl_mm: 40_001,
        h_acc_mm: 14,
        v_acc_mm: 21,
        vel_ned_mm_s: [0, 0, 0],
        ground_speed_mm_s: 0,
        head_motion_e5deg: 0,
        s_acc_mm_s: 30,
        head_acc_e5deg: 500_000,
        p_dop_e2: 120,
        flags3: 0,
        reserved: [0; 4],
        head_vehicle_e5deg: 0,
        mag_dec_e2deg: 0,
        mag_acc_e2deg: 0,
    };
    let hp = NavHpPosLlh {
        version: 0,
        reserved: [0; 2],
        flags: 0,
        itow_ms,
        lon_e7deg: pvt.lon_e7deg,
        lat_e7deg: pvt.lat_e7deg,
        height_ellipsoid_mm: pvt.height_ellipsoid_mm,
        height_msl_mm: pvt.height_msl_mm,
        lon_hp_e9deg: 12,
        lat_hp_e9deg: -7,
        height_ellipsoid_hp_e4m: 3,
        height_msl_hp_e4m: 3,
        h_acc_e4m: 140,
        v_acc_e4m: 210,
    };
    out.clear();
    write_ubx_frame(0x01, 0x07, &pvt.emit(), out).unwrap();
    write_ubx_frame(0x01, 0x14, &hp.emit(), out).unwrap();
    write_ubx_frame(0x01, 0x61, &NavEoe { itow_ms }.emit(), out).unwrap();
}

fn f9p(
    mut master: TTYPort,
    mode: F9pMode,
    seen: Arc<Mutex<F9pSeen>>,
    stop: Arc<AtomicBool>,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut demux = twinfuse_ubx::Demuxer::new();
        let mut buf = [0u8; 512];
        let mut next_epoch = Instant::now();
        let mut epoch = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            if let Ok(n) = master.read(&mut buf) {
                demux.push(&buf[..n]);
                let mut answers = Vec::new();
                while let Some(e) = demux.next() {
                    let twinfuse_ubx::Event::Frame(twinfuse_ubx::Frame::Ubx(f)) = e else {
                        panic!("the daemon wrote something else than UBX: {e:?}");
                    };
                    assert_eq!((f.class, f.id), (0x06, 0x8A), "only CFG-VALSET is sent");
                    // version, layers, 2 reserved, then one key (u32 LE) and its value.
                    let p = f.payload;
                    assert!(p.len() > 8, "a VALSET with one key: {p:02x?}");
                    assert_eq!(p[0], 0, "VALSET version");
                    let key = u32::from_le_bytes([p[4], p[5], p[6], p[7]]);
                    let value = p[8..].to_vec();
                    seen.lock().unwrap().valsets.push((p[1], key, value));
                    if let F9pMode::Answer { nak, .. } = mode {
                        answers.push(if nak == Some(key) { 0x00 } else { 0x01 });
                    }
                }
                for id in answers {
                    let mut ack = Vec::new();
                    write_ubx_frame(0x05, id, &[0x06, 0x8A], &mut ack).unwrap();
                    master.write_all(&ack).unwrap();
                }
            }
            let streaming = match mode {
                F9pMode::Silent => true,
                F9pMode::Answer { keys, .. } => {
                    let s = seen.lock().unwrap();
                    let mut ids: Vec<u32> = s.valsets.iter().map(|v| v.1).collect();
                    ids.dedup();
                    ids.len() >= keys
                }
            };
            if streaming && Instant::now() >= next_epoch {
                next_epoch += Duration::from_millis(100);
                f9p_epoch(&mut epoch);
                master.write_all(&epoch).unwrap();
                seen.lock().unwrap().epochs += 1;
            }
        }
    })
}

/// The keys the config below asks for, in the order they must go out, with their values
/// (u-blox interface description; `../shared/docs/gnss_imu.md`).
fn expected_keys(rtcm_in: bool) -> Vec<(u32, Vec<u8>)> {
    vec![
        (0x1074_0001, vec![1]),                       // CFG-UART1OUTPROT-UBX
        (0x1074_0002, vec![0]),                       // CFG-UART1OUTPROT-NMEA
        (0x1074_0004, vec![0]),                       // CFG-UART1OUTPROT-RTCM3X
        (0x1073_0001, vec![1]),                       // CFG-UART1INPROT-UBX
        (0x1073_0002, vec![0]),                       // CFG-UART1INPROT-NMEA
        (0x1073_0004, vec![u8::from(rtcm_in)]),       // CFG-UART1INPROT-RTCM3X
        (0x3021_0001, 200u16.to_le_bytes().to_vec()), // CFG-RATE-MEAS 200 ms
        (0x3021_0002, 1u16.to_le_bytes().to_vec()),   // CFG-RATE-NAV
        (0x2021_0003, vec![1]),                       // CFG-RATE-TIMEREF GPS
        (0x2091_0007, vec![1]),                       // CFG-MSGOUT-UBX_NAV_PVT_UART1
        (0x2091_0034, vec![1]),                       // CFG-MSGOUT-UBX_NAV_HPPOSLLH_UART1
        (0x2091_0160, vec![1]),                       // CFG-MSGOUT-UBX_NAV_EOE_UART1
    ]
}

// ---------------------------------------------------------------------------------------
// The daemon.

struct Devices {
    gnss: Option<&'static str>,
    ahrs: Option<&'static str>,
}

/// A config with the devices given as their `configure` tables (None: device absent).
fn config(dir: &Path, d: &Devices) -> (Config, PathBuf, PathBuf) {
    let (gnss, ahrs) = (dir.join("ttyGNSS"), dir.join("ttyAHRS"));
    let mut text = String::from("[daemon]\nrate_hz = 200\n");
    if let Some(c) = d.gnss {
        text += &format!(
            "[[serial]]\nname = \"gnss\"\nkind = \"ublox\"\npath = \"{}\"\nbaud = 460800\nconfigure = {c}\n",
            gnss.display()
        );
    }
    if let Some(c) = d.ahrs {
        text += &format!(
            "[[serial]]\nname = \"ahrs\"\nkind = \"xsens\"\npath = \"{}\"\nbaud = 921600\nconfigure = {c}\n",
            ahrs.display()
        );
    }
    let cfg = Config::parse(&text, "live.toml".as_ref(), "".as_ref()).unwrap();
    (cfg, gnss, ahrs)
}

type Records = Arc<Mutex<Vec<NavRecord>>>;

fn count(records: &Records, kind: fn(&NavData) -> bool) -> usize {
    records
        .lock()
        .unwrap()
        .iter()
        .filter(|r| kind(&r.data))
        .count()
}

fn is_attitude(d: &NavData) -> bool {
    matches!(d, NavData::Attitude(_))
}

fn is_fix(d: &NavData) -> bool {
    matches!(d, NavData::GnssFix(_))
}

const GNSS_CONFIGURE: &str =
    r#"{ rate_ms = 200, messages = ["nav_pvt", "nav_hpposllh", "nav_eoe"], timeout_ms = 3000 }"#;
/// RotationMatrix and no Quaternion: attitudes must come from the matrix.
const AHRS_CONFIGURE: &str = "{ outputs = [[0x1020, 65535], [0x1060, 65535], [0x1010, 100], [0x2020, 100], [0x4020, 100]], timeout_ms = 3000 }";

fn ahrs_outputs() -> OutputConfiguration {
    OutputConfiguration::new(&[
        setting(0x1020, 0xFFFF),
        setting(0x1060, 0xFFFF),
        setting(0x1010, 100),
        setting(0x2020, 100),
        setting(0x4020, 100),
    ])
    .unwrap()
}

fn configuration_sequence() -> Vec<Command> {
    vec![
        Command::GoToConfig,
        Command::ReqDid,
        Command::SetOutputConfiguration(ahrs_outputs()),
        Command::GoToMeasurement,
    ]
}

#[test]
fn devices_are_configured_before_they_stream_and_again_after_a_replug() {
    let dir = tempfile::tempdir().unwrap();
    let devices = Devices {
        gnss: Some(GNSS_CONFIGURE),
        ahrs: Some(AHRS_CONFIGURE),
    };
    let (cfg, gnss_link, ahrs_link) = config(dir.path(), &devices);
    let (gnss_master, _gnss_slave) = plug(&gnss_link, Duration::from_millis(10));
    let (ahrs_master, ahrs_slave) = plug(&ahrs_link, Duration::from_millis(10));
    let (stop_gnss, stop_ahrs) = (Arc::default(), Arc::new(AtomicBool::new(false)));
    let f9p_seen = Arc::new(Mutex::new(F9pSeen::default()));
    let keys = expected_keys(true);
    let gnss = f9p(
        gnss_master,
        F9pMode::Answer {
            nak: None,
            keys: keys.len(),
        },
        f9p_seen.clone(),
        Arc::clone(&stop_gnss),
    );
    let mti_seen = Arc::new(Mutex::new(MtiSeen::default()));
    let ahrs = mti(
        ahrs_master,
        MtiMode::Answer,
        mti_seen.clone(),
        stop_ahrs.clone(),
    );

    let records: Records = Arc::default();
    let r = records.clone();
    let live = start_live_with(&cfg, Vec::new(), move |p| {
        p.on_nav(move |rec| r.lock().unwrap().push(rec.clone()))
    })
    .unwrap();

    wait_for("the MTi to stream", WAIT_S, || {
        mti_seen.lock().unwrap().streamed >= 50
    });
    wait_for("the F9P to stream", WAIT_S, || {
        f9p_seen.lock().unwrap().epochs >= 5
    });
    wait_for("attitudes from the MTi", WAIT_S, || {
        count(&records, is_attitude) >= 50
    });
    wait_for("fixes from the F9P", WAIT_S, || {
        count(&records, is_fix) >= 5
    });
    assert_eq!(
        distinct_in_order(&mti_seen.lock().unwrap().commands),
        configuration_sequence()
    );
    {
        let f = f9p_seen.lock().unwrap();
        let mut sent: Vec<(u32, Vec<u8>)> = Vec::new();
        for (layers, key, value) in &f.valsets {
            assert_eq!(*layers, 0x01, "RAM layer only");
            if sent.last().map(|s| s.0) != Some(*key) {
                sent.push((*key, value.clone()));
            }
        }
        assert_eq!(sent, keys, "keys in order with their values");
    }

    // Unplugged: the pty and its path vanish; a fresh MTi (waiting for commands, silent
    // until configured) is plugged in at the same path.
    stop_ahrs.store(true, Ordering::Relaxed);
    ahrs.join().unwrap();
    drop(ahrs_slave);
    std::fs::remove_file(&ahrs_link).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let attitudes_before = count(&records, is_attitude);
    let (ahrs_master, _ahrs_slave) = plug(&ahrs_link, Duration::from_millis(10));
    let stop = Arc::new(AtomicBool::new(false));
    let mti_seen2 = Arc::new(Mutex::new(MtiSeen::default()));
    let ahrs = mti(
        ahrs_master,
        MtiMode::Answer,
        mti_seen2.clone(),
        stop.clone(),
    );
    wait_for("the replugged MTi to stream", WAIT_S, || {
        mti_seen2.lock().unwrap().streamed >= 50
    });
    wait_for("attitudes after the replug", WAIT_S, || {
        count(&records, is_attitude) >= attitudes_before + 50
    });
    assert_eq!(
        distinct_in_order(&mti_seen2.lock().unwrap().commands),
        configuration_sequence()
    );
    stop.store(true, Ordering::Relaxed);
    ahrs.join().unwrap();
    stop_gnss.store(true, Ordering::Relaxed);
    gnss.join().unwrap();

    let summary = live.stop();
    let devs = &summary.processor.serial;
    let (g, a) = (&devs[0].stats, &devs[1].stats);
    assert_eq!(
        (g.configured_ok, g.configured_failed, g.config_rejected_keys),
        (1, 0, 0),
        "{:?}",
        g.config_errors
    );
    assert_eq!(
        (a.configured_ok, a.configured_failed),
        (2, 0),
        "{:?}",
        a.config_errors
    );
    assert_eq!(a.sessions, 2);
    assert_eq!(a.framing_errors + a.data_errors + a.message_errors, 0);
    assert_eq!(g.framing_errors + g.data_errors, 0);
    // Every sample the MTi sent after configuration became an attitude from its rotation
    // matrix (no Quaternion configured) with the emulated orientation.
    let recs = records.lock().unwrap();
    let expected = mti_attitude();
    let mut attitudes = 0;
    for r in recs.iter().filter(|r| &*r.device == "ahrs") {
        if let NavData::Attitude(att) = &r.data {
            let [w, x, y, z] = att.q_enu_vehicle;
            let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
            assert!(q.angle_to(&expected) < 1e-6, "{att:?}");
            attitudes += 1;
        }
    }
    assert_eq!(attitudes, a.nav.attitudes);
    assert!(a.nav.attitudes >= 100);
    assert_eq!(a.nav.invalid_orientation, 0);
    assert!(g.nav.fixes >= 5);
}

#[test]
fn a_refused_key_is_reported_not_taken_as_configured() {
    let dir = tempfile::tempdir().unwrap();
    let devices = Devices {
        gnss: Some(GNSS_CONFIGURE),
        ahrs: None,
    };
    let (cfg, gnss_link, _) = config(dir.path(), &devices);
    let (gnss_master, _gnss_slave) = plug(&gnss_link, Duration::from_millis(10));
    let stop = Arc::new(AtomicBool::new(false));
    let seen = Arc::new(Mutex::new(F9pSeen::default()));
    let keys = expected_keys(true);
    // The receiver refuses RTCM3 in on UART1 (CFG-UART1INPROT-RTCM3X).
    let refused = 0x1073_0004;
    let gnss = f9p(
        gnss_master,
        F9pMode::Answer {
            nak: Some(refused),
            keys: keys.len(),
        },
        seen.clone(),
        stop.clone(),
    );
    let records: Records = Arc::default();
    let r = records.clone();
    let live = start_live_with(&cfg, Vec::new(), move |p| {
        p.on_nav(move |rec| r.lock().unwrap().push(rec.clone()))
    })
    .unwrap();
    wait_for("fixes after the configuration", WAIT_S, || {
        count(&records, is_fix) >= 5
    });
    stop.store(true, Ordering::Relaxed);
    gnss.join().unwrap();
    // The NAK did not stop the run: every key went out once, in order.
    let sent: Vec<u32> = seen.lock().unwrap().valsets.iter().map(|v| v.1).collect();
    let mut distinct = sent.clone();
    distinct.dedup();
    assert_eq!(distinct, keys.iter().map(|k| k.0).collect::<Vec<_>>());

    let summary = live.stop();
    let g = &summary.processor.serial[0].stats;
    assert_eq!(
        (g.configured_ok, g.configured_failed, g.config_rejected_keys),
        (0, 1, 1)
    );
    assert_eq!(
        g.config_errors,
        [
            "gnss: u-blox CFG-VALSET refused (ACK-NAK) for 1 of 12 keys: \
          Uart1InProtRtcm3x (0x10730004)"
        ]
    );
    assert!(g.nav.fixes >= 5);
}

#[test]
fn devices_that_never_answer_time_out_by_name_and_are_still_read() {
    let dir = tempfile::tempdir().unwrap();
    let devices = Devices {
        gnss: Some(r#"{ messages = ["nav_pvt"], attempts = 2, timeout_ms = 300 }"#),
        ahrs: Some(
            "{ outputs = [[0x1020, 65535], [0x2010, 100]], attempts = 3, timeout_ms = 300 }",
        ),
    };
    let (cfg, gnss_link, ahrs_link) = config(dir.path(), &devices);
    let (gnss_master, _gnss_slave) = plug(&gnss_link, Duration::from_millis(10));
    let (ahrs_master, _ahrs_slave) = plug(&ahrs_link, Duration::from_millis(10));
    let stop = Arc::new(AtomicBool::new(false));
    let f9p_seen = Arc::new(Mutex::new(F9pSeen::default()));
    let gnss = f9p(gnss_master, F9pMode::Silent, f9p_seen.clone(), stop.clone());
    let mti_seen = Arc::new(Mutex::new(MtiSeen::default()));
    let ahrs = mti(ahrs_master, MtiMode::Silent, mti_seen.clone(), stop.clone());
    let records: Records = Arc::default();
    let r = records.clone();
    let live = start_live_with(&cfg, Vec::new(), move |p| {
        p.on_nav(move |rec| r.lock().unwrap().push(rec.clone()))
    })
    .unwrap();

    // Every attempt went out; then the daemon gave up (no further command) ...
    wait_for("3 GoToConfig", WAIT_S, || {
        mti_seen.lock().unwrap().commands.len() >= 3
    });
    wait_for("2 CFG-VALSET", WAIT_S, || {
        f9p_seen.lock().unwrap().valsets.len() >= 2
    });
    std::thread::sleep(Duration::from_secs(2));
    // ... and kept reading: records still arrive after the give-up.
    let (attitudes, fixes) = (count(&records, is_attitude), count(&records, is_fix));
    wait_for("attitudes after the timeout", WAIT_S, || {
        count(&records, is_attitude) >= attitudes + 50
    });
    wait_for("fixes after the timeout", WAIT_S, || {
        count(&records, is_fix) >= fixes + 5
    });
    stop.store(true, Ordering::Relaxed);
    gnss.join().unwrap();
    ahrs.join().unwrap();
    assert_eq!(mti_seen.lock().unwrap().commands, [Command::GoToConfig; 3]);
    let valsets: Vec<u32> = f9p_seen
        .lock()
        .unwrap()
        .valsets
        .iter()
        .map(|v| v.1)
        .collect();
    // The first key (CFG-UART1OUTPROT-UBX), twice; the keys after it were never sent.
    assert_eq!(valsets, [0x1074_0001; 2]);

    let summary = live.stop();
    let devs = &summary.processor.serial;
    let (g, a) = (&devs[0].stats, &devs[1].stats);
    assert_eq!((g.configured_ok, g.configured_failed), (0, 1));
    assert_eq!((a.configured_ok, a.configured_failed), (0, 1));
    assert_eq!(
        a.config_errors,
        ["ahrs: Xsens start-up: no ack for GoToConfig after 3 attempts"]
    );
    // Output protocols (6), rate (3), NAV-PVT: the first of 10 keys got no answer.
    assert_eq!(
        g.config_errors,
        [
            "gnss: u-blox CFG-VALSET key 1 of 10, Uart1OutProtUbx (0x10740001): \
          no ACK-ACK/ACK-NAK after 2 attempts; later keys not sent"
        ]
    );
    assert_eq!(a.framing_errors + a.data_errors, 0);
    assert!(a.nav.attitudes >= 50 && g.nav.fixes >= 5);
}
