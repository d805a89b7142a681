//! GPU traversal hits equal CPU traversal hits (triangle id, t within a tolerance), over cameras
//! outside and inside the grid and over ray buffers, for both traversal variants; and both agree
//! with a float64 brute-force reference.

mod common;
use common::*;
use glam::Vec3;
use gridray::grid::{GpuGrid, GpuScene, TriLayout};
use gridray::scene::Camera;
use gridray::scene::{cornell_room, Scene};
use gridray::traverse::{brute_force_f64, trace_cpu, Hit, Query, Ray, TraceMode, TraceOptions};
use rand::seq::SliceRandom;
use rand::Rng;

const T_REL: f32 = 1e-5;

/// Both miss, or both hit at the same t; the triangle may differ only in a tie at that t (a ray
/// through a shared edge or vertex), which t agreeing already covers. Distances are compared with
/// a relative tolerance plus an absolute one of 1e-6 scene units along the ray, and a hit within that
/// distance of the origin (a camera lying in a surface) may be found by one side only: where the origin
/// is exactly on a triangle, whether t = 0 counts is decided by rounding.
fn same(a: &Hit, b: &Hit, dir_len: f32) -> bool {
    let near = 1e-6 / dir_len.max(1e-30);
    if !a.is_hit() || !b.is_hit() {
        let hit = if a.is_hit() { a } else { b };
        return a.is_hit() == b.is_hit() || hit.t <= near;
    }
    (a.t - b.t).abs() <= T_REL * a.t.abs().max(b.t.abs()) + near
}

/// Compares GPU hits to the CPU mirror; returns the number of rays that hit.
fn compare(
    scene: &Scene,
    gpu_hits: &[Hit],
    rays: &[Ray],
    grid_cpu: &gridray::grid::Grid,
    what: &str,
) -> usize {
    let mut bad = Vec::new();
    for (i, r) in rays.iter().enumerate() {
        let c = trace_cpu(scene, grid_cpu, r, Query::default());
        if !same(&gpu_hits[i], &c, glam::Vec3::from(r.dir).length()) {
            bad.push((i, gpu_hits[i], c));
        }
    }
    // Identical f32 operations on both sides; allow one disagreement in 10^4 for devices whose
    // division is not correctly rounded (lavapipe shows none).
    assert!(
        bad.len() <= rays.len() / 10_000,
        "{what}: {} of {} rays differ, first {:?}",
        bad.len(),
        rays.len(),
        &bad[..bad.len().min(5)]
    );
    gpu_hits.iter().filter(|h| h.is_hit()).count()
}

fn camera_rays(cam: &Camera, w: u32, h: u32) -> Vec<Ray> {
    let b = cam.basis(w, h);
    (0..h)
        .flat_map(|y| (0..w).map(move |x| b.ray(x, y)))
        .collect()
}

fn run_cameras(scene: &Scene, seed: u64) {
    let mut g = gpu();
    let (gs, grid): (GpuScene, GpuGrid) = g.build(scene);
    let cpu_grid = grid.download(&g.ctx).unwrap();
    let (w, h) = (96, 64);
    let mut total_hits = 0;
    for (i, cam) in random_cameras(scene, 6, seed).iter().enumerate() {
        let rays = camera_rays(cam, w, h);
        for (mode, wg) in [
            (TraceMode::Plain, [8, 8]),
            (TraceMode::Subgroup, [8, 8]),
            (TraceMode::Plain, [16, 4]),
            (TraceMode::Subgroup, [32, 1]),
        ] {
            let opts = TraceOptions {
                workgroup: wg,
                mode,
                persistent_groups: 16,
                ..Default::default()
            };
            let Gpu { ctx, tracer, .. } = &mut *g;
            let r = tracer
                .trace_camera(ctx, &gs, &grid, cam, w, h, &opts)
                .unwrap();
            assert_eq!(r.hits.len(), rays.len());
            total_hits += compare(
                scene,
                &r.hits,
                &rays,
                &cpu_grid,
                &format!("{} camera {i} {mode:?} {wg:?}", scene.name),
            );
        }
    }
    assert!(total_hits > 0, "{}: no ray hit anything", scene.name);
    g.assert_clean();
}

