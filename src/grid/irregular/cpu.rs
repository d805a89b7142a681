//! The irregular grid built on the CPU from a two-level grid, round for round as on the GPU: the
//! leaf cells become cells, merge rounds join pairs of cells where the cost model says so, each
//! cell's box is expanded, and the live cells are numbered in order. It is the reference the GPU
//! build is tested against and the structure the CPU mirror of the traversal walks.

use super::rules::{
    area_factors, expand, lower_sub_density, merges, pack_box, partner, rounds, sub_log2,
    sub_pairs_too_many, union, union_len, MergeCell, SUB_FLAG,
};
use super::{IrregularCell, IrregularGrid, IrregularOptions};
use crate::grid::two_level::leaf::{
    sub_cell_range, sub_pad, to_leaf_space, top_cell_coord, top_cell_lo, triangle_overlaps_cell,
    LeafBlock,
};
use crate::grid::two_level::TwoLevelGrid;
use crate::scene::Scene;
use glam::{IVec3, UVec3};
use rayon::prelude::*;

/// Leaf coordinate of slot `local` of block `k`.
fn block_coord(k: &LeafBlock, local: u32) -> UVec3 {
    let d = k.dims;
    k.lmin + UVec3::new(local % d.x, (local / d.x) % d.y, local / (d.x * d.y))
}

/// Top cell of every leaf slot.
fn slot_tops(two: &TwoLevelGrid) -> Vec<u32> {
    let mut tops = vec![0u32; two.leaves.len()];
    for (c, k) in two.blocks.iter().enumerate() {
        let b = two.leaf_begin[c] as usize;
        tops[b..b + k.cells() as usize].fill(c as u32);
    }
    tops
}

/// The largest leaf block extent per axis.
pub fn max_dims(blocks: &[LeafBlock]) -> UVec3 {
    blocks.iter().fold(UVec3::ZERO, |m, k| m.max(k.dims))
}

/// One merge round along `axis` over `cells` (indexed by slot; `None`: absorbed). Returns the
/// new cells and, per slot, the cell that absorbed it this round (itself if none).
fn merge_round(
    two: &TwoLevelGrid,
    cells: &[Option<MergeCell>],
    axis: usize,
    cap: u32,
) -> (Vec<Option<MergeCell>>, Vec<u32>) {
    let g = &two.params;
    let out: Vec<(Option<MergeCell>, u32)> = cells
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            let Some(c) = c else {
                return (None, i as u32);
            };
            let k = &two.blocks[c.top as usize];
            let keep = (Some(c.clone()), i as u32);
            let Some((p, lower)) = partner(k, c.lo, c.hi, axis) else {
                return keep;
            };
            let j = (two.leaf_begin[c.top as usize] + k.local_id(p)) as usize;
            let Some(o) = &cells[j] else {
                return keep;
            };
            let (a, b) = if lower { (c, o) } else { (o, c) };
            let s = a.hi[axis] - a.lo[axis];
            let mut want_lo = a.lo;
            want_lo[axis] = a.hi[axis];
            let mut want_hi = a.hi;
            want_hi[axis] += s;
            if b.lo != want_lo || b.hi != want_hi || o.lo != p {
                return keep;
            }
            if a.refs.len() + b.refs.len() > cap as usize {
                return keep;
            }
            let nu = union_len(&a.refs, &b.refs);
            let f = area_factors(g, k.res);
            let (na, nb) = (a.refs.len() as u32, b.refs.len() as u32);
            if !merges(f, a.hi - a.lo, b.hi - b.lo, b.hi - a.lo, na, nb, nu, cap) {
                return keep;
            }
            if lower {
                let m = MergeCell {
                    top: c.top,
                    lo: a.lo,
                    hi: b.hi,
                    refs: union(&a.refs, &b.refs),
                };
                (Some(m), i as u32)
            } else {
                (None, j as u32)
            }
        })
        .collect();
    out.into_iter().unzip()
}

/// The triangles of a cell that gets a sub-grid (log2 resolution `l`, its box leaf cell `c.lo` of
/// top cell `c.top`), each with the range of sub-cells (leaf coordinates at resolution `res << l`)
/// its padded box covers: the candidates of the GPU's "sub count".
fn sub_ranges_of<'a>(
    scene: &'a Scene,
    two: &'a TwoLevelGrid,
    c: &'a MergeCell,
    l: u32,
) -> impl Iterator<Item = (u32, [glam::Vec3; 3], IVec3, IVec3)> + 'a {
    let g = &two.params;
    let k = &two.blocks[c.top as usize];
    let coord = top_cell_coord(g, c.top);
    c.refs.iter().map(move |&t| {
        let tri = scene.triangle(t as usize);
        let (tlo, thi) = (
            tri[0].min(tri[1].min(tri[2])),
            tri[0].max(tri[1].max(tri[2])),
        );
        let (lo, hi) = sub_cell_range(g, two.cell_frames, coord, k.res, l, c.lo, tlo, thi);
        (t, tri, lo, hi)
    })
}

/// The candidate pairs of a cell's sub-grid.
fn sub_candidates(scene: &Scene, two: &TwoLevelGrid, c: &MergeCell, l: u32) -> u64 {
    sub_ranges_of(scene, two, c, l)
        .map(|(_, _, lo, hi)| {
            let d = (hi - lo + IVec3::ONE).as_uvec3();
            d.x as u64 * d.y as u64 * d.z as u64
        })
        .sum()
}

