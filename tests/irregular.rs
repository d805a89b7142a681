//! The irregular grid: its GPU build equals the CPU build (the same cells with the same merged
//! and expanded boxes, the same triangles in the same order, the same map from leaf cells to
//! cells) on the built-in room, a random soup, a flat scene, a single triangle and a small teapot
//! in a stadium, with merge and expansion each on and off; the merge and expansion rules against
//! their definitions; and closest and any hits over random cameras inside and outside equal the
//! float64 brute force, on the GPU (both launches) and the CPU mirror.

mod common;
use common::*;
use glam::UVec3;
use gridray::grid::irregular::rules::{
    expand, merges, subset, union, union_len, unpack_box, EXPAND_WORK, MERGE_LIST_CAP,
};
use gridray::grid::irregular::{
    build_irregular_cpu, ExpandLayout, IrregularGrid, IrregularOptions, MergeBlocks, STAGE_NAMES,
};
use gridray::grid::stages::PairLayout;
use gridray::grid::two_level::{build_two_level_cpu, leaf::LeafBlock};
use gridray::grid::{build_cpu_with, GridParams};
use gridray::scene::procedural::{generate, Family};
use gridray::scene::{cornell_room, Scene};
use gridray::traverse::{brute_force_f64, trace_cpu_irregular, Accel, Query, Ray};

const ALL: IrregularOptions = IrregularOptions {
    merge: true,
    expand: true,
    merge_cap: gridray::grid::irregular::rules::MERGE_LIST_CAP,
    expand_work: gridray::grid::irregular::rules::EXPAND_WORK,
    arena_slack: None,
    sub_min: gridray::grid::irregular::rules::SUB_MIN,
    sub_density: gridray::grid::irregular::rules::SUB_DENSITY,
    cell_copies: false,
    // Work lists on every scene, small as they are (on GPUs the default takes them from 2^20 leaf
    // cells).
    merge_lists_from: Some(0),
    // Blocks merged in shared memory where they fit, in all the room the kernel has (the
    // default on GPUs; CPU devices default to none); `block_merge_and_grid_rounds_build_the_same_grid`
    // runs the other budgets.
    merge_block_words: Some(u32::MAX),
    // The device's default (lavapipe: by cell); `every_expansion_layout_builds_the_same_grid` runs
    // each.
    expand_layout: None,
};
/// Sub-grids from four references on, up to 8 per axis on the test scenes.
const SUBS: IrregularOptions = IrregularOptions {
    sub_min: 4,
    sub_density: 8.0,
    ..ALL
};
/// Every block merged by the rounds over the grid (none in shared memory), for the tests of
/// those rounds' arenas and work lists.
const GRID_ROUNDS: IrregularOptions = IrregularOptions {
    merge_block_words: Some(0),
    ..ALL
};
/// No sub-grids.
const NO_SUBS: IrregularOptions = IrregularOptions { sub_min: 0, ..ALL };
/// Caps small enough to bind on the test scenes.
const TIGHT: IrregularOptions = IrregularOptions {
    merge_cap: 6,
    expand_work: 40,
    ..ALL
};

/// GPU build against the CPU build over the GPU's own top-level parameters.
fn check_build(scene: &Scene, top: f32, leaf: f32, irr: IrregularOptions) -> IrregularGrid {
    check_build_blocks(scene, top, leaf, irr).0
}

/// `check_build`, with how the GPU build merged its blocks.
fn check_build_blocks(
    scene: &Scene,
    top: f32,
    leaf: f32,
    irr: IrregularOptions,
) -> (IrregularGrid, MergeBlocks) {
    let g = gpu();
    let (_, grid, _) = g.build_irregular_with(scene, top, leaf, irr);
    let blocks = grid.merge_blocks;
    let got = grid.download(&g.ctx).unwrap();
    g.assert_clean();
    drop(g);
    let p = GridParams {
        refs: [0; 4],
        ..got.params
    };
    let two = build_two_level_cpu(scene, &build_cpu_with(scene, p), leaf);
    let want = build_irregular_cpu(scene, &two, &irr);
    let what = format!("{} {irr:?}", scene.name);
    assert_eq!(
        (got.params.span, &got.spanning),
        (want.params.span, &want.spanning),
        "{what}: spanning triangles"
    );
    assert_eq!(got.blocks, want.blocks, "{what}: leaf blocks");
    assert_eq!(got.cells.len(), want.cells.len(), "{what}: cells");
    if let Some(i) = (0..got.cells.len()).find(|&i| got.cells[i] != want.cells[i]) {
        panic!(
            "{what}: cell {i}: GPU {:?}, CPU {:?}",
            got.cells[i], want.cells[i]
        );
    }
    assert_eq!(got.map, want.map, "{what}: leaf map");
    assert_eq!(got.refs, want.refs, "{what}: references");
    assert_eq!(got.memory_bytes(), want.memory_bytes());
    check_invariants(&got, &two.leaves.len());
    (got, blocks)
}

