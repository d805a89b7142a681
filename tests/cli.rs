//! The command line: `render` writes a real image, bad inputs fail cleanly, nothing half-written.

use std::path::Path;
use std::process::Output;

mod common;
use common::{output_text, run_gridray, trace_copy_stages, trace_gather_stages};

fn gridray(args: &[&str]) -> Output {
    run_gridray(
        args,
        matches!(args.first(), Some(&"render") | Some(&"build")),
    )
}

fn text(o: &Output) -> String {
    output_text(o)
}

#[test]
fn render_default_scene_writes_a_real_image() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("out.png");
    let o = gridray(&[
        "render",
        "-o",
        png.to_str().unwrap(),
        "--size",
        "80x60",
        "--check-rays",
        "256",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let out = text(&o);
    for stage in [
        "bounds",
        "count",
        "scan",
        "write pairs",
        "sort",
        "cell ranges",
        "build total",
        "Mrays/s",
        "references",
        "0 false misses",
    ] {
        assert!(out.contains(stage), "missing '{stage}' in:\n{out}");
    }
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (80, 60));
    let mut colours: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(
        colours.len() > 50,
        "image looks blank: {} distinct colours",
        colours.len()
    );
    // The red left wall and green right wall of the built-in room are where they belong.
    let left = img.get_pixel(14, 30).0;
    let right = img.get_pixel(66, 30).0;
    assert!(
        left[0] > 2 * left[1].max(left[2]).max(1),
        "left wall not red: {left:?}"
    );
    assert!(
        right[1] > right[0] && right[1] > right[2],
        "right wall not green: {right:?}"
    );
}

#[test]
fn render_json_has_the_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("j.png");
    let o = gridray(&[
        "render",
        "--json",
        "-o",
        png.to_str().unwrap(),
        "--size",
        "32x32",
        "--mode",
        "plain",
        "--workgroup",
        "16x4",
        "--runs",
        "2",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    let v = &doc["result"];
    assert_eq!(v["triangles"], 2244);
    assert_eq!(v["runs"], 2);
    // render's default structure: the irregular grid, the two-level grid's stages and its own;
    // its leaves at the fast-trace preset's density.
    assert_eq!(v["structure"], "irregular");
    assert_eq!(
        v["leaf_density"].as_f64().unwrap() as f32,
        gridray::grid::two_level::TRACE_LEAF_DENSITY
    );
    // and, at that preset, a copy of each leaf cell's cell.
    assert_eq!(v["cell_copies"].as_bool(), Some(trace_copy_stages() == 1));
    assert_eq!(
        v["build_stages"].as_array().unwrap().len(),
        gridray::grid::two_level::STAGE_NAMES.len()
            + gridray::grid::irregular::STAGE_NAMES.len()
            + trace_copy_stages()
            + trace_gather_stages()
    );
    assert!(v["references"].as_u64().unwrap() >= 2244);
    assert_eq!(v["trace"]["rays"], 1024);
    assert_eq!(v["trace"]["workgroup"], serde_json::json!([16, 4]));
    assert!(v["trace"]["gpu_ms"].as_f64().unwrap() > 0.0);
    assert!(v["structure_bytes"].as_u64().unwrap() > 0);
}

/// The leaf density build uses: its default preset (fast-build), the fast-trace preset, and a
/// density given, which wins over a preset.
#[test]
fn prefer_picks_the_leaf_density_and_leaf_density_wins() {
    use gridray::grid::two_level::{DEFAULT_LEAF_DENSITY, TRACE_LEAF_DENSITY};
    let leaf_density = |extra: &[&str]| {
        let mut args = vec!["build", "--json"];
        args.extend_from_slice(extra);
        let o = gridray(&args);
        assert!(o.status.success(), "{}", text(&o));
        let doc: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
        (
            doc["result"]["leaf_density"].as_f64().unwrap(),
            doc["result"]["leaf_cells"].as_u64().unwrap(),
        )
    };
    let (fast_build, build_cells) = leaf_density(&[]);
    let (fast_trace, trace_cells) = leaf_density(&["--prefer", "fast-trace"]);
    let (given, _) = leaf_density(&["--prefer", "fast-trace", "--leaf-density", "3"]);
    // The report's f32 comes back through JSON's shortest decimal form.
    assert_eq!(fast_build as f32, DEFAULT_LEAF_DENSITY);
    assert_eq!(fast_trace as f32, TRACE_LEAF_DENSITY);
    assert_eq!(given, 3.0);
    assert!(trace_cells > build_cells, "{trace_cells} <= {build_cells}");
}

#[test]
fn build_reads_obj_with_quads_and_negative_indices() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("quads.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\no second\nv 0 0 1\nv 1 0 1\nv 1 1 1\nf 5 6 7\n").unwrap();
    let o = gridray(&["build", obj.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let out = text(&o);
    assert!(out.contains("3 triangles"), "{out}");
    assert!(out.contains("empty"), "{out}");
}

fn assert_fails(file: &Path, needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("never.png");
    let o = gridray(&[
        "render",
        file.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--size",
        "16x16",
    ]);
    let out = text(&o);
    assert!(!o.status.success(), "should fail: {out}");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        out.contains(&file.display().to_string()),
        "error does not name the file: {out}"
    );
    assert!(
        out.to_lowercase().contains(needle),
        "error does not say '{needle}': {out}"
    );
    assert!(!out.contains("panicked"), "{out}");
    assert!(!png.exists(), "an image was written");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "files left behind"
    );
}

