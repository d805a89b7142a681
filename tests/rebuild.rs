//! One-submission rebuilds. A rebuild given the sizes of an earlier build of the same scene runs
//! every stage in one submission (no mid-build readback) and gives exactly the first build's
//! structure, for the uniform and the two-level grid, on the room, a random soup, a flat scene, a
//! single triangle and a small teapot in a stadium. Given larger sizes (the scene got smaller) it
//! still takes one submission and gives the exact build's structure and hits; given smaller sizes
//! (the scene grew) it builds again at the exact sizes and says so in its submission count. The
//! irregular grid's rebuild takes two submissions instead of six, under the same checks.

mod common;
use common::*;
use gridray::grid::irregular::{ExpandLayout, IrregularOptions, IrregularSizes, MergePass};
use gridray::grid::two_level::{
    TwoLevelOptions, TwoLevelSizes, DEFAULT_LEAF_DENSITY, DEFAULT_TOP_DENSITY,
};
use gridray::grid::{BuildOptions, BuildTimings, GpuScene, UniformSizes};
use gridray::scene::procedural::{generate, Family};
use gridray::scene::{cornell_room, Scene};
use gridray::traverse::{trace_cpu, trace_cpu_irregular, trace_cpu_two_level, Accel, Query, Ray};

fn scenes() -> Vec<Scene> {
    vec![
        cornell_room(),
        soup(2000, 0.05, 41),
        flat(600, 42),
        single(),
        generate(Family::Stadium, 3000),
    ]
}

fn two_level_opts() -> TwoLevelOptions {
    TwoLevelOptions {
        top: BuildOptions {
            density: DEFAULT_TOP_DENSITY,
            ..Default::default()
        },
        leaf_density: DEFAULT_LEAF_DENSITY,
        spanning: gridray::grid::two_level::DEFAULT_SPANNING,
    }
}

fn submissions(t: &BuildTimings) -> u64 {
    t.host.submissions
}

/// Uniform grid: first build, then a rebuild at its sizes, then rebuilds at other sizes.
fn uniform_case(scene: &Scene, larger: UniformSizes, smaller: UniformSizes) {
    let g = gpu();
    let gs = GpuScene::upload(&g.ctx, scene).unwrap();
    let opts = BuildOptions::default();
    let (first, t) = g.kernels.build(&g.ctx, &gs, &opts).unwrap();
    assert_eq!(submissions(&t), 2, "{}: first build", scene.name);
    let want = first.download(&g.ctx).unwrap();

    let (again, t) = g
        .kernels
        .rebuild(&g.ctx, &gs, &opts, first.sizes())
        .unwrap();
    assert_eq!(submissions(&t), 1, "{}: rebuild", scene.name);
    assert_eq!(
        again.download(&g.ctx).unwrap(),
        want,
        "{}: rebuild",
        scene.name
    );
    assert_eq!(again.memory_bytes(), first.memory_bytes());
    assert_eq!(t.stages.len(), 6 + gather_stages());

    let (big, t) = g.kernels.rebuild(&g.ctx, &gs, &opts, larger).unwrap();
    assert_eq!(submissions(&t), 1, "{}: larger sizes", scene.name);
    assert_eq!(
        big.download(&g.ctx).unwrap(),
        want,
        "{}: larger",
        scene.name
    );
    assert_eq!(big.sizes(), first.sizes());

    let (small, t) = g.kernels.rebuild(&g.ctx, &gs, &opts, smaller).unwrap();
    let fits = smaller.cells as u64 >= first.params.cells()
        && smaller.refs as u64 >= first.params.total_refs();
    let want_subs = if fits { 1 } else { 3 };
    assert_eq!(submissions(&t), want_subs, "{}: smaller sizes", scene.name);
    assert_eq!(
        small.download(&g.ctx).unwrap(),
        want,
        "{}: smaller",
        scene.name
    );
    assert_eq!(small.memory_bytes(), first.memory_bytes());
    g.assert_clean();
}

fn grow(s: UniformSizes, by: u32) -> UniformSizes {
    UniformSizes {
        cells: s.cells + by,
        refs: s.refs * 2 + by,
    }
}

#[test]
fn uniform_rebuild_equals_build() {
    for scene in scenes() {
        let sizes = {
            let g = gpu();
            g.build(&scene).1.sizes()
        };
        // Smaller: cells fit, references do not; then neither.
        uniform_case(
            &scene,
            grow(sizes, 37),
            UniformSizes {
                refs: sizes.refs / 2,
                ..sizes
            },
        );
        uniform_case(
            &scene,
            grow(sizes, 1),
            UniformSizes {
                cells: (sizes.cells / 3).max(1),
                refs: sizes.refs,
            },
        );
    }
}