/// Every leaf cell maps to a cell whose expanded box holds it; the merged cells partition each
/// block (the map's cells cover it, and a cell's leaf cells are a box).
fn check_invariants(g: &IrregularGrid, leaf_cells: &usize) {
    assert_eq!(g.map.len(), *leaf_cells);
    let mut seen = vec![0u64; g.cells.len()];
    for (top, k) in g.blocks.iter().enumerate() {
        let begin = g.leaf_begin[top];
        for z in 0..k.dims.z {
            for y in 0..k.dims.y {
                for x in 0..k.dims.x {
                    let l = k.lmin + UVec3::new(x, y, z);
                    let id = g.map[(begin + k.local_id(l)) as usize] as usize;
                    let (lo, hi) = unpack_box(g.cells[id].ebox);
                    assert!(
                        l.cmpge(lo).all() && l.cmplt(hi).all(),
                        "leaf {l} outside {lo}..{hi}"
                    );
                    assert!(hi.cmple(k.lmin + k.dims).all() && lo.cmpge(k.lmin).all());
                    seen[id] += 1;
                }
            }
        }
    }
    assert!(seen.iter().all(|&n| n > 0), "every cell holds a leaf cell");
    let mut sub_cells = 0;
    for c in &g.cells {
        let r = match c.sub() {
            None => &g.refs[c.begin as usize..c.end as usize],
            Some((first, l)) => {
                // A sub-grid's cell is one leaf cell, unexpanded; sub-grids follow each other.
                let (lo, hi) = unpack_box(c.ebox);
                assert_eq!(hi - lo, UVec3::ONE, "a sub-grid's cell is one leaf cell");
                assert!((1..=4).contains(&l));
                assert_eq!(first, sub_cells);
                sub_cells += 1 << (3 * l);
                continue;
            }
        };
        assert!(
            r.windows(2).all(|w| w[0] < w[1]),
            "a cell's triangles are sorted and distinct"
        );
    }
    assert_eq!(sub_cells as usize, g.sub_ranges.len());
    for &r in &g.sub_ranges {
        let list = g.range_refs(r);
        assert!(
            list.windows(2).all(|w| w[0] < w[1]),
            "a sub-cell's triangles are sorted and distinct"
        );
    }
}

fn stadium() -> Scene {
    generate(Family::Stadium, 3000)
}

#[test]
fn gpu_build_equals_cpu_build() {
    for irr in [
        ALL,
        IrregularOptions {
            merge: false,
            ..ALL
        },
        IrregularOptions {
            expand: false,
            ..ALL
        },
        TIGHT,
        SUBS,
        NO_SUBS,
    ] {
        let room = check_build(&cornell_room(), 0.12, 2.4, irr);
        if irr.merge {
            assert!(
                room.cells.len() * 2 < room.map.len(),
                "merging joins the room's empty cells"
            );
        } else {
            assert_eq!(room.cells.len(), room.map.len());
        }
        check_build(&soup(3000, 0.05, 7), 0.12, 2.4, irr);
        check_build(&flat(800, 3), 0.12, 2.4, irr);
        check_build(&single(), 0.12, 2.4, irr);
        check_build(&stadium(), 0.12, 2.4, irr);
    }
    check_build(&soup(2000, 0.1, 9), 0.5, 1.0, ALL);
    check_build(&soup(2000, 0.1, 9), 0.05, 8.0, ALL);
    // The caps bind: fewer merges, and boxes that grow less.
    let scene = soup(3000, 0.05, 7);
    let (all, tight) = (
        check_build(&scene, 0.12, 2.4, ALL),
        check_build(&scene, 0.12, 2.4, TIGHT),
    );
    assert!(
        tight.cells.len() > all.cells.len(),
        "{} vs {} cells",
        tight.cells.len(),
        all.cells.len()
    );
    let volume = |g: &IrregularGrid| -> u64 {
        g.cells
            .iter()
            .map(|c| {
                let (lo, hi) = unpack_box(c.ebox);
                (hi - lo).as_u64vec3().element_product()
            })
            .sum()
    };
    let unexpanded = check_build(
        &scene,
        0.12,
        2.4,
        IrregularOptions {
            expand: false,
            ..TIGHT
        },
    );
    assert!(
        volume(&tight) > volume(&unexpanded),
        "the tight budget still expands"
    );
}

