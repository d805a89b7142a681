//! Generated and mutated inputs (proptest): OBJ text mutations, ray records at finite extremes,
//! signed zeros, NaN, inf and denormals, and scenes at extreme scales. Each case: no panic, and
//! either a clear error naming the file or GPU (both traversals) == CPU mirror, with the float64
//! reference where the answer is well defined. Bounded to well under a minute by default;
//! `PROPTEST_CASES=2000 cargo test --release --test properties` runs a longer search.

use gridray::grid::GpuScene;
use gridray::scene::Scene;
use gridray::traverse::{all_hits_f64, trace_cpu_all, Hit, Query, Ray, TraceMode, TraceOptions};
use proptest::prelude::*;

mod common;
use common::*;

/// GPU hits in both traversal modes, which must equal each other and the CPU mirror bit for bit.
fn gpu_equals_cpu(scene: &Scene, rays: &[Ray]) -> Vec<Hit> {
    let mut g = gpu();
    let gs = GpuScene::upload(&g.ctx, scene).expect("upload");
    let (grid, _) = g
        .kernels
        .build(&g.ctx, &gs, &Default::default())
        .expect("build");
    let cpu = trace_cpu_all(
        scene,
        &grid.download(&g.ctx).unwrap(),
        rays,
        Query::default(),
    );
    for mode in [TraceMode::Plain, TraceMode::Subgroup] {
        let opts = TraceOptions {
            mode,
            persistent_groups: 4,
            ..Default::default()
        };
        let Gpu { ctx, tracer, .. } = &mut *g;
        let hits = tracer
            .trace_rays(ctx, &gs, &grid, rays, &opts)
            .expect("trace")
            .hits;
        for (i, (a, b)) in hits.iter().zip(&cpu).enumerate() {
            let same = a.id == b.id && (a.t == b.t || (a.t.is_nan() && b.t.is_nan()));
            assert!(
                same,
                "{mode:?} ray {i} {:?}: GPU {a:?} vs CPU {b:?}",
                rays[i]
            );
        }
    }
    g.assert_clean();
    cpu
}

/// Every hit record is a finite t with a real triangle in [tmin, tmax], or the miss record.
fn well_formed(scene: &Scene, rays: &[Ray], hits: &[Hit]) {
    for (r, h) in rays.iter().zip(hits) {
        if h.is_hit() {
            assert!(
                (h.id as usize) < scene.triangle_count() && h.t.is_finite(),
                "{r:?}: {h:?}"
            );
            assert!(h.t >= r.tmin && h.t <= r.tmax, "{r:?}: {h:?}");
        } else {
            assert_eq!((h.t, h.u, h.v), (f32::INFINITY, 0.0, 0.0), "{r:?}: {h:?}");
        }
    }
}

const SEED_OBJ: &str = "# a room corner\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nf 1 2 3 4\nf 1 2 6 5\nf -1 -2 -3\nv 0.5 0.5 0.5\nf 7 1 2\n";

/// Extreme or odd values a mutated line may receive.
fn token() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("1e38".to_string()),
        Just("-3.4e38".to_string()),
        Just("1e-45".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-0".to_string()),
        Just("0".to_string()),
        Just("99999999999".to_string()),
        Just("-7".to_string()),
        Just("1/2/3".to_string()),
        Just("".to_string()),
        "[a-z]{1,3}",
        (-1e6f32..1e6).prop_map(|v| v.to_string()),
    ]
}

#[derive(Debug, Clone)]
enum Mutation {
    FlipByte(usize, u8),
    DropLine(usize),
    DuplicateLine(usize),
    ReplaceToken(usize, usize, String),
}

fn apply(text: &str, muts: &[Mutation]) -> Vec<u8> {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut bytes_flips = Vec::new();
    for m in muts {
        let n = lines.len().max(1);
        match m {
            Mutation::DropLine(i) if !lines.is_empty() => {
                lines.remove(i % n);
            }
            Mutation::DuplicateLine(i) if !lines.is_empty() => {
                let l = lines[i % n].clone();
                lines.insert(i % n, l);
            }
            Mutation::ReplaceToken(i, k, t) if !lines.is_empty() => {
                let mut toks: Vec<String> = lines[i % n].split(' ').map(String::from).collect();
                let m = toks.len();
                toks[k % m] = t.clone();
                lines[i % n] = toks.join(" ");
            }
            Mutation::FlipByte(i, b) => bytes_flips.push((*i, *b)),
            _ => {}
        }
    }
    let mut out = (lines.join("\n") + "\n").into_bytes();
    for (i, b) in bytes_flips {
        let n = out.len();
        out[i % n] ^= b;
    }
    out
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(i, b)| Mutation::FlipByte(i, b)),
        any::<usize>().prop_map(Mutation::DropLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>(), token())
            .prop_map(|(i, k, t)| Mutation::ReplaceToken(i, k, t)),
    ]
}

