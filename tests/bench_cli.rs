//! `bench`, `sweep` and `scaling` from the command line, at sizes lavapipe runs in seconds.

use std::process::Output;

mod common;
use common::{copy_stages, gather_stages, output_text, run_gridray, run_gridray_env};

fn gridray(args: &[&str]) -> Output {
    run_gridray(args, true)
}

fn ok(o: &Output) -> String {
    let t = output_text(o);
    assert!(o.status.success(), "{t}");
    t
}

#[test]
fn bench_reports_stages_ray_sets_cpu_version_and_targets() {
    let dir = tempfile::tempdir().unwrap();
    let (json, md) = (dir.path().join("b.json"), dir.path().join("b.md"));
    let out = ok(&gridray(&[
        "bench",
        "builtin",
        "--size",
        "64x48",
        "--runs",
        "2",
        "--json",
        json.to_str().unwrap(),
        "--markdown",
        md.to_str().unwrap(),
    ]));
    assert!(
        out.contains("| builtin | inside |") && out.contains("| builtin | random |"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let s = &v["result"][0];
    assert_eq!(s["triangles"], 2244);
    // The default structure, the two-level grid, reports its 17 stages (and the gather pass where
    // it is on).
    assert_eq!(
        s["stages"].as_array().unwrap().len(),
        gridray::grid::two_level::STAGE_NAMES.len() + gather_stages()
    );
    assert!(s["build"]["median_ms"].as_f64().unwrap() > 0.0);
    assert!(s["cpu_build"]["median_ms"].as_f64().unwrap() > 0.0);
    let sets = s["ray_sets"].as_array().unwrap();
    assert_eq!(sets.len(), 3);
    for set in sets {
        assert_eq!(set["rays"], 64 * 48);
        assert!(set["agreement"].as_f64().unwrap() >= 0.999, "{set}");
        assert!(set["cpu_mrays_per_s"].as_f64().unwrap() > 0.0);
        // The mirror's work counts, over every ray of a set this small.
        let w = &set["work"];
        assert_eq!(w["rays"], 64 * 48, "{set}");
        assert!(w["tests_p50"].as_u64().unwrap() <= w["tests_p99"].as_u64().unwrap());
        assert!(w["tests_p99"].as_u64().unwrap() <= w["tests_max"].as_u64().unwrap());
    }
    // Every ray from inside the closed room walks top cells and tests triangles.
    assert!(sets[0]["work"]["top_cells_mean"].as_f64().unwrap() >= 1.0);
    assert!(sets[0]["work"]["tests_mean"].as_f64().unwrap() >= 1.0);
    assert!(out.contains("| top cells / ray |"), "{out}");
    // Looking from the centre of the closed room along +x, every ray hits.
    assert_eq!(sets[0]["hits"], 64 * 48);
    assert_eq!(
        std::fs::read_to_string(&md).unwrap(),
        out.trim_start_matches(|c| c != 'D').to_string()
    );
}

#[test]
fn sweep_writes_rows_csv_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, png) = (dir.path().join("s.csv"), dir.path().join("s.png"));
    let out = ok(&gridray(&[
        "sweep",
        "builtin",
        "--size",
        "64x64",
        "--runs",
        "1",
        "--workgroups",
        "4x4,8x8,32x1,16x4",
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]));
    assert!(out.contains("| 8x8 |") && out.contains("| 32x1 |"), "{out}");
    let rows: Vec<String> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(String::from)
        .collect();
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r.split(',').count() == 8));
    let img = image::open(&png).expect("a PNG plot");
    // A 1000x640 chart with its legend beside it, on the right.
    assert_eq!(img.height(), 640);
    assert!(img.width() > 1000, "{} pixels wide", img.width());
    assert!(out.contains("Build stages per workgroup size"));
}

#[test]
fn scaling_runs_families_and_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("scale.png");
    let out = ok(&gridray(&[
        "scaling",
        "--sizes",
        "1k,4k",
        "--families",
        "sphere,stadium",
        "--size",
        "32x32",
        "--runs",
        "1",
        "--plot",
        png.to_str().unwrap(),
    ]));
    assert_eq!(out.matches("| sphere |").count(), 2, "{out}");
    assert_eq!(out.matches("| stadium |").count(), 2, "{out}");
    assert!(image::open(&png).is_ok());
}

