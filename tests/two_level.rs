//! The two-level grid: its GPU build equals the CPU build (top parameters, per top cell the leaf
//! resolution and first leaf cell, per leaf cell the same triangles in the same order) on the
//! built-in room, a random soup, a flat scene, a single triangle, a small teapot in a stadium and
//! the boundary sizes (everything in one top cell, empty top cells, one triangle); the leaf
//! resolution rule against its definition; and closest and any hits over random cameras inside
//! and outside equal the float64 brute force, on the GPU (both launches) and the CPU mirror.

mod common;
use common::*;
use glam::{UVec3, Vec3};
use gridray::grid::two_level::leaf::{
    axis_resolution, block_of, leaf_block, LeafBlock, MAX_LEAF_RES,
};
use gridray::grid::two_level::{build_two_level_cpu, TwoLevelGrid, STAGE_NAMES};
use gridray::grid::{build_cpu_with, GridParams};
use gridray::scene::procedural::{generate, Family};
use gridray::scene::{cornell_room, Scene};
use gridray::traverse::{trace_cpu_two_level, Accel, Hit, Query, Ray, TraceMode, TraceOptions};
use rand::Rng;

/// GPU build against the CPU build over the GPU's own top-level parameters.
fn check_build(scene: &Scene, top_density: f32, leaf_density: f32) -> TwoLevelGrid {
    let g = gpu();
    let (_, two) = g.build_two_level_with(scene, top_density, leaf_density);
    let got = two.download(&g.ctx).unwrap();
    g.assert_clean();
    drop(g);
    let top = build_cpu_with(scene, top_params(&got.params));
    let want = build_two_level_cpu(scene, &top, leaf_density);
    assert_eq!(
        got.params.res, want.params.res,
        "{}: top resolution",
        scene.name
    );
    assert_eq!(
        got.top_refs, want.top_refs,
        "{}: top references",
        scene.name
    );
    assert_eq!(
        (got.params.span, &got.spanning),
        (want.params.span, &want.spanning),
        "{}: spanning triangles",
        scene.name
    );
    assert_eq!(got.blocks, want.blocks, "{}: leaf blocks", scene.name);
    assert_eq!(
        got.cell_frames, want.cell_frames,
        "{}: cell frames",
        scene.name
    );
    assert_eq!(
        got.leaf_begin, want.leaf_begin,
        "{}: first leaf cells",
        scene.name
    );
    assert_eq!(
        got.leaves.len(),
        want.leaves.len(),
        "{}: leaf cells",
        scene.name
    );
    assert_eq!(
        got.refs.len(),
        want.refs.len(),
        "{}: leaf references",
        scene.name
    );
    let differ: Vec<usize> = (0..got.leaves.len())
        .filter(|&i| {
            let (a, b) = (got.leaves[i], want.leaves[i]);
            got.refs[a[0] as usize..a[1] as usize] != want.refs[b[0] as usize..b[1] as usize]
        })
        .collect();
    if let Some(&i) = differ.first() {
        panic!(
            "{}: {} of {} leaf cells differ; first {i}: GPU range {:?}, CPU range {:?}",
            scene.name,
            differ.len(),
            got.leaves.len(),
            got.leaves[i],
            want.leaves[i]
        );
    }
    assert_eq!(got.memory_bytes(), want.memory_bytes());
    got
}

/// The top level's parameters as the CPU build takes them (the counters zeroed; it fills them).
fn top_params(p: &GridParams) -> GridParams {
    GridParams { refs: [0; 4], ..*p }
}

/// A small teapot in a stadium: a dense sphere in a large box of a few huge triangles.
fn stadium() -> Scene {
    generate(Family::Stadium, 3000)
}

