//! Shared test fixture: one Vulkan context per test binary (validation with synchronisation
//! validation on unless GRIDRAY_VALIDATE=0), scene generators, and a check that no validation
//! message appeared.
#![allow(dead_code)]

use glam::Vec3;
use gridray::grid::irregular::{GpuIrregular, IrregularOptions};
use gridray::grid::two_level::{
    GpuTwoLevel, TwoLevelOptions, DEFAULT_LEAF_DENSITY, DEFAULT_TOP_DENSITY,
};
use gridray::grid::{BuildKernels, BuildOptions, GpuGrid, GpuScene};
use gridray::scene::Scene;
use gridray::traverse::{
    brute_force_f64, Accel, Hit, Intersector, Query, Ray, RefHit, TraceMode, TraceOptions, Tracer,
};
use gridray::vk::{Context, ContextOptions};
use rand::{rngs::SmallRng, Rng, SeedableRng};
use std::sync::{Mutex, MutexGuard, OnceLock};

pub struct Gpu {
    pub ctx: Context,
    pub kernels: BuildKernels,
    pub tracer: Tracer,
}

/// Two-level build options at the given densities, the rest default.
pub fn two_level_options(top_density: f32, leaf_density: f32) -> TwoLevelOptions {
    TwoLevelOptions {
        top: BuildOptions {
            density: top_density,
            ..Default::default()
        },
        leaf_density,
        spanning: gridray::grid::two_level::DEFAULT_SPANNING,
    }
}

impl Gpu {
    pub fn build(&self, scene: &Scene) -> (GpuScene, GpuGrid) {
        let gs = GpuScene::upload(&self.ctx, scene).expect("upload");
        let (g, _) = self
            .kernels
            .build(&self.ctx, &gs, &BuildOptions::default())
            .expect("build");
        (gs, g)
    }

    /// The two-level grid with the default densities.
    pub fn build_two_level(&self, scene: &Scene) -> (GpuScene, GpuTwoLevel) {
        self.build_two_level_with(scene, DEFAULT_TOP_DENSITY, DEFAULT_LEAF_DENSITY)
    }

    pub fn build_two_level_with(
        &self,
        scene: &Scene,
        top_density: f32,
        leaf_density: f32,
    ) -> (GpuScene, GpuTwoLevel) {
        self.build_two_level_opts(scene, &two_level_options(top_density, leaf_density))
    }

    pub fn build_two_level_opts(
        &self,
        scene: &Scene,
        opts: &TwoLevelOptions,
    ) -> (GpuScene, GpuTwoLevel) {
        let gs = GpuScene::upload(&self.ctx, scene).expect("upload");
        let (g, _) = self
            .kernels
            .build_two_level(&self.ctx, &gs, opts)
            .expect("two-level build");
        (gs, g)
    }

    /// The irregular grid over the two-level grid of the given densities.
    pub fn build_irregular_with(
        &self,
        scene: &Scene,
        top_density: f32,
        leaf_density: f32,
        irr: IrregularOptions,
    ) -> (GpuScene, GpuIrregular, gridray::grid::BuildTimings) {
        let gs = GpuScene::upload(&self.ctx, scene).expect("upload");
        let opts = two_level_options(top_density, leaf_density);
        let (g, t) = self
            .kernels
            .build_irregular(&self.ctx, &gs, &opts, &irr)
            .expect("irregular build");
        (gs, g, t)
    }

    /// Fails the test if the validation layer reported anything so far.
    pub fn assert_clean(&self) {
        let msgs = self.ctx.validation_messages();
        assert!(
            msgs.is_empty(),
            "{} validation message(s):\n{}",
            msgs.len(),
            msgs.join("\n")
        );
    }
}

static GPU: OnceLock<Mutex<Gpu>> = OnceLock::new();