#[test]
fn cameras_default_scene() {
    run_cameras(&cornell_room(), 20);
}

#[test]
fn cameras_soup() {
    run_cameras(&soup(2000, 0.1, 21), 22);
}

#[test]
fn cameras_flat_scene() {
    run_cameras(&flat(300, 23), 24);
}

/// Random rays from a buffer, with tmin/tmax windows, against the CPU mirror and the float64
/// reference: no false hits, no wrong triangle, t close, and false misses only at edges.
#[test]
fn ray_buffer_against_reference() {
    let scene = soup(400, 0.15, 30);
    let mut g = gpu();
    let (gs, grid) = g.build(&scene);
    let cpu_grid = grid.download(&g.ctx).unwrap();
    let mut r = rng(31);
    let mut rays = Vec::new();
    for i in 0..6000 {
        // Aim at a random point of a random triangle so that most rays must hit.
        let t = r.gen_range(0..scene.triangle_count());
        let [a, b, c] = scene.triangle(t);
        let (mut u, mut v) = (r.gen::<f32>(), r.gen::<f32>());
        if u + v > 1.0 {
            (u, v) = (1.0 - u, 1.0 - v);
        }
        let p = a + (b - a) * u + (c - a) * v;
        let o = Vec3::new(
            r.gen_range(-0.5..1.5),
            r.gen_range(-0.5..1.5),
            r.gen_range(-0.5..1.5),
        );
        let (tmin, tmax) = match i % 3 {
            0 => (0.0, f32::INFINITY),
            1 => (r.gen_range(0.0..0.5), r.gen_range(0.5..2.0)),
            _ => (0.0, 1.0 + 1e-4), // ends just past the aimed point
        };
        rays.push(Ray {
            origin: o.to_array(),
            tmin,
            dir: (p - o).to_array(),
            tmax,
        });
    }
    for mode in [TraceMode::Plain, TraceMode::Subgroup] {
        let opts = TraceOptions {
            mode,
            persistent_groups: 8,
            ..Default::default()
        };
        let Gpu { ctx, tracer, .. } = &mut *g;
        let res = tracer.trace_rays(ctx, &gs, &grid, &rays, &opts).unwrap();
        compare(
            &scene,
            &res.hits,
            &rays,
            &cpu_grid,
            &format!("ray buffer {mode:?}"),
        );
        let (mut false_miss, mut must_hit) = (0, 0);
        for (ray, h) in rays.iter().zip(&res.hits) {
            match brute_force_f64(&scene, ray) {
                None => assert!(!h.is_hit(), "false hit {h:?} for {ray:?}"),
                Some(rf) => {
                    must_hit += 1;
                    if !h.is_hit() {
                        false_miss += 1;
                        continue;
                    }
                    let rel = ((h.t as f64 - rf.t) / rf.t).abs();
                    // f32 error in t grows as the ray grazes the triangle: scale by 1/cos.
                    let [a, b, c] = scene.triangle(rf.id as usize);
                    let n = (b - a).cross(c - a).normalize();
                    let cos = n.dot(Vec3::from(ray.dir).normalize()).abs().max(1e-6) as f64;
                    assert!(
                        rel < 1e-5 / cos,
                        "t {} (triangle {}) vs reference {} (triangle {}) for {ray:?}",
                        h.t,
                        h.id,
                        rf.t,
                        rf.id
                    );
                    if h.id != rf.id {
                        // Only a tie at the same distance may pick another triangle.
                        assert!(
                            rel < 1e-5,
                            "triangle {} instead of {} for {ray:?}",
                            h.id,
                            rf.id
                        );
                    }
                }
            }
        }
        assert!(must_hit > 4000, "only {must_hit} rays must hit");
        assert!(
            false_miss * 1000 <= must_hit,
            "{false_miss} false misses of {must_hit}"
        );
    }
    g.assert_clean();
}