#[test]
fn gpu_build_equals_cpu_build() {
    let room = check_build(&cornell_room(), 0.12, 2.4);
    assert!(
        room.leaves.len() > room.blocks.len(),
        "leaves subdivide the room's top cells"
    );
    check_build(&soup(3000, 0.05, 7), 0.12, 2.4);
    check_build(&flat(800, 3), 0.12, 2.4);
    check_build(&single(), 0.12, 2.4);
    assert!(
        !room.cell_frames,
        "the room's leaves are large against its coordinates"
    );
    // The room's walls, floor and ceiling span more triangles than the list holds: none is kept.
    let cap = gridray::grid::two_level::DEFAULT_SPANNING;
    assert!(
        room.params.span[1] > cap && room.spanning.is_empty(),
        "{:?}",
        room.params.span
    );
    let s = check_build(&stadium(), 0.12, 2.4);
    // The stadium's 12 wall triangles are kept, in index order, and listed in no leaf cell.
    assert_eq!(s.params.span, [cap, 12, 12, 0]);
    assert!(s.spanning.windows(2).all(|w| w[0] < w[1]));
    assert!(s.refs.iter().all(|t| !s.spanning.contains(t)));
    assert!(
        s.cell_frames,
        "the stadium's sphere walks in its cells' frames"
    );
    // The dense sphere (radius 0.01 in a box 200 wide) sits in one top cell, whose leaf block
    // covers the sphere only, at a resolution that gives its ~3000 triangles ~2.4 leaves each:
    // far finer than the cell's own triangle count alone would give; empty space gets none.
    let sphere = s.blocks.iter().max_by_key(|k| k.cells()).copied().unwrap();
    assert!(sphere.res.x >= 10_000, "{sphere:?}");
    assert!(
        sphere.cells() <= (2.4 * 3000.0) as u64 && sphere.cells() > 1000,
        "{sphere:?}"
    );
    let empty = s.blocks.iter().filter(|k| k.is_empty()).count();
    assert!(empty > 0, "empty {empty} of {}", s.blocks.len());
    // The blocks compared above include the empty cells' boxes (stage "top skip"): in the
    // stadium's hollow some span two cells or more on every axis and three or more on one.
    let width = |k: &gridray::grid::two_level::leaf::LeafBlock| {
        k.reach.map(|w| (w & 0xffff) + (w >> 16) + 1)
    };
    let wide = s
        .blocks
        .iter()
        .filter(|k| k.is_empty())
        .map(width)
        .filter(|w| w.iter().all(|&x| x >= 2) && w.iter().any(|&x| x >= 3))
        .count();
    assert!(wide > 0, "no empty box wider than a cell on every axis");
    // Other densities, coarse and fine.
    check_build(&soup(2000, 0.1, 9), 0.5, 1.0);
    check_build(&soup(2000, 0.1, 9), 0.05, 8.0);
}

/// A denser teapot in a stadium (40,000 sphere triangles). While the insertion pad was set by the
/// box's coordinates it spanned most of a fine leaf on the sphere, the fine block failed the
/// candidate limit, and the cube rule's coarse block over the whole top cell put 5,763 triangles
/// into one leaf; the ladder's coarser step over the sphere (equal on the GPU and the CPU) kept the
/// densest leaf under 1,000. With the pad from the top cell's size the fine block is kept: the
/// bounds hold either way, and the coarse block stays where a cell's content fills it.
#[test]
fn ladder_keeps_small_object_leaves() {
    let scene = generate(Family::Stadium, 40_000);
    let s = check_build(&scene, 0.12, 2.4);
    let stats = s.stats(scene.triangle_count());
    assert!(stats.max_per_cell < 1000, "{stats:?}");
    assert!(
        s.cell_frames,
        "the sphere's fine leaves are small against the box's coordinates"
    );
    // The sphere straddles top cells; their fine steps give it thousands of leaves.
    assert!(s.leaves.len() > 10_000, "{} leaf cells", s.leaves.len());
    // A soup of 20,000 triangles 0.15 wide in the unit box, in the stadium: at the fine leaves
    // (about 36 along the soup's side) each triangle spans several leaves and the candidate pairs
    // pass the limit; the ladder's second step (a quarter of the resolution) is kept, where the
    // coarse block over the whole top cell would give the soup one or two leaves a side.
    let mut scene = soup(20_000, 0.15, 3);
    merge(&mut scene, &generate(Family::Stadium, 14));
    let s = check_build(&scene, 0.12, 2.4);
    let k = s.blocks.iter().max_by_key(|k| k.cells()).copied().unwrap();
    println!("soup block {k:?}");
    let side = k.dims.max_element();
    assert!((5..=20).contains(&side), "{k:?}");
}

