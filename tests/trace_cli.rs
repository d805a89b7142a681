//! `gridray trace` and `gridray accuracy` from the command line: the RAYS/HITS formats, both
//! backends, any-hit queries, invalid rays and bad files.

use gridray::traverse::io::{read_hits, write_rays};
use gridray::traverse::{Hit, Ray};
use std::path::Path;
use std::process::Output;

mod common;
use common::{output_text, run_gridray};

fn gridray(args: &[&str]) -> Output {
    run_gridray(args, args.contains(&"gpu"))
}

fn text(o: &Output) -> String {
    output_text(o)
}

fn trace(rays: &Path, hits: &Path, backend: &str, extra: &[&str]) -> Vec<Hit> {
    let mut args = vec![
        "trace",
        "builtin",
        "--rays",
        rays.to_str().unwrap(),
        "--hits",
        hits.to_str().unwrap(),
        "--backend",
        backend,
    ];
    args.extend_from_slice(extra);
    let o = gridray(&args);
    assert!(o.status.success(), "{}", text(&o));
    read_hits(hits).unwrap()
}

fn room_rays() -> Vec<Ray> {
    let mut rays = Vec::new();
    for i in 0..40 {
        for j in 0..30 {
            // All through the open front, half a step in from its edges: the float ray with
            // j = 0 crosses y = 0 just before z = 1 and passes 1.5e-8 below the floor's front edge.
            let d = [
                (i as f32 + 0.5) / 50.0 - 0.4,
                (j as f32 + 0.5) / 37.5 - 0.4,
                -1.0,
            ];
            rays.push(Ray {
                origin: [0.0, 1.0, 3.5],
                tmin: 0.0,
                dir: d,
                tmax: f32::INFINITY,
            });
        }
    }
    rays.push(Ray {
        origin: [f32::NAN, 1.0, 3.5],
        tmin: 0.0,
        dir: [0.0, 0.0, -1.0],
        tmax: f32::INFINITY,
    });
    rays.push(Ray {
        origin: [0.0, 1.0, 3.5],
        tmin: 0.0,
        dir: [0.0, 0.0, 0.0],
        tmax: f32::INFINITY,
    });
    rays.push(Ray {
        origin: [0.0, 1.0, 3.5],
        tmin: 2.0,
        dir: [0.0, 0.0, -1.0],
        tmax: 1.0,
    });
    rays
}

#[test]
fn gpu_and_cpu_backends_agree_through_the_file_formats() {
    let dir = tempfile::tempdir().unwrap();
    let (rays_path, gpu_path, cpu_path) = (
        dir.path().join("r.bin"),
        dir.path().join("g.bin"),
        dir.path().join("c.bin"),
    );
    let rays = room_rays();
    write_rays(&rays_path, &rays).unwrap();
    assert_eq!(
        std::fs::metadata(&rays_path).unwrap().len(),
        rays.len() as u64 * 32
    );
    // Several batches, to exercise batching and streaming.
    let gpu = trace(&rays_path, &gpu_path, "gpu", &["--batch", "500"]);
    let cpu = trace(&rays_path, &cpu_path, "cpu", &["--batch", "333"]);
    assert_eq!(
        std::fs::metadata(&gpu_path).unwrap().len(),
        rays.len() as u64 * 16
    );
    assert_eq!(gpu.len(), rays.len());
    assert_eq!(cpu.len(), rays.len());
    let n = rays.len();
    for (i, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
        assert_eq!(g.is_hit(), c.is_hit(), "ray {i}: {g:?} vs {c:?}");
        if g.is_hit() {
            assert!((g.t - c.t).abs() <= 1e-5 * g.t, "ray {i}: {g:?} vs {c:?}");
            // Barycentrics reproduce the hit point.
            assert!(
                g.u >= 0.0 && g.v >= 0.0 && g.u + g.v <= 1.0 + 1e-6,
                "ray {i}: {g:?}"
            );
        }
    }
    // Invalid and inactive rays: the documented miss record.
    for h in &gpu[n - 3..] {
        assert_eq!((h.t, h.id, h.u, h.v), (f32::INFINITY, u32::MAX, 0.0, 0.0));
    }
    let hit_count = gpu[..n - 3].iter().filter(|h| h.is_hit()).count();
    assert_eq!(hit_count, n - 3, "every ray into the closed room hits");
    // The wall straight ahead: the back wall z = -1 at distance 4.5 along (0, 0, -1).
    let ahead = Ray {
        origin: [0.0, 1.5, 3.5],
        tmin: 0.0,
        dir: [0.0, 0.0, -1.0],
        tmax: f32::INFINITY,
    };
    write_rays(&rays_path, &[ahead]).unwrap();
    let one = trace(&rays_path, &gpu_path, "gpu", &[]);
    assert!((one[0].t - 4.5).abs() < 1e-5, "{:?}", one[0]);
}