/// Rays that must be misses and must not hang: NaN, inf, zero direction, empty interval.
#[test]
fn invalid_rays_miss() {
    let scene = cornell_room();
    let mut g = gpu();
    let (gs, grid) = g.build(&scene);
    let o = [0.0, 1.0, 3.0];
    let d = [0.0, 0.0, -1.0];
    let nan = f32::NAN;
    let inf = f32::INFINITY;
    let rays = vec![
        Ray {
            origin: [nan, 1.0, 3.0],
            tmin: 0.0,
            dir: d,
            tmax: inf,
        },
        Ray {
            origin: o,
            tmin: 0.0,
            dir: [nan, 0.0, -1.0],
            tmax: inf,
        },
        Ray {
            origin: [inf, 1.0, 3.0],
            tmin: 0.0,
            dir: d,
            tmax: inf,
        },
        Ray {
            origin: o,
            tmin: 0.0,
            dir: [0.0, -inf, 0.0],
            tmax: inf,
        },
        Ray {
            origin: o,
            tmin: 0.0,
            dir: [0.0, 0.0, 0.0],
            tmax: inf,
        },
        Ray {
            origin: o,
            tmin: 0.0,
            dir: [-0.0, -0.0, -0.0],
            tmax: inf,
        },
        Ray {
            origin: o,
            tmin: 5.0,
            dir: d,
            tmax: 1.0,
        },
        Ray {
            origin: o,
            tmin: nan,
            dir: d,
            tmax: inf,
        },
        Ray {
            origin: o,
            tmin: 0.0,
            dir: d,
            tmax: 1.0,
        }, // stops before the room
        Ray {
            origin: [0.0, 1.5, 3.0],
            tmin: 0.0,
            dir: d,
            tmax: inf,
        }, // the one valid ray: the back wall
    ];
    let Gpu { ctx, tracer, .. } = &mut *g;
    let res = tracer
        .trace_rays(ctx, &gs, &grid, &rays, &TraceOptions::default())
        .unwrap();
    for (i, h) in res.hits[..9].iter().enumerate() {
        assert_eq!(*h, Hit::NONE, "ray {i} must miss");
    }
    let last = res.hits[9];
    assert!(last.is_hit());
    assert!(
        (last.t - 4.0).abs() < 1e-5,
        "back wall at distance 4, got {}",
        last.t
    );
    g.assert_clean();
}

/// Axis-parallel rays with +0.0 and -0.0 components, starting inside the grid and on its faces.
#[test]
fn axis_parallel_and_signed_zero() {
    let scene = cornell_room();
    let mut g = gpu();
    let (gs, grid) = g.build(&scene);
    let cpu_grid = grid.download(&g.ctx).unwrap();
    let mut rays = Vec::new();
    for &z in &[0.0f32, -0.0] {
        for &dir in &[
            [1.0, z, z],
            [-1.0, z, z],
            [z, 1.0, z],
            [z, -1.0, z],
            [z, z, -1.0],
            [z, z, 1.0],
        ] {
            for &o in &[
                [0.0, 1.0, 0.0],
                [-0.9, 0.1, 0.9],
                [0.5, 1.5, -0.5],
                [0.0, 0.0, 0.0],
                [-1.0, 1.0, 0.0],
                [0.0, 2.0, 0.0],
            ] {
                rays.push(Ray {
                    origin: o,
                    tmin: 0.0,
                    dir,
                    tmax: f32::INFINITY,
                });
            }
        }
    }
    let Gpu { ctx, tracer, .. } = &mut *g;
    let res = tracer
        .trace_rays(ctx, &gs, &grid, &rays, &TraceOptions::default())
        .unwrap();
    compare(&scene, &res.hits, &rays, &cpu_grid, "axis-parallel");
    // Every ray starting strictly inside the closed part of the room hits a wall, the floor,
    // the ceiling or an object, except those leaving through the open front (+z).
    for (r, h) in rays.iter().zip(&res.hits) {
        if r.dir[2] <= 0.0 && r.origin == [0.0, 1.0, 0.0] {
            assert!(h.is_hit(), "{r:?} must hit");
        }
        if let Some(rf) = brute_force_f64(&scene, r) {
            if h.is_hit() {
                assert!(
                    ((h.t as f64) - rf.t).abs() <= 1e-5 * rf.t.max(1.0),
                    "{r:?}: t {} vs {}",
                    h.t,
                    rf.t
                );
            }
        } else {
            assert!(!h.is_hit(), "{r:?}: false hit {h:?}");
        }
    }
    g.assert_clean();
}