/// Blocks merged in shared memory (glsl/grid/merge_blocks.comp) give the grid the rounds over
/// the grid give, and so does a build that merges some blocks one way and the rest the other:
/// budgets of none, a few hundred words (the room's and the soup's larger blocks then go to the
/// rounds over the grid) and all the kernel has, with the merge cap binding or not.
#[test]
fn block_merge_and_grid_rounds_build_the_same_grid() {
    let scenes = [
        cornell_room(),
        soup(3000, 0.05, 7),
        flat(800, 3),
        single(),
        stadium(),
        // Leaf blocks of one leaf cell beside blocks that merge: the block pass starts those
        // cells itself where it replaces the cells pass.
        specks(),
    ];
    for (k, scene) in scenes.iter().enumerate() {
        for base in [ALL, TIGHT] {
            let mut counts = Vec::new();
            for words in [0, 300, u32::MAX] {
                let irr = IrregularOptions {
                    merge_block_words: Some(words),
                    ..base
                };
                let (grid, b) = check_build_blocks(scene, 0.12, 2.4, irr);
                counts.push(b);
                if scene.name == "specks" {
                    let ones = grid
                        .blocks
                        .iter()
                        .filter(|k| k.res.x > 0 && k.dims == UVec3::ONE)
                        .count();
                    assert!(ones > 0, "specks: no leaf block of one leaf cell");
                }
            }
            let what = &scene.name;
            // No budget: the block pass does not run.
            assert_eq!(counts[0], MergeBlocks::default(), "{what}");
            // The room, the soup and the flat scene have blocks that fit (the small stadium's
            // one block of many leaf cells does not).
            if k < 3 {
                assert!(counts[2].merged > 0, "{what}: {:?}", counts[2]);
            }
            // The same blocks of more than one leaf cell, however they are merged.
            assert_eq!(
                counts[1].merged + counts[1].left,
                counts[2].merged + counts[2].left,
                "{what}"
            );
        }
    }
    // The small budget splits the room's and the soup's blocks between the two ways.
    for scene in &scenes[..2] {
        let irr = IrregularOptions {
            merge_block_words: Some(300),
            ..ALL
        };
        let (_, b) = check_build_blocks(scene, 0.12, 2.4, irr);
        assert!(b.merged > 0 && b.left > 0, "{}: {b:?}", scene.name);
    }
}

/// The merge arenas' two ways of placing merged lists give the same grid: with no slack the
/// first arena fills in one round, so every later round compacts into the other arena (and back);
/// with a little slack the rounds append a while, then compact, then append again.
#[test]
fn merge_arena_compaction_equals_cpu_build() {
    for slack in [0, 40, 400] {
        let irr = IrregularOptions {
            arena_slack: Some(slack),
            ..GRID_ROUNDS
        };
        check_build(&cornell_room(), 0.12, 2.4, irr);
        check_build(&soup(3000, 0.05, 7), 0.12, 2.4, irr);
        check_build(&stadium(), 0.12, 2.4, irr);
        check_build(&single(), 0.12, 2.4, irr);
    }
}

/// The merge's work lists change which slots the rounds run, never the grid: without them every
/// round runs every leaf cell's slot; with them the rounds after the first level run only the
/// slots that can still change, fewer than half as many; both builds equal the CPU build.
#[test]
fn merge_work_lists_run_fewer_slots_for_the_same_grid() {
    for scene in [cornell_room(), stadium(), soup(3000, 0.05, 7)] {
        let runs = |merge_lists_from| {
            let g = gpu();
            let irr = IrregularOptions {
                merge_lists_from: Some(merge_lists_from),
                ..GRID_ROUNDS
            };
            let (_, grid, _) = g.build_irregular_with(&scene, 0.12, 2.4, irr);
            g.assert_clean();
            assert!(grid.rounds > 3, "{}: {} rounds", scene.name, grid.rounds);
            (grid.merge_runs, grid.rounds as u64, grid.leaf_cells)
        };
        let (listed, rounds, slots) = runs(0);
        let every = rounds * slots;
        assert_eq!(
            runs(u32::MAX),
            (every, rounds, slots),
            "{}: without lists",
            scene.name
        );
        // The first level's three rounds run every slot; the lists save more than as many again.
        assert!(
            listed < 3 * slots + (every - 3 * slots) / 2,
            "{}: {listed} slots run with work lists, of {every} ({rounds} rounds)",
            scene.name
        );
        let irr = IrregularOptions {
            merge_lists_from: Some(u32::MAX),
            ..GRID_ROUNDS
        };
        check_build(&scene, 0.12, 2.4, irr);
    }
}

/// Conference (opt-in: GRIDRAY_BIG_TESTS=1; skipped with a reason otherwise): on a device that
/// runs many workgroups at once, the merge rounds (live cells only, links swapped with the cells)
/// still give the CPU build, with 692,000 leaf cells and 22 rounds.
#[test]
fn gpu_build_equals_cpu_build_on_conference() {
    let Some(scene) = big_test_scene("conference/conference.obj.gz") else {
        return;
    };
    check_build(&scene, 0.12, 2.4, ALL);
}