#[test]
fn boundary_sizes() {
    // Everything in one top cell: few triangles and a low top density give a 1x1x1 top level.
    let tiny = soup(8, 0.01, 5);
    let g = check_build(&tiny, 0.12, 2.4);
    assert_eq!(g.params.res[..3], [1, 1, 1]);
    assert_eq!(g.blocks.len(), 1);
    // One triangle: one top cell, a leaf level of its own.
    let one = check_build(&single(), 0.12, 2.4);
    assert_eq!(one.blocks.len(), 1);
    assert!(!one.blocks[0].is_empty());
    // Empty top cells: a soup in two far corners leaves the middle empty.
    let mut corners = soup(200, 0.02, 11);
    for p in corners.positions.iter_mut().skip(300) {
        p[0] += 20.0;
        p[1] += 20.0;
        p[2] += 20.0;
    }
    let c = check_build(&corners, 0.5, 2.4);
    assert!(
        c.blocks.iter().any(|k| k.is_empty()),
        "some top cells are empty"
    );
    for (cell, k) in c.blocks.iter().enumerate() {
        if k.is_empty() {
            // An empty top cell owns no leaf cells: its successor starts where it does.
            let next = c
                .leaf_begin
                .get(cell + 1)
                .copied()
                .unwrap_or(c.leaves.len() as u32);
            assert_eq!(next, c.leaf_begin[cell]);
        }
    }
}

/// The leaf block against its definition: the largest R (by counting, not bisection) whose block
/// over the content fits density * n cells is what the bisection finds wherever the count grows
/// with R, and the block always fits; a cell full of triangles gets about density * n leaves.
#[test]
fn leaf_block_rule() {
    let p = GridParams {
        cell: [1.0, 1.0, 1.0, 0.0],
        ..Default::default()
    };
    assert!(
        leaf_block(&p, 0, 2.4, Vec3::ZERO, Vec3::ONE).is_empty(),
        "empty cells have no leaves"
    );
    let count = |r: u32, lo: Vec3, hi: Vec3| {
        let (_, d) = block_of(axis_resolution(p.cell_size(), r), lo, hi);
        d.x as u64 * d.y as u64 * d.z as u64
    };
    for n in [1u32, 2, 7, 27, 100, 1000, 39382] {
        for d in [1.0f32, 2.4, 8.0] {
            let t = (d * n as f32).floor().max(1.0) as u64;
            // A full cell: the cube rule (R^3 <= d n).
            let k = leaf_block(&p, n, d, Vec3::ZERO, Vec3::ONE);
            let r = (1..=MAX_LEAF_RES)
                .take_while(|r| (*r as u64).pow(3) <= t)
                .last()
                .unwrap();
            assert_eq!(k.res, UVec3::splat(r), "n {n}, density {d}");
            assert_eq!((k.lmin, k.dims), (UVec3::ZERO, UVec3::splat(r)));
            // Content in a corner of a tenth of the cell per axis: ~10x finer, same cell count.
            let (lo, hi) = (Vec3::splat(0.3), Vec3::splat(0.4));
            let k = leaf_block(&p, n, d, lo, hi);
            assert!(k.cells() <= t, "n {n}, density {d}: {k:?}");
            assert_eq!(k.cells(), count(k.res.x, lo, hi));
            if t >= 27 {
                assert!(k.res.x >= 8 * r, "n {n}, density {d}: {k:?} against {r}");
            }
        }
    }
    // Flat content (a wall in the cell): a 2D block, finer than the 3D rule.
    let k = leaf_block(
        &p,
        50,
        2.0,
        Vec3::new(0.0, 0.5, 0.0),
        Vec3::new(1.0, 0.5, 1.0),
    );
    assert_eq!(k.dims.y, 1);
    assert_eq!(k.dims.x, 10, "{k:?}");
    // An elongated cell: each axis in proportion to its side.
    let q = GridParams {
        cell: [4.0, 2.0, 1.0, 0.0],
        ..Default::default()
    };
    let k = leaf_block(&q, 1000, 2.4, Vec3::ZERO, Vec3::ONE);
    assert_eq!(
        (k.res.y, k.res.z),
        ((k.res.x * 2) / 4, k.res.x / 4),
        "{k:?}"
    );
    assert!(k.cells() <= 2400);
    // The block words round-trip.
    assert_eq!(LeafBlock::from_words(&k.words()), k);
}

fn run_cameras(scene: &Scene, seed: u64) {
    let mut g = gpu();
    let (gs, two) = g.build_two_level(scene);
    let cpu = two.download(&g.ctx).unwrap();
    let mirror = |r: &Ray, q: Query| trace_cpu_two_level(scene, &cpu, r, q);
    compare_cameras(&mut g, scene, &gs, Accel::from(&two), &mirror, seed);
    g.assert_clean();
}

#[test]
fn hits_equal_brute_force_room() {
    run_cameras(&cornell_room(), 31);
}

#[test]
fn hits_equal_brute_force_soup_and_flat() {
    run_cameras(&soup(1500, 0.08, 13), 32);
    run_cameras(&flat(400, 14), 33);
}

