//! Command-line parsing and the subcommands. Errors are `anyhow` here (the binary) and
//! carry the typed library errors' messages, which name the file, offset, key or sensor.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use twinfuse::config::Config;
use twinfuse::pipeline::inspect::{InspectReport, config_for_metadata, inspect};
use twinfuse::pipeline::serial_inspect::inspect_serial_log;
use twinfuse::pipeline::serial_replay::{
    LOG_CHUNK, detect_serial_log, feed_serial_logs, parse_serial_arg,
};
use twinfuse::pipeline::{ReplayOptions, add_sinks, build_processor, load_sensors, replay};

mod demo;
mod evaluate;
mod georef;
mod report;
mod run;

#[derive(Parser, Debug)]
#[command(name = "twinfuse", version, about = "LiDAR/GNSS/AHRS fusion daemon")]
pub struct Cli {
    /// More log output (-v info, -vv debug); RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

impl Cli {
    pub fn log_level(&self) -> &'static str {
        match self.verbose {
            0 => "warn",
            1 => "info",
            _ => "debug",
        }
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Report what a capture holds: streams, packets, profile, frames, errors. A raw serial
    /// log (Xsens MT binary, .ubx; detected by content) gets counts per message type,
    /// errors with byte offsets and first/last time.
    Inspect {
        capture: PathBuf,
        /// Sensor metadata JSON (repeat for several sensors). Default: CAPTURE with .json.
        #[arg(long)]
        metadata: Vec<PathBuf>,
        /// Machine-readable output (docs/INSPECT.md).
        #[arg(long)]
        json: bool,
        /// The capture (pcap, pcapng, .lvx) holds a Livox device of this model
        /// (avia, horizon, tele15, mid40, mid70); no metadata is needed then.
        #[arg(long)]
        livox: Option<String>,
        /// Host data port of the Livox device (default 56001).
        #[arg(long)]
        livox_port: Option<u16>,
    },
    /// Replay captures through the daemon's processing path into the configured sinks.
    Replay {
        #[arg(long)]
        config: PathBuf,
        #[arg(required_unless_present = "serial")]
        captures: Vec<PathBuf>,
        /// A raw serial log of a `[[serial]]` device, as NAME=FILE (repeatable). Stamped by
        /// the device's own GNSS/UTC time: raw logs carry no receive times.
        #[arg(long, value_name = "NAME=FILE")]
        serial: Vec<String>,
        /// Pace at this multiple of capture time (1.0 = real time); default: as fast as possible.
        #[arg(long)]
        speed: Option<f64>,
    },
    /// Run live: connect to the configured sensors and process until Ctrl-C.
    Run {
        #[arg(long)]
        config: PathBuf,
        /// Stop after this many seconds (default: run until interrupted).
        #[arg(long)]
        seconds: Option<f64>,
    },
    /// Parse and validate a config file; exit status says whether it is good.
    CheckConfig { config: PathBuf },
    /// The built-in demo: simulated dual OS1-32 on a car, live over loopback, fused frames
    /// into ./demo-out.
    Demo(demo::DemoArgs),
    /// Write a simulated capture (pcap + metadata + ground truth) of the demo scene, or with
    /// --scenario a roadside scenario directory.
    Sim(demo::SimArgs),
    /// Convert JGD2011 `lat,lon,h` lines on stdin to Japan Plane Rectangular CS
    /// `X_north,Y_east,h` on stdout (degrees, metres, ellipsoidal height).
    Georef {
        /// JPRCS zone, 1..=19 (EPSG:6669-6687; Tokyo is zone 9).
        #[arg(long)]
        zone: u8,
        /// Convert `X_north,Y_east,h` back to `lat,lon,h`.
        #[arg(long)]
        inverse: bool,
    },
    /// Compare the roadside guarantee stage's output with a simulated scenario's ground
    /// truth: position residuals, time-guarantee correctness, false guarantees.
    Evaluate(evaluate::EvaluateArgs),
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Inspect {
            capture,
            metadata,
            json,
            livox,
            livox_port,
        } => cmd_inspect(&capture, metadata, json, livox.map(|m| (m, livox_port))),
        Command::Replay {
            config,
            captures,
            serial,
            speed,
        } => cmd_replay(&config, &captures, &serial, speed),
        Command::Run { config, seconds } => run::cmd_run(&config, seconds),
        Command::CheckConfig { config } => cmd_check_config(&config),
        Command::Demo(args) => demo::cmd_demo(&args),
        Command::Sim(args) => demo::cmd_sim(&args),
        Command::Georef { zone, inverse } => georef::cmd_georef(zone, inverse),
        Command::Evaluate(args) => evaluate::cmd_evaluate(&args),
    }
}

