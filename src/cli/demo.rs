//! `twinfuse demo` and `twinfuse sim`: the built-in simulator, live into the daemon or
//! written to a capture that `replay` and `inspect` read.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};

use twinfuse::config::FillChoice;
use twinfuse::demo::roadside::run_roadside_live;
use twinfuse::demo::{DemoOptions, run_demo};
use twinfuse_sim::roadside::{RoadsideOptions, generate};
use twinfuse_sim::{SimConfig, write_pcap};

use super::run::live_summary;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Fill {
    None,
    Paper,
    EdgeAware,
}

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Seconds of simulated driving (default 3; 10 with --scenario, whose first 3 s build the
    /// base map).
    #[arg(long)]
    seconds: Option<f64>,
    /// Instead of the dual-OS1 drive: generate this scenario into --out, replay it through
    /// the daemon with its roadside guarantee stage, and evaluate the result.
    #[arg(long, value_enum)]
    scenario: Option<Scenario>,
    /// Seed of the scenario (with --scenario).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// With --scenario: play it live in real time, the LiDARs over loopback UDP (Livox SDK 1
    /// discovery and handshake), GNSS and AHRS over pseudo-terminals, into the `run` path.
    #[arg(long, requires = "scenario")]
    live: bool,
    /// Output folder.
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
    /// Also write NPY files per channel.
    #[arg(long)]
    npy: bool,
    /// NaN-fill method.
    #[arg(long, value_enum, default_value_t = Fill::EdgeAware)]
    fill: Fill,
}

/// A scenario other than the dual-OS1 demo drive.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Scenario {
    /// Issue 7's roadside site: fixed AVIA, probe HORIZON + ZED-F9P + MTi-G-710 in a garden.
    Roadside,
    /// The same on an open flat roof, where registration is degenerate.
    RoadsideFeaturePoor,
}

#[derive(Args, Debug)]
pub struct SimArgs {
    /// The pcap to write; metadata (<stem>.<sensor>.json) and truth (<stem>.truth.json)
    /// are written beside it. With --scenario: the directory to write the scenario into.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
    /// Write this scenario's directory (captures, logs, facts, truth, roadside.toml).
    #[arg(long, value_enum)]
    scenario: Option<Scenario>,
    /// Seed of the scenario's noise, passers-by and clock offset.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The mobile clock's offset in ms (default: drawn from the seed within +-100 ms).
    #[arg(long, allow_negative_numbers = true)]
    clock_offset_ms: Option<f64>,
}

pub fn cmd_demo(a: &DemoArgs) -> Result<()> {
    if let Some(scenario) = a.scenario {
        return cmd_demo_scenario(a, scenario);
    }
    let seconds = a.seconds.unwrap_or(3.0);
    let opts = DemoOptions {
        seconds,
        out: a.out.clone(),
        npy: a.npy,
        fill: match a.fill {
            Fill::None => FillChoice::None,
            Fill::Paper => FillChoice::Paper,
            Fill::EdgeAware => FillChoice::EdgeAware,
        },
    };
    eprintln!(
        "twinfuse demo: two simulated OS1-32 (1024x20) on a car, {seconds} s live over loopback UDP"
    );
    let s = run_demo(&opts)?;
    println!("{}", live_summary(&s.live).trim_end());
    println!(
        "simulator sent {} packets; pairs checked against truth: {}/{} correct, true start gap mean {:.3} ms",
        s.sim_packets_sent,
        s.pairs_correct,
        s.pairs_checked,
        s.true_pair_gap_mean_ns * 1e-6
    );
    for e in &s.stamp_errors {
        println!(
            "  {}: frame stamp - true start over {} frames: mean {:.3} ms, max |err| {:.3} ms",
            e.name,
            e.frames,
            e.mean_ns * 1e-6,
            e.max_abs_ns as f64 * 1e-6
        );
    }
    println!("fused frames written to {}/", s.out.display());
    Ok(())
}

/// The roadside scenario end to end: simulate, replay through the daemon's own path (the
/// stage writes guarantee.jsonl, map.pcd, map.png, map.json), evaluate against the truth.
fn cmd_demo_scenario(a: &DemoArgs, scenario: Scenario) -> Result<()> {
    let sim = SimArgs {
        out: a.out.clone(),
        seconds: a.seconds.unwrap_or(10.0),
        scenario: Some(scenario),
        seed: a.seed,
        clock_offset_ms: None,
    };
    let dir = &a.out;
    if a.live {
        return cmd_demo_scenario_live(&sim, scenario);
    }
    let facts = cmd_sim_scenario(&sim, scenario)?;
    let captures = [
        dir.join(&facts.fixed.lidar.capture),
        dir.join(&facts.probe.lidar.capture),
    ];
    let serial = [
        format!("gnss={}", dir.join(&facts.probe.gnss_log).display()),
        format!("ahrs={}", dir.join(&facts.probe.ahrs_log).display()),
    ];
    super::cmd_replay(
        &dir.join(twinfuse_sim::roadside::CONFIG_FILE),
        &captures,
        &serial,
        None,
    )?;
    evaluate_scenario(dir)
}

