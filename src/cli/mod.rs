//! Command-line front end: each command file parses nothing itself (see `args`), calls the
//! library, and prints; `output` holds what they share (scene loading with a spinner, opening the
//! device, the JSON report, the clock-settling plan).

mod accuracy;
mod args;
mod bench;
mod converge;
mod devices;
mod output;
mod render;
mod scaling;
mod sweep;
mod sweep_params;
mod trace;

pub use args::{BenchArgs, Cli, Command, GpuArgs};
pub use bench::run as run_bench;

use clap::Parser;

/// Runs the command line; returns the process exit code.
pub fn main() -> i32 {
    crate::output::remove_temporaries_on_signals();
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => render::render(a),
        Command::Build(a) => render::build(a),
        Command::Converge(a) => converge::run(a),
        Command::Devices(a) => devices::run(a),
        Command::Trace(a) => trace::run(a),
        Command::Accuracy(a) => accuracy::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Scaling(a) => scaling::run(a),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("gridray: error: {e:#}");
            1
        }
    }
}
