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
        pub(super) source: &'a Scene,
        /// Wall time of geometry upload and BVH build (`rtcCommitScene`).
        pub(super) report: BuildReport,
        pub threads: usize,
        pub robust: bool,
    }

    /// Rays per rayon task: large enough to amortise scheduling, small enough to balance.
    const CHUNK: usize = 1024;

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
                source: scene,
                report: BuildReport::host(build_ms),
                threads: rayon::current_num_threads(),
                robust,
            })
        }

        /// Closest hits (or occlusion with `any_hit`) of `rays`, in order.
        pub fn trace_rays(&self, rays: &[Ray], any_hit: bool) -> Traced {
            let t0 = Instant::now();
            let mut hits = vec![Hit::NONE; rays.len()];
            hits.par_chunks_mut(CHUNK)
                .zip(rays.par_chunks(CHUNK))
                .for_each(|(out, rs)| {
                    let mut ctx = IntersectContext::incoherent();
                    for (h, r) in out.iter_mut().zip(rs) {
                        if !r.is_valid() {
                            continue;
                        }
                        // Embree wants tnear >= 0: a ray that starts behind its origin is moved
                        // back to where it starts, and its hit distance moved forward again.
                        let shift = r.tmin.min(0.0);
                        let o = [
                            r.origin[0] + shift * r.dir[0],
                            r.origin[1] + shift * r.dir[1],
                            r.origin[2] + shift * r.dir[2],
                        ];
                        let er = ERay::segment(o, r.dir, r.tmin - shift, r.tmax - shift);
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
                                    t: rh.ray.tfar + shift,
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
