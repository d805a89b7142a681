//! Mirror of the "top skip" stage (glsl/grid/top_skip.comp): each top cell's L-infinity
//! distance, in top cells, to the nearest top cell with content, by the same three separable
//! passes (x from the occupancy, then y, then z) and the same cap.

use super::leaf::LeafBlock;
use glam::UVec3;

/// The distance of a grid without content, and the most any distance is.
pub const SKIP_CAP: u32 = 65535;

/// One pass along `axis`: per cell the minimum over the axis of max(value, offset).
fn pass(res: UVec3, axis: usize, value: impl Fn(usize) -> u32) -> Vec<u32> {
    let n = (res.x * res.y * res.z) as usize;
    let stride = match axis {
        0 => 1,
        1 => res.x as usize,
        _ => (res.x * res.y) as usize,
    };
    (0..n)
        .map(|i| {
            let c = [
                i % res.x as usize,
                (i / res.x as usize) % res.y as usize,
                i / (res.x * res.y) as usize,
            ];
            let first = i - c[axis] * stride;
            (0..res[axis] as usize)
                .map(|j| value(first + j * stride).max(j.abs_diff(c[axis]) as u32))
                .fold(SKIP_CAP, u32::min)
        })
        .collect()
}

/// Sets every block's `skip` for a top grid of `res` cells.
pub fn set_skips(blocks: &mut [LeafBlock], res: UVec3) {
    let x = pass(res, 0, |i| if blocks[i].is_empty() { SKIP_CAP } else { 0 });
    let xy = pass(res, 1, |i| x[i]);
    let xyz = pass(res, 2, |i| xy[i]);
    for (k, d) in blocks.iter_mut().zip(xyz) {
        k.skip = d;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the definition: the smallest L-infinity distance to a cell with content.
    #[test]
    fn skips_are_chebyshev_distances() {
        let res = UVec3::new(7, 5, 4);
        let n = (res.x * res.y * res.z) as usize;
        let full = |i: usize| i % 11 == 3 || i == 17;
        let mut blocks: Vec<LeafBlock> = (0..n)
            .map(|i| LeafBlock {
                res: UVec3::splat(full(i) as u32),
                ..Default::default()
            })
            .collect();
        set_skips(&mut blocks, res);
        let coord = |i: usize| {
            let r = res.as_ivec3();
            glam::IVec3::new(
                i as i32 % r.x,
                (i as i32 / r.x) % r.y,
                i as i32 / (r.x * r.y),
            )
        };
        for (i, k) in blocks.iter().enumerate() {
            let want = (0..n)
                .filter(|&j| full(j))
                .map(|j| (coord(i) - coord(j)).abs().max_element() as u32)
                .min()
                .unwrap();
            assert_eq!(k.skip, want, "cell {i}");
        }
        let mut none = vec![LeafBlock::default(); 8];
        set_skips(&mut none, UVec3::splat(2));
        assert!(none.iter().all(|k| k.skip == SKIP_CAP));
    }
}
