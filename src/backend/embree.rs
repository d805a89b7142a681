//! Intel Embree 3 as a CPU backend: one triangle mesh in one scene, built by Embree's own threads,
//! traced with `rtcIntersect1` / `rtcOccluded1` over all cores. Compiled only with the cargo feature
//! `embree`; without it the backend reports itself unavailable.

use super::{Backend, BuildReport, Clock, Traced};
use crate::error::Error;
use crate::ray::Ray;
use crate::scene::Scene;
use anyhow::Result;

/// What to do to get the Embree backend.
pub const INSTALL_HINT: &str = "install Embree 3 (`apt-get install libembree-dev`; scripts/deps.sh does) and build with `cargo build --release --features embree`";

/// Why the backend cannot run in this build, if it cannot.
pub fn unavailable() -> Option<Error> {
    (!cfg!(feature = "embree")).then(|| Error::Unavailable {
        backend: "embree",
        reason: "it is not in this build of gridray".into(),
        hint: INSTALL_HINT.into(),
    })
}

impl Backend for EmbreeScene<'_> {
    fn label(&self) -> &'static str {
        if self.robust {
            "embree-robust"
        } else {
            "embree"
        }
    }
    fn device(&self) -> String {
        format!("Embree 3, {} threads", self.threads)
    }
    fn clock(&self) -> Clock {
        Clock::HostWall
    }
    fn build_report(&self) -> &BuildReport {
        &self.report
    }
    fn rebuild(&mut self) -> Result<BuildReport> {
        *self = EmbreeScene::build(self.source, self.robust)?;
        Ok(self.report.clone())
    }
    fn memory_bytes(&self) -> Option<u64> {
        None
    }
    fn max_batch(&self) -> usize {
        usize::MAX
    }
    fn trace(&mut self, rays: &[Ray], any_hit: bool) -> Result<Traced> {
        Ok(self.trace_rays(rays, any_hit))
    }
}

#[cfg(feature = "embree")]
mod imp {
    use super::*;
    use crate::ray::{Hit, MISS, OCCLUDED};
    use anyhow::{anyhow, bail};
    use embree3::{
        BufferUsage, Device, Format, GeometryKind, IntersectContext, Ray as ERay, RayHit,
        Scene as EScene, SceneFlags,
    };
    use rayon::prelude::*;
    use std::time::Instant;

