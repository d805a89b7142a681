//! Shared test fixture: one Vulkan context per test binary (validation with synchronisation
//! validation on unless GRIDRAY_VALIDATE=0), scene generators, and a check that no validation
//! message appeared.
#![allow(dead_code)]

use glam::Vec3;
use gridray::grid::two_level::{
    GpuTwoLevel, TwoLevelOptions, DEFAULT_LEAF_DENSITY, DEFAULT_TOP_DENSITY,
};
use gridray::grid::{BuildKernels, BuildOptions, GpuGrid, GpuScene};
use gridray::scene::Scene;
use gridray::traverse::Tracer;
use gridray::vk::{Context, ContextOptions};
use rand::{rngs::SmallRng, Rng, SeedableRng};
use std::sync::{Mutex, MutexGuard, OnceLock};

pub struct Gpu {
    pub ctx: Context,
    pub kernels: BuildKernels,
    pub tracer: Tracer,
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
        let gs = GpuScene::upload(&self.ctx, scene).expect("upload");
        let opts = TwoLevelOptions {
            top: BuildOptions {
                density: top_density,
                ..Default::default()
            },
            leaf_density,
        };
        let (g, _) = self
            .kernels
            .build_two_level(&self.ctx, &gs, &opts)
            .expect("two-level build");
        (gs, g)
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
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_gridray"));
    cmd.args(args);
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