/// Sub-grids past their pair budget: the build lowers the density (by eighths) until their
/// candidate pairs fit, on the GPU as on the CPU, and says so; past the last lowering it leaves
/// them out.
#[test]
fn sub_grid_budget_lowers_the_density() {
    let room = cornell_room();
    let dense = IrregularOptions {
        sub_min: 2,
        sub_density: 4096.0,
        ..ALL
    };
    let got = check_build(&room, 0.12, 2.4, dense);
    assert!(!got.sub_ranges.is_empty(), "sub-grids at a lower density");
    let g = gpu();
    let (_, grid, _) = g.build_irregular_with(&room, 0.12, 2.4, dense);
    let dropped = grid.sub_pairs_dropped.expect("the budget was passed");
    assert!(dropped > 8 * grid.leaf_refs, "{dropped} pairs");
    assert!(grid.sub_options.1 < 4096.0 && grid.sub_options.0 == 2);
    assert!(grid.sub_pair_count <= 8 * grid.leaf_refs);
    // A rebuild starts from the options the first build ended with: one attempt.
    let gs = gridray::grid::GpuScene::upload(&g.ctx, &room).unwrap();
    let (again, t) = g
        .kernels
        .rebuild_irregular(
            &g.ctx,
            &gs,
            &two_level_options(0.12, 2.4),
            &dense,
            grid.sizes(),
        )
        .unwrap();
    assert_eq!(
        again.download(&g.ctx).unwrap(),
        grid.download(&g.ctx).unwrap()
    );
    assert_eq!(again.sub_pairs_dropped, Some(dropped));
    assert_eq!(
        t.host.submissions, 2,
        "a rebuild at the sizes it ended with"
    );
    g.assert_clean();
}

#[test]
fn boundary_sizes() {
    // Everything in one top cell.
    let g = check_build(&soup(8, 0.01, 5), 0.12, 2.4, ALL);
    assert_eq!(g.blocks.len(), 1);
    // One triangle.
    let one = check_build(&single(), 0.12, 2.4, ALL);
    assert!(!one.cells.is_empty());
    // Empty top cells between two clusters.
    let mut corners = soup(200, 0.02, 11);
    for p in corners.positions.iter_mut().skip(300) {
        p[0] += 20.0;
        p[1] += 20.0;
        p[2] += 20.0;
    }
    check_build(&corners, 0.5, 2.4, ALL);
    // Thousands of empty top cells between them: the workgroup whose leaf cells reach across the
    // gap spans more top cells than the cells init's window (a workgroup's worth) holds, and its
    // slots past the window search the rest.
    let wide = check_build(&corners, 40.0, 2.4, ALL);
    assert!(
        spans_past_window(&wide.blocks, 256),
        "no workgroup of leaf cells spans more top cells than its window"
    );
}

/// Whether some workgroup of `wg` consecutive leaf cells has a slot in a top cell `wg` or more top
/// cells after its first slot's (glsl/grid/cells_init.comp searches past its window there).
fn spans_past_window(blocks: &[LeafBlock], wg: u64) -> bool {
    let mut starts = Vec::with_capacity(blocks.len());
    let mut total = 0u64;
    for b in blocks {
        starts.push(total);
        total += b.cells();
    }
    (0..total.div_ceil(wg)).any(|w| {
        let (s0, s1) = (w * wg, ((w + 1) * wg).min(total) - 1);
        let t0 = starts.partition_point(|&x| x <= s0) - 1;
        let t = t0 + wg as usize - 1;
        t < starts.len() && starts[t] <= s1
    })
}

