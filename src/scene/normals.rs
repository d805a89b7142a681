//! Shading normals: the file's corner normals where it gives them, otherwise computed per corner
//! as the area-weighted mean of the face normals around the corner's vertex, over the faces within
//! a crease angle of the corner's own face (so hard edges stay hard).

use super::Scene;
use glam::Vec3;

/// Faces whose normals differ by more than this stay sharp across their shared vertex.
pub const DEFAULT_CREASE_DEGREES: f32 = 60.0;

/// A triangle's geometric normal, scaled by twice its area.
fn face_normal(scene: &Scene, t: usize) -> Vec3 {
    let [a, b, c] = scene.triangle(t);
    (b - a).cross(c - a)
}

/// One unit normal per triangle corner (`3 * triangles`). A degenerate face (or a zero sum)
/// keeps its own geometric normal, or +z if it has none.
pub fn corner_normals(scene: &Scene, crease_degrees: f32) -> Vec<[f32; 3]> {
    let tris = scene.triangle_count();
    if scene.normals.len() == 3 * tris {
        return scene
            .normals
            .iter()
            .enumerate()
            .map(|(k, n)| {
                let n = Vec3::from(*n).normalize_or_zero();
                let n = if n == Vec3::ZERO {
                    face_normal(scene, k / 3).normalize_or(Vec3::Z)
                } else {
                    n
                };
                n.to_array()
            })
            .collect();
    }
    let faces: Vec<Vec3> = (0..tris).map(|t| face_normal(scene, t)).collect();
    // Faces around each vertex (compressed rows).
    let mut start = vec![0u32; scene.positions.len() + 1];
    for tri in &scene.indices {
        for &v in tri {
            start[v as usize + 1] += 1;
        }
    }
    for i in 0..scene.positions.len() {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut around = vec![0u32; 3 * tris];
    for (t, tri) in scene.indices.iter().enumerate() {
        for &v in tri {
            around[fill[v as usize] as usize] = t as u32;
            fill[v as usize] += 1;
        }
    }
    let cos_crease = crease_degrees.to_radians().cos();
    let mut out = Vec::with_capacity(3 * tris);
    for (t, tri) in scene.indices.iter().enumerate() {
        let own = faces[t].normalize_or_zero();
        for &v in tri {
            let (a, b) = (start[v as usize] as usize, start[v as usize + 1] as usize);
            let sum: Vec3 = around[a..b]
                .iter()
                .map(|&f| faces[f as usize])
                .filter(|n| n.normalize_or_zero().dot(own) >= cos_crease)
                .sum();
            let n = sum.normalize_or_zero();
            out.push(
                if n == Vec3::ZERO {
                    own.normalize_or(Vec3::Z)
                } else {
                    n
                }
                .to_array(),
            );
        }
    }
    out
}

/// Whether every corner normal is its face's own normal (then shading needs none of them).
pub fn all_flat(scene: &Scene, normals: &[[f32; 3]]) -> bool {
    normals.iter().enumerate().all(|(k, n)| {
        let f = face_normal(scene, k / 3).normalize_or_zero();
        f == Vec3::ZERO || Vec3::from(*n).dot(f) >= 1.0 - 1e-6
    })
}
