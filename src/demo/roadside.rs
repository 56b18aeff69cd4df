//! `twinfuse demo --scenario roadside --live`: the roadside scenario generated just ahead of
//! the host clock and played over the devices' real transports (Livox SDK 1 on loopback UDP,
//! UBX and MT binary on pseudo-terminals) into the daemon's ordinary live path, whose
//! roadside stage writes the same files as a replay.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use twinfuse_sim::roadside::live::{
    LivePlayed, LivePlayer, LiveTargets, SerialPlayer, host_tai_ns, loopback,
};
use twinfuse_sim::roadside::{Generated, RoadsideOptions, generate_timed};

use super::DemoError;
use crate::config::{Config, ConfigError};
use crate::pipeline::live::{LiveSummary, start_live};
use crate::pipeline::load_sensors;

/// The daemon needs this long from start to sampling devices (Livox broadcast every 200 ms,
/// handshake, start of sampling; serial ports opened).
const DAEMON_START_NS: i64 = 1_500_000_000;
/// Margin after the last scheduled message before the daemon is stopped, so the last frames
/// close and the stage runs on them.
const DRAIN: Duration = Duration::from_millis(1500);
/// Generation runs ten times faster than real time here; five times slower still fits.
const GENERATION_NS_PER_S: i64 = 500_000_000;

/// What the live run did.
#[derive(Debug)]
pub struct RoadsideLiveSummary {
    pub live: LiveSummary,
    pub played: LivePlayed,
    pub generated: Generated,
    /// How long generation took, and how far ahead of the host clock the scenario started.
    pub generation: Duration,
    pub lead: Duration,
}

/// Extra error kinds of the live scenario.
#[derive(Debug, thiserror::Error)]
pub enum RoadsideLiveError {
    #[error(transparent)]
    Demo(#[from] DemoError),
    #[error("scenario config {}: {source}", path.display())]
    Config { path: PathBuf, source: ConfigError },
    #[error(
        "generating the scenario took {took:?}, past its start {lead:?} ahead: too slow a \
         machine for a live run (use the replay: drop --live)"
    )]
    TooSlow { took: Duration, lead: Duration },
}

impl From<twinfuse_sim::SimError> for RoadsideLiveError {
    fn from(e: twinfuse_sim::SimError) -> Self {
        Self::Demo(DemoError::Sim(e))
    }
}

/// Generates the scenario of `opts` (its start replaced) into `dir` and runs it live.
pub fn run_roadside_live(
    opts: &RoadsideOptions,
    dir: &Path,
) -> Result<RoadsideLiveSummary, RoadsideLiveError> {
    let t0 = Instant::now();
    let lead_ns = DAEMON_START_NS + (opts.seconds * GENERATION_NS_PER_S as f64) as i64;
    // A whole 100 ms, as the replayed scenario starts, so frame boundaries fall alike.
    let start = (host_tai_ns() + lead_ns).div_euclid(100_000_000) * 100_000_000 + 100_000_000;
    let mut opts = opts.clone();
    opts.start_tai_ns = start;
    let generated = generate_timed(&opts, dir)?;
    let generation = t0.elapsed();
    let lead = Duration::from_nanos(u64::try_from(start - host_tai_ns()).unwrap_or(0));
    if lead.as_nanos() < DAEMON_START_NS as u128 {
        return Err(RoadsideLiveError::TooSlow {
            took: generation,
            lead: Duration::from_nanos(lead_ns as u64),
        });
    }

    let path = dir.join(twinfuse_sim::roadside::CONFIG_FILE);
    let cfg = live_config(&path, dir)?;
    // The devices are the ones the config's [roadside] section names.
    let invalid = |key: &str, message: String| RoadsideLiveError::Config {
        path: path.clone(),
        source: ConfigError::Invalid {
            path: path.clone(),
            key: key.into(),
            message,
        },
    };
    let Some(roles) = &cfg.roadside else {
        return Err(invalid("roadside", "missing".into()));
    };
    let link = |name: &str| {
        cfg.serial
            .iter()
            .find(|s| s.name == name)
            .map(|s| s.path.clone())
            .ok_or_else(|| invalid("serial", format!("no port named {name:?}")))
    };
    let gnss = SerialPlayer::open(&link(&roles.gnss)?)?;
    let ahrs = SerialPlayer::open(&link(&roles.ahrs)?)?;
    let setups = load_sensors(&cfg, true).map_err(DemoError::Build)?;
    let live = start_live(&cfg, setups).map_err(DemoError::Live)?;
    let broadcast_to = |name: &str| {
        live.livox_links
            .iter()
            .find(|l| l.0 == name)
            .map(|l| loopback(l.1.broadcast))
            .ok_or_else(|| invalid("sensor", format!("no Livox sensor named {name:?}")))
    };
    let targets = LiveTargets {
        fixed_broadcast_to: broadcast_to(&roles.fixed)?,
        probe_broadcast_to: broadcast_to(&roles.probe)?,
    };
    let player = LivePlayer::start(dir, &generated, &targets, gnss, ahrs)?;
    let end = start + (opts.seconds * 1e9) as i64;
    while host_tai_ns() < end {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(DRAIN);
    // The daemon first: devices that vanished under it would be logged as lost.
    let live = live.stop();
    let played = player.stop();
    Ok(RoadsideLiveSummary {
        live,
        played,
        generated,
        generation,
        lead,
    })
}

/// The scenario's own config with the devices where a live run finds them: Livox devices
/// discovered on loopback (any port, found by broadcast code), serial ports on ptys in `dir`.
fn live_config(path: &Path, dir: &Path) -> Result<Config, RoadsideLiveError> {
    let mut cfg = Config::load(path).map_err(|source| RoadsideLiveError::Config {
        path: path.to_path_buf(),
        source,
    })?;
    for s in &mut cfg.sensors {
        if let Some(l) = &mut s.livox {
            l.ip = None;
            l.host_ip = Some(std::net::Ipv4Addr::LOCALHOST);
            l.broadcast_port = 0;
            l.data_port = Some(0);
            l.cmd_port = Some(0);
            l.imu_port = Some(0);
        }
    }
    for s in &mut cfg.serial {
        s.path = dir.join(format!("tty-{}", s.name));
    }
    Ok(cfg)
}
