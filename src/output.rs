//! Output files that are never lost, half-written or clobbered.
//!
//! - A regular file (or a path that does not exist yet) is written to a temporary with a unique
//!   name in the target's own folder and renamed over it when complete, so concurrent runs never
//!   share a temporary and a reader sees the old file or the whole new one. Symbolic links are
//!   followed: the file they point at is replaced, the link stays.
//! - `-` is stdout; devices, FIFOs and sockets (`/dev/null`, `/dev/stdout`) are written directly:
//!   replacing them with a regular file would be wrong.
//! - A directory is refused before anything is created, and so is an output that is one of the
//!   command's inputs ([`refuse_inputs`]).
//! - Temporaries are removed on every exit path: on error (drop), and on SIGINT, SIGTERM and SIGHUP
//!   through [`remove_temporaries_on_signals`].

use anyhow::{bail, Context as _, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporaries alive now, for the signal handler.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn register(p: &Path) {
    if let Ok(mut v) = LIVE.lock() {
        v.push(p.to_path_buf());
    }
}

fn unregister(p: &Path) {
    if let Ok(mut v) = LIVE.lock() {
        v.retain(|q| q != p);
    }
}

/// Removes every live temporary and exits with 128 + the signal's number when the process gets
/// SIGINT, SIGTERM or SIGHUP. Call once, at start.
pub fn remove_temporaries_on_signals() {
    // ctrlc's handler runs on its own thread, so it may take the lock and touch the file system.
    let _ = ctrlc::set_handler(|| {
        if let Ok(v) = LIVE.lock() {
            for p in v.iter() {
                let _ = std::fs::remove_file(p);
            }
        }
        eprintln!("gridray: interrupted; no output was written");
        std::process::exit(130);
    });
}

enum Sink {
    Stdout(std::io::Stdout),
    /// A device, FIFO or socket, written in place.
    Direct(BufWriter<File>),
    /// A temporary beside the target, renamed over it by `finish`.
    Atomic {
        file: BufWriter<tempfile::NamedTempFile>,
        target: PathBuf,
    },
}

/// One output being written; dropped unfinished, it leaves the target as it was.
pub struct OutputFile {
    sink: Option<Sink>,
    name: String,
}

/// Fails if `output` is the same file as any of `inputs` (by device and inode, so links and
/// different spellings of one path count); paths that do not exist yet are never inputs.
pub fn refuse_inputs(output: &Path, inputs: &[&Path]) -> Result<()> {
    use std::os::unix::fs::MetadataExt;
    let Ok(out) = std::fs::metadata(output) else {
        return Ok(());
    };
    if !out.is_file() {
        return Ok(());
    }
    for input in inputs {
        if let Ok(m) = std::fs::metadata(input) {
            if m.dev() == out.dev() && m.ino() == out.ino() {
                bail!(
                    "{}: this output is the input {}; refusing to overwrite it",
                    output.display(),
                    input.display()
                );
            }
        }
    }
    Ok(())
}

impl OutputFile {
    pub fn create(path: &Path) -> Result<OutputFile> {
        let name = path.display().to_string();
        if path == Path::new("-") {
            return Ok(OutputFile {
                sink: Some(Sink::Stdout(std::io::stdout())),
                name: "stdout".into(),
            });
        }
        // Follow symbolic links to the file they name; the link itself stays.
        let target = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        if let Ok(m) = std::fs::metadata(&target) {
            if m.is_dir() {
                bail!("{name}: is a directory, not a file to write");
            }
            if !m.is_file() {
                let f = std::fs::OpenOptions::new()
                    .write(true)
                    .open(&target)
                    .with_context(|| format!("{name}: cannot open for writing"))?;
                return Ok(OutputFile {
                    sink: Some(Sink::Direct(BufWriter::new(f))),
                    name,
                });
            }
        }
        let dir = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let base = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        // A new file gets the usual 0666 less the umask (tempfile's own default is 0600); a
        // replaced one keeps its permissions.
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&target)
            .map(|m| m.permissions())
            .unwrap_or_else(|_| std::fs::Permissions::from_mode(0o666));
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{base}."))
            .suffix(".partial")
            .permissions(mode)
            .tempfile_in(dir)
            .with_context(|| {
                format!(
                    "{name}: cannot create a temporary file in {}",
                    dir.display()
                )
            })?;
        register(tmp.path());
        Ok(OutputFile {
            sink: Some(Sink::Atomic {
                file: BufWriter::new(tmp),
                target,
            }),
            name,
        })
    }

    pub fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let r = match self.sink.as_mut().expect("written after finish") {
            Sink::Stdout(s) => s.write_all(bytes),
            Sink::Direct(f) => f.write_all(bytes),
            Sink::Atomic { file, .. } => file.write_all(bytes),
        };
        r.with_context(|| format!("{}: write failed", self.name))
    }

    /// Flushes and, for a regular file, moves the complete file into place.
    pub fn finish(mut self) -> Result<()> {
        let name = self.name.clone();
        match self.sink.take().expect("finished twice") {
            Sink::Stdout(mut s) => s.flush().with_context(|| format!("{name}: write failed")),
            Sink::Direct(mut f) => f.flush().with_context(|| format!("{name}: write failed")),
            Sink::Atomic { file, target } => {
                let tmp = file
                    .into_inner()
                    .map_err(|e| e.into_error())
                    .with_context(|| format!("{name}: write failed"))?;
                let path = tmp.path().to_path_buf();
                let done = tmp
                    .as_file()
                    .sync_all()
                    .with_context(|| format!("{name}: write failed"))
                    .and_then(|_| {
                        tmp.persist(&target)
                            .map(|_| ())
                            .map_err(|e| anyhow::Error::new(e.error))
                            .with_context(|| format!("{name}: cannot move into place"))
                    });
                unregister(&path);
                done
            }
        }
    }
}

impl Drop for OutputFile {
    fn drop(&mut self) {
        // An unfinished temporary is deleted by its own drop; forget it here.
        if let Some(Sink::Atomic { file, .. }) = &self.sink {
            unregister(file.get_ref().path());
        }
    }
}

/// Writes `bytes` to `path` as one complete output (see the module notes).
pub fn write_all(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut out = OutputFile::create(path)?;
    out.write(bytes)?;
    out.finish()
}