/// The rules against their definitions.
#[test]
fn merge_and_expand_rules() {
    let a = [1, 4, 9];
    let b = [2, 4, 10, 11];
    assert_eq!(union(&a, &b), vec![1, 2, 4, 9, 10, 11]);
    assert_eq!(union_len(&a, &b), 6);
    assert!(subset(&[4, 9], &a) && !subset(&[4, 5], &a) && subset(&[], &a));
    assert!(subset(&a, &a) && !subset(&[1, 2, 3], &[1, 2]));
    let f = [1.0, 1.0, 1.0];
    let one = UVec3::ONE;
    let two = UVec3::new(2, 1, 1);
    // Empty cells and cells of the same triangles always merge; two full, disjoint cells do not.
    assert!(merges(f, one, one, two, 0, 0, 0, MERGE_LIST_CAP));
    assert!(merges(f, one, one, two, 5, 5, 5, MERGE_LIST_CAP));
    assert!(!merges(f, one, one, two, 5, 5, 10, MERGE_LIST_CAP));
    // Over the list cap nothing merges.
    assert!(!merges(f, one, one, two, 5000, 5000, 5000, MERGE_LIST_CAP));
    assert!(!merges(f, one, one, two, 5, 5, 5, 9));
    // Expansion: a cell of triangle 7 in a 4x1x1 block whose other cells are empty, 7 and 8.
    let k = LeafBlock {
        res: UVec3::new(4, 1, 1),
        lmin: UVec3::ZERO,
        dims: UVec3::new(4, 1, 1),
        reach: [0; 3],
    };
    let lists: [&[u32]; 4] = [&[], &[7], &[7], &[7, 8]];
    let owner = |l: UVec3| (l.x, lists[l.x as usize]);
    let (lo, hi) = expand(
        EXPAND_WORK,
        &k,
        UVec3::new(1, 0, 0),
        UVec3::new(2, 1, 1),
        &[7],
        owner,
    );
    assert_eq!((lo, hi), (UVec3::ZERO, UVec3::new(3, 1, 1)));
    // A budget of one leaf cell looks at the empty one below and stops there.
    let (lo, hi) = expand(1, &k, UVec3::new(1, 0, 0), UVec3::new(2, 1, 1), &[7], owner);
    assert_eq!((lo, hi), (UVec3::ZERO, UVec3::new(2, 1, 1)));
}

fn run_cameras(scene: &Scene, irr: IrregularOptions, seed: u64) {
    let mut g = gpu();
    let (gs, grid, _) = g.build_irregular_with(scene, 0.12, 2.4, irr);
    let cpu = grid.download(&g.ctx).unwrap();
    let mirror = |r: &Ray, q: Query| trace_cpu_irregular(scene, &cpu, r, q);
    compare_cameras(&mut g, scene, &gs, Accel::from(&grid), &mirror, seed);
    g.assert_clean();
}

#[test]
fn hits_equal_brute_force_room() {
    run_cameras(&cornell_room(), ALL, 41);
    run_cameras(
        &cornell_room(),
        IrregularOptions {
            expand: false,
            ..ALL
        },
        42,
    );
    run_cameras(&cornell_room(), TIGHT, 46);
    run_cameras(&cornell_room(), SUBS, 47);
}

#[test]
fn hits_equal_brute_force_soup_and_flat() {
    run_cameras(&soup(1500, 0.08, 13), ALL, 43);
    run_cameras(&flat(400, 14), ALL, 44);
    run_cameras(&soup(1500, 0.08, 13), SUBS, 48);
    run_cameras(&flat(400, 14), SUBS, 49);
}

#[test]
fn hits_equal_brute_force_stadium() {
    run_cameras(&stadium(), ALL, 45);
    run_cameras(&stadium(), SUBS, 50);
}

/// The copy of each leaf cell's cell (`IrregularOptions::cell_copies`): slot for slot the five
/// words of the cell the map names, and hits equal to the CPU mirror's and the brute force's.
#[test]
fn cell_copies_equal_their_cells() {
    for (scene, irr) in [
        (cornell_room(), ALL),
        (stadium(), SUBS),
        (soup(1500, 0.08, 13), TIGHT),
    ] {
        let irr = IrregularOptions {
            cell_copies: true,
            ..irr
        };
        let mut g = gpu();
        let (gs, grid, t) = g.build_irregular_with(&scene, 0.12, 2.4, irr);
        let cpu = grid.download(&g.ctx).unwrap();
        let copy = grid.slot_cells.as_ref().expect("a copy per leaf cell");
        let words: Vec<u32> = g.ctx.read_pod(copy).unwrap();
        assert_eq!(words.len(), cpu.map.len() * 5, "{}: copy size", scene.name);
        for (slot, &id) in cpu.map.iter().enumerate() {
            let c = cpu.cells[id as usize];
            let want = [c.begin, c.end, c.ebox[0], c.ebox[1], c.ebox[2]];
            assert_eq!(
                words[5 * slot..5 * slot + 5],
                want,
                "{}: slot {slot}",
                scene.name
            );
        }
        assert!(t
            .stages
            .iter()
            .any(|s| s.name == gridray::grid::COPY_CELLS_STAGE));
        assert_eq!(
            grid.memory_bytes(),
            cpu.memory_bytes() + copy.size + grid.tris.as_ref().map_or(0, |t| t.buf.size)
        );
        let mirror = |r: &Ray, q: Query| trace_cpu_irregular(&scene, &cpu, r, q);
        compare_cameras(&mut g, &scene, &gs, Accel::from(&grid), &mirror, 51);
        g.assert_clean();
    }
}

