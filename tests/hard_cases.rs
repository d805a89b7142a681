//! The hard cases, each built in code with a float64 reference: closed meshes far from the origin
//! and tiny, rays aimed exactly at vertices and edges, integer-grid planes hit by axis-parallel rays
//! with +0.0 and -0.0 components, flat scenes, a tiny mesh in a huge box, long thin triangles, tmin/tmax
//! windows, a far big triangle seen early with a near small one later, degenerate triangles, rays on
//! box faces and corners, invalid rays, a single triangle.
//!
//! Every case runs over every structure (uniform, two-level and irregular grid, the last also with
//! sub-grids nearly everywhere), on the GPU (plain and
//! subgroup traversal) and on the CPU mirror, with the
//! watertight test, and checks: no false miss on a ray the reference hits (rays aimed at the open
//! boundary of a surface are exempt: either answer is right there), no false hit, the triangle among
//! the reference's tied candidates, and t within the stated tolerance. Moeller-Trumbore is run on the
//! same rays and its escapes are printed, not asserted.

mod common;
use common::*;
use glam::Vec3;
use gridray::grid::two_level::TwoLevelOptions;
use gridray::scene::Scene;
use gridray::traverse::{
    all_hits_f64, plane_crossing_f64, trace_cpu_structure_all, Accel, CpuStructure, Hit,
    Intersector, Query, Ray, TraceMode, TraceOptions,
};
use rand::Rng;

/// Relative tolerance on t, plus an absolute one for the float spacing of the coordinates involved.
const T_REL: f64 = 2e-5;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Expect {
    /// Compare with the reference exactly: hit where it hits, miss where it misses.
    Reference,
    /// Aimed at an open boundary: a miss is acceptable; a hit must match the reference's candidates.
    Boundary,
}

struct Case {
    name: &'static str,
    scene: Scene,
    rays: Vec<Ray>,
    expect: Vec<Expect>,
}

impl Case {
    fn new(name: &'static str, scene: Scene) -> Case {
        Case {
            name,
            scene,
            rays: Vec::new(),
            expect: Vec::new(),
        }
    }
    fn ray(&mut self, o: Vec3, d: Vec3, tmin: f32, tmax: f32, e: Expect) {
        self.rays.push(Ray {
            origin: o.to_array(),
            tmin,
            dir: d.to_array(),
            tmax,
        });
        self.expect.push(e);
    }
    fn aim(&mut self, o: Vec3, target: Vec3, e: Expect) {
        self.ray(o, target - o, 0.0, f32::INFINITY, e);
    }
}

fn scene_magnitude(s: &Scene) -> f64 {
    s.positions
        .iter()
        .flat_map(|p| p.iter())
        .map(|c| c.abs() as f64)
        .fold(0.0, f64::max)
}

/// Where the ray meets triangle `tri`'s plane in float64: (t, smallest barycentric, incidence
/// cosine, longest edge over twice the area), or None when edge-on or degenerate.
fn plane_hit(s: &Scene, tri: u32, r: &Ray) -> Option<(f64, f64, f64, f64)> {
    plane_crossing_f64(s, tri, r).map(|c| (c.t, c.min_bary, c.cos, 1.0 / c.height))
}

