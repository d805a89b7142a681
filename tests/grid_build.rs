//! The GPU grid equals the CPU grid: parameters, and the set of triangles in every cell.

mod common;
use common::*;
use gridray::grid::{build_cpu, build_cpu_with, params_for_bounds, TriLayout, DEFAULT_MAX_CELLS};
use gridray::scene::{cornell_room, Scene};

fn check(scene: &Scene) {
    let g = gpu();
    // With the gather pass (off by default), so that its output is checked too.
    let gs = gridray::grid::GpuScene::upload(&g.ctx, scene).unwrap();
    let opts = gridray::grid::BuildOptions {
        triangles: TriLayout::ByReference,
        ..Default::default()
    };
    let (grid, _) = g.kernels.build(&g.ctx, &gs, &opts).unwrap();
    let p = grid.params;
    let (lo, hi) = scene.bounds();
    // Bounds are a min/max reduction: exact.
    assert_eq!(
        [p.bmin[0], p.bmin[1], p.bmin[2]],
        lo.to_array(),
        "{}: box minimum",
        scene.name
    );
    assert_eq!(
        [p.bmax[0], p.bmax[1], p.bmax[2]],
        hi.to_array(),
        "{}: box maximum",
        scene.name
    );
    // Resolution: same rule on both sides.
    let cpu_params = params_for_bounds(
        lo,
        hi,
        scene.triangle_count() as u32,
        5.0,
        DEFAULT_MAX_CELLS.min((g.ctx.max_binding_bytes() / 8) as u32),
    );
    assert_eq!(p.res, cpu_params.res, "{}: resolution", scene.name);
    for a in 0..3 {
        let rel = |x: f32, y: f32| (x - y).abs() <= 4.0 * f32::EPSILON * x.abs().max(y.abs());
        assert!(
            rel(p.inv_cell[a], cpu_params.inv_cell[a]),
            "{}: inverse cell size {a}",
            scene.name
        );
        assert!(
            rel(p.cell[a], cpu_params.cell[a]),
            "{}: cell size {a}",
            scene.name
        );
    }
    // Cell contents, built on the CPU from the GPU's parameters.
    let gpu_grid = grid.download(&g.ctx).unwrap();
    let cpu = build_cpu_with(scene, p);
    assert_eq!(
        p.total_refs(),
        cpu.refs.len() as u64,
        "{}: reference count",
        scene.name
    );
    assert_eq!(
        p.refs[2], cpu.params.refs[2],
        "{}: largest per-triangle count",
        scene.name
    );
    assert_eq!(gpu_grid.cells.len(), cpu.cells.len());
    for c in 0..cpu.cells.len() {
        let mut a = gpu_grid.cell(c).to_vec();
        let mut b = cpu.cell(c).to_vec();
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b, "{}: cell {c}", scene.name);
    }
    // Every triangle is somewhere, and the structure's size is what it holds: cells, references
    // and each reference's triangle in reference order.
    assert!(cpu.refs.len() >= scene.triangle_count());
    assert_eq!(
        grid.memory_bytes(),
        (cpu.cells.len() * 8 + cpu.refs.len() * 4 + size_of::<gridray::grid::GridParams>()) as u64
            + cpu.refs.len() as u64 * gridray::grid::GATHERED_BYTES
    );
    // The gathered triangles are each reference's triangle, bit for bit, in reference order.
    let record = |tris: &[u32], r: usize, t: u32, what: &str| {
        let w = &tris[12 * r..12 * r + 12];
        assert_eq!(w[3], t, "{}: {what} {r}'s triangle id", scene.name);
        for (k, &vi) in scene.indices[t as usize].iter().enumerate() {
            let want = scene.positions[vi as usize].map(f32::to_bits);
            assert_eq!(
                w[4 * k..4 * k + 3],
                want,
                "{}: {what} {r}, vertex {k}",
                scene.name
            );
        }
    };
    let gathered = grid.tris.as_ref().expect("gathered");
    assert_eq!(gathered.layout, TriLayout::ByReference);
    let tris: Vec<u32> = g.ctx.read_pod(&gathered.buf).unwrap();
    assert_eq!(tris.len(), gpu_grid.refs.len() * 12, "{}", scene.name);
    for (r, &t) in gpu_grid.refs.iter().enumerate() {
        record(&tris, r, t, "reference");
    }
    // Copied per triangle: every triangle once, in triangle order, and 48 bytes per triangle in
    // the structure's size instead of per reference.
    let opts = gridray::grid::BuildOptions {
        triangles: TriLayout::ByTriangle,
        ..Default::default()
    };
    let (by_tri, _) = g.kernels.build(&g.ctx, &gs, &opts).unwrap();
    let gathered = by_tri.tris.as_ref().expect("gathered");
    assert_eq!(gathered.layout, TriLayout::ByTriangle);
    assert_eq!(
        by_tri.memory_bytes(),
        (cpu.cells.len() * 8 + cpu.refs.len() * 4 + size_of::<gridray::grid::GridParams>()) as u64
            + scene.triangle_count() as u64 * gridray::grid::GATHERED_BYTES
    );
    let tris: Vec<u32> = g.ctx.read_pod(&gathered.buf).unwrap();
    assert_eq!(tris.len(), scene.triangle_count() * 12, "{}", scene.name);
    for t in 0..scene.triangle_count() {
        record(&tris, t, t as u32, "triangle");
    }
    g.assert_clean();
}

