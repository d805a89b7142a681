//! `cargo bench`: the same table as `gridray bench` (built-in scene plus every shared scene found
//! under ../shared/scenes, 1024x1024 rays per set, medians of 3 runs after a warm-up).

use clap::Parser;

fn main() {
    let scenes = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/scenes");
    let cli =
        gridray::cli::Cli::parse_from(["gridray", "bench", "--runs", "3", "--scene-dir", scenes]);
    if let gridray::cli::Command::Bench(args) = cli.command {
        if let Err(e) = gridray::cli::run_bench(&args) {
            eprintln!("gridray bench: {e:#}");
            std::process::exit(1);
        }
    }
}