/// Checks one backend's hits; returns (must-hit rays, false misses).
///
/// Tolerances: positions carry the float spacing of the largest coordinate involved (64 ulps);
/// turned into t and barycentric slack and divided by the cosine of the incidence angle, so grazing
/// hits get the slack their conditioning needs. A hit is right when its triangle really lies on the
/// ray within that slack at that t and no reference hit is clearly nearer; a ray the reference hits
/// robustly (away from every edge) or that the case marks as must-hit may not miss.
fn check(case: &Case, hits: &[Hit], what: &str) -> (usize, usize) {
    let mag = scene_magnitude(&case.scene);
    let (mut must, mut missed) = (0, 0);
    for (i, (r, h)) in case.rays.iter().zip(hits).enumerate() {
        let all = all_hits_f64(&case.scene, r);
        let dlen = Vec3::from(r.dir).length() as f64;
        let omag = r.origin.iter().map(|c| c.abs() as f64).fold(0.0, f64::max);
        let pos_tol = 64.0 * f32::EPSILON as f64 * (mag + omag);
        let t_tol =
            |t: f64, cos: f64| (T_REL * t.abs() + pos_tol / dlen.max(1e-30)) / cos.max(1e-3);
        let ctx = || {
            format!(
                "{}/{what}: ray {i} {r:?} got {h:?}, reference {:?}",
                case.name,
                &all[..all.len().min(4)]
            )
        };
        if h.is_hit() {
            let Some((t, min_bary, cos, shape)) = plane_hit(&case.scene, h.id, r) else {
                panic!("hit on an edge-on or degenerate triangle: {}", ctx());
            };
            let tol = t_tol(t, cos);
            let bary_tol = pos_tol * shape / cos.max(1e-3) + 1e-6;
            assert!(
                min_bary >= -bary_tol,
                "false hit: the ray passes outside triangle {} (barycentric {min_bary:.3e}): {}",
                h.id,
                ctx()
            );
            assert!(
                (h.t as f64 - t).abs() <= tol,
                "t off by {:.3e} (tolerance {tol:.1e}): {}",
                (h.t as f64 - t).abs(),
                ctx()
            );
            assert!(
                t >= r.tmin as f64 - tol && t <= r.tmax as f64 + tol,
                "hit outside [tmin, tmax]: {}",
                ctx()
            );
            if let Some(best) = all.first() {
                assert!(h.t as f64 <= best.t + tol, "not the closest hit: {}", ctx());
            }
        } else if let Some(best) = all.first() {
            let robust = plane_hit(&case.scene, best.id, r)
                .map(|(t, min_bary, cos, shape)| {
                    let tol = t_tol(t, cos);
                    min_bary > 2.0 * (pos_tol * shape / cos.max(1e-3) + 1e-6)
                        && t > r.tmin as f64 + tol
                        && t < r.tmax as f64 - tol
                })
                .unwrap_or(false);
            if case.expect[i] == Expect::Reference || robust {
                must += 1;
                missed += 1;
                eprintln!("false miss: {}", ctx());
            }
        } else if case.expect[i] == Expect::Reference {
            must += 1;
        }
        if h.is_hit() && (case.expect[i] == Expect::Reference) {
            must += 1;
        }
    }
    (must, missed)
}

fn run(case: &Case) {
    run_expecting_mt_escapes(case, false);
}

/// `mt_escapes`: the case is hard enough that Moeller-Trumbore must let some must-hit ray through
/// (shows that the suite can tell a watertight test from one that is not).
fn run_expecting_mt_escapes(case: &Case, mt_escapes: bool) {
    assert_eq!(case.rays.len(), case.expect.len());
    let mut g = gpu();
    let (gs, grid) = g.build(&case.scene);
    let cpu_grid = grid.download(&g.ctx).unwrap();
    let (_, two) = g.build_two_level(&case.scene);
    let cpu_two = two.download(&g.ctx).unwrap();
    // The two-level grid keeping every spanning triangle it may (up to the largest list), so that
    // the cases' walls, planes and huge triangles are tested from the list before the walk.
    let (_, span) = g.build_two_level_opts(
        &case.scene,
        &TwoLevelOptions {
            spanning: gridray::grid::two_level::MAX_SPANNING,
            ..two_level_options(
                gridray::grid::two_level::DEFAULT_TOP_DENSITY,
                gridray::grid::two_level::DEFAULT_LEAF_DENSITY,
            )
        },
    );
    let cpu_span = span.download(&g.ctx).unwrap();
    eprintln!(
        "{}: {} spanning triangles kept ({} spanned)",
        case.name,
        cpu_span.spanning.len(),
        cpu_span.params.span[1]
    );
    let (_, irr, _) = g.build_irregular_with(
        &case.scene,
        gridray::grid::two_level::DEFAULT_TOP_DENSITY,
        gridray::grid::two_level::DEFAULT_LEAF_DENSITY,
        Default::default(),
    );
    let cpu_irr = irr.download(&g.ctx).unwrap();
    // The irregular grid with a sub-grid in nearly every cell that holds two or more triangles,
    // so the cases' rays walk sub-grids.
    let (_, subs, _) = g.build_irregular_with(
        &case.scene,
        gridray::grid::two_level::DEFAULT_TOP_DENSITY,
        gridray::grid::two_level::DEFAULT_LEAF_DENSITY,
        gridray::grid::irregular::IrregularOptions {
            sub_min: 2,
            sub_density: 64.0,
            ..Default::default()
        },
    );
    let cpu_subs = subs.download(&g.ctx).unwrap();
    for intersector in [Intersector::Watertight, Intersector::Mt] {
        let mut results = Vec::new();
        let q = Query {
            intersector,
            any_hit: false,
        };
        // Every structure: the uniform, two-level and irregular grids, on the GPU in both
        // launches and on the CPU mirror.
        for (structure, accel, cpu) in [
            (
                "uniform",
                Accel::from(&grid),
                CpuStructure::Uniform(&cpu_grid),
            ),
            (
                "two-level",
                Accel::from(&two),
                CpuStructure::TwoLevel(&cpu_two),
            ),
            (
                "two-level, every spanning triangle",
                Accel::from(&span),
                CpuStructure::TwoLevel(&cpu_span),
            ),
            (
                "irregular",
                Accel::from(&irr),
                CpuStructure::Irregular(&cpu_irr),
            ),
            (
                "irregular with sub-grids",
                Accel::from(&subs),
                CpuStructure::Irregular(&cpu_subs),
            ),
        ] {
            for mode in [TraceMode::Plain, TraceMode::Subgroup] {
                let opts = TraceOptions {
                    mode,
                    intersector,
                    persistent_groups: 4,
                    ..Default::default()
                };
                let Gpu { ctx, tracer, .. } = &mut *g;
                let hits = tracer
                    .trace_rays(ctx, &gs, accel, &case.rays, &opts)
                    .unwrap()
                    .hits;
                results.push((format!("{structure} gpu {mode:?} {intersector:?}"), hits));
            }
            let hits = trace_cpu_structure_all(&case.scene, cpu, &case.rays, q);
            results.push((format!("{structure} cpu {intersector:?}"), hits));
        }
        for (what, hits) in &results {
            if intersector == Intersector::Watertight {
                let (must, missed) = check(case, hits, what);
                assert_eq!(
                    missed, 0,
                    "{}/{what}: {missed} of {must} must-hit rays escaped",
                    case.name
                );
            } else {
                let misses = case
                    .rays
                    .iter()
                    .zip(hits)
                    .zip(&case.expect)
                    .filter(|((r, h), e)| {
                        **e == Expect::Reference
                            && !h.is_hit()
                            && !all_hits_f64(&case.scene, r).is_empty()
                    })
                    .count();
                println!(
                    "{}: {what} false misses {misses} of {}",
                    case.name,
                    case.rays.len()
                );
                if mt_escapes {
                    assert!(
                        misses > 0,
                        "{}: {what} let no ray escape; the case is not hard",
                        case.name
                    );
                }
            }
        }
    }
    g.assert_clean();
}

