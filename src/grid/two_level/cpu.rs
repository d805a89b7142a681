//! The two-level grid built on the CPU, step for step as on the GPU (leaf resolution per top cell,
//! leaf counts per top-level reference, pairs kept by the triangle-box test, stable sort by leaf
//! cell, leaf ranges), parallel
//! over top cells. It is the reference the GPU build is tested against and the structure the CPU
//! mirror of the traversal walks.

use super::leaf::{
    cell_frames_on, cell_units_box, climbs_ladder, coarse_block, keep_fine, ladder_block,
    leaf_block, leaf_cell_frame, leaf_cell_range, to_leaf_space, top_cell_coord, top_cell_lo,
    triangle_overlaps_leaf, LeafBlock, LADDER,
};
use crate::grid::{Grid, GridParams};
use crate::scene::Scene;
use rayon::prelude::*;

/// A two-level grid: the top level's parameters, and per top cell its leaf block (empty for an
/// empty cell) and first leaf cell; per leaf cell its `[start, end)` in `refs`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TwoLevelGrid {
    pub params: GridParams,
    pub leaf_density: f32,
    pub blocks: Vec<LeafBlock>,
    pub leaf_begin: Vec<u32>,
    pub leaves: Vec<[u32; 2]>,
    pub refs: Vec<u32>,
    /// References of the top level (built and then dropped; kept for statistics).
    pub top_refs: u64,
    /// Whether the structure's leaf levels may walk in their top cell's frame (`cell_frames_on`):
    /// those whose `leaf_cell_frame` holds do, and have the cell's insertion pad.
    pub cell_frames: bool,
    /// The top level's spanning triangles (`Grid::spanning`): tested by every ray before its walk.
    pub spanning: Vec<u32>,
}

impl TwoLevelGrid {
    pub fn leaf(&self, id: usize) -> &[u32] {
        let [s, e] = self.leaves[id];
        &self.refs[s as usize..e as usize]
    }

    /// Occupancy of the leaf cells.
    pub fn stats(&self, triangles: usize) -> crate::grid::GridStats {
        crate::grid::GridStats::of(&self.leaves, self.refs.len(), triangles)
    }

    /// Bytes traversal reads: top cells (resolution and first leaf), leaf ranges, references, the
    /// parameter block and the spanning list at its capacity.
    pub fn memory_bytes(&self) -> u64 {
        (self.blocks.len() * super::TOP_CELL_BYTES as usize
            + self.leaves.len() * 8
            + self.refs.len() * 4) as u64
            + self.params.spanning_bytes()
            + super::PARAMS_BYTES
    }
}

