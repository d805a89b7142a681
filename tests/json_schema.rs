//! Every command's `--json` follows the one report schema of the README: a header (gridray's
//! version, the command line, the date, the device or null, the scenes) and the command's result;
//! stage times in one shape wherever they appear; enum values spelled as on the command line;
//! `--json FILE` writes the file and a bare `--json` (or `-`) writes stdout.

use serde_json::Value;

mod common;
use common::{
    copy_stages, gather_stages, output_text, run_gridray, trace_copy_stages, trace_gather_stages,
};

fn doc_from_stdout(args: &[&str]) -> Value {
    let o = run_gridray(args, args[0] != "devices");
    assert!(o.status.success(), "{args:?}: {}", output_text(&o));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "{args:?}: stdout is not one JSON document ({e}):\n{}",
            output_text(&o)
        )
    })
}

fn doc_from_file(args: &[&str]) -> Value {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("report.json");
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--json", path.to_str().unwrap()]);
    let o = run_gridray(&all, true);
    assert!(o.status.success(), "{args:?}: {}", output_text(&o));
    serde_json::from_slice(&std::fs::read(&path).expect("the report file")).unwrap()
}

/// The header, whatever the command.
fn check_header(doc: &Value, command: &str, gpu: bool, scenes: &[&str]) {
    let h = &doc["header"];
    assert_eq!(h["gridray"], env!("CARGO_PKG_VERSION"), "{h}");
    let cmd: Vec<&str> = h["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(cmd.get(1), Some(&command), "{h}");
    let date = h["date"].as_str().unwrap();
    assert!(
        date.len() == 20 && date.ends_with('Z') && date.as_bytes()[10] == b'T',
        "{date}"
    );
    assert!(date.starts_with("20"), "{date}");
    if gpu {
        let d = &h["device"];
        for key in ["name", "driver", "driver_info", "vulkan"] {
            assert!(d[key].is_string(), "{key} in {d}");
        }
        let kind = d["kind"].as_str().unwrap();
        assert!(
            [
                "discrete-gpu",
                "integrated-gpu",
                "virtual-gpu",
                "cpu",
                "other"
            ]
            .contains(&kind),
            "{kind}"
        );
    } else {
        assert!(h["device"].is_null(), "{h}");
    }
    let got: Vec<&str> = h["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(got, scenes, "{h}");
    assert!(!doc["result"].is_null(), "no result");
}

/// Every object that times something by name has median, min and max in ms; returns how many.
fn stage_shapes(v: &Value) -> usize {
    match v {
        Value::Object(m) => {
            let own = if m.contains_key("name") && m.contains_key("median_ms") {
                for k in ["min_ms", "max_ms"] {
                    assert!(m[k].is_f64(), "{k} missing in {v}");
                }
                assert!(m["min_ms"].as_f64() <= m["median_ms"].as_f64(), "{v}");
                assert!(m["median_ms"].as_f64() <= m["max_ms"].as_f64(), "{v}");
                1
            } else {
                0
            };
            own + m.values().map(stage_shapes).sum::<usize>()
        }
        Value::Array(a) => a.iter().map(stage_shapes).sum(),
        _ => 0,
    }
}

#[test]
fn render_and_build() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("r.png");
    let render = |more: &[&str]| {
        let mut args = vec![
            "render",
            "-o",
            png.to_str().unwrap(),
            "--size",
            "16x16",
            "--json",
        ];
        args.extend(more);
        doc_from_stdout(&args)
    };
    let d = render(&[]);
    check_header(&d, "render", true, &["builtin"]);
    assert_eq!(d["result"]["trace"]["mode"], "subgroup");
    // render's default structure is the irregular grid, every other command's the two-level grid.
    // render's preset copies the triangles (the gather pass), as --triangles can ask elsewhere.
    let two = gridray::grid::two_level::STAGE_NAMES.len() + gather_stages();
    let render_two = gridray::grid::two_level::STAGE_NAMES.len() + trace_gather_stages();
    let irregular = render_two + gridray::grid::irregular::STAGE_NAMES.len() + trace_copy_stages();
    assert_eq!(d["result"]["structure"], "irregular");
    assert_eq!(stage_shapes(&d["result"]["build_stages"]), irregular);
    let d = render(&["--structure", "two-level"]);
    assert_eq!(d["result"]["structure"], "two-level");
    assert_eq!(stage_shapes(&d["result"]["build_stages"]), render_two);
    let d = render(&["--structure", "two-level", "--triangles", "indexed"]);
    assert_eq!(d["result"]["triangle_layout"], "indexed");
    assert_eq!(
        stage_shapes(&d["result"]["build_stages"]),
        gridray::grid::two_level::STAGE_NAMES.len()
    );
    // The uniform grid reports the paper's six stages (and the gather pass where it is on).
    let d = doc_from_file(&["build", "--runs", "2"]);
    check_header(&d, "build", true, &["builtin"]);
    assert_eq!(stage_shapes(&d), two);
    assert_eq!(d["result"]["structure"], "two-level");
    // The first build reads its sizes back between submissions; the timed rebuilds take one.
    assert_eq!(d["result"]["first_build_submissions"], 4);
    assert_eq!(d["result"]["build_host"]["submissions"], 1);
    let d = doc_from_file(&["build", "--runs", "2", "--structure", "uniform"]);
    assert_eq!(stage_shapes(&d), 6 + gather_stages());
    assert_eq!(d["result"]["structure"], "uniform");
    assert_eq!(d["result"]["first_build_submissions"], 2);
    assert_eq!(d["result"]["build_host"]["submissions"], 1);
    assert!(d["result"]["first_build_host_ms"].as_f64().unwrap() > 0.0);
    // The two-level grid: its stages in the same shape, and its leaf level's figures.
    let d = doc_from_file(&["build", "--structure", "two-level"]);
    check_header(&d, "build", true, &["builtin"]);
    assert_eq!(
        stage_shapes(&d),
        gridray::grid::two_level::STAGE_NAMES.len() + gather_stages()
    );
    let r = &d["result"];
    assert_eq!(r["structure"], "two-level");
    assert!(r["leaf_cells"].as_u64().unwrap() > r["cells"].as_u64().unwrap());
    assert!(r["leaf_references"].as_u64().unwrap() > 0);
    assert!(r["structure_bytes_per_triangle"].as_f64().unwrap() > 0.0);
    // The built-in room's leaves are large against its coordinates: no cell frames.
    assert_eq!(r["cell_frames"].as_bool(), Some(false));
    // The irregular grid: the two-level grid's stages and its own, its merged cells.
    let d = doc_from_file(&["build", "--structure", "irregular"]);
    assert_eq!(
        stage_shapes(&d),
        gridray::grid::two_level::STAGE_NAMES.len()
            + gridray::grid::irregular::STAGE_NAMES.len()
            + copy_stages()
            + gather_stages()
    );
    let r = &d["result"];
    assert_eq!(r["structure"], "irregular");
    let merged = r["merged_cells"].as_u64().unwrap();
    assert!(merged > 0 && merged < r["leaf_cells"].as_u64().unwrap());
    let rounds = r["merge_rounds"].as_u64().unwrap();
    assert!(rounds > 0);
    assert!(r["merged_references"].as_u64().unwrap() > 0);
    // The first level's three rounds run every slot; the later ones every slot, or (with the
    // merge's work lists: on CPU devices always) fewer. A rebuild whose first build merged every
    // block in shared memory runs no rounds over the grid (GPUs; CPU devices run no block pass).
    let leaf_cells = r["leaf_cells"].as_u64().unwrap();
    let runs = r["merge_runs"].as_u64().unwrap();
    let grid_rounds = r["merge_grid_rounds"].as_bool().unwrap();
    assert!(r["merge_block_pass"].is_boolean());
    let shared = r["merge_blocks_shared"].as_u64().unwrap();
    let left = r["merge_blocks_left"].as_u64().unwrap();
    if grid_rounds {
        assert!(
            runs >= rounds.min(3) * leaf_cells && runs <= rounds * leaf_cells,
            "{runs} slot runs over {rounds} rounds of {leaf_cells} leaf cells"
        );
    } else {
        assert_eq!((runs, left), (0, 0));
        assert!(shared > 0);
    }
}

#[test]
fn trace_accuracy_and_devices() {
    let dir = tempfile::tempdir().unwrap();
    let (rays, hits) = (dir.path().join("r.bin"), dir.path().join("h.bin"));
    let r = gridray::ray::Ray {
        origin: [0.0, 0.0, 0.0],
        tmin: 0.0,
        dir: [1.0, 0.0, 0.0],
        tmax: f32::INFINITY,
    };
    gridray::traverse::io::write_rays(&rays, &[r; 4]).unwrap();
    let args = [
        "trace",
        "builtin",
        "--rays",
        rays.to_str().unwrap(),
        "--hits",
        hits.to_str().unwrap(),
        "--backend",
        "cpu",
        "--json",
        "-",
    ];
    let d = doc_from_stdout(&args);
    check_header(&d, "trace", false, &["builtin"]);
    assert_eq!(d["result"]["backend"], "cpu");
    assert_eq!(d["result"]["build_clock"], "host-wall");
    let d = doc_from_file(&[
        "accuracy",
        "builtin",
        "--side",
        "16",
        "--per-kind",
        "64",
        "--reference-rays",
        "60",
        "--runs",
        "1",
    ]);
    check_header(&d, "accuracy", true, &["builtin"]);
    let v = d["result"]["variants"].as_array().unwrap();
    assert!(
        v.iter()
            .any(|x| x["intersector"] == "watertight" && x["traversal"] == "subgroup"),
        "{v:?}"
    );
    let d = doc_from_stdout(&["devices", "--json"]);
    check_header(&d, "devices", false, &[]);
    assert!(d["result"]
        .as_array()
        .unwrap()
        .iter()
        .any(|x| x["kind"] == "cpu" || x["kind"] == "discrete-gpu"));
}

#[test]
fn bench_sweep_and_scaling() {
    let d = doc_from_file(&["bench", "builtin", "--size", "16x16", "--runs", "1"]);
    check_header(&d, "bench", true, &["builtin"]);
    let scene = &d["result"][0];
    assert_eq!(
        stage_shapes(&scene["stages"]),
        gridray::grid::two_level::STAGE_NAMES.len() + gather_stages()
    );
    assert!(scene["build"]["median_ms"].as_f64().unwrap() > 0.0);
    let d = doc_from_stdout(&[
        "sweep",
        "builtin",
        "--size",
        "16x16",
        "--runs",
        "1",
        "--workgroups",
        "8x8",
        "--json",
    ]);
    check_header(&d, "sweep", true, &["builtin"]);
    assert_eq!(d["result"]["mode"], "plain");
    assert!(stage_shapes(&d["result"]["build"]) >= 6);
    let d = doc_from_file(&[
        "scaling",
        "--sizes",
        "1k",
        "--families",
        "soup",
        "--size",
        "16x16",
        "--runs",
        "1",
    ]);
    check_header(&d, "scaling", true, &[]);
    assert_eq!(d["result"][0]["family"], "soup");
    assert_eq!(
        stage_shapes(&d["result"][0]["stages"]),
        gridray::grid::two_level::STAGE_NAMES.len() + gather_stages()
    );
}