/// `got` equals `want` bit for bit, ray for ray (the same length too); the message names the first
/// rays that differ.
fn assert_same_hits(got: &[Hit], want: &[Hit], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: hit count");
    let bad: Vec<usize> = (0..want.len()).filter(|&k| got[k] != want[k]).collect();
    assert!(
        bad.is_empty(),
        "{what}: {} rays differ, first {:?}",
        bad.len(),
        bad.iter()
            .take(3)
            .map(|&k| (k, got[k], want[k]))
            .collect::<Vec<_>>()
    );
}

/// Both variants give identical hits on a full-size image, including the persistent launch with
/// a single workgroup (every ray taken through the subgroup work counter) and with the default
/// count (0: sized in subgroups) at three workgroup shapes.
#[test]
fn variants_agree_on_a_full_image() {
    let scene = cornell_room();
    let mut g = gpu();
    let (gs, grid) = g.build(&scene);
    let cam = scene.camera.unwrap();
    let Gpu { ctx, tracer, .. } = &mut *g;
    let plain = TraceOptions {
        mode: TraceMode::Plain,
        ..Default::default()
    };
    let reference = tracer
        .trace_camera(ctx, &gs, &grid, &cam, 512, 512, &plain)
        .unwrap()
        .hits;
    for (groups, workgroup) in [
        (1, [8, 8]),
        (7, [8, 8]),
        (1024, [8, 8]),
        (0, [8, 8]),
        (0, [8, 4]),
        (0, [16, 16]),
    ] {
        let opts = TraceOptions {
            mode: TraceMode::Subgroup,
            persistent_groups: groups,
            workgroup,
            ..Default::default()
        };
        let hits = tracer
            .trace_camera(ctx, &gs, &grid, &cam, 512, 512, &opts)
            .unwrap()
            .hits;
        assert_same_hits(
            &hits,
            &reference,
            &format!("subgroup variant with {groups} groups of {workgroup:?}"),
        );
    }
    assert!(reference.iter().filter(|h| h.is_hit()).count() > 200_000);
    g.assert_clean();
}

/// The persistent launch hands out camera rays in whole 8x8 tiles and a list's rays in batches of
/// a subgroup: at image sizes that are not whole tiles, and ray counts that fill neither a batch
/// nor the plain launch's near-square image, every ray is traced once and lands in its own slot,
/// as the plain launch and the CPU mirror answer it.
#[test]
fn persistent_launch_takes_every_ray_of_odd_sizes() {
    let scene = cornell_room();
    let mut g = gpu();
    let (gs, grid) = g.build(&scene);
    let cpu_grid = grid.download(&g.ctx).unwrap();
    let cam = scene.camera.unwrap();
    let Gpu { ctx, tracer, .. } = &mut *g;
    let persistent = |workgroup, groups| TraceOptions {
        mode: TraceMode::Subgroup,
        persistent_groups: groups,
        workgroup,
        ..Default::default()
    };
    let plain = TraceOptions {
        mode: TraceMode::Plain,
        ..Default::default()
    };
    let launches = [([8, 8], 0), ([32, 1], 3), ([16, 16], 1)];
    for (w, h) in [(1, 1), (7, 3), (13, 9), (33, 5), (9, 37)] {
        let rays = camera_rays(&cam, w, h);
        for (wg, groups) in launches {
            let r = tracer
                .trace_camera(ctx, &gs, &grid, &cam, w, h, &persistent(wg, groups))
                .unwrap();
            assert_eq!(r.hits.len(), rays.len());
            compare(
                &scene,
                &r.hits,
                &rays,
                &cpu_grid,
                &format!("camera {w}x{h} {wg:?}"),
            );
        }
    }
    // Distinct rays (a 61 x 67 camera's, in a shuffled order) so a ray answered in another's slot
    // shows.
    let mut all = camera_rays(&cam, 61, 67);
    all.shuffle(&mut rng(77));
    for n in [1, 2, 31, 33, 97, 1000, 1025, 4087] {
        let rays = &all[..n];
        let reference = tracer
            .trace_rays(ctx, &gs, &grid, rays, &plain)
            .unwrap()
            .hits;
        compare(
            &scene,
            &reference,
            rays,
            &cpu_grid,
            &format!("{n} rays plain"),
        );
        for (wg, groups) in launches {
            let hits = tracer
                .trace_rays(ctx, &gs, &grid, rays, &persistent(wg, groups))
                .unwrap()
                .hits;
            assert_same_hits(&hits, &reference, &format!("{n} rays, {wg:?} x {groups}"));
        }
    }
    g.assert_clean();
}