/// The shared GPU fixture; tests hold the lock for their whole GPU use (a Vulkan queue and command
/// pool are used from one thread at a time).
pub fn gpu() -> MutexGuard<'static, Gpu> {
    let m = GPU.get_or_init(|| {
        let mut opts = ContextOptions::from_env();
        opts.validate = std::env::var("GRIDRAY_VALIDATE")
            .map(|v| v != "0")
            .unwrap_or(true);
        let ctx = Context::new(&opts)
            .expect("no usable Vulkan device: run scripts/deps.sh (installs lavapipe) first");
        assert!(
            !opts.validate || ctx.validation,
            "validation requested but not active"
        );
        let kernels = BuildKernels::new(&ctx, 256).expect("build kernels");
        Mutex::new(Gpu {
            ctx,
            kernels,
            tracer: Tracer::default(),
        })
    });
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A scene of the shared set (where `bench` finds them: `GRIDRAY_SCENES`, else ../shared/scenes), for
/// the opt-in big tests (GRIDRAY_BIG_TESTS=1); None, with the reason printed, when they are off or
/// the file is absent.
#[allow(dead_code)]
pub fn big_test_scene(rel: &str) -> Option<Scene> {
    if std::env::var("GRIDRAY_BIG_TESTS").as_deref() != Ok("1") {
        println!("skipped: set GRIDRAY_BIG_TESTS=1 to run (builds {rel})");
        return None;
    }
    let Some(dir) = gridray::scene::shared_scene_dir(None) else {
        println!("skipped: no shared scene directory (set GRIDRAY_SCENES)");
        return None;
    };
    let path = dir.join(rel);
    if !path.exists() {
        println!("skipped: {} is absent", path.display());
        return None;
    }
    Some(gridray::scene::load_file(&path).unwrap())
}

pub fn rng(seed: u64) -> SmallRng {
    SmallRng::seed_from_u64(seed)
}

/// `n` random triangles of size up to `size` inside the unit cube.
pub fn soup(n: usize, size: f32, seed: u64) -> Scene {
    let mut r = rng(seed);
    let mut s = Scene {
        name: "soup".into(),
        ..Default::default()
    };
    for t in 0..n {
        let c = [r.gen::<f32>(), r.gen::<f32>(), r.gen::<f32>()];
        for _ in 0..3 {
            s.positions.push([
                c[0] + size * (r.gen::<f32>() - 0.5),
                c[1] + size * (r.gen::<f32>() - 0.5),
                c[2] + size * (r.gen::<f32>() - 0.5),
            ]);
        }
        s.indices
            .push([3 * t as u32, 3 * t as u32 + 1, 3 * t as u32 + 2]);
    }
    s
}

/// A flat scene: a random triangulated height-free patch in the plane z = 0.5.
pub fn flat(n: usize, seed: u64) -> Scene {
    let mut s = soup(n, 0.2, seed);
    for p in &mut s.positions {
        p[2] = 0.5;
    }
    s.name = "flat".into();
    s
}

/// A soup of 400 triangles in the unit cube beside 30 specks (triangles 0.002 across) scattered
/// over three times its extent, most alone in their top cell: leaf blocks of one leaf cell.
pub fn specks() -> Scene {
    let mut s = soup(400, 0.05, 11);
    let mut r = rng(12);
    for _ in 0..30 {
        let c = [
            3.0 * r.gen::<f32>(),
            3.0 * r.gen::<f32>(),
            3.0 * r.gen::<f32>(),
        ];
        let t = s.positions.len() as u32;
        s.positions.push(c);
        s.positions.push([c[0] + 0.002, c[1], c[2] + 0.001]);
        s.positions.push([c[0], c[1] + 0.002, c[2]]);
        s.indices.push([t, t + 1, t + 2]);
    }
    s.name = "specks".into();
    s
}

pub fn single() -> Scene {
    Scene {
        name: "single".into(),
        positions: vec![[0.0, 0.0, 0.0], [1.0, 0.2, 0.1], [0.3, 1.0, -0.4]],
        indices: vec![[0, 1, 2]],
        ..Default::default()
    }
}

/// An icosphere (subdivided icosahedron): closed, every edge shared by two triangles.
pub fn icosphere(centre: [f64; 3], radius: f64, subdivisions: u32) -> Scene {
    use std::collections::HashMap;
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut verts: Vec<[f64; 3]> = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::new();
        for f in &faces {
            let mut m = [0u32; 3];
            for e in 0..3 {
                let (a, b) = (f[e], f[(e + 1) % 3]);
                let key = (a.min(b), a.max(b));
                m[e] = *mid.entry(key).or_insert_with(|| {
                    let (p, q) = (verts[a as usize], verts[b as usize]);
                    verts.push([
                        (p[0] + q[0]) / 2.0,
                        (p[1] + q[1]) / 2.0,
                        (p[2] + q[2]) / 2.0,
                    ]);
                    (verts.len() - 1) as u32
                });
            }
            next.push([f[0], m[0], m[2]]);
            next.push([f[1], m[1], m[0]]);
            next.push([f[2], m[2], m[1]]);
            next.push([m[0], m[1], m[2]]);
        }
        faces = next;
    }
    let positions = verts
        .iter()
        .map(|v| {
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            [
                (centre[0] + radius * v[0] / l) as f32,
                (centre[1] + radius * v[1] / l) as f32,
                (centre[2] + radius * v[2] / l) as f32,
            ]
        })
        .collect();
    Scene {
        name: "icosphere".into(),
        positions,
        indices: faces,
        ..Default::default()
    }
}