#[test]
fn hits_equal_brute_force_stadium() {
    run_cameras(&stadium(), 34);
}

#[test]
fn build_report_names_every_stage() {
    let g = gpu();
    let gs = gridray::grid::GpuScene::upload(&g.ctx, &cornell_room()).unwrap();
    let opts = gridray::grid::two_level::TwoLevelOptions {
        top: Default::default(),
        leaf_density: 2.4,
        spanning: gridray::grid::two_level::DEFAULT_SPANNING,
    };
    let (_, t) = g.kernels.build_two_level(&g.ctx, &gs, &opts).unwrap();
    let names: Vec<&str> = t.stages.iter().map(|s| s.name).collect();
    let mut want = STAGE_NAMES.to_vec();
    if gather_stages() > 0 {
        want.push(gridray::grid::GATHER_STAGE);
    }
    assert_eq!(names, want);
    assert!(t.stages.iter().all(|s| s.ms >= 0.0 && s.ms.is_finite()));
    assert!(t.host_ms >= t.gpu_total_ms * 0.5);
    g.assert_clean();
}

/// 70,000 copies of one small triangle fill the leaf cells it touches however fine the leaves
/// are; rays through one of those cells, just past the triangle's long edge (missing it), hit a
/// big triangle below. On a device with a loop budget the walks are cut and finished on the CPU
/// mirror of the two-level traversal, so every answer equals the mirror's.
#[test]
fn walks_longer_than_the_loop_cap() {
    let mut s = Scene {
        name: "one leaf".into(),
        ..Default::default()
    };
    s.positions
        .extend([[2.0, 2.0, 0.0], [2.01, 2.0, 0.0], [2.0, 2.01, 0.0]]);
    s.indices.extend(std::iter::repeat_n([0, 1, 2], 70_000));
    s.positions
        .extend([[0.0, 0.0, -1.0], [5.0, 0.0, -1.0], [0.0, 5.0, -1.0]]);
    s.indices.push([3, 4, 5]);
    let rays: Vec<Ray> = (0..16)
        .map(|k| Ray {
            // x + y = 4.0102: 1.4e-4 beyond the edge x + y = 4.01.
            origin: [
                2.004 + 0.0002 * k as f32,
                4.0102 - (2.004 + 0.0002 * k as f32),
                1.0,
            ],
            tmin: 0.0,
            dir: [0.0, 0.0, -1.0],
            tmax: f32::INFINITY,
        })
        .collect();
    let mut g = gpu();
    let (gs, two) = g.build_two_level(&s);
    let cpu = two.download(&g.ctx).unwrap();
    // 70,000 copies of one triangle gain nothing from leaves finer than the triangle: the fine
    // block (which would make every copy a candidate in every one of its cells) is refused for
    // the coarse one, so the references stay within the candidate limit.
    let n = 70_001u64;
    assert!(
        (cpu.refs.len() as u64) <= gridray::grid::two_level::leaf::CANDIDATE_FACTOR * 3 * n,
        "{} leaf references",
        cpu.refs.len()
    );
    let want: Vec<Hit> = rays
        .iter()
        .map(|r| trace_cpu_two_level(&s, &cpu, r, Query::default()))
        .collect();
    assert!(
        want.iter().all(|h| h.is_hit() && h.id == 70_000),
        "{want:?}"
    );
    for mode in [TraceMode::Plain, TraceMode::Subgroup] {
        let opts = TraceOptions {
            mode,
            ..Default::default()
        };
        let Gpu { ctx, tracer, .. } = &mut *g;
        let r = tracer
            .trace_rays(ctx, &gs, Accel::from(&two), &rays, &opts)
            .unwrap();
        assert_eq!(r.hits, want, "{mode:?}");
        if ctx.info.kind == gridray::vk::DeviceKind::Cpu {
            assert!(
                r.cut_rays > 0,
                "{mode:?}: the budget should have cut these walks"
            );
        }
    }
    g.assert_clean();
}

/// A shared scene at a fine leaf density (opt-in: GRIDRAY_BIG_TESTS=1; skipped with a reason
/// otherwise): the GPU build still equals the CPU build when the leaf level has millions of cells.
#[test]
fn gpu_build_equals_cpu_build_on_conference() {
    let Some(scene) = big_test_scene("conference/conference.obj.gz") else {
        return;
    };
    check_build(&scene, 0.5, 24.0);
}

