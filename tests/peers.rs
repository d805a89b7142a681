//! The peers on the same rays as gridray: Embree (with the cargo feature `embree`) and the driver's
//! ray-tracing pipeline (where the device exposes it), each judged against the float64 reference on
//! primary, random and vertex-aimed rays, with the hard rays every backend must answer alike; and
//! both reported unavailable, with the reason, where they cannot run.

use gridray::backend::{self, Backend, BackendKind, BackendOptions, Gpu};
use gridray::grid::build_cpu;
use gridray::measure::{generate_rays, Reference};
use gridray::scene::{cameras, Scene};
use gridray::traverse::{trace_cpu_all, Hit, Intersector, Query, Ray};
use gridray::vk::ContextOptions;

mod common;
use common::{icosphere, output_text, run_gridray, soup};

fn scenes() -> Vec<Scene> {
    vec![
        gridray::scene::load(None).expect("built-in scene"),
        // Closed and far from the origin: rays aimed at its shared vertices and edges.
        icosphere([5000.0, -3000.0, 12000.0], 40.0, 3),
        soup(400, 10.0, 7),
    ]
}

/// Rays on which every backend must give the same answer as the reference: axis-parallel rays with
/// -0.0 and +0.0 components, rays that start behind their origin (negative tmin), and rays that
/// every backend must answer with a miss.
fn special_rays(scene: &Scene) -> Vec<Ray> {
    let (lo, hi) = scene.bounds();
    let c = ((lo + hi) * 0.5).to_array();
    let ext = (hi - lo).max_element();
    let mut rays = Vec::new();
    for axis in 0..3 {
        for sign in [1.0f32, -1.0] {
            let mut d = [-0.0f32, 0.0, -0.0];
            d[axis] = sign;
            let mut o = c;
            o[axis] -= sign * 2.0 * ext;
            rays.push(Ray {
                origin: o,
                tmin: 0.0,
                dir: d,
                tmax: f32::INFINITY,
            });
            // The same ray from the far side, counting hits from 4 extents behind its origin.
            let mut o2 = c;
            o2[axis] += sign * 2.0 * ext;
            rays.push(Ray {
                origin: o2,
                tmin: -4.0 * ext,
                dir: d,
                tmax: f32::INFINITY,
            });
        }
    }
    let bad = [
        Ray {
            origin: [f32::NAN, 0.0, 0.0],
            tmin: 0.0,
            dir: [1.0, 0.0, 0.0],
            tmax: f32::INFINITY,
        },
        Ray {
            origin: c,
            tmin: 0.0,
            dir: [0.0, 0.0, 0.0],
            tmax: f32::INFINITY,
        },
        Ray {
            origin: c,
            tmin: 0.0,
            dir: [f32::INFINITY, 1.0, 0.0],
            tmax: f32::INFINITY,
        },
        Ray {
            origin: c,
            tmin: 2.0,
            dir: [1.0, 0.0, 0.0],
            tmax: 1.0,
        },
        Ray {
            origin: c,
            tmin: f32::NAN,
            dir: [1.0, 0.0, 0.0],
            tmax: f32::INFINITY,
        },
    ];
    rays.extend(bad);
    rays
}

