//! Outputs are never lost, half-written or clobbered: signals, concurrent writers, device and FIFO
//! targets, symbolic links, directories and outputs that are inputs.

use gridray::traverse::io::{read_hits, write_rays};
use gridray::traverse::Ray;
use std::path::Path;
use std::process::{Command, Stdio};

mod common;
use common::output_text;

fn gridray() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gridray"))
}

fn rays(n: usize, seed: u32) -> Vec<Ray> {
    (0..n)
        .map(|i| {
            let k = (i as u32).wrapping_mul(2654435761).wrapping_add(seed);
            let f = |s: u32| ((k >> s) & 0xff) as f32 / 255.0 - 0.5;
            Ray {
                origin: [0.0, 1.0, 0.0],
                tmin: 0.0,
                dir: [f(0), f(8), f(16) + 0.01],
                tmax: f32::INFINITY,
            }
        })
        .collect()
}

/// Files in `dir` other than those named.
fn leftovers(dir: &Path, keep: &[&str]) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !keep.contains(&n.as_str()))
        .collect()
}

fn trace(rays: &Path, hits: &Path, extra: &[&str]) -> std::process::Output {
    gridray()
        .args([
            "trace",
            "builtin",
            "--rays",
            rays.to_str().unwrap(),
            "--hits",
            hits.to_str().unwrap(),
        ])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn signals_leave_no_temporary_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let (r, h) = (dir.path().join("r.bin"), dir.path().join("h.bin"));
    write_rays(&r, &rays(400_000, 1)).unwrap();
    for sig in ["INT", "TERM", "HUP"] {
        let mut child = gridray()
            .args([
                "trace",
                "builtin",
                "--rays",
                r.to_str().unwrap(),
                "--hits",
                h.to_str().unwrap(),
                "--batch",
                "500",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let start = std::time::Instant::now();
        // Wait for the temporary to appear, then signal.
        while leftovers(dir.path(), &["r.bin"]).is_empty() {
            assert!(start.elapsed().as_secs() < 60, "no temporary appeared");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        Command::new("kill")
            .args([&format!("-{sig}"), &child.id().to_string()])
            .status()
            .unwrap();
        let status = child.wait().unwrap();
        assert!(!status.success(), "SIG{sig}: exit {status:?}");
        assert_eq!(
            leftovers(dir.path(), &["r.bin"]),
            Vec::<String>::new(),
            "SIG{sig} left files"
        );
    }
}

#[test]
fn concurrent_writers_each_leave_a_whole_file() {
    let dir = tempfile::tempdir().unwrap();
    let (ra, rb, h) = (
        dir.path().join("a.bin"),
        dir.path().join("b.bin"),
        dir.path().join("h.bin"),
    );
    write_rays(&ra, &rays(20_000, 2)).unwrap();
    write_rays(&rb, &rays(30_000, 3)).unwrap();
    let spawn = |r: &Path| {
        gridray()
            .args([
                "trace",
                "builtin",
                "--backend",
                "cpu",
                "--batch",
                "1000",
                "--rays",
                r.to_str().unwrap(),
                "--hits",
                h.to_str().unwrap(),
            ])
            .output()
    };
    let (oa, ob) = std::thread::scope(|s| {
        let a = s.spawn(|| spawn(&ra).unwrap());
        let b = s.spawn(|| spawn(&rb).unwrap());
        (a.join().unwrap(), b.join().unwrap())
    });
    assert!(
        oa.status.success() && ob.status.success(),
        "{}{}",
        output_text(&oa),
        output_text(&ob)
    );
    let got = read_hits(&h).unwrap();
    assert!(
        got.len() == 20_000 || got.len() == 30_000,
        "a mixed file of {} records",
        got.len()
    );
    // Whichever run renamed last, the file is that run's whole output.
    let alone = dir.path().join("alone.bin");
    let which = if got.len() == 20_000 { &ra } else { &rb };
    assert!(trace(which, &alone, &["--backend", "cpu"]).status.success());
    assert_eq!(read_hits(&alone).unwrap(), got);
    assert_eq!(
        leftovers(dir.path(), &["a.bin", "b.bin", "h.bin", "alone.bin"]),
        Vec::<String>::new()
    );
}

#[test]
fn devices_fifos_and_links_are_written_in_place() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path().join("r.bin");
    write_rays(&r, &rays(64, 4)).unwrap();
    // /dev/null stays a device.
    let o = trace(&r, Path::new("/dev/null"), &["--backend", "cpu"]);
    assert!(o.status.success(), "{}", output_text(&o));
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    // `-` is stdout: exactly the records there, the summary on stderr.
    let o = trace(&r, Path::new("-"), &["--backend", "cpu"]);
    assert!(o.status.success(), "{}", output_text(&o));
    assert_eq!(o.stdout.len(), 64 * 16);
    // A symbolic link is followed: the file it names gets the records, the link stays a link.
    let real = dir.path().join("real.bin");
    std::fs::write(&real, b"old").unwrap();
    let link = dir.path().join("link.bin");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let o = trace(&r, &link, &["--backend", "cpu"]);
    assert!(o.status.success(), "{}", output_text(&o));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::metadata(&real).unwrap().len(), 64 * 16);
    // A replaced file keeps its permissions.
    use std::os::unix::fs::PermissionsExt;
    let kept = dir.path().join("kept.bin");
    std::fs::write(&kept, b"old").unwrap();
    std::fs::set_permissions(&kept, std::fs::Permissions::from_mode(0o640)).unwrap();
    assert!(trace(&r, &kept, &["--backend", "cpu"]).status.success());
    assert_eq!(
        std::fs::metadata(&kept).unwrap().permissions().mode() & 0o777,
        0o640
    );
    // A FIFO is written in place (a reader on the other end gets the records).
    let fifo = dir.path().join("fifo");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(&fifo).unwrap())
    };
    let o = trace(&r, &fifo, &["--backend", "cpu"]);
    assert!(o.status.success(), "{}", output_text(&o));
    assert_eq!(reader.join().unwrap().len(), 64 * 16);
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
}

#[test]
fn directories_and_inputs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path().join("r.bin");
    write_rays(&r, &rays(64, 5)).unwrap();
    let before = std::fs::read(&r).unwrap();
    let o = trace(&r, &r, &["--backend", "cpu"]);
    assert_eq!(o.status.code(), Some(1), "{}", output_text(&o));
    assert!(
        output_text(&o).contains("is the input"),
        "{}",
        output_text(&o)
    );
    assert_eq!(std::fs::read(&r).unwrap(), before, "the input was touched");
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let o = trace(&r, &sub, &["--backend", "cpu"]);
    assert_eq!(o.status.code(), Some(1), "{}", output_text(&o));
    assert!(
        output_text(&o).contains("is a directory"),
        "{}",
        output_text(&o)
    );
    assert_eq!(
        leftovers(dir.path(), &["r.bin", "sub"]),
        Vec::<String>::new()
    );
    assert_eq!(leftovers(&sub, &[]), Vec::<String>::new());
    // A render over its own scene file is refused too.
    let obj = dir.path().join("s.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let o = gridray()
        .args(["render", obj.to_str().unwrap(), "-o", obj.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", output_text(&o));
}