/// A ray that must test more than 65,535 triangles in one walk (llvmpipe ends any shader loop
/// there, silently): all of them in one cell, or 80,000 over two cells. The answers equal the CPU
/// mirror on every launch; on a device with a loop budget, the cut rays are counted and finished
/// by the CPU mirror, so no answer is cut short.
#[test]
fn walks_longer_than_the_loop_cap() {
    let tiny = |s: &mut Scene, x: f32, y: f32, z: f32, size: f32| {
        let b = s.positions.len() as u32;
        s.positions
            .extend([[x, y, z], [x + size, y, z], [x, y + size, z]]);
        s.indices.push([b, b + 1, b + 2]);
    };
    let mut one = Scene {
        name: "one cell".into(),
        ..Default::default()
    };
    for i in 0..69_999 {
        tiny(
            &mut one,
            2.0 + (i % 300) as f32 * 0.01,
            (i / 300) as f32 * 0.01,
            0.0,
            0.005,
        );
    }
    tiny(&mut one, 0.0, 0.0, 0.5, 1.0);
    let mut two = Scene {
        name: "two cells".into(),
        ..Default::default()
    };
    for z in [7.5, 2.5] {
        for i in 0..40_000 {
            tiny(
                &mut two,
                2.0 + (i % 300) as f32 * 0.01,
                (i / 300) as f32 * 0.01,
                z,
                0.005,
            );
        }
    }
    tiny(&mut two, 0.0, 0.0, 1.0, 1.0);
    tiny(&mut two, 0.0, 0.0, 10.0, 0.001);
    let mut g = gpu();
    for (scene, cells, origin_z) in [(&one, 1, 2.0f32), (&two, 2, 9.9)] {
        let gs = GpuScene::upload(&g.ctx, scene).unwrap();
        let opts = gridray::grid::BuildOptions {
            max_cells: cells,
            ..Default::default()
        };
        let (grid, _) = g.kernels.build(&g.ctx, &gs, &opts).unwrap();
        assert_eq!(grid.params.cells(), cells as u64);
        let rays: Vec<Ray> = (0..16)
            .map(|k| Ray {
                origin: [
                    0.05 + 0.05 * (k % 4) as f32,
                    0.05 + 0.05 * (k / 4) as f32,
                    origin_z,
                ],
                tmin: 0.0,
                dir: [0.0, 0.0, -1.0],
                tmax: f32::INFINITY,
            })
            .collect();
        let want = gridray::traverse::trace_cpu_all(
            scene,
            &grid.download(&g.ctx).unwrap(),
            &rays,
            Query::default(),
        );
        assert!(want.iter().all(|h| h.is_hit()), "{want:?}");
        for mode in [TraceMode::Plain, TraceMode::Subgroup] {
            let opts = TraceOptions {
                mode,
                ..Default::default()
            };
            let Gpu { ctx, tracer, .. } = &mut *g;
            let r = tracer.trace_rays(ctx, &gs, &grid, &rays, &opts).unwrap();
            assert_eq!(r.hits, want, "{} {mode:?}", scene.name);
            if ctx.info.kind == gridray::vk::DeviceKind::Cpu {
                assert!(
                    r.cut_rays > 0,
                    "{} {mode:?}: the budget should have cut these walks",
                    scene.name
                );
            }
            println!(
                "{} {mode:?}: {} rays finished on the CPU mirror",
                scene.name, r.cut_rays
            );
        }
    }
    g.assert_clean();
}