/// A few rays at the scene from outside and inside.
fn probe_rays(scene: &Scene) -> Vec<Ray> {
    let (lo, hi) = scene.bounds();
    let c = (lo + hi) * 0.5;
    let ext = (hi - lo).max_element().max(1e-3);
    let mut rays = Vec::new();
    for k in 0..16 {
        let a = k as f32 * 0.7;
        let d = glam::Vec3::new(a.cos(), a.sin(), 0.3 - 0.05 * k as f32);
        rays.push(Ray {
            origin: (c - d * 3.0 * ext).to_array(),
            tmin: 0.0,
            dir: d.to_array(),
            tmax: f32::INFINITY,
        });
        rays.push(Ray {
            origin: c.to_array(),
            tmin: 0.0,
            dir: d.to_array(),
            tmax: f32::INFINITY,
        });
    }
    rays
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(128),
        ..ProptestConfig::default()
    })]

    /// A mutated OBJ either loads to a valid scene that the GPU and CPU trace alike, or fails with
    /// an error that names the file.
    #[test]
    fn mutated_obj_files(muts in proptest::collection::vec(mutation(), 1..6)) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.obj");
        std::fs::write(&p, apply(SEED_OBJ, &muts)).unwrap();
        match gridray::scene::load(Some(p.to_str().unwrap())) {
            Err(e) => {
                let e = format!("{e:#}");
                prop_assert!(e.contains("m.obj"), "error without the file name: {e}");
            }
            Ok(scene) => {
                let rays = probe_rays(&scene);
                let hits = gpu_equals_cpu(&scene, &rays);
                well_formed(&scene, &rays, &hits);
            }
        }
    }

    /// Ray records at finite extremes, signed zeros, NaN, inf and denormals: GPU == CPU, every
    /// record well formed, and agreement with the float64 reference for ordinary rays.
    #[test]
    fn extreme_ray_records(raw in proptest::collection::vec(proptest::array::uniform8(component()), 1..48)) {
        let scene = gridray::scene::cornell_room();
        let rays: Vec<Ray> = raw
            .iter()
            .map(|c| Ray { origin: [c[0], c[1], c[2]], tmin: c[3], dir: [c[4], c[5], c[6]], tmax: c[7] })
            .collect();
        let hits = gpu_equals_cpu(&scene, &rays);
        well_formed(&scene, &rays, &hits);
        for (r, h) in rays.iter().zip(&hits) {
            let ordinary = r.is_valid()
                && r.origin.iter().chain(&r.dir).all(|c| c.abs() < 1e4 && (c.abs() > 1e-3 || *c == 0.0))
                && r.tmin.abs() < 1e4
                && (r.tmax.abs() < 1e4 || r.tmax == f32::INFINITY);
            if !ordinary {
                continue;
            }
            let reference = all_hits_f64(&scene, r);
            let best = reference.first();
            // Well defined: a hit well inside [tmin, tmax] and away from others, or no hit at all.
            match (best, h.is_hit()) {
                (None, hit) => prop_assert!(!hit || reference.is_empty() && h.t.is_finite(), "{r:?}: {h:?}"),
                (Some(b), false) => {
                    let edge = b.t < r.tmin as f64 + 1e-3 || b.t > r.tmax as f64 - 1e-3;
                    let grazing = gridray::traverse::plane_crossing_f64(&scene, b.id, r).map(|c| c.min_bary < 1e-4).unwrap_or(true);
                    prop_assert!(edge || grazing, "false miss {r:?}, reference {b:?}");
                }
                (Some(b), true) => {
                    prop_assert!((h.t as f64 - b.t).abs() <= 1e-4 * b.t.abs().max(1.0), "{r:?}: {h:?} vs {b:?}");
                }
            }
        }
    }

    /// The room scaled by 2^k (exact) and traced with rays scaled alike gives the same triangles
    /// and the same t as the room itself, from 2^-60 to 2^60.
    #[test]
    fn scenes_at_extreme_scales(k in -60i32..=60) {
        let room = gridray::scene::cornell_room();
        let s = 2f32.powi(k);
        let mut scaled = room.clone();
        scaled.positions.iter_mut().for_each(|p| p.iter_mut().for_each(|c| *c *= s));
        let rays = probe_rays(&room);
        let scaled_rays: Vec<Ray> = rays
            .iter()
            .map(|r| Ray { origin: r.origin.map(|c| c * s), dir: r.dir.map(|c| c * s), ..*r })
            .collect();
        let base = gpu_equals_cpu(&room, &rays);
        let got = gpu_equals_cpu(&scaled, &scaled_rays);
        for (i, (a, b)) in base.iter().zip(&got).enumerate() {
            prop_assert_eq!(a.is_hit(), b.is_hit(), "2^{}: ray {}", k, i);
            if a.id != b.id {
                // Only a tie may differ: the ray meets both triangles at one t (a shared edge).
                let both = all_hits_f64(&room, &rays[i]);
                let at = |id: u32| both.iter().find(|h| h.id == id).map(|h| h.t);
                let (ta, tb) = (at(a.id), at(b.id));
                prop_assert!(
                    matches!((ta, tb), (Some(x), Some(y)) if (x - y).abs() <= 1e-6 * x.abs()),
                    "2^{}: ray {}: triangle {} vs {} are not tied ({:?}, {:?})", k, i, a.id, b.id, ta, tb
                );
            }
            if a.is_hit() {
                prop_assert!((a.t - b.t).abs() <= 1e-5 * a.t, "2^{}: ray {}: t {} vs {}", k, i, a.t, b.t);
            }
        }
    }
}

/// A ray component: ordinary values most of the time, extremes the rest.
fn component() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -3.0f32..3.0,
        1 => Just(0.0f32),
        1 => Just(-0.0f32),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::NAN),
        1 => Just(1e-40f32),
        1 => Just(-1e-40f32),
        1 => Just(3e38f32),
        1 => Just(-3e38f32),
        1 => Just(1e20f32),
        1 => -1e30f32..1e30,
    ]
}