#[test]
fn default_scene() {
    check(&cornell_room());
}

#[test]
fn random_soup() {
    check(&soup(3000, 0.08, 1));
}

#[test]
fn soup_with_large_triangles() {
    check(&soup(200, 0.9, 2));
}

#[test]
fn flat_scene() {
    let s = flat(500, 3);
    check(&s);
    let cpu = build_cpu(&s, 5.0, DEFAULT_MAX_CELLS);
    assert_eq!(cpu.params.res[2], 1, "a flat axis gets one cell");
    assert!(cpu.params.cells() > 1);
}

#[test]
fn single_triangle() {
    check(&single());
}

#[test]
fn cell_cap_limits_resolution() {
    let s = soup(2000, 0.05, 4);
    let g = gpu();
    let gs = gridray::grid::GpuScene::upload(&g.ctx, &s).unwrap();
    let opts = gridray::grid::BuildOptions {
        density: 5.0,
        max_cells: 1000,
        workgroup: 256,
        triangles: TriLayout::Indexed,
        ..Default::default()
    };
    let (grid, _) = g.kernels.build(&g.ctx, &gs, &opts).unwrap();
    assert!(grid.params.cells() <= 1000);
    assert!(grid.params.clamped());
    let cpu = build_cpu_with(&s, grid.params);
    let gg = grid.download(&g.ctx).unwrap();
    assert_eq!(gg.cells, cpu.cells);
    assert_eq!(gg.refs, cpu.refs);
    g.assert_clean();
}

#[test]
fn resolution_rule() {
    use glam::Vec3;
    use gridray::grid::resolution;
    // A cube with P triangles gets about k*P cells.
    let (n, clamped) = resolution(Vec3::splat(2.0), 1000, 5.0, 1 << 26);
    assert!(!clamped);
    assert_eq!(n.x, 17);
    assert_eq!((n.x, n.y), (n.y, n.z));
    // A flat square: one cell in z, the rest shared by x and y.
    let (n, _) = resolution(Vec3::new(1.0, 1.0, 0.0), 20, 5.0, 1 << 26);
    assert_eq!((n.x, n.y, n.z), (10, 10, 1));
    // A point: one cell.
    let (n, _) = resolution(Vec3::ZERO, 5, 5.0, 1 << 26);
    assert_eq!((n.x, n.y, n.z), (1, 1, 1));
    // A thin slab drops to the 2D rule continuously.
    let (n, _) = resolution(Vec3::new(1.0, 1.0, 1e-3), 20, 5.0, 1 << 26);
    assert_eq!((n.x, n.y, n.z), (10, 10, 1));
    // The cap holds.
    let (n, clamped) = resolution(Vec3::ONE, 1_000_000, 5.0, 1000);
    assert!(clamped && n.x * n.y * n.z <= 1000);
}