/// A rebuild at larger sizes leaves unused slots after the real references; the walk over the
/// rebuilt grid, with gathered triangles too, equals the brute force and the CPU mirror.
#[test]
fn uniform_rebuild_at_larger_sizes_traces_the_same() {
    let scene = soup(1500, 0.08, 43);
    let mut g = gpu();
    let gs = GpuScene::upload(&g.ctx, &scene).unwrap();
    use gridray::grid::TriLayout;
    for triangles in [
        TriLayout::Indexed,
        TriLayout::ByReference,
        TriLayout::ByTriangle,
    ] {
        let opts = BuildOptions {
            triangles,
            ..Default::default()
        };
        let (first, _) = g.kernels.build(&g.ctx, &gs, &opts).unwrap();
        let (big, t) = g
            .kernels
            .rebuild(&g.ctx, &gs, &opts, grow(first.sizes(), 500))
            .unwrap();
        assert_eq!(submissions(&t), 1);
        let cpu = big.download(&g.ctx).unwrap();
        let mirror = |r: &Ray, q: Query| trace_cpu(&scene, &cpu, r, q);
        compare_cameras(&mut g, &scene, &gs, Accel::from(&big), &mirror, 44);
    }
    g.assert_clean();
}

fn two_level_grow(s: TwoLevelSizes) -> TwoLevelSizes {
    TwoLevelSizes {
        top: grow(s.top, 5),
        leaf_cells: s.leaf_cells + 100,
        leaf_pairs: s.leaf_pairs * 2 + 3,
        leaf_refs: s.leaf_refs + 50,
    }
}

/// Two-level grid: the same three cases, plus smaller sizes at each of its levels; with the
/// device's pair layout (on lavapipe these scenes' pairs are sorted without their compaction) and
/// with the kept pairs compacted before the sort, as on GPUs (the compaction's output then has
/// spare slots at the larger sizes).
#[test]
fn two_level_rebuild_equals_build() {
    for compact in [false, true] {
        let alt = compact.then(|| {
            let g = gpu();
            let layout = gridray::grid::stages::PairLayout {
                compact_from: 0,
                ..gridray::grid::stages::PairLayout::for_device(&g.ctx)
            };
            gridray::grid::BuildKernels::with_pair_layout(&g.ctx, 256, layout).unwrap()
        });
        let default = alt.map(|k| std::mem::replace(&mut gpu().kernels, k));
        two_level_rebuilds();
        if let Some(k) = default {
            gpu().kernels = k;
        }
    }
}

fn two_level_rebuilds() {
    let opts = two_level_opts();
    for scene in scenes() {
        let g = gpu();
        let gs = GpuScene::upload(&g.ctx, &scene).unwrap();
        let (first, t) = g.kernels.build_two_level(&g.ctx, &gs, &opts).unwrap();
        assert_eq!(submissions(&t), 4, "{}: first build", scene.name);
        let want = first.download(&g.ctx).unwrap();
        let s = first.sizes();
        let (again, t) = g.kernels.rebuild_two_level(&g.ctx, &gs, &opts, s).unwrap();
        assert_eq!(submissions(&t), 1, "{}: rebuild", scene.name);
        assert_eq!(again.download(&g.ctx).unwrap(), want, "{}", scene.name);
        assert_eq!(again.level2.max_dims, first.level2.max_dims);
        assert_eq!(again.memory_bytes(), first.memory_bytes());
        let (big, t) = g
            .kernels
            .rebuild_two_level(&g.ctx, &gs, &opts, two_level_grow(s))
            .unwrap();
        assert_eq!(submissions(&t), 1, "{}: larger sizes", scene.name);
        assert_eq!(
            big.download(&g.ctx).unwrap(),
            want,
            "{}: larger",
            scene.name
        );
        assert_eq!(big.sizes(), s);
        let short = [
            TwoLevelSizes {
                top: UniformSizes {
                    refs: s.top.refs - 1,
                    ..s.top
                },
                ..s
            },
            TwoLevelSizes {
                leaf_cells: s.leaf_cells - 1,
                ..s
            },
            TwoLevelSizes {
                leaf_pairs: s.leaf_pairs - 1,
                ..s
            },
            TwoLevelSizes {
                leaf_refs: s.leaf_refs - 1,
                ..s
            },
        ];
        for (k, small) in short.into_iter().enumerate() {
            let (got, t) = g
                .kernels
                .rebuild_two_level(&g.ctx, &gs, &opts, small)
                .unwrap();
            // A size of zero cannot size a rebuild: that is the exact build's four at once.
            let usable = [
                small.top.refs,
                small.leaf_cells,
                small.leaf_pairs,
                small.leaf_refs,
            ]
            .iter()
            .all(|&v| v > 0);
            let subs = if usable { 5 } else { 4 };
            assert_eq!(submissions(&t), subs, "{}: short size {k}", scene.name);
            assert_eq!(
                got.download(&g.ctx).unwrap(),
                want,
                "{}: short {k}",
                scene.name
            );
        }
        g.assert_clean();
    }
}

