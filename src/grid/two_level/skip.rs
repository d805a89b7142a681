//! Mirror of the "top skip" stage (glsl/grid/top_skip.comp): for each empty top cell, a box of
//! empty top cells around it, which a walk in that cell leaves in one step.
//!
//! Whether a box of cells is empty is eight reads of a summed-volume table of the top cells with
//! content (three separable prefix passes, x then y then z). The box starts as the largest empty
//! cube centred on the cell (clipped to the grid; found by bisection), so it holds every cell the
//! walk skipped before boxes (the cube of cells within the L-infinity distance to content minus
//! one). Then each of the six faces grows in turn by a step that doubles after every success and
//! halves after a failure, until a one-cell step fails, the grid ends or the round bound is
//! reached: a box that stops early is still empty, only smaller. Integer arithmetic throughout,
//! so the GPU's boxes equal these exactly.

use super::leaf::{grid_coord, LeafBlock};
use glam::{IVec3, UVec3};

/// Rounds of face growth at most (every face either grows, halves its step or stops per round).
const GROW_ROUNDS: u32 = 64;

/// The most cells a box reaches past its cell on one side (its 16-bit field).
const REACH_CAP: u32 = 65535;

/// Inclusive prefix sums of `value` along `axis` of a grid of `res` cells.
fn prefix(res: UVec3, axis: usize, value: impl Fn(usize) -> u32) -> Vec<u32> {
    let n = (res.x * res.y * res.z) as usize;
    let stride = match axis {
        0 => 1,
        1 => res.x as usize,
        _ => (res.x * res.y) as usize,
    };
    (0..n)
        .map(|i| {
            let c = grid_coord(res, i as u32)[axis] as usize;
            let first = i - c * stride;
            (0..=c).fold(0u32, |s, j| s.wrapping_add(value(first + j * stride)))
        })
        .collect()
}

/// The summed-volume table of the top cells with content: entry (x, y, z) counts those in
/// [0, x] x [0, y] x [0, z].
fn content_table(blocks: &[LeafBlock], res: UVec3) -> Vec<u32> {
    let x = prefix(res, 0, |i| (!blocks[i].is_empty()) as u32);
    let xy = prefix(res, 1, |i| x[i]);
    prefix(res, 2, |i| xy[i])
}

/// Cells with content in the box [lo, hi] (inclusive, inside the grid) from the table `t`.
fn content_in(t: &[u32], res: UVec3, lo: IVec3, hi: IVec3) -> u32 {
    let at = |x: i32, y: i32, z: i32| {
        if x < 0 || y < 0 || z < 0 {
            0
        } else {
            t[((z as u32 * res.y + y as u32) * res.x + x as u32) as usize]
        }
    };
    let (a, b) = (lo - IVec3::ONE, hi);
    at(b.x, b.y, b.z)
        .wrapping_sub(at(a.x, b.y, b.z))
        .wrapping_sub(at(b.x, a.y, b.z))
        .wrapping_sub(at(b.x, b.y, a.z))
        .wrapping_add(at(a.x, a.y, b.z))
        .wrapping_add(at(a.x, b.y, a.z))
        .wrapping_add(at(b.x, a.y, a.z))
        .wrapping_sub(at(a.x, a.y, a.z))
}