#[test]
fn build_report_names_every_stage() {
    let g = gpu();
    let (_, grid, t) = g.build_irregular_with(&cornell_room(), 0.12, 2.4, ALL);
    let names: Vec<&str> = t.stages.iter().map(|s| s.name).collect();
    // The two-level grid's stages but its last, the top skip, which the irregular build runs
    // before its expansion (timed whole, beside it).
    let two = gridray::grid::two_level::STAGE_NAMES;
    let (top_skip, two) = two.split_last().unwrap();
    let mut want: Vec<&str> = two.to_vec();
    for name in STAGE_NAMES {
        if name == "expand" {
            want.push(top_skip);
        }
        want.push(name);
    }
    if copy_stages() > 0 {
        want.push(gridray::grid::COPY_CELLS_STAGE);
    }
    if gather_stages() > 0 {
        want.push(gridray::grid::GATHER_STAGE);
    }
    assert_eq!(names, want);
    assert!(t.stages.iter().all(|s| s.ms >= 0.0 && s.ms.is_finite()));
    assert!(grid.rounds > 0 && grid.cell_count > 0);
    g.assert_clean();
}

/// The CPU mirror's count of each ray's work (the `work` column of `bench`): counting changes no
/// hit; a ray that misses the box does no work and a hit tests at least its own triangle; counted
/// in parallel equals counted one ray at a time; and on the uniform grid a ray along a row of
/// cells that hits nothing visits every cell of the row and tests exactly their triangles.
#[test]
fn work_per_ray() {
    use gridray::grid::{build_cpu, build_cpu_with};
    use gridray::traverse::{trace_cpu_structure, trace_cpu_structure_work, CpuStructure, Work};
    use rayon::prelude::*;
    let scene = soup(300, 0.08, 21);
    let uniform = build_cpu(&scene, 5.0, 1 << 22);
    let two = build_two_level_cpu(&scene, &build_cpu_with(&scene, uniform.params), 2.4);
    let irr = build_irregular_cpu(&scene, &two, &SUBS);
    let (lo, hi) = scene.bounds();
    let rays = gridray::traverse::raygen::random_rays(lo, hi, 2000, 0.2, 5);
    let q = Query::default();
    for s in [
        CpuStructure::Uniform(&uniform),
        CpuStructure::TwoLevel(&two),
        CpuStructure::Irregular(&irr),
    ] {
        let one: Vec<(gridray::traverse::Hit, Work)> = rays
            .iter()
            .map(|r| trace_cpu_structure_work(&scene, s, r, q))
            .collect();
        let par: Vec<(gridray::traverse::Hit, Work)> = rays
            .par_iter()
            .map(|r| trace_cpu_structure_work(&scene, s, r, q))
            .collect();
        assert_eq!(one, par, "parallel counts");
        for (r, (h, w)) in rays.iter().zip(&one) {
            assert_eq!(
                *h,
                trace_cpu_structure(&scene, s, r, q),
                "counting changed a hit"
            );
            if h.is_hit() {
                assert!(w.cells >= 1 && w.tests >= 1, "a hit without work: {w:?}");
            }
        }
        assert!(one.iter().any(|(h, _)| h.is_hit()) && one.iter().any(|(h, _)| !h.is_hit()));
        let away = Ray {
            origin: [lo.x - 10.0, lo.y - 10.0, lo.z - 10.0],
            tmin: 0.0,
            dir: [-1.0, 0.0, 0.0],
            tmax: f32::INFINITY,
        };
        assert_eq!(
            trace_cpu_structure_work(&scene, s, &away, q).1,
            Work::default()
        );
    }
    // Rows of uniform cells along x, through cell centres.
    let p = uniform.params;
    let (res, cell) = (p.res(), p.cell_size());
    let mut checked = 0;
    for y in 0..res.y as i32 {
        for z in 0..res.z as i32 {
            let ray = Ray {
                origin: [
                    p.lo().x - 1.0,
                    p.lo().y + (y as f32 + 0.5) * cell.y,
                    p.lo().z + (z as f32 + 0.5) * cell.z,
                ],
                tmin: 0.0,
                dir: [1.0, 0.0, 0.0],
                tmax: f32::INFINITY,
            };
            let (h, w) = trace_cpu_structure_work(&scene, CpuStructure::Uniform(&uniform), &ray, q);
            if h.is_hit() {
                continue;
            }
            let ids = (0..res.x as i32).map(|x| p.cell_id(glam::IVec3::new(x, y, z)) as usize);
            let tests: usize = ids.map(|id| uniform.cell(id).len()).sum();
            assert_eq!(
                (w.cells, w.tests as usize),
                (res.x, tests),
                "row y {y} z {z}"
            );
            checked += (tests > 0) as usize;
        }
    }
    assert!(checked > 0, "no row with triangles and no hit");
}

