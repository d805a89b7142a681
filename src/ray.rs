//! Rays and hits as the GPU stores them and as RAYS and HITS files hold them: the types every
//! layer above (scenes, cameras, traversal, backends) shares.

use bytemuck::{Pod, Zeroable};

/// A ray as stored on the GPU and in RAYS files: origin, tmin, direction, tmax.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct Ray {
    pub origin: [f32; 3],
    pub tmin: f32,
    pub dir: [f32; 3],
    pub tmax: f32,
}

/// A hit as stored on the GPU and in HITS files: `t` (+inf on a miss), the triangle id
/// (`MISS` on a miss) and the barycentrics u, v of `p = (1-u-v) v0 + u v1 + v v2`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub id: u32,
    pub u: f32,
    pub v: f32,
}

impl Ray {
    /// Finite origin and direction, a non-zero direction and `tmin <= tmax`; every backend answers
    /// any other ray with a miss.
    pub fn is_valid(&self) -> bool {
        let o = glam::Vec3::from(self.origin);
        let d = glam::Vec3::from(self.dir);
        o.is_finite()
            && d.is_finite()
            && !self.tmin.is_nan()
            && !self.tmax.is_nan()
            && d != glam::Vec3::ZERO
            && self.tmin <= self.tmax
    }
}

pub const MISS: u32 = u32::MAX;
/// The triangle index of an any-hit answer from a backend whose occlusion query names no triangle
/// (Embree's `rtcOccluded1`): the ray is blocked, by which triangle is unknown.
pub const OCCLUDED: u32 = u32::MAX - 1;

impl Hit {
    pub const NONE: Hit = Hit {
        t: f32::INFINITY,
        id: MISS,
        u: 0.0,
        v: 0.0,
    };
    pub fn is_hit(&self) -> bool {
        self.id != MISS
    }
}

/// The near-square image (width, rows) that the traversal's plain launch, and the driver peer's
/// launch, lay over a list of `count` rays: a list of camera rays in rows of about that width
/// (bench's sets are) then gives each workgroup neighbouring rays.
pub fn list_image(count: u64) -> (u32, u32) {
    let side = ((count as f64).sqrt().ceil() as u64).max(1);
    (side as u32, count.div_ceil(side) as u32)
}

#[cfg(test)]
mod tests {
    use super::list_image;

    /// The image holds every ray, leaves no row empty, and is about square.
    #[test]
    fn list_image_holds_every_ray() {
        let counts = (1..=5000u64).chain([1 << 20, (1 << 20) + 1, 3_000_017, 1 << 27]);
        for n in counts {
            let (w, h) = list_image(n);
            let (w, h) = (w as u64, h as u64);
            assert!(w * h >= n && w * (h - 1) < n, "{n}: {w}x{h}");
            assert!(w >= h && w - h <= 1, "{n}: {w}x{h} is not near-square");
        }
        assert_eq!(list_image(1 << 20), (1024, 1024));
    }
}
