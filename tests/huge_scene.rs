//! Opt-in (`GRIDRAY_BIG_TESTS=1`): a sphere of 12 million triangles, whose index buffer alone is
//! beyond lavapipe's 128 MiB storage-binding limit, built and traced with the device's real limit.

use gridray::grid::GpuScene;
use gridray::scene::procedural::{generate, Family};
use gridray::traverse::{trace_cpu_all, Query, Ray, TraceMode, TraceOptions};

mod common;
use common::*;

#[test]
fn scene_beyond_lavapipes_binding_limit() {
    if std::env::var("GRIDRAY_BIG_TESTS").is_err() {
        println!("skipping: set GRIDRAY_BIG_TESTS=1 to build and trace 12M triangles (minutes on lavapipe)");
        return;
    }
    let scene = generate(Family::Sphere, 12_000_000);
    let mut g = gpu();
    let limit = g.ctx.max_binding_bytes();
    assert!(
        (scene.indices.len() * 12) as u64 > limit,
        "{} bytes of indices, limit {limit}",
        scene.indices.len() * 12
    );
    let gs = GpuScene::upload(&g.ctx, &scene).unwrap();
    let (grid, t) = g.kernels.build(&g.ctx, &gs, &Default::default()).unwrap();
    println!(
        "{} triangles built in {:.1} ms GPU, {} references",
        scene.triangle_count(),
        t.gpu_total_ms,
        grid.params.total_refs()
    );
    let (lo, hi) = scene.bounds();
    let rays: Vec<Ray> = gridray::traverse::raygen::random_rays(lo, hi, 2048, 0.2, 3);
    let cpu = trace_cpu_all(
        &scene,
        &grid.download(&g.ctx).unwrap(),
        &rays,
        Query::default(),
    );
    let Gpu { ctx, tracer, .. } = &mut *g;
    let opts = TraceOptions {
        mode: TraceMode::Plain,
        ..Default::default()
    };
    let hits = tracer
        .trace_rays(ctx, &gs, &grid, &rays, &opts)
        .unwrap()
        .hits;
    assert_eq!(hits, cpu);
    assert!(hits.iter().filter(|h| h.is_hit()).count() > 100);
}