/// A small dense object in a large scene keeps short lists: the teapot in a stadium (100,000
/// triangles on a sphere of radius 0.01 in a box 200 wide), seen from inside the sphere (the
/// bench's inside rays, from the box centre) and from the scene's camera just outside it. The leaf
/// walk runs in its top cell's frame, so the leaf level's insertion pad is sized from the cell
/// (6.5 units), not from the box's coordinates (100); with the pad from the box's coordinates the
/// two-level grid made 142 tests per inside ray here.
#[test]
fn small_object_keeps_short_lists_in_a_large_scene() {
    use gridray::grid::build_cpu;
    use gridray::grid::two_level::{DEFAULT_LEAF_DENSITY, DEFAULT_TOP_DENSITY};
    use gridray::scene::cameras;
    use gridray::traverse::{trace_cpu_structure_work, CpuStructure};
    use rayon::prelude::*;
    let scene = generate(Family::Stadium, 100_000);
    let top = build_cpu(&scene, DEFAULT_TOP_DENSITY, 1 << 24);
    let two = build_two_level_cpu(&scene, &top, DEFAULT_LEAF_DENSITY);
    let irr = build_irregular_cpu(&scene, &two, &IrregularOptions::default());
    assert!(two.cell_frames && irr.cell_frames);
    for (view, cam) in [
        ("inside", cameras::inside(&scene)),
        ("scene camera", scene.camera.unwrap()),
    ] {
        let b = cam.basis(48, 32);
        let rays: Vec<Ray> = (0..32)
            .flat_map(|y| (0..48).map(move |x| b.ray(x, y)))
            .collect();
        for (name, s) in [
            ("two-level", CpuStructure::TwoLevel(&two)),
            ("irregular", CpuStructure::Irregular(&irr)),
        ] {
            let work: Vec<_> = rays
                .par_iter()
                .map(|r| trace_cpu_structure_work(&scene, s, r, Query::default()))
                .collect();
            let hits = work.iter().filter(|(h, _)| h.is_hit()).count();
            let tests = work.iter().map(|(_, w)| w.tests as f64).sum::<f64>() / rays.len() as f64;
            println!(
                "{view} {name}: {tests:.1} tests per ray, {hits} hits of {}",
                rays.len()
            );
            assert!(hits > rays.len() / 4, "{view} {name}: {hits} hits");
            assert!(tests <= 40.0, "{view} {name}: {tests:.1} tests per ray");
        }
    }
}

/// Rays that start on surfaces, as a path tracer's bounces do: from the hit points of a camera's
/// rays, in random directions, with tmin 0 and a small tmin, over sub-grids in nearly every
/// crowded cell. Such a ray starts inside its cell, whose sub-grid walk starts where the ray's line
/// enters the cell, before the ray's start: the GPU (both launches) equals the CPU mirror and the
/// float64 brute force.
#[test]
fn rays_starting_on_surfaces_in_sub_grids() {
    use rand::Rng;
    let mut g = gpu();
    // Layers: a soup squashed into a slab 0.1 thick, so that a ray that goes on through one
    // triangle meets the next close by, in the same crowded cell.
    let mut layers = soup(2000, 0.06, 15);
    for p in &mut layers.positions {
        p[2] = 0.5 + (p[2] - 0.5) * 0.1;
    }
    layers.name = "layers".into();
    for (scene, seed) in [
        (layers, 63u64),
        (soup(1500, 0.08, 13), 61),
        (cornell_room(), 62),
    ] {
        let (gs, grid, _) = g.build_irregular_with(&scene, 0.12, 2.4, SUBS);
        let cpu = grid.download(&g.ctx).unwrap();
        assert!(
            cpu.sub_ranges.len() > 100,
            "{}: too few sub-cells",
            scene.name
        );
        let q = Query::default();
        let mut r = rng(seed);
        let mut rays = Vec::new();
        for cam in random_cameras(&scene, 6, seed) {
            let b = cam.basis(48, 32);
            for y in 0..32 {
                for x in 0..48 {
                    let p = b.ray(x, y);
                    let h = trace_cpu_irregular(&scene, &cpu, &p, q);
                    if !h.is_hit() {
                        continue;
                    }
                    let at = glam::Vec3::from(p.origin) + h.t * glam::Vec3::from(p.dir);
                    // Half go on through the surface (the next hit is often in the same
                    // crowded cell), half in a random direction.
                    let dir = if rays.len() % 4 < 2 {
                        glam::Vec3::from(p.dir).normalize()
                    } else {
                        loop {
                            let v = glam::Vec3::new(r.gen(), r.gen(), r.gen()) * 2.0 - 1.0;
                            if v.length() > 0.1 && v.length() <= 1.0 {
                                break v.normalize();
                            }
                        }
                    };
                    let tmin = if rays.len() % 2 == 0 { 0.0 } else { 1e-4 };
                    let ray = Ray {
                        origin: at.into(),
                        tmin,
                        dir: dir.into(),
                        tmax: f32::INFINITY,
                    };
                    // A hit within 1e-3 of the start (a neighbouring wall met at a grazing
                    // angle) has a t whose rounding passes the check's tolerance, in any
                    // structure; those rays do not test the walk.
                    if brute_force_f64(&scene, &ray).is_none_or(|w| w.t > 1e-3) {
                        rays.push(ray);
                    }
                }
            }
        }
        assert!(rays.len() > 400, "{}: {} bounces", scene.name, rays.len());
        let mirror = |r: &Ray, q: Query| trace_cpu_irregular(&scene, &cpu, r, q);
        let what = format!("{} bounces", scene.name);
        compare_rays(
            &mut g,
            &scene,
            &gs,
            Accel::from(&grid),
            &rays,
            &mirror,
            gridray::traverse::Intersector::Watertight,
            &what,
        );
    }
    g.assert_clean();
}