/// The largest empty cube of cells within `r` of empty cell `c` (clipped to the grid), by
/// bisection over r (an empty cube's smaller cubes are empty).
fn empty_cube(t: &[u32], res: UVec3, c: IVec3) -> u32 {
    let last = res.as_ivec3() - IVec3::ONE;
    let (mut lo, mut hi) = (0u32, res.max_element());
    while lo < hi {
        let mid = (lo + hi).div_ceil(2);
        let m = IVec3::splat(mid as i32);
        if content_in(t, res, (c - m).max(IVec3::ZERO), (c + m).min(last)) == 0 {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    lo
}

/// The empty box grown around empty cell `c` (see the module's comment), as (lo, hi).
fn grow_box(t: &[u32], res: UVec3, c: IVec3) -> (IVec3, IVec3) {
    let r = res.as_ivec3();
    // From the largest empty cube around the cell, so that the box holds it: growing from the
    // cell alone, a face whose doubled step fails may find its slab taken by the others' growth.
    let m = IVec3::splat(empty_cube(t, res, c).min(REACH_CAP) as i32);
    let (mut lo, mut hi) = ((c - m).max(IVec3::ZERO), (c + m).min(r - IVec3::ONE));
    let mut step = [1i32; 6];
    let mut done = 0u32;
    for _ in 0..GROW_ROUNDS {
        if done == 0x3f {
            break;
        }
        for (f, s) in step.iter_mut().enumerate() {
            if done & (1 << f) != 0 {
                continue;
            }
            let (a, above) = (f / 2, f % 2 == 1);
            let reach = if above { hi[a] - c[a] } else { c[a] - lo[a] };
            let room = if above { r[a] - 1 - hi[a] } else { lo[a] }.min(REACH_CAP as i32 - reach);
            let k = (*s).min(room);
            if k == 0 {
                done |= 1 << f;
                continue;
            }
            let (mut slo, mut shi) = (lo, hi);
            if above {
                slo[a] = hi[a] + 1;
                shi[a] = hi[a] + k;
            } else {
                slo[a] = lo[a] - k;
                shi[a] = lo[a] - 1;
            }
            if content_in(t, res, slo, shi) == 0 {
                if above {
                    hi[a] += k;
                } else {
                    lo[a] -= k;
                }
                *s = k * 2;
            } else if k > 1 {
                *s = k / 2;
            } else {
                done |= 1 << f;
            }
        }
    }
    (lo, hi)
}

/// Sets every empty block's `reach` for a top grid of `res` cells (content cells keep 0).
pub fn set_skips(blocks: &mut [LeafBlock], res: UVec3) {
    let t = content_table(blocks, res);
    for (i, k) in blocks.iter_mut().enumerate() {
        if !k.is_empty() {
            continue;
        }
        let c = grid_coord(res, i as u32).as_ivec3();
        let (lo, hi) = grow_box(&t, res, c);
        let (below, above) = ((c - lo).as_uvec3(), (hi - c).as_uvec3());
        k.reach = [0, 1, 2].map(|a| below[a] | (above[a] << 16));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coord(res: UVec3, i: usize) -> IVec3 {
        grid_coord(res, i as u32).as_ivec3()
    }

    /// Every box is empty, holds its cell and the cube of cells nearer than any content, lies in
    /// the grid, and no face could grow by one more layer where the rounds did not run out; a grid
    /// without content gives the whole grid.
    #[test]
    fn boxes_are_empty_and_maximal_per_face() {
        let res = UVec3::new(9, 6, 5);
        let n = (res.x * res.y * res.z) as usize;
        let full = |i: usize| i % 23 == 3 || i == 17 || i == 200;
        let mut blocks: Vec<LeafBlock> = (0..n)
            .map(|i| LeafBlock {
                res: UVec3::splat(full(i) as u32),
                ..Default::default()
            })
            .collect();
        set_skips(&mut blocks, res);
        let empty_box = |lo: IVec3, hi: IVec3| {
            (0..n).all(|j| {
                let p = coord(res, j);
                !full(j) || p.cmplt(lo).any() || p.cmpgt(hi).any()
            })
        };
        let mut grown = 0;
        for (i, k) in blocks.iter().enumerate() {
            let c = coord(res, i);
            if full(i) {
                assert_eq!(k.reach, [0; 3], "cell {i}");
                continue;
            }
            let below = IVec3::from_array(k.reach.map(|w| (w & 0xffff) as i32));
            let above = IVec3::from_array(k.reach.map(|w| (w >> 16) as i32));
            let (lo, hi) = (c - below, c + above);
            assert!(
                lo.cmpge(IVec3::ZERO).all() && hi.cmplt(res.as_ivec3()).all(),
                "cell {i}"
            );
            assert!(empty_box(lo, hi), "cell {i}: box {lo} - {hi} holds content");
            // It holds the cube of cells nearer than the nearest content (the skip before boxes).
            let d = (0..n)
                .filter(|&j| full(j))
                .map(|j| (coord(res, j) - c).abs().max_element())
                .min()
                .unwrap();
            let cube = IVec3::splat(d - 1);
            let last = res.as_ivec3() - IVec3::ONE;
            assert!(
                lo.cmple((c - cube).max(IVec3::ZERO)).all() && hi.cmpge((c + cube).min(last)).all(),
                "cell {i}: box {lo} - {hi} misses the cube of radius {}",
                d - 1
            );
            for a in 0..3 {
                let (mut l2, mut h2) = (lo, hi);
                l2[a] -= 1;
                h2[a] += 1;
                assert!(
                    lo[a] == 0 || !empty_box(l2, hi),
                    "cell {i} could grow below on {a}"
                );
                assert!(
                    hi[a] == res[a] as i32 - 1 || !empty_box(lo, h2),
                    "cell {i} above on {a}"
                );
            }
            grown += (below + above).element_sum();
        }
        assert!(grown > 0);
        let mut none = vec![LeafBlock::default(); 24];
        set_skips(&mut none, UVec3::new(2, 3, 4));
        for (i, k) in none.iter().enumerate() {
            let c = coord(UVec3::new(2, 3, 4), i);
            let hi = IVec3::new(1, 2, 3) - c;
            let want = [0, 1, 2].map(|a| c[a] as u32 | ((hi[a] as u32) << 16));
            assert_eq!(k.reach, want, "cell {i}");
        }
    }
}
