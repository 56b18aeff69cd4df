//! `twinfuse run`: live, from the config alone, until Ctrl-C (or `--seconds`).

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};

use twinfuse::config::Config;
use twinfuse::pipeline::live::{LiveSummary, start_live};
use twinfuse::pipeline::load_sensors;

use super::report;

pub fn cmd_run(config: &Path, seconds: Option<f64>) -> Result<()> {
    let cfg = Config::load(config)?;
    let setups = load_sensors(&cfg, true)?;
    let live = start_live(&cfg, setups)?;
    for (s, (lidar, imu)) in cfg.sensors.iter().zip(&live.sensor_addrs) {
        tracing::info!(sensor = %s.name, %lidar, %imu, "listening");
    }
    eprintln!("twinfuse: running; Ctrl-C stops");
    wait_for_stop(seconds)?;
    let summary = live.stop();
    eprint!("{}", live_summary(&summary));
    Ok(())
}

/// Blocks until Ctrl-C or the optional duration.
fn wait_for_stop(seconds: Option<f64>) -> Result<()> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("signal runtime")?;
    rt.block_on(async {
        match seconds {
            Some(s) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = tokio::time::sleep(Duration::from_secs_f64(s.max(0.0))) => {}
                }
            }
            None => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    });
    Ok(())
}

pub fn live_summary(s: &LiveSummary) -> String {
    let mut out = report::run_summary(&s.processor);
    for (addr, c, dropped) in &s.sockets {
        out.push_str(&format!(
            "socket {addr}: received {} ({} B), unknown source {}, no kernel timestamp {}, truncated {}, queue drops {dropped}\n",
            c.received, c.bytes, c.dropped_unknown_source, c.no_kernel_timestamp, c.truncated
        ));
    }
    for h in &s.serial {
        use std::sync::atomic::Ordering::Relaxed;
        let st = &h.stats;
        out.push_str(&format!(
            "serial {} at {}: opens {}, open failures {}, disconnects {}, reads {} ({} B), writes {} ({} failed), queue drops {}\n",
            h.name,
            h.path,
            st.opens.load(Relaxed),
            st.open_failures.load(Relaxed),
            st.disconnects.load(Relaxed),
            st.reads.load(Relaxed),
            st.bytes.load(Relaxed),
            st.writes.load(Relaxed),
            st.write_errors.load(Relaxed),
            h.queue.dropped()
        ));
    }
    out
}