/// Checks one backend's closest hits on every scene; `trace` maps (scene index, rays) to hits.
/// `watertight`: the backend claims not to let rays through shared edges and vertices, so rays
/// aimed exactly at them must hit like every other ray.
fn check_backend(
    name: &str,
    watertight: bool,
    mut trace: impl FnMut(usize, &Scene, &[Ray], bool) -> Vec<Hit>,
) {
    for (si, scene) in scenes().iter().enumerate() {
        let cam = cameras::default_view(scene);
        let (rays, kinds) = generate_rays(scene, &cam, 48, 1500, 0);
        let hits = trace(si, scene, &rays, false);
        assert_eq!(hits.len(), rays.len());
        for (kind, range) in ["primary", "random", "aimed"].iter().zip(kinds) {
            let r = &rays[range.clone()];
            let h = &hits[range];
            let acc = Reference::new(scene, r, 400).evaluate(scene, r, h);
            println!("{name} on {} ({kind}): {acc:?}", scene.name);
            assert!(
                acc.rays > 300,
                "{name}: too few rays with a defined answer: {acc:?}"
            );
            let errors = acc.false_misses + acc.false_hits + acc.wrong_ids;
            // A test that is not watertight lets rays aimed exactly at shared vertices and edges
            // slip through a crack to a surface behind: that is the only error allowed, and only
            // to such a backend (a tenth of those rays at most; they are printed above).
            if watertight || *kind != "aimed" {
                assert_eq!(errors, 0, "{name} on {} ({kind}): {acc:?}", scene.name);
                // Random soup triangles meet rays at grazing angles, where t from a ratio of float32
                // determinants loses digits (1.6e-4 seen with Embree): a looser bound than a
                // well-conditioned hit needs, still far below any wrong-surface error.
                assert!(
                    acc.t_rel_err_max < 1e-3,
                    "{name} on {} ({kind}): {acc:?}",
                    scene.name
                );
            } else {
                assert_eq!(
                    acc.false_hits, 0,
                    "{name} on {} ({kind}): {acc:?}",
                    scene.name
                );
                assert!(
                    errors * 10 <= acc.rays,
                    "{name} on {} ({kind}): {acc:?}",
                    scene.name
                );
            }
        }

        // The hard rays: the same answer as gridray's CPU backend, hit or miss, and the same t.
        let special = special_rays(scene);
        let grid = build_cpu(scene, 5.0, gridray::grid::DEFAULT_MAX_CELLS);
        let want = trace_cpu_all(scene, &grid, &special, Query::default());
        let got = trace(si, scene, &special, false);
        for (i, (w, g)) in want.iter().zip(&got).enumerate() {
            assert_eq!(
                w.is_hit(),
                g.is_hit(),
                "{name} on {}: ray {i} {:?}: {g:?} vs {w:?}",
                scene.name,
                special[i]
            );
            if w.is_hit() {
                assert!(
                    (w.t - g.t).abs() <= 1e-4 * w.t.abs().max(1.0),
                    "{name}: ray {i}: t {} vs {}",
                    g.t,
                    w.t
                );
            }
        }
        let invalid = special.len() - 5..special.len();
        assert!(
            got[invalid].iter().all(|h| *h == Hit::NONE),
            "{name}: invalid rays must be misses"
        );

        // Occlusion: blocked exactly when the closest-hit query finds something, on segments
        // ending halfway to the closest hit and just past it.
        let closest = trace(si, scene, &rays, false);
        let segments: Vec<Ray> = rays
            .iter()
            .zip(&closest)
            .enumerate()
            .filter(|(_, (_, h))| h.is_hit())
            .map(|(i, (r, h))| Ray {
                tmax: if i % 2 == 0 { h.t * 0.5 } else { h.t * 1.01 },
                ..*r
            })
            .collect();
        let blocked = trace(si, scene, &segments, true);
        let want = trace_cpu_all(
            scene,
            &grid,
            &segments,
            Query {
                any_hit: true,
                ..Default::default()
            },
        );
        let differ = blocked
            .iter()
            .zip(&want)
            .filter(|(a, b)| a.is_hit() != b.is_hit())
            .count();
        // Segments ending within float precision of a surface may go either way.
        assert!(
            differ * 200 <= segments.len(),
            "{name}: {differ} of {} occlusion answers differ",
            segments.len()
        );
    }
}

/// Creates `kind` over every test scene through the one backend interface and checks it there.
/// `watertight`: see `check_backend`.
fn check_through_interface(
    kind: BackendKind,
    intersector: Intersector,
    gpu: Option<&Gpu>,
    watertight: bool,
) {
    let scenes = scenes();
    let opts = BackendOptions {
        intersector,
        ..Default::default()
    };
    let mut built: Vec<Box<dyn Backend + '_>> = scenes
        .iter()
        .map(|s| backend::create(kind, s, gpu, &opts).expect("backend build"))
        .collect();
    let name = built[0].label();
    for b in built.iter_mut() {
        assert!(b.build_report().ms > 0.0, "{name}: no build time");
        assert!(b.max_batch() >= 1);
        let again = b.rebuild().expect("rebuild");
        assert!(
            again.ms > 0.0 && again.clock == b.clock(),
            "{name}: {again:?}"
        );
        if let Some(m) = b.memory_bytes() {
            assert!(m > 0, "{name}: empty structure");
        }
        assert!(!b.device().is_empty());
    }
    check_backend(name, watertight, |si, _, rays, any| {
        built[si].trace_all(rays, any).expect("trace").hits
    });
    for b in &built {
        b.finish().expect("no validation messages");
    }
}

#[test]
fn cpu_mirror_matches_the_reference_through_the_interface() {
    check_through_interface(BackendKind::Cpu, Intersector::Watertight, None, true);
}

#[test]
fn gpu_grid_matches_the_reference_through_the_interface() {
    let gpu = gpu(false);
    check_through_interface(BackendKind::Gpu, Intersector::Watertight, Some(&gpu), true);
}

#[cfg(feature = "embree")]
#[test]
fn embree_matches_the_reference() {
    // Robust mode is watertight; Embree's default flags let aimed rays through cracks.
    check_through_interface(BackendKind::Embree, Intersector::Watertight, None, true);
    check_through_interface(BackendKind::Embree, Intersector::Mt, None, false);
}