/// Appends `other`'s triangles to `s`.
pub fn merge(s: &mut Scene, other: &Scene) {
    let base = s.positions.len() as u32;
    s.positions.extend_from_slice(&other.positions);
    s.indices
        .extend(other.indices.iter().map(|t| t.map(|i| i + base)));
}

/// Runs the gridray binary; `validate` adds `--validate` unless GRIDRAY_VALIDATE=0.
pub fn run_gridray(args: &[&str], validate: bool) -> std::process::Output {
    run_gridray_env(args, validate, &[])
}

/// `run_gridray` with environment variables set for the child.
pub fn run_gridray_env(
    args: &[&str],
    validate: bool,
    env: &[(&str, &str)],
) -> std::process::Output {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_gridray"));
    cmd.args(args).envs(env.iter().copied());
    if validate
        && std::env::var("GRIDRAY_VALIDATE")
            .map(|v| v != "0")
            .unwrap_or(true)
    {
        cmd.arg("--validate");
    }
    cmd.output().expect("running gridray")
}

/// stdout and stderr together.
pub fn output_text(o: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `n` cameras with random fields of view looking at random points of the scene's box: even ones
/// from inside the box, odd ones from outside (1.2 box diagonals from the centre).
pub fn random_cameras(scene: &Scene, n: usize, seed: u64) -> Vec<gridray::scene::Camera> {
    let (lo, hi) = scene.bounds();
    let (c, ext) = ((lo + hi) * 0.5, hi - lo);
    let mut r = rng(seed);
    (0..n)
        .map(|i| {
            let eye = if i % 2 == 0 {
                lo + ext
                    * Vec3::new(
                        r.gen_range(0.1..0.9),
                        r.gen_range(0.1..0.9),
                        r.gen_range(0.1..0.9),
                    )
            } else {
                c + Vec3::new(
                    r.gen_range(-1.0..1.0),
                    r.gen_range(-1.0..1.0),
                    r.gen_range(-1.0..1.0),
                )
                .normalize()
                    * ext.length()
                    * 1.2
            };
            gridray::scene::Camera {
                eye,
                target: lo + ext * Vec3::new(r.gen(), r.gen(), r.gen()),
                up: Vec3::Y,
                fov_y_deg: r.gen_range(30.0..80.0),
            }
        })
        .collect()
}

/// Closest-hit t and any-hit answers against the float64 brute force: a hit where it hits (within
/// the tolerance of a grazing or tied answer) and a miss where it misses.
pub fn check_hits(scene: &Scene, rays: &[Ray], hits: &[Hit], any: &[Hit], what: &str) {
    let mut bad = Vec::new();
    for (i, r) in rays.iter().enumerate() {
        let want = brute_force_f64(scene, r);
        let h = &hits[i];
        let dlen = Vec3::from(r.dir).length() as f64;
        // A camera lying in a surface (the flat scene) meets it at t = 0, where rounding decides
        // whether the hit counts: within 1e-6 scene units of the origin either answer is right.
        let near = 1e-6 / dlen;
        let grazing =
            want.as_ref().is_some_and(|w| w.t <= near) || (h.is_hit() && (h.t as f64) <= near);
        if grazing {
            continue;
        }
        let ok = match want {
            None => !h.is_hit(),
            Some(RefHit { t, .. }) => {
                h.is_hit() && ((h.t as f64) - t).abs() <= 2e-5 * t.abs() + 1e-6 / dlen
            }
        };
        // Occlusion over [tmin, tmax] is true exactly when a closest hit exists.
        if !ok || any[i].is_hit() != h.is_hit() {
            bad.push((i, *h, want, any[i].is_hit()));
        }
    }
    // A ray grazing an edge or a vertex may go either way in float: allow 1 in 2000.
    assert!(
        bad.len() <= rays.len() / 2000,
        "{what}: {} of {} rays wrong, first {:?}",
        bad.len(),
        rays.len(),
        &bad[..bad.len().min(4)]
    );
}

/// Random cameras inside and outside `scene`, both intersectors, closest and any hit: the CPU
/// mirror `mirror` against the float64 brute force, and the GPU walk of `accel` (plain and
/// subgroup launches) against the mirror and the brute force.
pub fn compare_cameras(
    g: &mut Gpu,
    scene: &Scene,
    gs: &gridray::grid::GpuScene,
    accel: Accel<'_>,
    mirror: &dyn Fn(&Ray, Query) -> Hit,
    seed: u64,
) {
    let (w, h) = (64, 48);
    for (i, cam) in random_cameras(scene, 4, seed).iter().enumerate() {
        let b = cam.basis(w, h);
        let rays: Vec<Ray> = (0..h)
            .flat_map(|y| (0..w).map(move |x| b.ray(x, y)))
            .collect();
        for intersector in [Intersector::Watertight, Intersector::Mt] {
            let what = format!("{} camera {i}", scene.name);
            compare_rays(g, scene, gs, accel, &rays, mirror, intersector, &what);
        }
    }
}

/// `rays` with one intersector, closest and any hit: the CPU mirror against the float64 brute
/// force (watertight test), and the GPU walk of `accel` (plain and subgroup launches) against the
/// mirror and (watertight test) the brute force.
#[allow(clippy::too_many_arguments)]
pub fn compare_rays(
    g: &mut Gpu,
    scene: &Scene,
    gs: &gridray::grid::GpuScene,
    accel: Accel<'_>,
    rays: &[Ray],
    mirror: &dyn Fn(&Ray, Query) -> Hit,
    intersector: Intersector,
    what: &str,
) {
    let q = |any_hit| Query {
        intersector,
        any_hit,
    };
    let closest: Vec<Hit> = rays.iter().map(|r| mirror(r, q(false))).collect();
    let any: Vec<Hit> = rays.iter().map(|r| mirror(r, q(true))).collect();
    let watertight = intersector == Intersector::Watertight;
    if watertight {
        check_hits(scene, rays, &closest, &any, &format!("{what} cpu"));
    }
    for mode in [TraceMode::Plain, TraceMode::Subgroup] {
        let opts = |any_hit| TraceOptions {
            mode,
            intersector,
            any_hit,
            persistent_groups: 8,
            ..Default::default()
        };
        let Gpu { ctx, tracer, .. } = &mut *g;
        let rc = tracer
            .trace_rays(ctx, gs, accel, rays, &opts(false))
            .unwrap();
        let ra = tracer
            .trace_rays(ctx, gs, accel, rays, &opts(true))
            .unwrap();
        // No walk here is long enough for the loop budget: every answer is the device's own.
        assert_eq!(
            (rc.cut_rays, ra.cut_rays),
            (0, 0),
            "{what} {mode:?}: rays came back cut"
        );
        let (gc, ga) = (rc.hits, ra.hits);
        // The GPU walks exactly as its CPU mirror: the same hits and the same answers.
        let differ = (0..rays.len())
            .filter(|&k| gc[k].id != closest[k].id || ga[k].is_hit() != any[k].is_hit())
            .count();
        assert!(
            differ <= rays.len() / 2000,
            "{what} {mode:?} {intersector:?}: {differ} rays differ from the mirror"
        );
        if watertight {
            check_hits(scene, rays, &gc, &ga, &format!("{what} gpu {mode:?}"));
        }
    }
}

/// Stages the gather pass adds to a build report where the triangle layout is `preset`'s (as
/// `GRIDRAY_GATHER` may override it): one for a copy of the triangles, none for the indices.
fn gather_stages_at(preset: gridray::grid::TriLayout) -> usize {
    use gridray::grid::TriLayout;
    (TriLayout::or_env(preset) != TriLayout::Indexed) as usize
}

/// Gather stages at the fast-build preset, every command's but render's (none unless
/// `GRIDRAY_GATHER` asks for a copy).
pub fn gather_stages() -> usize {
    gather_stages_at(gridray::grid::TriLayout::Indexed)
}

/// Gather stages at the fast-trace preset, render's, which copies the triangles unless
/// `GRIDRAY_GATHER=0`.
pub fn trace_gather_stages() -> usize {
    gather_stages_at(gridray::grid::TriLayout::ByTriangle)
}

/// Stages the copy of the cells per leaf cell adds to an irregular build report where the preset
/// asks for it or not (as `GRIDRAY_CELL_COPIES` may override it).
fn copy_stages_at(preset: bool) -> usize {
    let o = gridray::grid::irregular::IrregularOptions {
        cell_copies: preset,
        ..Default::default()
    };
    o.cells_per_leaf() as usize
}

/// Copy stages of an irregular build at the fast-build preset (none unless `GRIDRAY_CELL_COPIES`
/// asks for the copy).
pub fn copy_stages() -> usize {
    copy_stages_at(false)
}

/// Copy stages of an irregular build at the fast-trace preset, render's (one unless
/// `GRIDRAY_CELL_COPIES=0`).
pub fn trace_copy_stages() -> usize {
    copy_stages_at(true)
}

/// Bytes the given buffers hold (a structure's, for its memory report).
pub fn bytes_held(buffers: &[Option<&gridray::vk::Buffer>]) -> u64 {
    buffers.iter().flatten().map(|b| b.size).sum()
}
