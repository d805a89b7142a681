//! The grid description shared by the GPU stages (mirror of `struct GridParams` in glsl/common.glsl)
//! and the CPU mirror of how the bounds stage derives it.

use bytemuck::{Pod, Zeroable};
use glam::{IVec3, UVec3, Vec3};

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GridParams {
    pub bmin: [f32; 4],
    pub bmax: [f32; 4],
    pub cell: [f32; 4],
    pub inv_cell: [f32; 4],
    pub res: [u32; 4],
    pub info: [u32; 4],
    pub bmin_bits: [u32; 4],
    pub bmax_bits: [u32; 4],
    pub refs: [u32; 4],
    /// Spanning triangles (`spanning_cut`): x: the list's capacity (0: the build keeps none);
    /// y: triangles counted as spanning; z: triangles the list holds.
    pub span: [u32; 4],
}

/// Mirror of `spanning_cut` in glsl/grid/cells.glsl: a triangle whose padded box covers at least
/// this many cells of a grid of resolution `r` (a quarter of its largest cross-section, and two
/// cells) is a wall or a floor of the scene's size. Where the build keeps spanning triangles,
/// every ray tests them once before its walk instead of in every cell they fill.
pub fn spanning_cut(r: UVec3) -> u32 {
    let face = (r.x * r.y).max(r.y * r.z).max(r.x * r.z);
    (face / 4).max(2)
}

/// What the host sets before the bounds stage runs: empty box encodings and zeroed counters.
pub fn initial_params() -> GridParams {
    GridParams {
        bmin_bits: [u32::MAX; 4],
        bmax_bits: [0; 4],
        ..Default::default()
    }
}

impl GridParams {
    pub fn res(&self) -> UVec3 {
        UVec3::new(self.res[0], self.res[1], self.res[2])
    }
    /// Spanning triangles the structure keeps in its list (tested by every ray before its walk).
    pub fn spanning(&self) -> u32 {
        self.span[2]
    }
    /// Bytes of the spanning list: it holds `--spanning` entries (`span[0]`), the most the count
    /// stage may keep. That capacity is also the count stage's limit, above which it keeps none,
    /// and a one-submission rebuild learns the count kept only at its end, so the list is not
    /// cut to the count kept.
    pub fn spanning_bytes(&self) -> u64 {
        self.span[0] as u64 * 4
    }
    pub fn cells(&self) -> u64 {
        self.res[0] as u64 * self.res[1] as u64 * self.res[2] as u64
    }
    pub fn lo(&self) -> Vec3 {
        Vec3::new(self.bmin[0], self.bmin[1], self.bmin[2])
    }
    pub fn hi(&self) -> Vec3 {
        Vec3::new(self.bmax[0], self.bmax[1], self.bmax[2])
    }
    pub fn cell_size(&self) -> Vec3 {
        Vec3::new(self.cell[0], self.cell[1], self.cell[2])
    }
    pub fn inv_cell_size(&self) -> Vec3 {
        Vec3::new(self.inv_cell[0], self.inv_cell[1], self.inv_cell[2])
    }
    pub fn pad(&self) -> f32 {
        self.bmin[3]
    }
    /// The largest coordinate magnitude of the box.
    pub fn magnitude(&self) -> f32 {
        self.bmax[3]
    }
    pub fn total_refs(&self) -> u64 {
        self.refs[0] as u64 | ((self.refs[1] as u64) << 32)
    }
    pub fn clamped(&self) -> bool {
        self.info[0] != 0
    }

    /// Cells a triangle is inserted into: its bounding box widened by `pad` cells (mirror of
    /// `triangle_cell_range` in glsl/cells.glsl, same f32 operations in the same order).
    pub fn cell_range(&self, tri: &[Vec3; 3]) -> (IVec3, IVec3) {
        let lo = tri[0].min(tri[1].min(tri[2]));
        let hi = tri[0].max(tri[1].max(tri[2]));
        let inv = self.inv_cell_size();
        let pad = Vec3::splat(self.pad());
        let lo_f = (lo - self.lo()) * inv - pad;
        let hi_f = (hi - self.lo()) * inv + pad;
        let top = (self.res().as_ivec3() - IVec3::ONE).as_vec3();
        (
            lo_f.floor().clamp(Vec3::ZERO, top).as_ivec3(),
            hi_f.floor().clamp(Vec3::ZERO, top).as_ivec3(),
        )
    }

    pub fn cell_id(&self, c: IVec3) -> u32 {
        (c.z as u32 * self.res[1] + c.y as u32) * self.res[0] + c.x as u32
    }
}

/// Mirror of `grid_resolution` in glsl/resolution.glsl (see there for the rule).
pub fn resolution(ext: Vec3, tris: u32, density: f32, max_cells: u32) -> (UVec3, bool) {
    let ext = ext.to_array();
    let mut live = ext.map(|e| e > 0.0);
    let target = (density * tris as f32).max(1.0);
    let mut s = 0.0f32;
    for _ in 0..3 {
        let m = live.iter().filter(|&&a| a).count();
        if m == 0 {
            break;
        }
        let prod: f32 = (0..3).filter(|&a| live[a]).map(|a| ext[a]).product();
        s = (target / prod).powf(1.0 / m as f32);
        let mut changed = false;
        for a in 0..3 {
            if live[a] && ext[a] * s < 1.0 {
                live[a] = false;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let m = live.iter().filter(|&&a| a).count();
    let mut nf = [1.0f32; 3];
    for a in 0..3 {
        if live[a] {
            nf[a] = (ext[a] * s).floor().max(1.0);
        }
    }
    let total: f32 = nf.iter().product();
    let mut clamped = false;
    if total > max_cells as f32 && m > 0 {
        clamped = true;
        s *= (max_cells as f32 / total).powf(1.0 / m as f32);
        for a in 0..3 {
            if live[a] {
                nf[a] = (ext[a] * s).floor().max(1.0);
            }
        }
    }
    let mut n = nf.map(|f| f.min(max_cells as f32) as u32);
    for _ in 0..64 {
        if (n[0] as u64 * n[1] as u64 * n[2] as u64) <= max_cells as u64 {
            break;
        }
        clamped = true;
        let a = if n[0] >= n[1] && n[0] >= n[2] {
            0
        } else if n[1] >= n[2] {
            1
        } else {
            2
        };
        n[a] -= 1;
    }
    (UVec3::from(n), clamped)
}

/// The whole parameter block the bounds stage would write for a scene with this box.
pub fn params_for_bounds(
    lo: Vec3,
    hi: Vec3,
    tris: u32,
    density: f32,
    max_cells: u32,
) -> GridParams {
    let ext = hi - lo;
    let (n, clamped) = resolution(ext, tris, density, max_cells);
    let nf = n.as_vec3();
    let mut cell = [0.0f32; 4];
    let mut inv = [0.0f32; 4];
    for a in 0..3 {
        if ext[a] > 0.0 {
            cell[a] = ext[a] / nf[a];
            inv[a] = nf[a] / ext[a];
        }
    }
    let mag = lo.abs().max(hi.abs()).max_element();
    let inv_max = inv[0].max(inv[1]).max(inv[2]);
    let pad = 1e-4 + 16.0 * 1.192_092_9e-7 * mag * inv_max;
    GridParams {
        bmin: [lo.x, lo.y, lo.z, pad],
        bmax: [hi.x, hi.y, hi.z, mag],
        cell,
        inv_cell: inv,
        res: [n.x, n.y, n.z, n.x.wrapping_mul(n.y).wrapping_mul(n.z)],
        info: [clamped as u32, tris, 0, 0],
        ..Default::default()
    }
}
