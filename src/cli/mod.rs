//! Command-line front end: `render`, `build`, `devices`.

mod accuracy;
mod args;
mod devices;
mod render;
mod report;

pub use accuracy::{sample_accuracy, Accuracy};
pub use args::{Cli, Command};

use clap::Parser;

/// Runs the command line; returns the process exit code.
pub fn main() -> i32 {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => render::run(a, false),
        Command::Build(a) => render::run(a, true),
        Command::Devices(a) => devices::run(a),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("gridray: error: {e:#}");
            1
        }
    }
}