/// Rays from the centre of a closed mesh at every vertex and every edge midpoint: none may escape.
fn closed_mesh_case(name: &'static str, centre: [f64; 3], radius: f64) -> Case {
    let scene = icosphere(centre, radius, 3);
    let mut case = Case::new(name, scene.clone());
    let o = Vec3::new(centre[0] as f32, centre[1] as f32, centre[2] as f32);
    for p in &scene.positions {
        case.aim(o, Vec3::from(*p), Expect::Reference);
    }
    for t in &scene.indices {
        for e in 0..3 {
            let (a, b) = (
                Vec3::from(scene.positions[t[e] as usize]),
                Vec3::from(scene.positions[t[(e + 1) % 3] as usize]),
            );
            case.aim(o, (a + b) * 0.5, Expect::Reference);
        }
    }
    // And from off-centre interior points.
    let mut r = rng(7);
    for _ in 0..500 {
        let off = Vec3::new(
            r.gen_range(-0.5..0.5),
            r.gen_range(-0.5..0.5),
            r.gen_range(-0.5..0.5),
        ) * radius as f32;
        let v = Vec3::from(scene.positions[r.gen_range(0..scene.positions.len())]);
        case.aim(o + off, v, Expect::Reference);
    }
    case
}

#[test]
fn closed_mesh_far_from_origin() {
    run_expecting_mt_escapes(
        &closed_mesh_case("far sphere", [148376.0, 1234.0, -223423.0], 100.0),
        true,
    );
}

#[test]
fn closed_mesh_tiny() {
    run_expecting_mt_escapes(
        &closed_mesh_case("tiny sphere", [0.25, -0.5, 0.125], 1e-3),
        true,
    );
}

