//! The CPU grid build: the same six steps written plainly (bounds, resolution, per-triangle cell
//! ranges, offsets, pairs, stable sort by cell, cell ranges), parallel over all cores with rayon.
//! It is the reference the GPU grid is tested against, cell by cell, and the "CPU version" the
//! bench compares with.

use super::params::{params_for_bounds, spanning_cut, GridParams};
use crate::scene::Scene;
use rayon::prelude::*;
use serde::Serialize;

/// A finished grid: per-cell `[start, end)` into `refs`, the triangle ids sorted by cell.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Grid {
    pub params: GridParams,
    pub cells: Vec<[u32; 2]>,
    pub refs: Vec<u32>,
    /// The spanning triangles (`spanning_cut`) in index order: tested by every ray before its
    /// walk and listed in no cell. Empty unless the build keeps them (`params.span[0]`).
    pub spanning: Vec<u32>,
}

#[derive(Clone, Debug, Serialize)]
pub struct GridStats {
    pub empty_cells: u64,
    pub empty_fraction: f64,
    pub max_per_cell: u32,
    pub mean_per_nonempty_cell: f64,
    pub refs_per_triangle: f64,
}

impl GridStats {
    /// Occupancy of `cells` (`[start, end)` ranges) holding `refs` references in all.
    pub fn of(cells: &[[u32; 2]], refs: usize, triangles: usize) -> GridStats {
        let mut empty = 0u64;
        let mut max = 0u32;
        for &[s, e] in cells {
            let n = e - s;
            if n == 0 {
                empty += 1;
            }
            max = max.max(n);
        }
        let cells = cells.len() as u64;
        let nonempty = cells - empty;
        GridStats {
            empty_cells: empty,
            empty_fraction: if cells > 0 {
                empty as f64 / cells as f64
            } else {
                0.0
            },
            max_per_cell: max,
            mean_per_nonempty_cell: if nonempty > 0 {
                refs as f64 / nonempty as f64
            } else {
                0.0
            },
            refs_per_triangle: refs as f64 / triangles.max(1) as f64,
        }
    }
}

impl Grid {
    pub fn cell(&self, id: usize) -> &[u32] {
        let [s, e] = self.cells[id];
        &self.refs[s as usize..e as usize]
    }

    pub fn stats(&self, triangles: usize) -> GridStats {
        GridStats::of(&self.cells, self.refs.len(), triangles)
    }

    /// Bytes of the structure traversal reads: cell ranges, sorted references, parameters, and
    /// the spanning list at its capacity.
    pub fn memory_bytes(&self) -> u64 {
        (self.cells.len() * 8 + self.refs.len() * 4 + std::mem::size_of::<GridParams>()) as u64
            + self.params.spanning_bytes()
    }
}

/// Mirror of `degenerate_triangle` in glsl/cells.glsl: the float cross product of the edges is zero.
pub fn degenerate(tri: &[glam::Vec3; 3]) -> bool {
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let n = glam::Vec3::new(
        e1.y * e2.z - e1.z * e2.y,
        e1.z * e2.x - e1.x * e2.z,
        e1.x * e2.y - e1.y * e2.x,
    );
    n == glam::Vec3::ZERO
}

pub fn build_cpu(scene: &Scene, density: f32, max_cells: u32) -> Grid {
    build_cpu_with(scene, params_for_scene(scene, density, max_cells))
}

/// The parameter block the bounds stage would write for `scene` (its box, its triangle count).
pub fn params_for_scene(scene: &Scene, density: f32, max_cells: u32) -> GridParams {
    let (lo, hi) = scene.bounds();
    params_for_bounds(lo, hi, scene.triangle_count() as u32, density, max_cells)
}

/// Builds with given parameters (for example those the GPU derived, so that a comparison of cell
/// contents does not depend on how each device rounds a division).
pub fn build_cpu_with(scene: &Scene, mut params: GridParams) -> Grid {
    let n = scene.triangle_count();
    // Degenerate triangles get an empty range (lo > hi), exactly as the count stage gives them 0.
    let mut ranges: Vec<_> = (0..n)
        .into_par_iter()
        .map(|t| {
            let tri = scene.triangle(t);
            if degenerate(&tri) {
                (glam::IVec3::ONE, glam::IVec3::ZERO)
            } else {
                params.cell_range(&tri)
            }
        })
        .collect();
    let mut counts: Vec<u64> = ranges
        .par_iter()
        .map(|(lo, hi)| {
            let s = (*hi - *lo + 1).max(glam::IVec3::ZERO).as_uvec3();
            s.x as u64 * s.y as u64 * s.z as u64
        })
        .collect();
    let largest = counts.iter().copied().max().unwrap_or(0) as u32;
    let spanning = take_spanning(&mut params, &mut ranges, &mut counts);
    let total: u64 = counts.iter().sum();
    // Pairs in triangle order, each triangle's cells x fastest, then y, then z (as on the GPU).
    let mut pairs: Vec<(u32, u32)> = ranges
        .par_iter()
        .enumerate()
        .flat_map_iter(|(t, (lo, hi))| {
            let p = &params;
            (lo.z..=hi.z).flat_map(move |z| {
                (lo.y..=hi.y).flat_map(move |y| {
                    (lo.x..=hi.x).map(move |x| (p.cell_id(glam::IVec3::new(x, y, z)), t as u32))
                })
            })
        })
        .collect();
    pairs.par_sort_by_key(|p| p.0); // stable: triangle order is kept within a cell
    let cells_n = params.cells() as usize;
    let mut cells = vec![[0u32; 2]; cells_n];
    for (i, &(c, _)) in pairs.iter().enumerate() {
        if i == 0 || pairs[i - 1].0 != c {
            cells[c as usize][0] = i as u32;
        }
        if i + 1 == pairs.len() || pairs[i + 1].0 != c {
            cells[c as usize][1] = i as u32 + 1;
        }
    }
    params.refs = [total as u32, (total >> 32) as u32, largest, 0];
    Grid {
        params,
        cells,
        refs: pairs.into_iter().map(|p| p.1).collect(),
        spanning,
    }
}

/// Mirror of the count stage's spanning list and of glsl/grid/spanning.comp: where the build keeps
/// up to `params.span[0]` spanning triangles and no more span, they leave their cells (an empty
/// range, a count of 0) and are returned in index order; where more span, none is kept. Sets
/// `params.span` as the GPU leaves it.
fn take_spanning(
    params: &mut GridParams,
    ranges: &mut [(glam::IVec3, glam::IVec3)],
    counts: &mut [u64],
) -> Vec<u32> {
    let cap = params.span[0];
    if cap == 0 {
        params.span = [0; 4];
        return Vec::new();
    }
    let cut = spanning_cut(params.res()) as u64;
    let found: Vec<u32> = (0..counts.len() as u32)
        .filter(|&t| counts[t as usize] >= cut)
        .collect();
    let spanned = found.len() as u32;
    let kept = if spanned <= cap { found } else { Vec::new() };
    for &t in &kept {
        ranges[t as usize] = (glam::IVec3::ONE, glam::IVec3::ZERO);
        counts[t as usize] = 0;
    }
    params.span = [cap, spanned, kept.len() as u32, 0];
    kept
}