/// The memory the structure reports is the bytes its buffers hold: every buffer traversal reads
/// is sized to its content, the spanning list at its capacity.
#[test]
fn memory_report_is_its_buffers() {
    for scene in [cornell_room(), stadium(), single()] {
        for cell_copies in [false, true] {
            let irr = IrregularOptions {
                cell_copies,
                ..SUBS
            };
            let g = gpu();
            let (_, grid, _) = g.build_irregular_with(&scene, 0.12, 2.4, irr);
            let held = bytes_held(&[
                Some(&grid.params_buf),
                Some(&grid.blocks),
                Some(&grid.leaf_begin),
                Some(&grid.map),
                Some(&grid.cells),
                Some(&grid.refs),
                Some(&grid.sub_ranges),
                grid.slot_cells.as_ref(),
                grid.spanning.as_ref(),
                grid.tris.as_ref().map(|t| &t.buf),
            ]);
            assert_eq!(
                grid.memory_bytes(),
                held,
                "{} (cell copies {cell_copies}): spanning {:?}",
                scene.name,
                grid.params.span
            );
            g.assert_clean();
        }
    }
}

/// The pairs passes' layouts (each subgroup a run of pair slots, the GPUs' default, or its width of
/// references, the CPU devices'; the kept pairs compacted before the sort, as from 2^18 slots, or
/// every slot sorted) build the same grid, equal to the CPU build, with and without sub-grids: on
/// the room, the stadium, and a dense soup under a sheet of two triangles whose references each
/// cover many runs of slots.
#[test]
fn pair_layouts_build_the_same_grid() {
    let mut sheet = soup(3000, 0.05, 7);
    sheet.name = "soup under a sheet".into();
    let corners = [
        [0.0, 0.5, 0.0],
        [1.0, 0.5, 0.0],
        [1.0, 0.5, 1.0],
        [0.0, 0.5, 1.0],
    ];
    let base = sheet.positions.len() as u32;
    sheet.positions.extend_from_slice(&corners);
    sheet.indices.push([base, base + 1, base + 2]);
    sheet.indices.push([base, base + 2, base + 3]);
    // Runs of one subgroup width and of eight (as from 2^20 slots), references; compacted or not.
    for (runs, long_runs_from, compact_from) in [
        (false, 0, 0),
        (true, u32::MAX, 0),
        (true, 0, 0),
        (true, 0, u32::MAX),
    ] {
        let mut g = gpu();
        let layout = PairLayout {
            runs,
            long_runs_from,
            compact_from,
        };
        let alt = gridray::grid::BuildKernels::with_pair_layout(&g.ctx, 256, layout).unwrap();
        let default = std::mem::replace(&mut g.kernels, alt);
        drop(g);
        for irr in [SUBS, NO_SUBS] {
            check_build(&cornell_room(), 0.12, 2.4, irr);
            check_build(&stadium(), 0.12, 2.4, irr);
            check_build(&sheet, 0.12, 6.0, irr);
            check_build(&sheet, 0.02, 8.0, irr);
        }
        gpu().kernels = default;
    }
}

/// The expansion by leaf cell (one invocation per slot, the live ones expanding), by live cell (a
/// pass listing the live cells, then one invocation each) and by subgroup (the same list, then a
/// subgroup per cell) give the same grid, with the default work and a tight one, with sub-grids
/// and without. lavapipe's subgroups are 8 lanes wide, so the room's and the stadium's larger
/// faces take several rounds of lanes.
#[test]
fn every_expansion_layout_builds_the_same_grid() {
    for scene in [cornell_room(), stadium(), soup(3000, 0.05, 7)] {
        for base in [NO_SUBS, TIGHT, SUBS] {
            for layout in [
                ExpandLayout::Slots,
                ExpandLayout::Cells,
                ExpandLayout::Groups,
            ] {
                let irr = IrregularOptions {
                    expand_layout: Some(layout),
                    ..base
                };
                check_build(&scene, 0.12, 2.4, irr);
            }
        }
    }
}
