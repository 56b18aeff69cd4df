//! The `twinfuse` command line: `run` (live), `replay` (captures through the same code),
//! `inspect` (what a capture holds), `check-config`, `sim` (write a simulated capture) and
//! `demo` (the simulator streaming two OS1-32 live into the daemon).

mod cli;

#[global_allocator]
static ALLOCATOR: twinfuse::alloc::LineAligned = twinfuse::alloc::LineAligned;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse();
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(args.log_level()));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