/// The triangle-box test that drops leaf pairs is conservative: against a float64 separating-axis
/// test on the cell itself, every triangle that touches the cell is kept (random triangles around
/// a cell, many of them grazing it), and triangles far from it are dropped.
#[test]
fn triangle_box_test_is_conservative() {
    use glam::{DVec3, IVec3};
    use gridray::grid::two_level::leaf::triangle_overlaps_leaf;
    fn overlaps_f64(v: [DVec3; 3], c: DVec3, h: f64) -> bool {
        let v = v.map(|x| x - c);
        let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
        let mut axes = vec![DVec3::X, DVec3::Y, DVec3::Z, e[0].cross(e[1])];
        for u in [DVec3::X, DVec3::Y, DVec3::Z] {
            axes.extend(e.iter().map(|ed| u.cross(*ed)));
        }
        axes.iter().all(|a| {
            let p = v.map(|x| x.dot(*a));
            let r = h * (a.x.abs() + a.y.abs() + a.z.abs());
            !(p[0].min(p[1].min(p[2])) > r || p[0].max(p[1].max(p[2])) < -r)
        })
    }
    let mut g = GridParams::default();
    g.bmin[3] = 1e-4; // the insertion pad in top cells
    let r = UVec3::new(8, 8, 8);
    let mut rng = rng(41);
    let (mut touching, mut far_dropped, mut far) = (0, 0, 0);
    for _ in 0..200_000 {
        let l = IVec3::new(
            rng.gen_range(0..8),
            rng.gen_range(0..8),
            rng.gen_range(0..8),
        );
        let centre = l.as_vec3() + Vec3::splat(0.5);
        let size = [0.01f32, 0.5, 3.0][rng.gen_range(0..3)];
        let base = centre
            + Vec3::new(
                rng.gen_range(-1.5..1.5),
                rng.gen_range(-1.5..1.5),
                rng.gen_range(-1.5..1.5),
            );
        let q = [0; 3].map(|_| {
            base + size
                * Vec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                )
        });
        let exact = overlaps_f64(q.map(|p| p.as_dvec3()), centre.as_dvec3(), 0.5);
        let kept = triangle_overlaps_leaf(&g, false, r, q, l);
        if exact {
            touching += 1;
            assert!(kept, "a triangle touching leaf {l:?} was dropped: {q:?}");
        } else if !overlaps_f64(q.map(|p| p.as_dvec3()), centre.as_dvec3(), 0.51) {
            far += 1;
            far_dropped += (!kept) as usize;
        }
    }
    assert!(touching > 10_000, "{touching} touching cases");
    assert_eq!(
        far_dropped, far,
        "every triangle 0.01 cells away or more is dropped"
    );
}

/// The top skip changes the path, not the answer: with every empty block's box zeroed the walk
/// takes one top cell at a time (the walk before the skip), and on scenes with large empty regions
/// (a teapot in a stadium, two far clusters, the room) both walks give the same closest and any
/// hits for random rays from inside and outside the box, on the two-level and the irregular grid,
/// while the skipping walk visits fewer top cells.
/// The spanning list changes the walk, not the hits: the stadium (12 walls) and the room (29
/// spanning triangles, all kept at a capacity of 32) trace random rays to the same closest hits
/// with and without it on the CPU mirror of both structures, and the stadium's walls no longer
/// fill the top cells its random rays cross.
#[test]
fn spanning_keeps_every_hit() {
    use gridray::grid::irregular::{build_irregular_cpu, IrregularOptions};
    use gridray::traverse::{trace_cpu_structure_work, CpuStructure};
    for (scene, kept) in [(stadium(), 12), (cornell_room(), 29)] {
        let (lo, hi) = scene.bounds();
        let build = |cap: u32| {
            let mut p = gridray::grid::params_for_scene(&scene, 0.12, 1 << 22);
            p.span[0] = cap;
            let two = build_two_level_cpu(&scene, &build_cpu_with(&scene, p), 2.4);
            let irr = build_irregular_cpu(&scene, &two, &IrregularOptions::default());
            (two, irr)
        };
        let (two_s, irr_s) = build(32);
        let (two, irr) = build(0);
        assert_eq!(two_s.spanning.len(), kept, "{}", scene.name);
        assert_eq!(irr_s.spanning, two_s.spanning);
        assert!(two.spanning.is_empty() && two.params.span == [0; 4]);
        let rays = gridray::traverse::raygen::random_rays(lo, hi, 3000, 0.3, 21);
        for (with, without, what) in [
            (
                CpuStructure::TwoLevel(&two_s),
                CpuStructure::TwoLevel(&two),
                "two-level",
            ),
            (
                CpuStructure::Irregular(&irr_s),
                CpuStructure::Irregular(&irr),
                "irregular",
            ),
        ] {
            let mut tops = [0u64; 2];
            for any_hit in [false, true] {
                let q = Query {
                    any_hit,
                    ..Default::default()
                };
                for r in &rays {
                    let (a, wa) = trace_cpu_structure_work(&scene, with, r, q);
                    let (b, wb) = trace_cpu_structure_work(&scene, without, r, q);
                    // An occlusion query may report another of the triangles it meets.
                    let key = |h: gridray::traverse::Hit| match any_hit {
                        false => (h.id, h.t.to_bits(), h.is_hit()),
                        true => (0, 0, h.is_hit()),
                    };
                    assert_eq!(
                        key(a),
                        key(b),
                        "{} {what}: ray {r:?}, any hit {any_hit}",
                        scene.name
                    );
                    tops[0] += wa.top_cells as u64;
                    tops[1] += wb.top_cells as u64;
                }
            }
            eprintln!(
                "{} {what}: top cells {} -> {}",
                scene.name, tops[1], tops[0]
            );
            if kept == 12 {
                assert!(
                    2 * tops[0] < tops[1],
                    "{what}: the walls still fill the walk's top cells"
                );
            }
        }
    }
}