#[cfg(not(feature = "embree"))]
#[test]
fn embree_is_reported_unavailable_without_the_feature() {
    use gridray::Error;
    let why = backend::unavailable(BackendKind::Embree, None).expect("no Embree in this build");
    assert!(
        matches!(
            why,
            Error::Unavailable {
                backend: "embree",
                ..
            }
        ),
        "{why:?}"
    );
    let why = why.to_string();
    assert!(
        why.contains("--features embree") && why.contains("libembree-dev"),
        "{why}"
    );
    let scene = common::single();
    let err = backend::create(
        BackendKind::Embree,
        &scene,
        None,
        &BackendOptions::default(),
    )
    .err()
    .expect("must fail");
    assert!(
        matches!(err.downcast_ref::<Error>(), Some(Error::Unavailable { .. })),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    let (rays, hits) = (dir.path().join("r.bin"), dir.path().join("h.bin"));
    gridray::traverse::io::write_rays(&rays, &special_rays(&common::single())).unwrap();
    let o = run_gridray(
        &[
            "trace",
            "builtin",
            "--rays",
            rays.to_str().unwrap(),
            "--hits",
            hits.to_str().unwrap(),
            "--backend",
            "embree",
        ],
        false,
    );
    assert_eq!(o.status.code(), Some(1), "{}", output_text(&o));
    assert!(
        output_text(&o).contains("libembree-dev"),
        "{}",
        output_text(&o)
    );
    assert!(
        !hits.exists(),
        "nothing may be written when the backend is unavailable"
    );
}

/// The device under validation (unless GRIDRAY_VALIDATE=0), with ray tracing where it has it.
fn gpu(ray_tracing: bool) -> Gpu {
    let mut opts = ContextOptions::from_env();
    opts.validate = std::env::var("GRIDRAY_VALIDATE")
        .map(|v| v != "0")
        .unwrap_or(true);
    opts.ray_tracing = ray_tracing;
    Gpu::open(&opts, 256).expect("no usable Vulkan device: run scripts/deps.sh first")
}

#[test]
fn khr_rt_matches_the_reference_where_the_device_has_it() {
    let gpu = gpu(true);
    if let Some(why) = backend::unavailable(BackendKind::KhrRt, Some(&gpu)) {
        let scene = common::single();
        let err = backend::create(
            BackendKind::KhrRt,
            &scene,
            Some(&gpu),
            &BackendOptions::default(),
        )
        .err()
        .expect("must fail")
        .to_string();
        assert!(
            err.contains("unavailable") && err.contains("VK_KHR_ray_tracing_pipeline"),
            "{err}"
        );
        println!("skipping the khr-rt comparison: {why}");
        return;
    }
    check_through_interface(
        BackendKind::KhrRt,
        Intersector::Watertight,
        Some(&gpu),
        false,
    );
}

#[test]
fn trace_cli_runs_each_peer_or_says_why_not() {
    let dir = tempfile::tempdir().unwrap();
    let rays_path = dir.path().join("rays.bin");
    let scene = gridray::scene::load(None).unwrap();
    let (rays, _) = generate_rays(&scene, &cameras::default_view(&scene), 16, 200, 0);
    gridray::traverse::io::write_rays(&rays_path, &rays).unwrap();
    let run = |backend: &str| {
        let hits = dir.path().join(format!("{backend}.bin"));
        let o = run_gridray(
            &[
                "trace",
                "builtin",
                "--rays",
                rays_path.to_str().unwrap(),
                "--hits",
                hits.to_str().unwrap(),
                "--backend",
                backend,
                "--json",
            ],
            backend == "khr-rt",
        );
        (o, hits)
    };
    let (o, cpu_hits) = run("cpu");
    assert!(o.status.success(), "{}", output_text(&o));
    let want = gridray::traverse::io::read_hits(&cpu_hits).unwrap();
    let has_rt = backend::unavailable(BackendKind::KhrRt, Some(&gpu(true))).is_none();
    for (backend, available) in [("embree", cfg!(feature = "embree")), ("khr-rt", has_rt)] {
        let (o, hits) = run(backend);
        if !available {
            assert_eq!(o.status.code(), Some(1), "{backend}: {}", output_text(&o));
            assert!(!hits.exists(), "{backend}: no output when unavailable");
            println!("{backend} unavailable here: {}", output_text(&o).trim());
            continue;
        }
        assert!(o.status.success(), "{backend}: {}", output_text(&o));
        let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(summary["result"]["backend"], backend);
        assert_eq!(summary["result"]["rays"], rays.len() as u64);
        let got = gridray::traverse::io::read_hits(&hits).unwrap();
        let differ = got
            .iter()
            .zip(&want)
            .filter(|(a, b)| a.is_hit() != b.is_hit())
            .count();
        assert!(
            differ * 100 <= rays.len(),
            "{backend}: {differ} hit/miss answers differ from the CPU backend"
        );
    }
}

#[test]
fn bench_peers_puts_every_backend_beside_gridray() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let o = run_gridray(
        &[
            "bench",
            "builtin",
            "--size",
            "24x24",
            "--runs",
            "1",
            "--peers",
            "--reference-rays",
            "120",
            "--json",
            json.to_str().unwrap(),
        ],
        true,
    );
    assert!(o.status.success(), "{}", output_text(&o));
    assert!(
        output_text(&o).contains("Peers on the same rays"),
        "{}",
        output_text(&o)
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let rows = v["result"][0]["peers"].as_array().expect("peer rows");
    let names: Vec<&str> = rows
        .iter()
        .map(|r| r["backend"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "gridray-two-level",
            "gridray-cpu-two-level",
            "embree",
            "embree-robust",
            "khr-rt"
        ]
    );
    let has_rt = backend::unavailable(BackendKind::KhrRt, Some(&gpu(true))).is_none();
    for (r, available) in rows.iter().zip([
        true,
        true,
        cfg!(feature = "embree"),
        cfg!(feature = "embree"),
        has_rt,
    ]) {
        assert_eq!(r["unavailable"].is_null(), available, "{r}");
        if !available {
            continue;
        }
        assert!(r["build"]["median_ms"].as_f64().unwrap() > 0.0, "{r}");
        let sets = r["sets"].as_array().unwrap();
        assert_eq!(sets.len(), 3);
        for s in sets {
            assert!(s["mrays_per_s"].as_f64().unwrap() > 0.0, "{s}");
            let a = &s["accuracy"];
            assert!(a["rays"].as_u64().unwrap() > 60, "{s}");
            let errors = ["false_misses", "false_hits", "wrong_ids"]
                .iter()
                .map(|k| a[k].as_u64().unwrap())
                .sum::<u64>();
            assert_eq!(errors, 0, "{}: {s}", r["backend"]);
        }
    }
}

/// Rays beyond the range Embree accepts (components past 1.8e18, a very negative tmin, a huge
/// direction) are answered as gridray's CPU backend answers them, never by aborting.
#[cfg(feature = "embree")]
#[test]
fn embree_answers_rays_beyond_its_range() {
    let scene = gridray::scene::load(None).unwrap();
    let mut rays = Vec::new();
    for k in 0..8 {
        let x = -0.8 + 0.2 * k as f32;
        rays.push(Ray {
            origin: [x, 1.0, 1e20],
            tmin: 0.0,
            dir: [0.0, 0.0, -1.0],
            tmax: f32::INFINITY,
        });
        rays.push(Ray {
            origin: [x, 1.0, 0.5],
            tmin: -1e25,
            dir: [0.0, 0.0, -1.0],
            tmax: f32::INFINITY,
        });
        rays.push(Ray {
            origin: [x, 1.5, 3.0],
            tmin: 0.0,
            dir: [0.0, -0.1 * 3e38, -3e38],
            tmax: f32::INFINITY,
        });
        rays.push(Ray {
            origin: [x * 1e19, 1.0, 0.0],
            tmin: 0.0,
            dir: [-x * 1e19, 0.01, 0.0],
            tmax: f32::INFINITY,
        });
    }
    let grid = build_cpu(&scene, 5.0, gridray::grid::DEFAULT_MAX_CELLS);
    let want = trace_cpu_all(&scene, &grid, &rays, Query::default());
    for intersector in [Intersector::Watertight, Intersector::Mt] {
        let opts = BackendOptions {
            intersector,
            ..Default::default()
        };
        let mut b = backend::create(BackendKind::Embree, &scene, None, &opts).unwrap();
        let got = b.trace_all(&rays, false).unwrap().hits;
        for (i, (w, g)) in want.iter().zip(&got).enumerate() {
            assert_eq!(
                w.is_hit(),
                g.is_hit(),
                "ray {i} {:?}: {g:?} vs {w:?}",
                rays[i]
            );
            if w.is_hit() {
                assert_eq!(w.id, g.id, "ray {i}");
                assert!(
                    (w.t - g.t).abs() <= 1e-5 * w.t.abs().max(1.0),
                    "ray {i}: {g:?} vs {w:?}"
                );
            }
        }
        assert!(want.iter().filter(|h| h.is_hit()).count() >= 24, "{want:?}");
    }
}