/// The two-level rebuild at larger sizes traces as the exact build does.
#[test]
fn two_level_rebuild_at_larger_sizes_traces_the_same() {
    let scene = generate(Family::Stadium, 3000);
    let mut g = gpu();
    let gs = GpuScene::upload(&g.ctx, &scene).unwrap();
    let opts = two_level_opts();
    let (first, _) = g.kernels.build_two_level(&g.ctx, &gs, &opts).unwrap();
    let (big, t) = g
        .kernels
        .rebuild_two_level(&g.ctx, &gs, &opts, two_level_grow(first.sizes()))
        .unwrap();
    assert_eq!(submissions(&t), 1);
    let cpu = big.download(&g.ctx).unwrap();
    let mirror = |r: &Ray, q: Query| trace_cpu_two_level(&scene, &cpu, r, q);
    compare_cameras(&mut g, &scene, &gs, Accel::from(&big), &mirror, 45);
    g.assert_clean();
}

/// Irregular grid: a rebuild at its sizes takes two submissions (the two-level grid, then the
/// irregular stages) instead of six and gives the same structure; larger sizes too; fewer cells
/// or references than it needs build again at exact sizes.
#[test]
fn irregular_rebuild_equals_build() {
    let opts = two_level_opts();
    for (k, scene) in scenes().into_iter().enumerate() {
        // Every other scene with many sub-grids, the merge's work lists (which these small
        // scenes leave out by default on GPUs) and the expansion by leaf cell (which CPU devices
        // leave out by default).
        let irr = if k % 2 == 1 {
            IrregularOptions {
                sub_min: 4,
                sub_density: 8.0,
                merge_lists_from: Some(0),
                expand_layout: Some(ExpandLayout::Slots),
                ..Default::default()
            }
        } else {
            IrregularOptions::default()
        };
        let mut g = gpu();
        let gs = GpuScene::upload(&g.ctx, &scene).unwrap();
        let (first, t) = g.kernels.build_irregular(&g.ctx, &gs, &opts, &irr).unwrap();
        // Sub-grids add two readbacks.
        let exact = if first.sub_grid_refs > 0 { 8 } else { 6 };
        assert_eq!(submissions(&t), exact, "{}: first build", scene.name);
        let want = first.download(&g.ctx).unwrap();
        let s = first.sizes();
        let (again, t) = g
            .kernels
            .rebuild_irregular(&g.ctx, &gs, &opts, &irr, s)
            .unwrap();
        assert_eq!(submissions(&t), 2, "{}: rebuild", scene.name);
        assert_eq!(again.download(&g.ctx).unwrap(), want, "{}", scene.name);
        assert_eq!(again.memory_bytes(), first.memory_bytes());
        let larger = IrregularSizes {
            two: two_level_grow(s.two),
            cells: s.cells + 9,
            refs: s.refs * 2,
            sub_cells: s.sub_cells + 64,
            sub_refs: s.sub_refs + 5,
            sub_pairs: s.sub_pairs * 2 + 3,
            sub_kept: s.sub_kept * 2 + 3,
            ..s
        };
        let (big, t) = g
            .kernels
            .rebuild_irregular(&g.ctx, &gs, &opts, &irr, larger)
            .unwrap();
        assert_eq!(submissions(&t), 2, "{}: larger sizes", scene.name);
        assert_eq!(
            big.download(&g.ctx).unwrap(),
            want,
            "{}: larger",
            scene.name
        );
        // The same sizes; the slots run differ where every block merged in shared memory (the
        // rebuild then runs no rounds over the grid).
        assert_eq!(
            IrregularSizes {
                merge_runs: s.merge_runs,
                ..big.sizes()
            },
            s
        );
        // The soup and the stadium: the walk over the rebuilt grid.
        if k == 1 || k == 4 {
            let cpu = big.download(&g.ctx).unwrap();
            let mirror = |r: &Ray, q: Query| trace_cpu_irregular(&scene, &cpu, r, q);
            compare_cameras(&mut g, &scene, &gs, Accel::from(&big), &mirror, 46);
        }
        for small in [
            IrregularSizes {
                cells: s.cells - 1,
                ..s
            },
            IrregularSizes {
                refs: s.refs - 1,
                ..s
            },
        ] {
            let (got, t) = g
                .kernels
                .rebuild_irregular(&g.ctx, &gs, &opts, &irr, small)
                .unwrap();
            let subs = if small.cells == 0 || small.refs == 0 {
                exact
            } else {
                exact + 2
            };
            assert_eq!(submissions(&t), subs, "{}: short {small:?}", scene.name);
            assert_eq!(got.download(&g.ctx).unwrap(), want, "{}: short", scene.name);
        }
        g.assert_clean();
    }
}