/// Two soups of 400 triangles far apart: a top grid with wide empty space between them.
fn two_clusters() -> Scene {
    let mut clusters = soup(400, 0.02, 31);
    let mut far = soup(400, 0.02, 32);
    for p in &mut far.positions {
        *p = [p[0] + 40.0, p[1] - 25.0, p[2] + 60.0];
    }
    merge(&mut clusters, &far);
    clusters
}

#[test]
fn top_skip_keeps_every_hit() {
    use gridray::grid::irregular::{build_irregular_cpu, IrregularOptions};
    use gridray::traverse::{trace_cpu_structure_work, CpuStructure};
    let clusters = two_clusters();
    // Top densities fine enough that each scene has top cells two or more from any content.
    for (scene, density) in [(stadium(), 1.0), (clusters, 0.12), (cornell_room(), 2.0)] {
        let (lo, hi) = scene.bounds();
        let top = gridray::grid::build_cpu(&scene, density, 1 << 22);
        let two = build_two_level_cpu(&scene, &top, 2.4);
        assert!(
            two.blocks.iter().any(|k| k.reach != [0; 3]),
            "{}: no empty box to skip",
            scene.name
        );
        let mut plain = two.clone();
        for k in &mut plain.blocks {
            k.reach = [0; 3];
        }
        let irr_opts = IrregularOptions::default();
        let (irr, irr_plain) = (
            build_irregular_cpu(&scene, &two, &irr_opts),
            build_irregular_cpu(&scene, &plain, &irr_opts),
        );
        let rays = gridray::traverse::raygen::random_rays(lo, hi, 3000, 0.3, 9);
        for (skipping, stepping, what) in [
            (
                CpuStructure::TwoLevel(&two),
                CpuStructure::TwoLevel(&plain),
                "two-level",
            ),
            (
                CpuStructure::Irregular(&irr),
                CpuStructure::Irregular(&irr_plain),
                "irregular",
            ),
        ] {
            let (mut fewer, mut tops) = (0u64, [0u64; 2]);
            for any_hit in [false, true] {
                let q = Query {
                    any_hit,
                    ..Default::default()
                };
                for r in &rays {
                    let (a, wa) = trace_cpu_structure_work(&scene, skipping, r, q);
                    let (b, wb) = trace_cpu_structure_work(&scene, stepping, r, q);
                    assert_eq!(
                        (a.id, a.t.to_bits(), a.is_hit()),
                        (b.id, b.t.to_bits(), b.is_hit()),
                        "{} {what}: ray {r:?}, any hit {any_hit}",
                        scene.name
                    );
                    assert!(wa.top_cells <= wb.top_cells);
                    fewer += (wa.top_cells < wb.top_cells) as u64;
                    tops[0] += wa.top_cells as u64;
                    tops[1] += wb.top_cells as u64;
                }
            }
            assert!(
                fewer > 0,
                "{} {what}: the skip never shortened a walk",
                scene.name
            );
            eprintln!(
                "{} {what}: top cells {} -> {}",
                scene.name, tops[1], tops[0]
            );
        }
    }
}