/// Runs `sweep builtin ARGS --runs 1 --json FILE --plot FILE` and returns its rows, checking that
/// the plot is an image.
fn sweep_rows(args: &[&str]) -> Vec<serde_json::Value> {
    let dir = tempfile::tempdir().unwrap();
    let (json, png) = (dir.path().join("p.json"), dir.path().join("p.png"));
    let mut all = vec!["sweep", "builtin", "--runs", "1"];
    all.extend_from_slice(args);
    all.extend([
        "--json",
        json.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    ok(&gridray(&all));
    assert!(image::open(&png).is_ok());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    v["result"]["rows"].as_array().unwrap().clone()
}

/// A density sweep of the two-level grid: one row per (top, leaf) combination, with the leaf
/// level's stages, memory and each ray set; more leaf cells per reference cost memory.
#[test]
fn sweep_over_two_level_densities() {
    let rows = sweep_rows(&[
        "--structure",
        "two-level",
        "--top-densities",
        "0.06,0.25",
        "--leaf-densities",
        "1,6",
        "--size",
        "32x32",
    ]);
    let rows = &rows;
    assert_eq!(rows.len(), 4);
    let key = |r: &serde_json::Value| {
        (
            r["density"].as_f64().unwrap(),
            r["leaf_density"].as_f64().unwrap(),
        )
    };
    let got: Vec<_> = rows.iter().map(key).collect();
    assert_eq!(got, [(0.06, 1.0), (0.06, 6.0), (0.25, 1.0), (0.25, 6.0)]);
    for r in rows {
        assert_eq!(
            r["stages"].as_array().unwrap().len(),
            gridray::grid::two_level::STAGE_NAMES.len() + gather_stages()
        );
        assert_eq!(r["sets"].as_array().unwrap().len(), 3);
        assert!(r["build"]["median_ms"].as_f64().unwrap() > 0.0);
    }
    let mem = |i: usize| rows[i]["memory_bytes"].as_u64().unwrap();
    assert!(
        mem(1) > mem(0) && mem(3) > mem(2),
        "a finer leaf level takes more memory"
    );
    // The uniform grid's parameter is refused for the two-level grid, and the other way round.
    let o = gridray(&[
        "sweep",
        "builtin",
        "--structure",
        "two-level",
        "--densities",
        "2,4",
    ]);
    assert!(!o.status.success() && output_text(&o).contains("--top-densities"));
    let o = gridray(&[
        "sweep",
        "builtin",
        "--structure",
        "uniform",
        "--leaf-densities",
        "2,4",
    ]);
    assert!(!o.status.success() && output_text(&o).contains("--structure two-level"));
}

/// The irregular grid's passes swept: one row per leaf density and passes, the irregular stages
/// in every row; merging leaves fewer cells, so less memory, than keeping the leaf cells.
#[test]
fn sweep_over_irregular_passes() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("p.json");
    ok(&gridray(&[
        "sweep",
        "builtin",
        "--structure",
        "irregular",
        "--leaf-densities",
        "1,4",
        "--passes",
        "merge+expand,none",
        "--size",
        "32x32",
        "--runs",
        "1",
        "--json",
        json.to_str().unwrap(),
    ]));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = v["result"]["rows"].as_array().unwrap();
    let got: Vec<(f64, &str)> = rows
        .iter()
        .map(|r| {
            (
                r["leaf_density"].as_f64().unwrap(),
                r["passes"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            (1.0, "merge+expand"),
            (1.0, "none"),
            (4.0, "merge+expand"),
            (4.0, "none")
        ]
    );
    let stages = gridray::grid::two_level::STAGE_NAMES.len()
        + gridray::grid::irregular::STAGE_NAMES.len()
        + copy_stages()
        + gather_stages();
    for r in rows {
        assert_eq!(r["stages"].as_array().unwrap().len(), stages);
        assert_eq!(r["sets"].as_array().unwrap().len(), 3);
    }
    let mem = |i: usize| rows[i]["memory_bytes"].as_u64().unwrap();
    assert!(
        mem(0) < mem(1) && mem(2) < mem(3),
        "merged cells take less memory"
    );
    let o = gridray(&[
        "sweep",
        "builtin",
        "--structure",
        "two-level",
        "--passes",
        "none",
    ]);
    assert!(!o.status.success() && output_text(&o).contains("--structure irregular"));
    let o = gridray(&[
        "sweep",
        "builtin",
        "--structure",
        "irregular",
        "--passes",
        "most",
    ]);
    assert!(!o.status.success() && output_text(&o).contains("expected merge+expand"));
}

/// The irregular grid's merge cap and expansion work as sweep axes: one row per combination, in
/// order, each carrying its values; a tighter cap keeps more cells; `--merge-cap` applies to
/// `--passes` rows; the plot runs along the merge cap.
#[test]
fn sweep_over_irregular_caps() {
    let rows = sweep_rows(&[
        "--structure",
        "irregular",
        "--merge-caps",
        "6,64",
        "--expand-works",
        "0,256",
        "--size",
        "16x16",
    ]);
    let got: Vec<(u64, u64)> = rows
        .iter()
        .map(|r| {
            (
                r["merge_cap"].as_u64().unwrap(),
                r["expand_work"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(got, [(6, 0), (6, 256), (64, 0), (64, 256)]);
    let mem = |i: usize| rows[i]["memory_bytes"].as_u64().unwrap();
    assert!(mem(0) > mem(2), "a cap of 6 keeps more cells than 64");
    assert_eq!(mem(0), mem(1), "the expansion changes boxes, not cells");
    let o = gridray(&[
        "sweep",
        "builtin",
        "--structure",
        "irregular",
        "--passes",
        "merge+expand,none",
        "--merge-cap",
        "6",
        "--size",
        "16x16",
        "--runs",
        "1",
        "--json",
    ]);
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for r in v["result"]["rows"].as_array().unwrap() {
        assert_eq!(r["merge_cap"].as_u64(), Some(6), "{r}");
    }
    let o = gridray(&[
        "sweep",
        "builtin",
        "--structure",
        "two-level",
        "--merge-caps",
        "6",
    ]);
    assert!(!o.status.success() && output_text(&o).contains("--structure irregular"));
}

/// The sub-grid threshold as a sweep axis: each value its row; sub-grids from 4 references on
/// cost the builtin room memory that none (0) does not, and the threshold is the chart's axis.
#[test]
fn sweep_over_sub_grid_thresholds() {
    let dir = tempfile::tempdir().unwrap();
    let (json, png) = (dir.path().join("s.json"), dir.path().join("s.png"));
    ok(&gridray(&[
        "sweep",
        "builtin",
        "--structure",
        "irregular",
        "--sub-mins",
        "0,4",
        "--size",
        "16x16",
        "--runs",
        "1",
        "--json",
        json.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = v["result"]["rows"].as_array().unwrap();
    let got: Vec<u64> = rows
        .iter()
        .map(|r| r["sub_min"].as_u64().unwrap())
        .collect();
    assert_eq!(got, [0, 4]);
    let mem = |i: usize| rows[i]["memory_bytes"].as_u64().unwrap();
    assert!(
        mem(1) > mem(0),
        "sub-grids take memory: {} {}",
        mem(0),
        mem(1)
    );
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    let o = gridray(&[
        "sweep",
        "builtin",
        "--structure",
        "two-level",
        "--sub-mins",
        "0,4",
    ]);
    assert!(!o.status.success() && output_text(&o).contains("--structure irregular"));
}

/// The two-level and irregular walks run both levels in one loop by default; the nested loops
/// (`GRIDRAY_FLAT_WALK=0`) must give the same hits bit for bit, in both launches, closest and any
/// hit, and so must the CPU mirror.
#[test]
fn walk_variants_agree() {
    let dir = tempfile::tempdir().unwrap();
    let scene = gridray::scene::cornell_room();
    let (lo, hi) = scene.bounds();
    let mut rays = gridray::traverse::raygen::random_rays(lo, hi, 4000, 0.3, 21);
    // Primary-like rays from outside too, so the walks enter through empty top cells.
    rays.extend(gridray::traverse::raygen::random_rays(
        lo, hi, 2000, 2.0, 22,
    ));
    let path = dir.path().join("rays.bin");
    gridray::traverse::io::write_rays(&path, &rays).unwrap();
    let rays_arg = path.to_str().unwrap();
    for structure in ["two-level", "irregular"] {
        for extra in [
            &["--mode", "plain"][..],
            &["--mode", "subgroup"],
            &["--any-hit"],
        ] {
            let mut hits = Vec::new();
            // The one loop with whole lists, nested loops, the one loop with lists in chunks of
            // one and of two tests, the CPU mirror, the one loop with tests shared between lanes
            // wherever they can be and where one list is at least twice the shared rounds.
            for (backend, flat, chunk, shared) in [
                ("gpu", "1", "0", "0"),
                ("gpu", "0", "0", "0"),
                ("gpu", "1", "1", "0"),
                ("gpu", "1", "2", "0"),
                ("cpu", "1", "0", "0"),
                ("gpu", "1", "0", "1"),
                ("gpu", "1", "0", "2"),
            ] {
                let out = dir
                    .path()
                    .join(format!("{structure}-{backend}-{flat}-{chunk}-{shared}.bin"));
                let mut args = vec![
                    "trace",
                    "builtin",
                    "--rays",
                    rays_arg,
                    "--hits",
                    out.to_str().unwrap(),
                    "--structure",
                    structure,
                    "--backend",
                    backend,
                ];
                if backend == "gpu" || extra[0] == "--any-hit" {
                    args.extend_from_slice(extra);
                }
                ok(&run_gridray_env(
                    &args,
                    backend == "gpu",
                    &[
                        ("GRIDRAY_FLAT_WALK", flat),
                        ("GRIDRAY_TEST_CHUNK", chunk),
                        ("GRIDRAY_SHARED_TESTS", shared),
                    ],
                ));
                hits.push(gridray::traverse::io::read_hits(&out).unwrap());
            }
            let n_hit = hits[0].iter().filter(|h| h.is_hit()).count();
            assert!(
                n_hit > 1000 && n_hit < rays.len(),
                "{structure} {extra:?}: {n_hit} hits"
            );
            assert!(
                hits[0] == hits[1],
                "{structure} {extra:?}: flat and nested walks differ"
            );
            for (k, chunk) in [(2, 1), (3, 2)] {
                assert!(
                    hits[0] == hits[k],
                    "{structure} {extra:?}: whole lists and chunks of {chunk} differ"
                );
            }
            assert!(
                hits[0] == hits[4],
                "{structure} {extra:?}: GPU and CPU mirror differ"
            );
            for (k, shared) in [(5, 1), (6, 2)] {
                assert!(
                    hits[0] == hits[k],
                    "{structure} {extra:?}: own tests and tests shared from {shared}x differ"
                );
            }
        }
    }
}
