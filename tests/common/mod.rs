//! Shared test fixture: one Vulkan context per test binary (validation with synchronisation
//! validation on unless GRIDRAY_VALIDATE=0), scene generators, and a check that no validation
//! message appeared.
#![allow(dead_code)]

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
        let (g, _) = self.kernels.build(&self.ctx, &gs, &BuildOptions::default()).expect("build");
        (gs, g)
    }

    /// Fails the test if the validation layer reported anything so far.
    pub fn assert_clean(&self) {
        let msgs = self.ctx.validation_messages();
        assert!(msgs.is_empty(), "{} validation message(s):\n{}", msgs.len(), msgs.join("\n"));
    }
}

static GPU: OnceLock<Mutex<Gpu>> = OnceLock::new();

/// The shared GPU fixture; tests hold the lock for their whole GPU use (a Vulkan queue and command
/// pool are used from one thread at a time).
pub fn gpu() -> MutexGuard<'static, Gpu> {
    let m = GPU.get_or_init(|| {
        let mut opts = ContextOptions::from_env();
        opts.validate = std::env::var("GRIDRAY_VALIDATE").map(|v| v != "0").unwrap_or(true);
        let ctx = Context::new(&opts).expect("no usable Vulkan device: run scripts/deps.sh (installs lavapipe) first");
        assert!(!opts.validate || ctx.validation, "validation requested but not active");
        let kernels = BuildKernels::new(&ctx, 256).expect("build kernels");
        Mutex::new(Gpu { ctx, kernels, tracer: Tracer::default() })
    });
    m.lock().unwrap_or_else(|e| e.into_inner())
}

pub fn rng(seed: u64) -> SmallRng {
    SmallRng::seed_from_u64(seed)
}

/// `n` random triangles of size up to `size` inside the unit cube.
pub fn soup(n: usize, size: f32, seed: u64) -> Scene {
    let mut r = rng(seed);
    let mut s = Scene { name: "soup".into(), ..Default::default() };
    for t in 0..n {
        let c = [r.gen::<f32>(), r.gen::<f32>(), r.gen::<f32>()];
        for _ in 0..3 {
            s.positions.push([
                c[0] + size * (r.gen::<f32>() - 0.5),
                c[1] + size * (r.gen::<f32>() - 0.5),
                c[2] + size * (r.gen::<f32>() - 0.5),
            ]);
        }
        s.indices.push([3 * t as u32, 3 * t as u32 + 1, 3 * t as u32 + 2]);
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