/// Irregular grid with its blocks merged in shared memory: where the first build left no block to
/// the rounds over the grid, a rebuild runs none of them (no slot runs) in two submissions and
/// gives the same structure; where it left some, a rebuild runs the rounds alone, with the same
/// structure; told wrongly that none were left (sizes from a smaller budget that left blocks, marked
/// as leaving none), the rebuild finds the blocks it left and builds again at exact sizes, with
/// the grid the first build gave.
#[test]
fn irregular_rebuild_skips_the_grid_rounds_only_where_no_block_was_left() {
    let opts = two_level_opts();
    let (mut skipped, mut left) = (0, 0);
    for scene in scenes() {
        let g = gpu();
        let gs = GpuScene::upload(&g.ctx, &scene).unwrap();
        for words in [u32::MAX, 300] {
            let irr = IrregularOptions {
                merge_block_words: Some(words),
                ..Default::default()
            };
            let (first, t) = g.kernels.build_irregular(&g.ctx, &gs, &opts, &irr).unwrap();
            let exact = submissions(&t);
            let want = first.download(&g.ctx).unwrap();
            let s = first.sizes();
            let b = s.merge_blocks;
            let what = format!("{} at {words} words: {b:?}", scene.name);
            if b.merged == 0 {
                continue;
            }
            assert!(
                first.merge_runs > 0,
                "{what}: a first build runs the grid rounds"
            );
            assert_eq!(
                first.merge_pass,
                MergePass {
                    blocks: true,
                    grid: true
                },
                "{what}"
            );
            // A rebuild at the first build's sizes: two submissions, the one pass `blocks` names
            // (the block pass, or the rounds over the grid), the same grid.
            let rebuild_one_pass = |blocks: bool| {
                let (again, t) = g
                    .kernels
                    .rebuild_irregular(&g.ctx, &gs, &opts, &irr, s)
                    .unwrap();
                assert_eq!(submissions(&t), 2, "{what}");
                let pass = MergePass {
                    blocks,
                    grid: !blocks,
                };
                assert_eq!(again.merge_pass, pass, "{what}");
                assert_eq!(again.merge_blocks, b, "{what}");
                assert_eq!(again.download(&g.ctx).unwrap(), want, "{what}");
                again
            };
            if b.left == 0 {
                let again = rebuild_one_pass(true);
                assert_eq!(again.merge_runs, 0, "{what}: no rounds over the grid");
                skipped += 1;
            } else {
                // Blocks were left: the rebuild runs the rounds over the grid alone.
                rebuild_one_pass(false);
                left += 1;
                let told = IrregularSizes {
                    merge_blocks: gridray::grid::irregular::MergeBlocks { left: 0, ..b },
                    ..s
                };
                let (again, t) = g
                    .kernels
                    .rebuild_irregular(&g.ctx, &gs, &opts, &irr, told)
                    .unwrap();
                assert_eq!(submissions(&t), exact + 2, "{what}: built again");
                assert_eq!(again.merge_blocks, b, "{what}");
                assert_eq!(again.download(&g.ctx).unwrap(), want, "{what}");
            }
        }
        g.assert_clean();
    }
    assert!(skipped > 0, "some scene leaves no block to the grid rounds");
    assert!(left > 0, "some scene leaves blocks to the grid rounds");
}