/// The sub-grid of a cell: per sub-cell (x fastest) its triangles in list order, the candidates
/// that pass the triangle-box test, as the GPU's pairs and stable sort give them.
fn sub_lists(scene: &Scene, two: &TwoLevelGrid, c: &MergeCell, l: u32) -> Vec<Vec<u32>> {
    let g = &two.params;
    let s = 1i32 << l;
    let k = &two.blocks[c.top as usize];
    let clo = top_cell_lo(g, top_cell_coord(g, c.top));
    let r = k.res << l;
    let pad = sub_pad(g, two.cell_frames, k.res, l);
    let first = (c.lo << l).as_ivec3();
    let mut lists = vec![Vec::new(); (s * s * s) as usize];
    for (t, tri, lo, hi) in sub_ranges_of(scene, two, c, l) {
        let q = tri.map(|p| to_leaf_space(g, clo, r, p));
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    if triangle_overlaps_cell(q, IVec3::new(x, y, z), pad) {
                        let d = IVec3::new(x, y, z) - first;
                        lists[((d.z * s + d.y) * s + d.x) as usize].push(t);
                    }
                }
            }
        }
    }
    lists
}

/// Builds the irregular grid over a finished two-level grid of `scene`.
pub fn build_irregular_cpu(
    scene: &Scene,
    two: &TwoLevelGrid,
    opts: &IrregularOptions,
) -> IrregularGrid {
    let tops = slot_tops(two);
    let mut cells: Vec<Option<MergeCell>> = (0..two.leaves.len())
        .map(|s| {
            let top = tops[s];
            let k = &two.blocks[top as usize];
            let lo = block_coord(k, s as u32 - two.leaf_begin[top as usize]);
            Some(MergeCell {
                top,
                lo,
                hi: lo + UVec3::ONE,
                refs: two.leaf(s).to_vec(),
            })
        })
        .collect();
    let mut owner: Vec<u32> = (0..cells.len() as u32).collect();
    if opts.merge {
        for (axis, _) in rounds(max_dims(&two.blocks)) {
            let (next, link) = merge_round(two, &cells, axis as usize, opts.merge_cap);
            for o in owner.iter_mut() {
                *o = link[*o as usize];
            }
            cells = next;
        }
    }
    // Live cells numbered in slot order; each expanded.
    let mut ids = vec![u32::MAX; cells.len()];
    let mut n = 0u32;
    for (i, c) in cells.iter().enumerate() {
        if c.is_some() {
            ids[i] = n;
            n += 1;
        }
    }
    let live: Vec<(usize, &MergeCell)> = cells
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.as_ref().map(|c| (i, c)))
        .collect();
    // Each live cell's sub-grid resolution (log2; 0 for none), at a lower density, or none at
    // all, where their candidate pairs would pass the budget (as the GPU build decides from its
    // candidate total).
    let mut o = *opts;
    let mut lowering = 0;
    let subs: Vec<u32> = loop {
        let subs: Vec<u32> = live
            .iter()
            .map(|&(_, c)| {
                let n = c.refs.len() as u32;
                sub_log2(c.lo, c.hi, n, o.sub_min, o.sub_density)
            })
            .collect();
        let candidates: u64 = live
            .par_iter()
            .zip(subs.par_iter())
            .filter(|(_, &l)| l > 0)
            .map(|(&(_, c), &l)| sub_candidates(scene, two, c, l))
            .sum();
        if !sub_pairs_too_many(candidates, two.refs.len() as u64) {
            break subs;
        }
        lowering += 1;
        lower_sub_density(&mut o, lowering);
    };
    let boxes: Vec<[u32; 3]> = live
        .par_iter()
        .zip(subs.par_iter())
        .map(|(&(_, c), &sub)| {
            let k = &two.blocks[c.top as usize];
            let begin = two.leaf_begin[c.top as usize];
            // A cell with a sub-grid keeps its box: the sub-grid covers that box alone.
            let (elo, ehi) = if opts.expand && sub == 0 {
                expand(opts.expand_work, k, c.lo, c.hi, &c.refs, |l| {
                    let o = owner[(begin + k.local_id(l)) as usize];
                    (
                        o,
                        &cells[o as usize].as_ref().expect("owners are live").refs[..],
                    )
                })
            } else {
                (c.lo, c.hi)
            };
            pack_box(elo, ehi)
        })
        .collect();
    let mut refs = Vec::new();
    let mut out = Vec::with_capacity(live.len());
    let mut sub_cells = 0u32;
    for ((&(_, c), b), &sub) in live.iter().zip(boxes).zip(&subs) {
        if sub > 0 {
            out.push(IrregularCell {
                begin: SUB_FLAG | sub_cells,
                end: sub,
                ebox: b,
            });
            sub_cells += 1 << (3 * sub);
            continue;
        }
        let begin = refs.len() as u32;
        refs.extend_from_slice(&c.refs);
        out.push(IrregularCell {
            begin,
            end: refs.len() as u32,
            ebox: b,
        });
    }
    // The sub-cells' lists follow the cells' references, in sub-cell order.
    let lists: Vec<Vec<Vec<u32>>> = live
        .par_iter()
        .zip(subs.par_iter())
        .filter(|(_, &sub)| sub > 0)
        .map(|(&(_, c), &sub)| sub_lists(scene, two, c, sub))
        .collect();
    let mut sub_ranges = Vec::with_capacity(sub_cells as usize);
    for list in lists.iter().flatten() {
        let begin = refs.len() as u32;
        refs.extend_from_slice(list);
        sub_ranges.push(if list.is_empty() {
            [0, 0]
        } else {
            [begin, refs.len() as u32]
        });
    }
    IrregularGrid {
        params: two.params,
        blocks: two.blocks.clone(),
        leaf_begin: two.leaf_begin.clone(),
        map: owner.iter().map(|&o| ids[o as usize]).collect(),
        cells: out,
        refs,
        sub_ranges,
        leaf_cells: two.leaves.len() as u64,
        leaf_refs: two.refs.len() as u64,
        cell_frames: two.cell_frames,
        spanning: two.spanning.clone(),
    }
}