    /// A committed Embree scene over the triangles of one gridray scene.
    pub struct EmbreeScene<'a> {
        scene: EScene<'static>,
        _device: Device,
        /// The scene's box, where rays beyond Embree's range are moved to.
        bounds: (glam::Vec3, glam::Vec3),
        pub(super) source: &'a Scene,
        /// Wall time of geometry upload and BVH build (`rtcCommitScene`).
        pub(super) report: BuildReport,
        pub threads: usize,
        pub robust: bool,
    }

    /// Rays per rayon task: large enough to amortise scheduling, small enough to balance.
    const CHUNK: usize = 1024;

    /// Embree asserts (and aborts the process) on a ray with a component beyond about 1.844e18
    /// in magnitude, a negative tnear or a non-finite value.
    const EMBREE_LIMIT: f32 = 1.8e18;

    /// A ray as Embree accepts it, and how to turn its hit distance back into the ray's t.
    pub(super) struct Segment {
        o: [f32; 3],
        d: [f32; 3],
        tnear: f32,
        tfar: f32,
        /// t = (t' + offset) / scale.
        offset: f64,
        scale: f64,
    }

    impl Segment {
        fn t(&self, t: f32) -> f32 {
            ((t as f64 + self.offset) / self.scale) as f32
        }
    }

    /// The ray in Embree's range, answering the same query: gridray's rays may have any finite
    /// components and a negative tmin. A direction beyond the range is scaled by a power of two
    /// (exact; t scales back), and an origin beyond it (or a negative tmin) is moved, in double
    /// precision, to where the ray's [tmin, tmax] meets the scene's box, widened a little. None: the
    /// ray misses the box, or is invalid.
    pub(super) fn segment(r: &Ray, (lo, hi): (glam::Vec3, glam::Vec3)) -> Option<Segment> {
        if !r.is_valid() {
            return None;
        }
        let fits = |v: &[f32; 3]| v.iter().all(|c| c.abs() <= EMBREE_LIMIT);
        if r.tmin >= 0.0 && fits(&r.origin) && fits(&r.dir) {
            return Some(Segment {
                o: r.origin,
                d: r.dir,
                tnear: r.tmin,
                tfar: r.tmax,
                offset: 0.0,
                scale: 1.0,
            });
        }
        let m = r.dir.iter().fold(0.0f32, |a, c| a.max(c.abs()));
        let e = ((m.to_bits() >> 23) & 0xff) as i32 - 127;
        let scale = if e > 40 { 2f64.powi(e - 40) } else { 1.0 };
        let d = r.dir.map(|c| (c as f64 / scale) as f32);
        // t along d / scale is t along d times scale.
        let (tmin, tmax) = (r.tmin as f64 * scale, r.tmax as f64 * scale);
        let extent = (hi - lo).max_element() as f64;
        let margin = (extent * 1e-5).max(1e-30);
        let clip = |o: &[f32; 3], (mut t0, mut t1): (f64, f64)| {
            for a in 0..3 {
                let (o, dd) = (o[a] as f64, d[a] as f64);
                let (bl, bh) = (lo[a] as f64 - margin, hi[a] as f64 + margin);
                if dd == 0.0 {
                    if o < bl || o > bh {
                        return None;
                    }
                } else {
                    let (ta, tb) = ((bl - o) / dd, (bh - o) / dd);
                    t0 = t0.max(ta.min(tb));
                    t1 = t1.min(ta.max(tb));
                }
            }
            (t0 <= t1).then_some((t0, t1))
        };
        // Moved to the entry point, and again while still far (each move rounds at the origin's
        // magnitude; four reach any scene from any finite origin).
        let (mut o, mut offset) = (r.origin, 0.0f64);
        let (mut t0, mut t1) = clip(&o, (tmin, tmax))?;
        let dmax = d.iter().fold(0.0f64, |a, c| a.max(c.abs() as f64));
        for _ in 0..4 {
            if t0.abs() * dmax <= extent && fits(&o) {
                break;
            }
            o = [0, 1, 2].map(|a| (o[a] as f64 + t0 * d[a] as f64) as f32);
            offset += t0;
            (t0, t1) = clip(&o, (tmin - offset, tmax - offset))?;
        }
        if !fits(&o) {
            return None; // the scene itself lies beyond Embree's range
        }
        // Embree starts at tnear = t0 >= 0 from the moved origin: shift it there too.
        if t0 < 0.0 {
            o = [0, 1, 2].map(|a| (o[a] as f64 + t0 * d[a] as f64) as f32);
            return Some(Segment {
                o,
                d,
                tnear: 0.0,
                tfar: (t1 - t0) as f32,
                offset: offset + t0,
                scale,
            });
        }
        Some(Segment {
            o,
            d,
            tnear: t0 as f32,
            tfar: t1 as f32,
            offset,
            scale,
        })
    }

    impl<'a> EmbreeScene<'a> {
        /// `robust` sets `RTC_SCENE_FLAG_ROBUST` (traversal and triangle tests that do not let rays
        /// through shared edges and vertices, at some cost in speed); otherwise Embree's defaults.
        pub fn build(scene: &'a Scene, robust: bool) -> Result<EmbreeScene<'a>> {
            let device = Device::new()
                .map_err(|e| anyhow!("cannot create an Embree device: {e:?} ({INSTALL_HINT})"))?;
            let n = scene.indices.len();
            if n > u32::MAX as usize / 2 {
                bail!(
                    "scene '{}' has {n} triangles, more than Embree's index range",
                    scene.name
                );
            }
            let t0 = Instant::now();
            let mut es = device
                .create_scene()
                .map_err(|e| anyhow!("rtcNewScene failed: {e:?}"))?;
            if robust {
                es.set_flags(SceneFlags::ROBUST);
            }
            let mut mesh = device
                .create_geometry(GeometryKind::TRIANGLE)
                .map_err(|e| anyhow!("rtcNewGeometry failed: {e:?}"))?;
            // Embree reads vertex buffers 16 bytes at a time: one float of padding past the end
            // keeps the last vertex readable, as its documentation asks.
            let vcount = scene.positions.len();
            mesh.set_new_buffer::<[f32; 3]>(BufferUsage::VERTEX, 0, Format::FLOAT3, 12, vcount + 1)
                .map_err(|e| anyhow!("Embree vertex buffer of {vcount} vertices: {e:?}"))?
                [..vcount]
                .copy_from_slice(&scene.positions);
            mesh.set_new_buffer::<[u32; 3]>(BufferUsage::INDEX, 0, Format::UINT3, 12, n)
                .map_err(|e| anyhow!("Embree index buffer of {n} triangles: {e:?}"))?
                .copy_from_slice(&scene.indices);
            let mesh = mesh.commit();
            es.attach_geometry(&mesh);
            es.commit();
            let build_ms = t0.elapsed().as_secs_f64() * 1e3;
            Ok(EmbreeScene {
                scene: es,
                _device: device,
                bounds: scene.bounds(),
                source: scene,
                report: BuildReport::host(build_ms),
                threads: rayon::current_num_threads(),
                robust,
            })
        }

        /// Closest hits (or occlusion with `any_hit`) of `rays`, in order.
        pub fn trace_rays(&self, rays: &[Ray], any_hit: bool) -> Traced {
            // The answer's memory is written (so its pages are faulted in) before the clock
            // starts: on 16 cores a serial fill of 16 MB took a fifth of a 1M-ray trace.
            let mut hits = vec![Hit::NONE; rays.len()];
            let t0 = Instant::now();
            hits.par_chunks_mut(CHUNK)
                .zip(rays.par_chunks(CHUNK))
                .for_each(|(out, rs)| {
                    let mut ctx = IntersectContext::incoherent();
                    for (h, r) in out.iter_mut().zip(rs) {
                        let Some(seg) = segment(r, self.bounds) else {
                            continue;
                        };
                        let er = ERay::segment(seg.o, seg.d, seg.tnear, seg.tfar);
                        if any_hit {
                            let mut er = er;
                            if self.scene.occluded(&mut ctx, &mut er) {
                                *h = Hit {
                                    t: 0.0,
                                    id: OCCLUDED,
                                    u: 0.0,
                                    v: 0.0,
                                };
                            }
                        } else {
                            let mut rh = RayHit::from(er);
                            self.scene.intersect(&mut ctx, &mut rh);
                            if rh.hit.is_valid() && rh.hit.primID != MISS {
                                *h = Hit {
                                    t: seg.t(rh.ray.tfar),
                                    id: rh.hit.primID,
                                    u: rh.hit.u,
                                    v: rh.hit.v,
                                };
                            }
                        }
                    }
                });
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            Traced {
                hits,
                ms,
                host_ms: ms,
                finished_on_cpu: 0,
            }
        }
    }
}

#[cfg(not(feature = "embree"))]
mod imp {
    use super::*;

    /// Stands in for the Embree scene in a build without the feature; it cannot be constructed.
    pub struct EmbreeScene<'a> {
        pub(super) source: &'a Scene,
        pub(super) report: BuildReport,
        pub threads: usize,
        pub robust: bool,
        never: std::convert::Infallible,
    }

    impl<'a> EmbreeScene<'a> {
        pub fn build(_scene: &'a Scene, _robust: bool) -> Result<EmbreeScene<'a>> {
            Err(unavailable().expect("without the feature").into())
        }

        pub fn trace_rays(&self, _rays: &[Ray], _any_hit: bool) -> Traced {
            match self.never {}
        }
    }
}

pub use imp::EmbreeScene;