/// The memory the structure reports is the bytes its buffers hold (the spanning list at its
/// capacity).
#[test]
fn memory_report_is_its_buffers() {
    for scene in [cornell_room(), generate(Family::Stadium, 2000), single()] {
        let g = gpu();
        let (_, two) = g.build_two_level_with(&scene, 0.12, 2.4);
        let held = bytes_held(&[
            Some(&two.params_buf),
            Some(&two.blocks),
            Some(&two.leaf_begin),
            Some(&two.leaves),
            Some(&two.refs),
            two.spanning.as_ref(),
            two.tris.as_ref().map(|t| &t.buf),
        ]);
        assert_eq!(
            two.memory_bytes(),
            held,
            "{}: spanning {:?}",
            scene.name,
            two.params.span
        );
        g.assert_clean();
    }
}

/// The top skip in one dispatch (each workgroup's table in shared memory) gives the boxes of the
/// four-dispatch top skip and of the CPU mirror, on top grids from one cell to past the fused
/// pass's bound, a word of the device's shared memory per cell (where the build takes the four
/// dispatches).
#[test]
fn fused_top_skip_gives_the_cpu_boxes() {
    let clusters = two_clusters();
    let (mut small, mut large) = (0, 0);
    let g = gpu();
    let bound = g.kernels.top_skip_fused_cells();
    for (scene, density) in [
        (cornell_room(), 2.0),
        (stadium(), 1.0),
        (clusters.clone(), 0.12),
        (clusters.clone(), 8.0),
        // 800 triangles at 30 top cells each: past a 48 KiB table.
        (clusters, 30.0),
        (flat(600, 42), 2.0),
        (single(), 1.0),
    ] {
        let gs = gridray::grid::GpuScene::upload(&g.ctx, &scene).unwrap();
        let mut got = Vec::new();
        for up_to in [Some(0), Some(u32::MAX)] {
            let mut opts = two_level_options(density, 2.4);
            opts.top.top_skip_fused_up_to = up_to;
            let (two, _) = g.kernels.build_two_level(&g.ctx, &gs, &opts).unwrap();
            got.push(two.download(&g.ctx).unwrap());
        }
        let top = build_cpu_with(&scene, top_params(&got[1].params));
        let want = build_two_level_cpu(&scene, &top, 2.4);
        let what = format!("{} at top density {density}", scene.name);
        assert_eq!(got[0].blocks, want.blocks, "{what}: four dispatches");
        assert_eq!(got[1].blocks, want.blocks, "{what}: fused");
        let cells = want.blocks.len() as u32;
        if cells > bound {
            large += 1;
        } else if want.blocks.iter().any(|k| k.reach != [0; 3]) {
            small += 1;
        }
    }
    g.assert_clean();
    assert!(
        small >= 3 && large >= 1,
        "{small} fused grids with boxes, {large} past the bound"
    );
}

/// The float order as unsigned integers (`float_to_ordered` in glsl/common.glsl), the form of the
/// content extents.
fn float_to_ordered(f: f32) -> u32 {
    let u = f.to_bits();
    if u & 0x8000_0000 != 0 {
        !u
    } else {
        u | 0x8000_0000
    }
}