/// Traversal over the triangles copied per reference and per triangle (`BuildOptions::triangles`)
/// answers exactly as over the indices, bit for bit, for all three structures, closest and any
/// hit, on random rays through the room and a random soup.
#[test]
fn gathered_triangles_give_the_same_hits() {
    use gridray::grid::irregular::IrregularOptions;
    use gridray::grid::two_level::TwoLevelOptions;
    use gridray::grid::BuildOptions;
    let mut g = gpu();
    let mut r = rng(31);
    for scene in [cornell_room(), soup(1500, 0.08, 3)] {
        let (lo, hi) = scene.bounds();
        let rays: Vec<Ray> = (0..4000)
            .map(|_| {
                let o = lo + (hi - lo) * Vec3::new(r.gen(), r.gen(), r.gen());
                let d = Vec3::new(
                    r.gen::<f32>() - 0.5,
                    r.gen::<f32>() - 0.5,
                    r.gen::<f32>() - 0.5,
                );
                Ray {
                    origin: o.to_array(),
                    tmin: 0.0,
                    dir: d.to_array(),
                    tmax: f32::INFINITY,
                }
            })
            .collect();
        let gs = GpuScene::upload(&g.ctx, &scene).unwrap();
        let opts = |triangles| TwoLevelOptions {
            top: BuildOptions {
                density: 0.12,
                triangles,
                ..Default::default()
            },
            leaf_density: 2.4,
            spanning: gridray::grid::two_level::DEFAULT_SPANNING,
        };
        let Gpu {
            ctx,
            tracer,
            kernels,
            ..
        } = &mut *g;
        for any_hit in [false, true] {
            let t = TraceOptions {
                any_hit,
                ..Default::default()
            };
            let mut answers = Vec::new();
            for triangles in [
                TriLayout::Indexed,
                TriLayout::ByReference,
                TriLayout::ByTriangle,
            ] {
                let uniform = BuildOptions {
                    triangles,
                    ..Default::default()
                };
                let (u, _) = kernels.build(ctx, &gs, &uniform).unwrap();
                let (two, _) = kernels.build_two_level(ctx, &gs, &opts(triangles)).unwrap();
                let (irr, _) = kernels
                    .build_irregular(ctx, &gs, &opts(triangles), &IrregularOptions::default())
                    .unwrap();
                let layout = |t: &Option<gridray::grid::GatheredTris>| {
                    t.as_ref().map_or(TriLayout::Indexed, |t| t.layout)
                };
                assert_eq!(layout(&u.tris), triangles);
                assert_eq!(layout(&two.tris), triangles);
                assert_eq!(layout(&irr.tris), triangles);
                answers.push([
                    tracer.trace_rays(ctx, &gs, &u, &rays, &t).unwrap().hits,
                    tracer.trace_rays(ctx, &gs, &two, &rays, &t).unwrap().hits,
                    tracer.trace_rays(ctx, &gs, &irr, &rays, &t).unwrap().hits,
                ]);
            }
            for copied in &answers[1..] {
                for (k, (plain, gathered)) in answers[0].iter().zip(copied).enumerate() {
                    assert_eq!(
                        plain, gathered,
                        "{}: structure {k}, any hit {any_hit}",
                        scene.name
                    );
                    assert!(plain.iter().filter(|h| h.is_hit()).count() > 200);
                }
            }
        }
    }
    g.assert_clean();
}
