//! gridray's CPU backend: the mirror of the grid builds (uniform, two-level or irregular) and of the
//! traversal kernel, over all cores (the reference the GPU stages are tested against).

use super::{Backend, BackendOptions, BuildReport, Clock, Gpu, Repeats, Structure, Traced};
use crate::grid::irregular::{build_irregular_cpu, IrregularGrid, IrregularOptions};
use crate::grid::two_level::{build_two_level_cpu, TwoLevelGrid};
use crate::grid::{build_cpu_with, params_for_scene, Grid, GridParams};
use crate::ray::{Hit, Ray};
use crate::scene::Scene;
use crate::traverse::{
    trace_cpu_structure_into, trace_cpu_structure_work, CpuStructure, Intersector, Query, Work,
};
use anyhow::Result;
use rayon::prelude::*;
use std::time::Instant;

/// The structure the mirror built.
pub enum CpuBuilt {
    Uniform(Grid),
    TwoLevel(TwoLevelGrid),
    Irregular(IrregularGrid),
}

impl CpuBuilt {
    pub fn structure(&self) -> CpuStructure<'_> {
        match self {
            CpuBuilt::Uniform(g) => CpuStructure::Uniform(g),
            CpuBuilt::TwoLevel(g) => CpuStructure::TwoLevel(g),
            CpuBuilt::Irregular(g) => CpuStructure::Irregular(g),
        }
    }
    pub fn params(&self) -> GridParams {
        match self {
            CpuBuilt::Uniform(g) => g.params,
            CpuBuilt::TwoLevel(g) => g.params,
            CpuBuilt::Irregular(g) => g.params,
        }
    }
    pub fn memory_bytes(&self) -> u64 {
        match self {
            CpuBuilt::Uniform(g) => g.memory_bytes(),
            CpuBuilt::TwoLevel(g) => g.memory_bytes(),
            CpuBuilt::Irregular(g) => g.memory_bytes(),
        }
    }
}

pub struct CpuGridBackend<'a> {
    scene: &'a Scene,
    built: CpuBuilt,
    structure: Structure,
    params: Option<GridParams>,
    density: f32,
    leaf_density: f32,
    spanning: u32,
    irregular: IrregularOptions,
    max_cells: u32,
    intersector: Intersector,
    report: BuildReport,
}

impl<'a> CpuGridBackend<'a> {
    /// With `gpu`, the cell cap is lowered to what that device binds, as the GPU grid's is.
    pub fn new(scene: &'a Scene, opts: &BackendOptions, gpu: Option<&Gpu>) -> Self {
        let max_cells = match gpu {
            Some(g) => opts
                .max_cells
                .min((g.ctx.max_binding_bytes() / 8).min(u32::MAX as u64) as u32),
            None => opts.max_cells,
        };
        let mut b = CpuGridBackend {
            scene,
            built: CpuBuilt::Uniform(Grid::default()),
            structure: opts.structure,
            params: opts.grid_params,
            density: opts.structure.grid_density(opts),
            leaf_density: opts.leaf_density,
            spanning: opts.spanning,
            irregular: opts.irregular,
            max_cells,
            intersector: opts.intersector,
            report: BuildReport::host(0.0),
        };
        b.report = b.build();
        b
    }

    fn build(&mut self) -> BuildReport {
        let t = Instant::now();
        let top = match self.params {
            Some(p) => build_cpu_with(self.scene, p),
            None => {
                let mut p = params_for_scene(self.scene, self.density, self.max_cells);
                if self.structure != Structure::Uniform {
                    p.span[0] = self.spanning;
                }
                build_cpu_with(self.scene, p)
            }
        };
        self.built = match self.structure {
            Structure::Uniform => CpuBuilt::Uniform(top),
            Structure::TwoLevel => {
                CpuBuilt::TwoLevel(build_two_level_cpu(self.scene, &top, self.leaf_density))
            }
            Structure::Irregular => {
                let two = build_two_level_cpu(self.scene, &top, self.leaf_density);
                CpuBuilt::Irregular(build_irregular_cpu(self.scene, &two, &self.irregular))
            }
        };
        BuildReport::host(t.elapsed().as_secs_f64() * 1e3)
    }
}

impl Backend for CpuGridBackend<'_> {
    fn label(&self) -> &'static str {
        match self.structure {
            Structure::Uniform => "gridray-cpu",
            Structure::TwoLevel => "gridray-cpu-two-level",
            Structure::Irregular => "gridray-cpu-irregular",
        }
    }
    fn device(&self) -> String {
        format!("CPU, {} threads", rayon::current_num_threads())
    }
    fn clock(&self) -> Clock {
        Clock::HostWall
    }
    fn build_report(&self) -> &BuildReport {
        &self.report
    }
    fn rebuild(&mut self) -> Result<BuildReport> {
        self.report = self.build();
        Ok(self.report.clone())
    }
    fn memory_bytes(&self) -> Option<u64> {
        Some(self.built.memory_bytes())
    }
    fn max_batch(&self) -> usize {
        usize::MAX
    }
    fn trace(&mut self, rays: &[Ray], any_hit: bool) -> Result<Traced> {
        let q = Query {
            intersector: self.intersector,
            any_hit,
        };
        // The answer's pages are faulted in before the clock starts (as for Embree).
        let mut hits = vec![Hit::NONE; rays.len()];
        let t = Instant::now();
        trace_cpu_structure_into(self.scene, self.built.structure(), rays, q, &mut hits);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        Ok(Traced {
            hits,
            ms,
            host_ms: ms,
            finished_on_cpu: 0,
        })
    }
    fn grid_params(&self) -> Option<GridParams> {
        Some(self.built.params())
    }
    fn work(&self, rays: &[Ray]) -> Option<Vec<Work>> {
        let q = Query {
            intersector: self.intersector,
            any_hit: false,
        };
        let s = self.built.structure();
        Some(
            rays.par_iter()
                .map(|r| trace_cpu_structure_work(self.scene, s, r, q).1)
                .collect(),
        )
    }
    fn repeats(&self) -> Repeats {
        Repeats::Few
    }
}
