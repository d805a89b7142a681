//! Errors the library can name, so that callers and tests can match them; commands wrap them in
//! `anyhow` with context at the top.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A backend this build or this device cannot run, with what would make it available.
    #[error("the {backend} backend is unavailable: {reason}; {hint}")]
    Unavailable {
        backend: &'static str,
        reason: String,
        hint: String,
    },
    /// The device lacks something a command asked for.
    #[error("device '{device}' lacks {feature}")]
    DeviceLacks { device: String, feature: String },
    /// One buffer would exceed what a single storage binding of the device covers.
    #[error("{what} needs {needed} bytes in one buffer; this device binds at most {limit} bytes per buffer{advice}")]
    OverBindingLimit {
        what: String,
        needed: u64,
        limit: u64,
        /// What the user can do about it, starting with "; " (or empty).
        advice: String,
    },
    /// An input file that cannot be used, and why.
    #[error("{}: {what}", path.display())]
    BadFile { path: PathBuf, what: String },
    /// The validation layer reported messages (with validation on, any message fails the run).
    #[error("{messages} Vulkan validation message(s); see above")]
    Validation { messages: usize },
}

impl Error {
    pub fn bad_file(path: impl Into<PathBuf>, what: impl Into<String>) -> Self {
        Error::BadFile {
            path: path.into(),
            what: what.into(),
        }
    }
}