/// The live form of [`cmd_demo_scenario`]: generated just ahead of the host clock, played in
/// real time over loopback UDP and ptys into the daemon's live path, then evaluated alike.
fn cmd_demo_scenario_live(a: &SimArgs, scenario: Scenario) -> Result<()> {
    let opts = scenario_options(a, scenario);
    eprintln!(
        "twinfuse demo: roadside scenario, {} s live (Livox SDK 1 on loopback UDP, UBX and MT on ptys)",
        opts.seconds
    );
    let s = run_roadside_live(&opts, &a.out)
        .with_context(|| format!("live scenario in {}", a.out.display()))?;
    print_facts(&s.generated.facts, a);
    println!(
        "generated in {:.2} s, started {:.2} s ahead of the host clock",
        s.generation.as_secs_f64(),
        s.lead.as_secs_f64()
    );
    println!("{}", live_summary(&s.live).trim_end());
    let p = &s.played;
    println!(
        "devices sent: fixed AVIA {} packets, probe HORIZON {} packets; GNSS {} epochs ({} late), AHRS {} samples ({} late)",
        p.fixed.packets, p.probe.packets, p.gnss.chunks, p.gnss.late, p.ahrs.chunks, p.ahrs.late
    );
    evaluate_scenario(&a.out)
}

fn evaluate_scenario(dir: &std::path::Path) -> Result<()> {
    let output = dir.join("out/roadside");
    super::evaluate::cmd_evaluate(&super::evaluate::EvaluateArgs {
        scenario: dir.to_path_buf(),
        json: Some(output.join("evaluation.json")),
        output: output.clone(),
        position_tolerance_m: 0.06,
    })?;
    println!(
        "4D map, top view and per-frame guarantees in {}/ (map.pcd, map.png, guarantee.jsonl)",
        output.display()
    );
    Ok(())
}

pub fn cmd_sim(a: &SimArgs) -> Result<()> {
    if let Some(scenario) = a.scenario {
        return cmd_sim_scenario(a, scenario).map(drop);
    }
    let truth = write_pcap(SimConfig::dual_os1_32_demo(), a.seconds, &a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    for s in &truth.sensors {
        println!(
            "{}: {} packets, metadata {}",
            s.name,
            s.packets_sent,
            s.metadata_file.as_deref().unwrap_or("-")
        );
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

/// Writes the scenario's directory and says what it holds; returns its facts.
fn cmd_sim_scenario(
    a: &SimArgs,
    scenario: Scenario,
) -> Result<twinfuse_sim::roadside::ScenarioFacts> {
    let opts = scenario_options(a, scenario);
    let f = generate(&opts, &a.out).with_context(|| format!("writing {}", a.out.display()))?;
    print_facts(&f, a);
    Ok(f)
}

fn scenario_options(a: &SimArgs, scenario: Scenario) -> RoadsideOptions {
    let mut opts = RoadsideOptions::new(a.seed, a.seconds);
    opts.feature_poor = matches!(scenario, Scenario::RoadsideFeaturePoor);
    opts.clock_offset_ns = a.clock_offset_ms.map(|ms| (ms * 1e6).round() as i64);
    opts
}

fn print_facts(f: &twinfuse_sim::roadside::ScenarioFacts, a: &SimArgs) {
    println!(
        "{}: seed {}, {} s, mobile clock offset {:.3} ms",
        f.name,
        f.seed,
        f.duration_s,
        f.probe.clock_offset_ns as f64 * 1e-6
    );
    println!(
        "fixed AVIA at {:.7} N {:.7} E h {:.3} m, heading {:.2} pitch {:.2} roll {:.2} deg",
        f.fixed.position.lat_deg,
        f.fixed.position.lon_deg,
        f.fixed.position.h_m,
        f.fixed.heading_deg,
        f.fixed.pitch_deg,
        f.fixed.roll_deg
    );
    println!(
        "wrote {}/ ({}, {}, {}, {}, {}, {}, {})",
        a.out.display(),
        f.fixed.lidar.capture,
        f.probe.lidar.capture,
        f.probe.gnss_log,
        f.probe.ahrs_log,
        twinfuse_sim::roadside::FACTS_FILE,
        twinfuse_sim::roadside::TRUTH_FILE,
        twinfuse_sim::roadside::CONFIG_FILE
    );
}
