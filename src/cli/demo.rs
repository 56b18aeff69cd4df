//! `twinfuse demo` and `twinfuse sim`: the built-in simulator, live into the daemon or
//! written to a capture that `replay` and `inspect` read.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};

use twinfuse::config::FillChoice;
use twinfuse::demo::{DemoOptions, run_demo};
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
    /// Seconds of simulated driving.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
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

#[derive(Args, Debug)]
pub struct SimArgs {
    /// The pcap to write; metadata (<stem>.<sensor>.json) and truth (<stem>.truth.json)
    /// are written beside it.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
}

pub fn cmd_demo(a: &DemoArgs) -> Result<()> {
    let opts = DemoOptions {
        seconds: a.seconds,
        out: a.out.clone(),
        npy: a.npy,
        fill: match a.fill {
            Fill::None => FillChoice::None,
            Fill::Paper => FillChoice::Paper,
            Fill::EdgeAware => FillChoice::EdgeAware,
        },
    };
    eprintln!(
        "twinfuse demo: two simulated OS1-32 (1024x20) on a car, {} s live over loopback UDP",
        a.seconds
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

pub fn cmd_sim(a: &SimArgs) -> Result<()> {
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
