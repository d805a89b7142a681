//! Scenes beyond one storage binding: the vertices, indices and references are reached through
//! device addresses, so device memory is the only limit. The binding limit gridray plans with is
//! lowered to 1 MiB here (GRIDRAY_MAX_BINDING_BYTES) so that a 200,000-triangle sphere needs several
//! times that in one buffer. tests/huge_scene.rs (opt-in) goes beyond lavapipe's real 128 MiB.

use gridray::grid::GpuScene;
use gridray::measure::Reference;
use gridray::scene::procedural::{generate, Family};
use gridray::traverse::{trace_cpu_all, Query, Ray, TraceMode, TraceOptions};

mod common;
use common::*;

fn check(scene: &gridray::scene::Scene, g: &mut Gpu, rays: usize) {
    let gs = GpuScene::upload(&g.ctx, scene).expect("upload beyond the binding limit");
    let (grid, _) = g
        .kernels
        .build(&g.ctx, &gs, &Default::default())
        .expect("build");
    let limit = g.ctx.max_binding_bytes();
    println!(
        "{}: {} triangles, indices {} bytes, references {} bytes, binding limit {limit}",
        scene.name,
        scene.triangle_count(),
        scene.indices.len() * 12,
        grid.refs.size
    );
    assert!((scene.indices.len() * 12) as u64 > limit && grid.refs.size > limit);
    let (lo, hi) = scene.bounds();
    let rays: Vec<Ray> = gridray::traverse::raygen::random_rays(lo, hi, rays, 0.2, 9);
    let cpu = trace_cpu_all(
        scene,
        &grid.download(&g.ctx).unwrap(),
        &rays,
        Query::default(),
    );
    for mode in [TraceMode::Plain, TraceMode::Subgroup] {
        let opts = TraceOptions {
            mode,
            ..Default::default()
        };
        let Gpu { ctx, tracer, .. } = &mut *g;
        let hits = tracer
            .trace_rays(ctx, &gs, &grid, &rays, &opts)
            .unwrap()
            .hits;
        assert_eq!(hits, cpu, "{mode:?}");
    }
    let acc = Reference::new(scene, &rays, 200).evaluate(scene, &rays, &cpu);
    assert!(
        acc.rays > 150 && acc.false_misses + acc.false_hits + acc.wrong_ids == 0,
        "{acc:?}"
    );
    g.assert_clean();
}

#[test]
fn scene_beyond_one_binding() {
    // Set before this binary's one context is created (this is its only test that opens it).
    std::env::set_var("GRIDRAY_MAX_BINDING_BYTES", "1048576");
    let mut g = gpu();
    check(&generate(Family::Sphere, 200_000), &mut g, 4096);
    if std::env::var("GRIDRAY_BIG_TESTS").is_err() {
        println!(
            "skipping the 128 MiB scene: set GRIDRAY_BIG_TESTS=1 to run it (minutes on lavapipe)"
        );
    }
}