/// The leaf-resolution stage alone, its fine and coarse blocks against the host mirror's, with
/// every lane group the device takes (one lane per top cell, the two searches side by side, and
/// groups that test several bisection steps at once): 300 top cells of three top grids (one of
/// them flat along an axis), with empty cells, one reference, a few, many and more than the leaf
/// budget's float holds exactly, and contents from a point to the whole cell.
#[test]
fn leaf_resolution_in_lane_groups_gives_the_cpu_blocks() {
    use gridray::grid::stages::{Extents, LeafRes};
    use gridray::grid::two_level::leaf::{coarse_block, leaf_cell_frame};
    use gridray::grid::two_level::Level2;
    use gridray::vk::MemoryKind;
    let g = gpu();
    let ctx = &g.ctx;
    let stage = LeafRes::new(ctx, 256).unwrap();
    let lanes: Vec<u32> = [1, 2, 4, 8, 16, 32]
        .into_iter()
        .filter(|&l| stage.lanes(300, Some(l)).is_ok())
        .collect();
    if lanes.len() < 2 {
        println!(
            "only one lane per top cell on this device (no full subgroups): lane groups untested"
        );
    }
    assert!(stage.lanes(300, Some(3)).is_err() && stage.lanes(300, Some(0)).is_err());
    let mut r = rng(61);
    let counts = [0u32, 1, 2, 3, 7, 40, 999, 70_000, 3_000_000, 2_000_000_000];
    let cells = 300u32;
    let mut ranges = Vec::new();
    let mut boxes = Vec::new();
    for c in 0..cells {
        ranges.extend([0, counts[c as usize % counts.len()]]);
        let (lo, hi) = match c % 5 {
            0 => (Vec3::ZERO, Vec3::ONE),
            1 => {
                let p = Vec3::new(r.gen(), r.gen(), r.gen());
                (p, p)
            }
            _ => {
                let a = Vec3::new(r.gen(), r.gen(), r.gen());
                let b = Vec3::new(r.gen(), r.gen(), r.gen());
                (a.min(b), a.max(b))
            }
        };
        boxes.push((lo, hi));
    }
    let flat = gridray::grid::params_for_scene(&flat(600, 42), 0.5, 1 << 20);
    for (what, params) in [
        (
            "room",
            gridray::grid::params_for_scene(&cornell_room(), 0.12, 1 << 20),
        ),
        (
            "stadium",
            gridray::grid::params_for_scene(&stadium(), 1.0, 1 << 20),
        ),
        ("flat", flat),
    ] {
        let density = 2.4f32;
        let l2 = Level2 {
            density: [density, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        let mut want_blocks = Vec::new();
        let mut want_alt = Vec::new();
        let mut want_frames = 0u32;
        for c in 0..cells as usize {
            let n = ranges[2 * c + 1] - ranges[2 * c];
            let (lo, hi) = if n > 0 {
                boxes[c]
            } else {
                (Vec3::ZERO, Vec3::ZERO)
            };
            let fine = leaf_block(&params, n, density, lo, hi);
            if n > 0 && leaf_cell_frame(&params, fine.res) {
                want_frames = want_frames.wrapping_add(n);
            }
            want_blocks.extend(fine.words());
            want_alt.extend(coarse_block(&params, n, density, lo, hi).words());
        }
        for &l in &lanes {
            let mut bytes = bytemuck::bytes_of(&params).to_vec();
            bytes.extend(bytemuck::bytes_of(&l2));
            let params_buf = ctx.upload("leaf res params", &bytes).unwrap();
            let top = ctx
                .upload("leaf res ranges", bytemuck::cast_slice(&ranges))
                .unwrap();
            let ordered = |f: &dyn Fn(&(Vec3, Vec3)) -> Vec3| -> Vec<u32> {
                boxes
                    .iter()
                    .flat_map(|b| f(b).to_array().map(float_to_ordered))
                    .collect()
            };
            let extents = Extents {
                lo: ctx
                    .upload("leaf res lo", bytemuck::cast_slice(&ordered(&|b| b.0)))
                    .unwrap(),
                hi: ctx
                    .upload("leaf res hi", bytemuck::cast_slice(&ordered(&|b| b.1)))
                    .unwrap(),
            };
            let size = cells as u64 * 32;
            let blocks = ctx.buffer("fine", size, MemoryKind::Device).unwrap();
            let alt = ctx.buffer("coarse", size, MemoryKind::Device).unwrap();
            let mut rec = ctx.recorder().unwrap();
            stage
                .record(
                    &mut rec,
                    &params_buf,
                    &top,
                    &extents,
                    cells,
                    l,
                    &blocks,
                    &alt,
                )
                .unwrap();
            rec.submit_and_wait().unwrap();
            let got_blocks: Vec<u32> = ctx.read_pod(&blocks).unwrap();
            let got_alt: Vec<u32> = ctx.read_pod(&alt).unwrap();
            let back: Vec<u32> = ctx.read_pod(&params_buf).unwrap();
            let kept_at = (size_of::<GridParams>() + std::mem::offset_of!(Level2, kept)) / 4;
            for c in 0..cells as usize {
                let w = 8 * c..8 * c + 8;
                let n = ranges[2 * c + 1] - ranges[2 * c];
                assert_eq!(
                    got_blocks[w.clone()],
                    want_blocks[w.clone()],
                    "{what}, {l} lanes: top cell {c}'s fine block ({n} references)"
                );
                assert_eq!(
                    got_alt[w.clone()],
                    want_alt[w],
                    "{what}, {l} lanes: top cell {c}'s coarse block ({n} references)"
                );
            }
            assert_eq!(
                back[kept_at + 1],
                want_frames,
                "{what}, {l} lanes: cell-frame references"
            );
        }
    }
    g.assert_clean();
}