fn cmd_inspect(
    capture: &Path,
    mut metadata: Vec<PathBuf>,
    json: bool,
    livox: Option<(String, Option<u16>)>,
) -> Result<()> {
    if metadata.is_empty()
        && livox.is_none()
        && let Some(kind) = detect_serial_log(capture)
    {
        let report = inspect_serial_log(capture, kind)?;
        let text = if json {
            serde_json::to_string_pretty(&report)? + "\n"
        } else {
            report::serial_inspect_text(&report)
        };
        return print_stdout(&text);
    }
    if metadata.is_empty() && livox.is_none() {
        let guess = capture.with_extension("json");
        if !guess.exists() {
            bail!(
                "{}: no --metadata given and no {} beside it",
                capture.display(),
                guess.display()
            );
        }
        metadata.push(guess);
    }
    let mut cfg = config_for_metadata(&metadata);
    if let Some((model, port)) = livox {
        cfg.sensors.push(twinfuse::pipeline::inspect::livox_sensor(
            capture, &model, port,
        )?);
    }
    let setups = load_sensors(&cfg, false)?;
    let report = inspect(&cfg, &setups, &[capture.to_owned()])?;
    let text = if json {
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        report::inspect_text(&report)
    };
    print_stdout(&text)?;
    fail_on_capture_errors(&report)
}

/// Writes to stdout; a reader that went away (`inspect ... | head`) is not an error.
fn print_stdout(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

fn fail_on_capture_errors(report: &InspectReport) -> Result<()> {
    let errors: Vec<String> = report
        .captures
        .iter()
        .flat_map(|c| c.errors.iter().map(|e| e.message.clone()))
        .collect();
    if !errors.is_empty() {
        bail!("{}", errors.join("; "));
    }
    Ok(())
}

fn cmd_replay(
    config: &Path,
    captures: &[PathBuf],
    serial: &[String],
    speed: Option<f64>,
) -> Result<()> {
    let cfg = Config::load(config)?;
    let setups = load_sensors(&cfg, false)?;
    let mut processor = build_processor(&cfg, &setups)?;
    add_sinks(&cfg, &mut processor)?;
    let names: Vec<&str> = cfg.serial.iter().map(|s| s.name.as_str()).collect();
    let logs = serial
        .iter()
        .map(|a| parse_serial_arg(a, &names))
        .collect::<Result<Vec<_>, _>>()?;
    // Serial logs first: their records go to the nav sinks, which do not wait for frames.
    feed_serial_logs(&mut processor, &logs, LOG_CHUNK)?;
    let opts = ReplayOptions {
        speed,
        progress: true,
        queue_capacity: cfg.daemon.queue_capacity,
    };
    let report = replay(processor, captures, cfg.daemon.rate_hz, &opts);
    eprint!("{}", report::run_summary(&report.summary));
    for e in &report.errors {
        eprintln!("error: {e} (byte offset {})", e.offset());
    }
    if !report.errors.is_empty() {
        bail!(
            "{} capture error(s); frames before them were written",
            report.errors.len()
        );
    }
    Ok(())
}

fn cmd_check_config(config: &Path) -> Result<()> {
    let cfg = Config::load(config)?;
    for (i, s) in cfg.sensors.iter().enumerate() {
        if let Some(m) = &s.metadata {
            let path = cfg.resolve(m);
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("sensor[{i}].metadata: {}", path.display()))?;
            twinfuse_ouster::SensorInfo::from_json(&text)
                .with_context(|| format!("sensor[{i}].metadata: {}", path.display()))?;
        }
    }
    println!(
        "{}: ok ({} sensor(s), fusion {}, {} sink(s))",
        config.display(),
        cfg.sensors.len(),
        if cfg.fusion.is_some() { "on" } else { "off" },
        cfg.sinks.len()
    );
    Ok(())
}