#[test]
fn bad_scene_files_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    assert_fails(&p("missing.obj"), "cannot open");
    std::fs::write(p("points.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    assert_fails(&p("points.obj"), "no triangles");
    std::fs::write(p("nan.obj"), "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    assert_fails(&p("nan.obj"), "non-finite");
    std::fs::write(p("inf.obj"), "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n").unwrap();
    assert_fails(&p("inf.obj"), "non-finite");
    std::fs::write(p("range.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
    assert_fails(&p("range.obj"), "obj");
    std::fs::write(p("garbage.obj"), "v 0 0 zero\nf 1 2 3\n").unwrap();
    assert_fails(&p("garbage.obj"), "obj");
    std::fs::write(p("empty.obj"), "").unwrap();
    assert_fails(&p("empty.obj"), "no triangles");
    std::fs::write(
        p("broken.obj.gz"),
        [0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 3, 1, 2, 3],
    )
    .unwrap();
    assert_fails(&p("broken.obj.gz"), "gzip");
}

#[test]
fn bad_arguments_fail_clearly() {
    let o = gridray(&["render", "--size", "0x10"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("at least 1"));
    let o = gridray(&[
        "render",
        "--camera",
        "0,0,0:0,0,0",
        "-o",
        "/nonexistent/x.png",
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("coincide"), "{}", text(&o));
    let o = gridray(&["render", "--device", "no-such-device"]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("no Vulkan device matches"),
        "{}",
        text(&o)
    );
}

#[test]
fn devices_lists_lavapipe_or_a_gpu() {
    let o = gridray(&["devices"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("subgroup size"));
    let o = gridray(&["devices", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["result"]
        .as_array()
        .unwrap()
        .iter()
        .any(|d| d["subgroup_size"].as_u64().unwrap() >= 1));
}

/// An image whose hits exceed one storage binding is traced in batches, with the same pixels as
/// one launch (the binding limit is lowered to 1 MiB so that a small image needs two batches).
#[test]
fn render_beyond_one_binding_is_batched() {
    let dir = tempfile::tempdir().unwrap();
    let (one, batched) = (dir.path().join("one.png"), dir.path().join("batched.png"));
    let args = |p: &std::path::Path| {
        vec![
            "render".to_string(),
            "--size".into(),
            "256x160".into(),
            "-o".into(),
            p.to_str().unwrap().into(),
        ]
    };
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gridray"))
        .args(args(&one))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gridray"))
        .args(args(&batched))
        .env("GRIDRAY_MAX_BINDING_BYTES", "1048576")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let (a, b) = (
        image::open(&one).unwrap().to_rgb8(),
        image::open(&batched).unwrap().to_rgb8(),
    );
    assert_eq!(a.dimensions(), (256, 160));
    assert!(a == b, "the batched render differs from the single launch");
}

/// Counts and limits are checked before any work starts.
#[test]
fn limits_are_checked_first() {
    for args in [
        &["scaling", "--sizes", "99999999999"][..],
        &["scaling", "--sizes", "0"],
        &["scaling", "--sizes", "1k", "--runs", "0"],
        &["sweep", "builtin", "--runs", "0"],
        &["bench", "builtin", "--runs", "0"],
        &["render", "--runs", "0"],
        &["render", "--device", ""],
    ] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_gridray"))
            .args(args)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", text(&o));
        assert!(
            text(&o).contains("gridray: error:"),
            "{args:?}: {}",
            text(&o)
        );
    }
}

/// `--kernel-stats` names every traversal kernel a bench creates with the driver's statistics
/// where the device reports them, and says plainly that it does not where it does not.
#[test]
fn kernel_stats_are_reported_or_said_to_be_absent() {
    let args = [
        "bench",
        "builtin",
        "--size",
        "16x16",
        "--runs",
        "1",
        "--no-cpu",
        "--structure",
        "two-level",
        "--kernel-stats",
    ];
    let o = gridray(&args);
    assert!(o.status.success(), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    // The device the trace ran on either reports statistics or is said not to.
    let reports = !err.contains("does not report pipeline statistics");
    if reports {
        let line = err
            .lines()
            .find(|l| l.starts_with("kernel traverse [TwoLevel"))
            .unwrap_or_else(|| panic!("no traversal kernel statistics in:\n{err}"));
        // Every statistic is a name and a value.
        let stats = line.split_once(": ").unwrap().1;
        assert!(stats.contains("subgroup"), "{line}");
        assert!(stats.split(", ").count() >= 2, "{line}");
        println!("{line}");
    } else {
        assert!(
            !err.lines().any(|l| l.starts_with("kernel traverse")),
            "{err}"
        );
        println!("skipped the statistics themselves: the device does not report them");
    }
}