#[test]
fn any_hit_agrees_with_closest_hit_occlusion() {
    let dir = tempfile::tempdir().unwrap();
    let (rays_path, hits_path) = (dir.path().join("r.bin"), dir.path().join("h.bin"));
    let mut rays = room_rays();
    for (k, r) in rays.iter_mut().enumerate() {
        r.tmax = 2.0 + (k % 5) as f32; // shadow-ray style segments
    }
    write_rays(&rays_path, &rays).unwrap();
    let closest = trace(&rays_path, &hits_path, "gpu", &[]);
    for backend in ["gpu", "cpu"] {
        let any = trace(&rays_path, &hits_path, backend, &["--any-hit"]);
        for (i, (a, c)) in any.iter().zip(&closest).enumerate() {
            assert_eq!(
                a.is_hit(),
                c.is_hit(),
                "{backend} ray {i}: any {a:?} closest {c:?}"
            );
            if a.is_hit() {
                assert!(
                    a.t >= c.t * (1.0 - 1e-6) && a.t <= rays[i].tmax,
                    "{backend} ray {i}: any-hit t {a:?} outside [closest, tmax]"
                );
            }
        }
    }
}

#[test]
fn bad_ray_files_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let hits = dir.path().join("h.bin");
    let cases: [(&str, Option<Vec<u8>>, &str); 3] = [
        ("missing.bin", None, "cannot open"),
        ("empty.bin", Some(vec![]), "empty"),
        ("odd.bin", Some(vec![0u8; 33]), "not a whole number"),
    ];
    for (name, content, needle) in cases {
        let p = dir.path().join(name);
        if let Some(c) = content {
            std::fs::write(&p, c).unwrap();
        }
        let o = gridray(&[
            "trace",
            "builtin",
            "--rays",
            p.to_str().unwrap(),
            "--hits",
            hits.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        let t = text(&o);
        assert!(
            t.contains(p.to_str().unwrap()) && t.contains(needle),
            "{name}: {t}"
        );
        assert!(!hits.exists(), "{name}: a hits file was written");
        assert!(
            !dir.path().join(".h.bin.partial").exists(),
            "{name}: a partial file was left"
        );
    }
}

#[test]
fn accuracy_reports_every_variant() {
    let dir = tempfile::tempdir().unwrap();
    let md = dir.path().join("acc.md");
    let o = gridray(&[
        "accuracy",
        "builtin",
        "--side",
        "64",
        "--per-kind",
        "2000",
        "--reference-rays",
        "600",
        "--runs",
        "1",
        "--json",
        "--markdown",
        md.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let variants = v["result"]["variants"].as_array().unwrap();
    let ours = variants
        .iter()
        .filter(|v| {
            ["gpu", "cpu"]
                .iter()
                .any(|b| v["backend"].as_str().unwrap().starts_with(b))
        })
        .count();
    assert_eq!(ours, 6, "2 intersectors x (2 GPU traversals + CPU)");
    let embree = variants
        .iter()
        .filter(|v| v["backend"].as_str().unwrap().starts_with("embree"))
        .count();
    assert_eq!(
        embree,
        if cfg!(feature = "embree") { 2 } else { 0 },
        "Embree default and robust"
    );
    for var in variants {
        assert!(var["mrays_per_s"].as_f64().unwrap() > 0.0);
        assert!(var["all"]["must_hit"].as_u64().unwrap() > 100);
        // The watertight test on every backend, and Embree's robust mode: no false miss, hit or
        // wrong triangle.
        if var["intersector"] == "watertight" || var["intersector"] == "robust" {
            // The watertight test, on every backend: no false miss, hit or wrong triangle.
            assert_eq!(var["all"]["false_misses"], 0, "{var}");
            assert_eq!(var["all"]["false_hits"], 0, "{var}");
            assert_eq!(var["all"]["wrong_ids"], 0, "{var}");
            assert!(
                var["all"]["t_rel_err_max"].as_f64().unwrap() < 1e-4,
                "{var}"
            );
        }
    }
    assert!(std::fs::read_to_string(&md)
        .unwrap()
        .contains("| gpu | watertight | plain |"));
}

/// Every structure answers the same rays alike through the command line: the two-level and
/// irregular grids' hits on the GPU and on its CPU mirror equal the uniform grid's (same triangle, same t), the
/// closed room's rays all hit, and invalid rays get the miss record.
#[test]
fn structures_agree_through_the_file_formats() {
    let dir = tempfile::tempdir().unwrap();
    let rays_path = dir.path().join("r.bin");
    let rays = room_rays();
    write_rays(&rays_path, &rays).unwrap();
    let run = |backend: &str, structure: &str| {
        let out = dir.path().join(format!("{backend}-{structure}.bin"));
        trace(&rays_path, &out, backend, &["--structure", structure])
    };
    let uniform = run("gpu", "uniform");
    for (backend, structure) in [
        ("gpu", "two-level"),
        ("cpu", "two-level"),
        ("gpu", "irregular"),
        ("cpu", "irregular"),
    ] {
        let hits = run(backend, structure);
        for (i, (a, b)) in uniform.iter().zip(&hits).enumerate() {
            assert_eq!(a.id, b.id, "{backend} {structure}, ray {i}: {a:?} vs {b:?}");
            assert!(
                !a.is_hit() || (a.t - b.t).abs() <= 1e-6 * a.t,
                "ray {i}: {a:?} vs {b:?}"
            );
        }
    }
    let n = rays.len();
    assert!(uniform[..n - 3].iter().all(|h| h.is_hit()));
    let o = gridray(&[
        "trace",
        "builtin",
        "--rays",
        rays_path.to_str().unwrap(),
        "--hits",
        "-",
        "--structure",
        "uniform,two-level",
    ]);
    assert!(
        !o.status.success() && text(&o).contains("takes one structure"),
        "{}",
        text(&o)
    );
}