/// Builds timed whole (`BuildTiming::Whole`): each submission of a first build and of a rebuild is
/// one span, none between its stages, each within the host's wait for the GPU; and the structure
/// is the one the build timed per stage gives. Timed whole, the irregular build's top skip runs
/// beside its expansion (`Recorder::beside`), in one dispatch or, with the fused pass turned off,
/// in four; and each of the stages that can run beside the next runs there with the others alone
/// (`BuildOptions::beside`), and none of them.
#[test]
fn whole_submission_timing_times_each_submission_and_builds_the_same() {
    use gridray::grid::{BesideStages, BuildTiming};
    use gridray::vk::WHOLE_SUBMISSION;
    fn check(t: &BuildTimings, whole: bool, what: &str) {
        let spans = t
            .stages
            .iter()
            .filter(|s| s.name == WHOLE_SUBMISSION)
            .count();
        if whole {
            assert_eq!(spans, t.stages.len(), "{what}: {:?}", t.stages);
            assert_eq!(
                spans as u64,
                submissions(t),
                "{what}: one span per submission"
            );
        } else {
            assert_eq!(spans, 0, "{what}");
            assert!(t.stages.len() as u64 > submissions(t), "{what}");
        }
        assert!(
            t.stages.iter().all(|s| s.ms > 0.0),
            "{what}: {:?}",
            t.stages
        );
        // A submission's GPU time lies within the host's wait for its fence.
        assert!(
            t.gpu_total_ms <= t.host.wait_ms + 0.05,
            "{what}: GPU {} ms, host waited {} ms",
            t.gpu_total_ms,
            t.host.wait_ms
        );
    }
    let g = gpu();
    for scene in [cornell_room(), generate(Family::Stadium, 3000)] {
        let gs = GpuScene::upload(&g.ctx, &scene).unwrap();
        let mut want = None;
        // Each stage that can run beside the next one alone beside it, the others alone.
        let only = |s: &str| BesideStages {
            leaf_cell_scan: s == "scan",
            top_skip: s == "skip",
            refs_compact: s == "compact",
        };
        let runs = [
            (BuildTiming::Stages, None, None),
            (BuildTiming::Whole, None, Some(BesideStages::ALL)),
            (BuildTiming::Whole, Some(0), Some(BesideStages::ALL)),
            (BuildTiming::Whole, None, Some(BesideStages::NONE)),
            (BuildTiming::Whole, None, Some(only("scan"))),
            (BuildTiming::Whole, None, Some(only("skip"))),
            (BuildTiming::Whole, None, Some(only("compact"))),
        ];
        for (timing, fused_up_to, beside) in runs {
            let whole = timing == BuildTiming::Whole;
            let name = |what: &str| {
                format!(
                    "{} {what} {timing:?} {fused_up_to:?} {beside:?}",
                    scene.name
                )
            };
            let uopts = BuildOptions {
                timing,
                top_skip_fused_up_to: fused_up_to,
                beside,
                ..Default::default()
            };
            let mut opts = two_level_opts();
            opts.top.timing = timing;
            opts.top.top_skip_fused_up_to = fused_up_to;
            opts.top.beside = beside;
            let irr = IrregularOptions::default();

            let (u, t) = g.kernels.build(&g.ctx, &gs, &uopts).unwrap();
            check(&t, whole, &name("uniform"));
            let (u2, t) = g.kernels.rebuild(&g.ctx, &gs, &uopts, u.sizes()).unwrap();
            check(&t, whole, &name("uniform rebuild"));
            let (l, t) = g.kernels.build_two_level(&g.ctx, &gs, &opts).unwrap();
            check(&t, whole, &name("two-level"));
            let (l2, t) = g
                .kernels
                .rebuild_two_level(&g.ctx, &gs, &opts, l.sizes())
                .unwrap();
            check(&t, whole, &name("two-level rebuild"));
            let (i, t) = g.kernels.build_irregular(&g.ctx, &gs, &opts, &irr).unwrap();
            check(&t, whole, &name("irregular"));
            let (i2, t) = g
                .kernels
                .rebuild_irregular(&g.ctx, &gs, &opts, &irr, i.sizes())
                .unwrap();
            check(&t, whole, &name("irregular rebuild"));
            let got = (
                u2.download(&g.ctx).unwrap(),
                l2.download(&g.ctx).unwrap(),
                i2.download(&g.ctx).unwrap(),
            );
            assert_eq!(got.0, u.download(&g.ctx).unwrap(), "{}", name("uniform"));
            match &want {
                None => want = Some(got),
                Some(w) => assert!(w == &got, "{}: another structure", name("builds")),
            }
        }
    }
    g.assert_clean();
}