/// Builds the leaf level over a finished top-level grid.
pub fn build_two_level_cpu(scene: &Scene, top: &Grid, leaf_density: f32) -> TwoLevelGrid {
    let g = &top.params;
    let cells = top.cells.len();
    let tri_box = |t: u32| {
        let tri = scene.triangle(t as usize);
        (
            tri[0].min(tri[1].min(tri[2])),
            tri[0].max(tri[1].max(tri[2])),
        )
    };
    // Per top cell: the extent of its content in cell units and its fine and coarse blocks (the
    // leaf-resolution stage), then whether the structure uses cell frames (the references of the
    // fine blocks that would walk in their cell's frame, summed as that stage does).
    let extents: Vec<(glam::Vec3, glam::Vec3, LeafBlock, LeafBlock)> = (0..cells)
        .into_par_iter()
        .map(|c| {
            let refs = top.cell(c);
            let coord = top_cell_coord(g, c as u32);
            let clo = top_cell_lo(g, coord);
            let (mut umin, mut umax) = (glam::Vec3::splat(f32::INFINITY), glam::Vec3::ZERO);
            for &t in refs {
                let (tlo, thi) = tri_box(t);
                let (a, b) = cell_units_box(g, clo, tlo, thi);
                umin = umin.min(a);
                umax = umax.max(b);
            }
            if refs.is_empty() {
                umin = glam::Vec3::ZERO;
            }
            let n = refs.len() as u32;
            let fine = leaf_block(g, n, leaf_density, umin, umax);
            let coarse = coarse_block(g, n, leaf_density, umin, umax);
            (umin, umax, fine, coarse)
        })
        .collect();
    let frame_refs: u32 = (0..cells)
        .filter(|&c| !top.cell(c).is_empty() && leaf_cell_frame(g, extents[c].2.res))
        .map(|c| top.cell(c).len() as u32)
        .fold(0u32, u32::wrapping_add);
    let frames = cell_frames_on(g, frame_refs);
    let mut blocks: Vec<LeafBlock> = (0..cells)
        .into_par_iter()
        .map(|c| {
            let refs = top.cell(c);
            let coord = top_cell_coord(g, c as u32);
            let (umin, umax, fine, coarse) = extents[c];
            let n = refs.len() as u32;
            if n == 0 {
                return fine;
            }
            // The probe and the choice: the finest step of the ladder whose candidate pairs
            // (every reference's leaf cells in it) are within the limit, not coarser than the
            // coarse block; else the coarse block (as on the GPU).
            let steps = if climbs_ladder(n, leaf_density, &coarse) {
                LADDER
            } else {
                1
            };
            for j in 0..steps {
                let step = ladder_block(g, &fine, j, umin, umax);
                if step.res.max_element() < coarse.res.max_element() {
                    break;
                }
                let candidates: u64 = refs
                    .iter()
                    .map(|&t| {
                        let (tlo, thi) = tri_box(t);
                        let (lo, hi) = leaf_cell_range(g, frames, coord, &step, tlo, thi);
                        let s = (hi - lo + glam::IVec3::ONE).as_uvec3();
                        s.x as u64 * s.y as u64 * s.z as u64
                    })
                    .sum();
                if keep_fine(n, leaf_density, candidates) {
                    return step;
                }
            }
            coarse
        })
        .collect();
    super::skip::set_skips(&mut blocks, g.res());
    let mut leaf_begin = Vec::with_capacity(cells);
    let mut total = 0u64;
    for k in &blocks {
        leaf_begin.push(total as u32);
        total += k.cells();
    }
    // Per top cell, its pairs in triangle order, each triangle's leaves x fastest, then sorted
    // stably by leaf cell: the order the GPU's pairs and stable radix sort give.
    let per_cell: Vec<Vec<(u32, u32)>> = (0..cells)
        .into_par_iter()
        .map(|c| {
            let k = blocks[c];
            let r = k.res;
            let coord = top_cell_coord(g, c as u32);
            let mut pairs = Vec::new();
            for &t in top.cell(c) {
                let tri = scene.triangle(t as usize);
                let (tlo, thi) = tri_box(t);
                let (lo, hi) = leaf_cell_range(g, frames, coord, &k, tlo, thi);
                let clo = top_cell_lo(g, coord);
                let q = tri.map(|p| to_leaf_space(g, clo, r, p));
                for z in lo.z..=hi.z {
                    for y in lo.y..=hi.y {
                        for x in lo.x..=hi.x {
                            // Only the leaf cells the triangle itself touches (as on the GPU).
                            if triangle_overlaps_leaf(g, frames, r, q, glam::IVec3::new(x, y, z)) {
                                let l = glam::UVec3::new(x as u32, y as u32, z as u32);
                                pairs.push((leaf_begin[c] + k.local_id(l), t));
                            }
                        }
                    }
                }
            }
            pairs.sort_by_key(|p| p.0);
            pairs
        })
        .collect();
    let mut leaves = vec![[0u32; 2]; total as usize];
    let mut refs = Vec::with_capacity(per_cell.iter().map(Vec::len).sum());
    for pairs in per_cell {
        for (i, &(k, t)) in pairs.iter().enumerate() {
            let at = refs.len() as u32;
            if i == 0 || pairs[i - 1].0 != k {
                leaves[k as usize][0] = at;
            }
            leaves[k as usize][1] = at + 1;
            refs.push(t);
        }
    }
    TwoLevelGrid {
        params: *g,
        leaf_density,
        blocks,
        leaf_begin,
        leaves,
        refs,
        top_refs: top.refs.len() as u64,
        cell_frames: frames,
        spanning: top.spanning.clone(),
    }
}
