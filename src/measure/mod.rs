//! Measurement as a library: the float64 judge and its ambiguity rule, seeded ray sets, GPU clock
//! settling, warm-up / median / min / max, one runner that measures any backend the same way, the
//! bench, accuracy, sweep (launch shapes and structure parameters) and scaling experiments, their tables and plots, and the one JSON report schema.

pub mod accuracy;
pub mod bench;
pub mod clock;
pub mod converge;
pub mod judge;
pub mod params;
pub mod plot;
pub mod raysets;
pub mod report;
pub mod runner;
pub mod scaling;
pub mod stats;
pub mod sweep;
pub mod tables;

pub use judge::{sample_accuracy, spread_sample, Accuracy, Reference};
pub use raysets::{bench_sets, generate_rays, RaySet, DEFAULT_SEED};
pub use stats::{after_warmup_settled, median, StageStat, Stat};