/// A z = 0 plane triangulated on the integer grid, hit by axis-parallel rays through its vertices,
/// edge midpoints and cell centres, with +0.0 and -0.0 direction components and origins on cell planes.
#[test]
fn integer_grid_plane_axis_parallel() {
    let n = 8;
    let mut scene = Scene {
        name: "grid plane".into(),
        ..Default::default()
    };
    for j in 0..=n {
        for i in 0..=n {
            scene.positions.push([i as f32, j as f32, 0.0]);
        }
    }
    let at = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            scene
                .indices
                .push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            scene
                .indices
                .push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    let mut case = Case::new("grid plane", scene);
    for j in 0..=2 * n {
        for i in 0..=2 * n {
            let (x, y) = (i as f32 * 0.5, j as f32 * 0.5);
            let boundary = i == 0 || j == 0 || i == 2 * n || j == 2 * n;
            let e = if boundary {
                Expect::Boundary
            } else {
                Expect::Reference
            };
            for zero in [0.0f32, -0.0] {
                case.ray(
                    Vec3::new(x, y, 3.0),
                    Vec3::new(zero, zero, -1.0),
                    0.0,
                    f32::INFINITY,
                    e,
                );
                case.ray(
                    Vec3::new(x, y, -2.0),
                    Vec3::new(zero, zero, 2.0),
                    0.0,
                    f32::INFINITY,
                    e,
                );
                // Starting exactly on the plane: t = 0 is inside [0, inf).
                case.ray(
                    Vec3::new(x, y, 0.0),
                    Vec3::new(zero, zero, 1.0),
                    0.0,
                    f32::INFINITY,
                    e,
                );
            }
        }
    }
    // Rays lying in the plane (edge-on: no hit, and no hang), along grid lines and diagonals.
    for k in 0..=n {
        case.ray(
            Vec3::new(-1.0, k as f32, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            0.0,
            f32::INFINITY,
            Expect::Reference,
        );
        case.ray(
            Vec3::new(k as f32, -1.0, 0.0),
            Vec3::new(-0.0, 1.0, 0.0),
            0.0,
            f32::INFINITY,
            Expect::Reference,
        );
        case.ray(
            Vec3::new(-1.0, -1.0 + k as f32, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            0.0,
            f32::INFINITY,
            Expect::Reference,
        );
    }
    run(&case);
}

/// A flat scene (the grid box has zero thickness) hit from both sides at many angles.
#[test]
fn flat_zero_thickness_box() {
    let scene = flat(400, 40);
    let mut case = Case::new("flat", scene.clone());
    let mut r = rng(41);
    for t in 0..scene.triangle_count() {
        let [a, b, c] = scene.triangle(t);
        let centroid = (a + b + c) / 3.0;
        let side = if t % 2 == 0 { 1.0 } else { -1.0 };
        let o = centroid
            + Vec3::new(
                r.gen_range(-0.3..0.3),
                r.gen_range(-0.3..0.3),
                side * r.gen_range(0.01..1.0),
            );
        case.aim(o, centroid, Expect::Reference);
    }
    run(&case);
}

/// A small dense closed mesh inside a huge box (two far triangles stretch the grid), seen from far away.
#[test]
fn tiny_dense_mesh_in_huge_box() {
    let mut scene = icosphere([0.0, 0.0, 0.0], 0.01, 3);
    let far = Scene {
        positions: vec![
            [-1e4, -1e4, -1e4],
            [-1e4 + 1.0, -1e4, -1e4],
            [-1e4, -1e4 + 1.0, -1e4],
            [1e4, 1e4, 1e4],
            [1e4 - 1.0, 1e4, 1e4],
            [1e4, 1e4 - 1.0, 1e4],
        ],
        indices: vec![[0, 1, 2], [3, 4, 5]],
        ..Default::default()
    };
    merge(&mut scene, &far);
    let mut case = Case::new("tiny in huge", scene.clone());
    let mut r = rng(50);
    for v in scene.positions.iter().take(scene.positions.len() - 6) {
        // From outside, within about 45 degrees of the outward normal at the vertex, so the ray
        // enters the sphere there rather than grazing it (a tangent ray may rightly miss).
        let p = Vec3::from(*v);
        let jitter = Vec3::new(
            r.gen_range(-0.4..0.4),
            r.gen_range(-0.4..0.4),
            r.gen_range(-0.4..0.4),
        );
        let dir = (p.normalize() + jitter).normalize();
        let o = p + dir * 50.0;
        case.aim(o, p, Expect::Reference);
        // And from inside.
        case.aim(Vec3::ZERO, p, Expect::Reference);
    }
    run(&case);
}

/// Small dense spheres in a large box, seen from its far corners: the leaf walks run in their top
/// cell's frame with an insertion pad sized from the cell, not from the distance the rays came
/// (about 170 units, 17,000 sphere radii) or the box's coordinates. One sphere is centred on the
/// origin, where top-cell planes of the symmetric box meet, so its triangles straddle several top
/// cells; the other lies inside one. Rays from the corners at vertices, edge midpoints and random
/// points of the spheres, and from each sphere's centre at its vertices.
#[test]
fn small_spheres_seen_from_far_corners() {
    let case = small_spheres_case();
    // The spheres' cells hold most references: the structure walks them in their cells' frames.
    let g = gpu();
    let (_, two) = g.build_two_level(&case.scene);
    assert!(two.level2.cell_frames(&two.params));
    drop(g);
    run(&case);
}

fn small_spheres_case() -> Case {
    let mut scene = icosphere([0.0, 0.0, 0.0], 0.01, 4);
    let off = icosphere([21.37, -13.61, 7.93], 0.004, 3);
    merge(&mut scene, &off);
    let mut walls = Scene::default();
    gridray::scene::procedural::box_walls(&mut walls, 100.0);
    merge(&mut scene, &walls);
    let mut case = Case::new("small spheres, far corners", scene.clone());
    let mut r = rng(51);
    // A point near the corner of the box on the side the surface at `p` faces (the outward
    // normal's octant), so the ray meets the sphere at least 54 degrees from grazing: a ray along
    // the silhouette may rightly miss, its sliver lost to the rounding of coordinates 170 away.
    let corner = |r: &mut rand::rngs::SmallRng, n: Vec3| {
        let s = |x: f32| if x >= 0.0 { 1.0 } else { -1.0 };
        Vec3::new(
            s(n.x) * r.gen_range(80.0..99.0),
            s(n.y) * r.gen_range(80.0..99.0),
            s(n.z) * r.gen_range(80.0..99.0),
        )
    };
    for (sphere, centre, step) in [
        (0usize, Vec3::ZERO, 6usize),
        (1, Vec3::new(21.37, -13.61, 7.93), 3),
    ] {
        let tris: Vec<[u32; 3]> = scene
            .indices
            .iter()
            .copied()
            .filter(|t| {
                let p = Vec3::from(scene.positions[t[0] as usize]);
                (p - centre).length() < 0.02
            })
            .collect();
        assert!(!tris.is_empty(), "sphere {sphere}");
        let verts: Vec<Vec3> = tris
            .iter()
            .flat_map(|t| t.iter().map(|&i| Vec3::from(scene.positions[i as usize])))
            .collect();
        for v in verts.iter().step_by(3 * step) {
            let o = corner(&mut r, *v - centre);
            case.aim(o, *v, Expect::Reference);
            case.aim(centre, *v, Expect::Reference);
        }
        for t in tris.iter().step_by(step) {
            let p = |k: usize| Vec3::from(scene.positions[t[k] as usize]);
            let mid = (p(0) + p(1)) * 0.5;
            let o = corner(&mut r, mid - centre);
            case.aim(o, mid, Expect::Reference);
            let (a, b) = (r.gen_range(0.0..1.0f32), r.gen_range(0.0..1.0f32));
            let (a, b) = if a + b > 1.0 {
                (1.0 - a, 1.0 - b)
            } else {
                (a, b)
            };
            let q = p(0) + (p(1) - p(0)) * a + (p(2) - p(0)) * b;
            let o = corner(&mut r, q - centre);
            case.aim(o, q, Expect::Reference);
        }
    }
    case
}

/// Long thin triangles crossing the whole grid, hit at random points along their length.
#[test]
fn long_thin_triangles() {
    let mut scene = Scene {
        name: "slivers".into(),
        ..Default::default()
    };
    let mut r = rng(60);
    for _ in 0..60 {
        let a = Vec3::new(r.gen(), r.gen(), r.gen()) * 0.1;
        let b = Vec3::ONE - Vec3::new(r.gen(), r.gen(), r.gen()) * 0.1;
        let w = Vec3::new(
            r.gen_range(-1.0..1.0),
            r.gen_range(-1.0..1.0),
            r.gen_range(-1.0..1.0),
        ) * 0.01;
        let base = scene.positions.len() as u32;
        scene
            .positions
            .extend([a.to_array(), b.to_array(), (a + w).to_array()]);
        scene.indices.push([base, base + 1, base + 2]);
    }
    merge(&mut scene, &soup(300, 0.05, 61));
    let mut case = Case::new("slivers", scene.clone());
    for t in 0..60 {
        let [a, b, c] = scene.triangle(t);
        for _ in 0..20 {
            let (s, q) = (r.gen::<f32>(), r.gen::<f32>() * 0.5);
            let p = a + (b - a) * s * (1.0 - q) + (c - a) * q * (1.0 - s);
            let o = Vec3::new(
                r.gen_range(-0.5..1.5),
                r.gen_range(-0.5..1.5),
                r.gen_range(-0.5..1.5),
            );
            case.aim(o, p, Expect::Reference);
        }
    }
    run(&case);
}

/// A random soup traced with random tmin/tmax windows: only hits inside the window count.
#[test]
fn soup_with_intervals() {
    let scene = soup(1500, 0.1, 70);
    let mut case = Case::new("soup windows", scene.clone());
    let mut r = rng(71);
    for _ in 0..3000 {
        let o = Vec3::new(
            r.gen_range(-0.2..1.2),
            r.gen_range(-0.2..1.2),
            r.gen_range(-0.2..1.2),
        );
        let d = Vec3::new(
            r.gen_range(-1.0..1.0),
            r.gen_range(-1.0..1.0),
            r.gen_range(-1.0..1.0),
        );
        let tmin = r.gen_range(0.0..0.6);
        let tmax = tmin + r.gen_range(0.0..0.8);
        case.ray(o, d, tmin, tmax, Expect::Boundary);
        case.ray(o, d, 0.0, f32::INFINITY, Expect::Boundary);
    }
    run(&case);
}

/// A big triangle whose bounding box covers the first cells along the ray, hit far away, and a small
/// triangle nearer that lies in a later cell: the walk must not stop at the big triangle's hit.
#[test]
fn far_big_triangle_seen_early() {
    let mut scene = soup(500, 0.02, 80); // gives the grid a fine resolution
    let big = Scene {
        positions: vec![[0.0, -2.0, -2.0], [1.0, -2.0, 3.0], [1.0, 3.0, -2.0]],
        indices: vec![[0, 1, 2]],
        ..Default::default()
    };
    merge(&mut scene, &big);
    let small_at = 0.55f32;
    let small = Scene {
        positions: vec![
            [small_at, 0.3, 0.3],
            [small_at, 0.7, 0.3],
            [small_at, 0.3, 0.7],
        ],
        indices: vec![[0, 1, 2]],
        ..Default::default()
    };
    merge(&mut scene, &small);
    let mut case = Case::new("far big triangle", scene);
    let mut r = rng(81);
    for _ in 0..400 {
        let (y, z) = (r.gen_range(0.32..0.5), r.gen_range(0.32..0.5));
        case.aim(
            Vec3::new(-0.5, y, z),
            Vec3::new(1.0, y, z),
            Expect::Reference,
        );
        case.aim(
            Vec3::new(0.05, y, z),
            Vec3::new(1.0, y, z),
            Expect::Reference,
        );
    }
    run(&case);
}

/// Degenerate triangles (collinear, repeated vertices, a point) among real ones never hit, and the
/// real ones behind them are still found.
#[test]
fn degenerate_triangles_mixed() {
    let mut scene = soup(300, 0.1, 90);
    let real = scene.triangle_count();
    let mut r = rng(91);
    // Coordinates on a 1/256 grid, so that the midpoint of two of them is exactly representable
    // and (a, b, midpoint) is exactly collinear in float.
    let dyadic = |r: &mut rand::rngs::SmallRng| {
        Vec3::new(
            r.gen_range(0..256) as f32,
            r.gen_range(0..256) as f32,
            r.gen_range(0..256) as f32,
        ) / 256.0
    };
    for _ in 0..300 {
        let a = dyadic(&mut r);
        let b = dyadic(&mut r);
        let base = scene.positions.len() as u32;
        let mid = (a + b) * 0.5;
        scene
            .positions
            .extend([a.to_array(), b.to_array(), mid.to_array()]);
        match r.gen_range(0..3) {
            0 => scene.indices.push([base, base + 1, base + 2]), // collinear
            1 => scene.indices.push([base, base, base + 1]),     // repeated vertex
            _ => scene.indices.push([base + 2, base + 2, base + 2]), // a point
        }
    }
    let mut case = Case::new("degenerate", scene.clone());
    for t in real..scene.triangle_count() {
        let [a, b, _] = scene.triangle(t);
        let o = Vec3::new(r.gen_range(-0.5..1.5), r.gen_range(-0.5..1.5), 2.0);
        case.aim(o, (a + b) * 0.5, Expect::Reference);
        case.aim(o, a, Expect::Reference);
    }
    for t in 0..real {
        let [a, b, c] = scene.triangle(t);
        case.aim(
            Vec3::new(0.5, 0.5, 3.0),
            (a + b + c) / 3.0,
            Expect::Reference,
        );
    }
    run(&case);
    // Degenerate triangles are not in the grid at all.
    let g = gpu();
    let (_, grid) = g.build(&scene);
    let cells = grid.download(&g.ctx).unwrap();
    assert!(
        cells.refs.iter().all(|&t| (t as usize) < real),
        "a degenerate triangle was inserted"
    );
}

/// Rays that start exactly on the grid box's faces, edges and corners, going in, out and along.
#[test]
fn rays_on_box_faces_and_corners() {
    let scene = icosphere([0.5, 0.5, 0.5], 0.5, 2); // touches all six faces of its box
    let (lo, hi) = scene.bounds();
    let mut case = Case::new("box faces", scene.clone());
    let mut r = rng(100);
    let corners: Vec<Vec3> = (0..8)
        .map(|k| {
            Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            )
        })
        .collect();
    let centre = (lo + hi) * 0.5;
    for c in &corners {
        case.aim(*c, centre, Expect::Reference);
        case.ray(*c, *c - centre, 0.0, f32::INFINITY, Expect::Reference); // pointing out
    }
    for _ in 0..300 {
        let axis = r.gen_range(0..3);
        let mut p = lo + (hi - lo) * Vec3::new(r.gen(), r.gen(), r.gen());
        p[axis] = if r.gen() { lo[axis] } else { hi[axis] };
        let target = lo + (hi - lo) * Vec3::new(r.gen(), r.gen(), r.gen());
        case.aim(p, target, Expect::Boundary);
        // Along the face.
        let mut d = Vec3::new(
            r.gen_range(-1.0..1.0),
            r.gen_range(-1.0..1.0),
            r.gen_range(-1.0..1.0),
        );
        d[axis] = 0.0;
        case.ray(p, d, 0.0, f32::INFINITY, Expect::Boundary);
    }
    run(&case);
}

/// NaN, inf, zero-direction and inactive rays are misses and do not hang; valid rays among them
/// still hit.
#[test]
fn invalid_and_inactive_rays() {
    let scene = icosphere([0.0, 0.0, 0.0], 1.0, 2);
    let mut case = Case::new("invalid", scene);
    let (nan, inf) = (f32::NAN, f32::INFINITY);
    let o = Vec3::new(0.0, 0.0, -5.0);
    let d = Vec3::Z;
    for (oo, dd, tmin, tmax) in [
        (Vec3::new(nan, 0.0, -5.0), d, 0.0, inf),
        (o, Vec3::new(0.0, nan, 1.0), 0.0, inf),
        (Vec3::new(0.0, -inf, -5.0), d, 0.0, inf),
        (o, Vec3::new(inf, 0.0, 1.0), 0.0, inf),
        (o, Vec3::ZERO, 0.0, inf),
        (o, Vec3::splat(-0.0), 0.0, inf),
        (o, d, 3.0, 2.0),
        (o, d, nan, inf),
        (o, d, 0.0, nan),
        (o, d, inf, inf),
        (o, d, 0.0, 3.9), // ends before the sphere at t = 4
        (o, d, 0.0, inf), // valid: hits at t = 4
        (o, d, 4.5, inf), // valid: the far side at t = 6
    ] {
        case.ray(oo, dd, tmin, tmax, Expect::Reference);
    }
    run(&case);
}

/// A single triangle: rays at its vertices and edges (boundary), its centre and near misses.
#[test]
fn single_triangle_scene() {
    let scene = single();
    let [a, b, c] = scene.triangle(0);
    let mut case = Case::new("single", scene);
    let o = Vec3::new(0.3, 0.3, 2.0);
    for p in [a, b, c, (a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5] {
        case.aim(o, p, Expect::Boundary);
    }
    case.aim(o, (a + b + c) / 3.0, Expect::Reference);
    case.aim(
        o,
        (a + b + c) / 3.0 + Vec3::new(3.0, 3.0, 0.0),
        Expect::Reference,
    );
    run(&case);
}

/// Rays on one line give one answer wherever their origin sits on it: axis-parallel lines (exact
/// at any distance) into the room from 10 to 1e30 units away, and diagonal ones from exactly
/// representable points up to 2^16 lengths away (the room is in 1/64 steps; 3 * 2^16 fits 24 bits).
#[test]
fn far_origins_on_one_line() {
    let scene = gridray::scene::cornell_room();
    let (lo, hi) = scene.bounds();
    let mut case = Case::new("far origins", scene);
    let mut r = rng(77);
    for _ in 0..12 {
        let p = lo + (hi - lo) * Vec3::new(r.gen(), r.gen(), r.gen());
        for axis in 0..3 {
            for sign in [1.0f32, -1.0] {
                let mut d = Vec3::ZERO;
                d[axis] = sign;
                for dist in [10.0f32, 1e4, 1e8, 1e12, 1e20, 1e30] {
                    let mut o = p;
                    o[axis] = if sign > 0.0 {
                        lo[axis] - dist
                    } else {
                        hi[axis] + dist
                    };
                    case.ray(o, d, 0.0, f32::INFINITY, Expect::Reference);
                }
            }
        }
        let d = Vec3::new(1.0, 2.0, 3.0);
        let q = (p * 64.0).round() / 64.0;
        for k in [4, 8, 12, 16] {
            let s = (1u32 << k) as f32;
            case.ray(q - d * s, d, 0.0, f32::INFINITY, Expect::Reference);
        }
    }
    run(&case);
    // Beyond the reference's checks: every ray of one line hits the same triangle.
    let mut g = gpu();
    let (gs, grid) = g.build(&case.scene);
    let Gpu { ctx, tracer, .. } = &mut *g;
    let hits = tracer
        .trace_rays(ctx, &gs, &grid, &case.rays, &TraceOptions::default())
        .unwrap()
        .hits;
    // Per point: 6 axis-parallel lines of 6 origins each, then one diagonal line of 4.
    for point in hits.chunks(40) {
        for line in point[..36].chunks(6).chain([&point[36..]]) {
            assert!(
                line.iter().all(|h| h.id == line[0].id),
                "one line, several answers: {line:?}"
            );
        }
    }
}

/// Scenes whose coordinates or extents are far beyond the cube root of float's range: products in
/// the intersection test overflow float there, and cell coordinates overflow int.
#[test]
fn huge_extents_and_coordinates() {
    // A unit triangle beside a sliver reaching 1e16 (the insertion pad is then billions of cells).
    let mut s = Scene {
        name: "sliver".into(),
        ..Default::default()
    };
    s.positions = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [5.0, 5.0, 5.0],
        [6.0, 5.0, 5.0],
        [5.0, -1e16, 5.0],
    ];
    s.indices = vec![[0, 1, 2], [3, 4, 5]];
    let mut case = Case::new("sliver to 1e16", s);
    let mut r = rng(5);
    for _ in 0..64 {
        let (u, v): (f32, f32) = (r.gen_range(0.05..0.45), r.gen_range(0.05..0.45));
        case.ray(
            Vec3::new(u, v, 1.0),
            Vec3::new(0.0, 0.0, -1.0),
            0.0,
            f32::INFINITY,
            Expect::Reference,
        );
    }
    run(&case);

    // A closed mesh of unit size with one vertex far away at -3e38.
    let mut s = icosphere([0.0, 0.0, 0.0], 1.0, 2);
    let n = s.positions.len() as u32;
    s.positions
        .extend([[0.0, -3e38, 0.0], [1.0, -3e38, 0.0], [0.0, 5.0, 5.0]]);
    s.indices.push([n, n + 1, n + 2]);
    let mut case = Case::new("vertex at -3e38", s.clone());
    for i in 0..200 {
        let p = Vec3::from(s.positions[(i * 7) % n as usize]);
        let o = p * 4.0 + Vec3::new(0.3, 0.1, 0.2);
        case.aim(o, p * 0.999, Expect::Reference);
    }
    run(&case);

    // Triangles at 1e13 (cubes of coordinates overflow float) and of size 1e15.
    for (name, scale) in [
        ("triangle at 1e13", 1e13f32),
        ("triangle of size 1e15", 1e15),
    ] {
        let mut s = Scene {
            name: name.into(),
            ..Default::default()
        };
        s.positions = vec![
            [-scale, -scale, scale],
            [scale, -scale, scale],
            [0.0, scale, scale],
            [5.0, 5.0, 0.0],
            [6.0, 5.0, 0.0],
            [5.0, 6.0, 0.0],
        ];
        s.indices = vec![[0, 1, 2], [3, 4, 5]];
        let mut case = Case::new(name, s);
        for i in 0..64 {
            let d = Vec3::new(
                ((i % 8) as f32 - 3.5) * 0.05,
                ((i / 8) as f32 - 3.5) * 0.05,
                1.0,
            );
            case.ray(
                Vec3::new(0.0, -scale * 0.25, 1.0),
                d,
                0.0,
                f32::INFINITY,
                Expect::Reference,
            );
        }
        run(&case);
    }
}

/// A scene whose extent overflows float32 is refused, naming the file and why.
#[test]
fn extent_beyond_float_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("huge.obj");
    std::fs::write(&obj, "v -3e38 0 0\nv 3e38 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let err = gridray::scene::load(Some(obj.to_str().unwrap()))
        .expect_err("refused")
        .to_string();
    assert!(
        err.contains("huge.obj") && err.contains("overflows float32"),
        "{err}"
    );
}
