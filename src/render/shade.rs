//! Shading from the geometric normal: a headlight term so shape reads clearly, times the triangle's
//! diffuse colour. PNGs go through `output::OutputFile`, so a failed run never leaves a half-written image.

use crate::scene::Basis;
use crate::scene::Scene;
use crate::traverse::Hit;
use anyhow::{Context as _, Result};
use glam::Vec3;
use std::path::Path;

pub fn shade(
    scene: &Scene,
    hits: &[Hit],
    basis: &Basis,
    width: u32,
    height: u32,
) -> image::RgbImage {
    let mut img = image::RgbImage::new(width, height);
    for y in 0..height {
        for x in 0..width {
            let h = hits[(y * width + x) as usize];
            let rgb = if h.is_hit() && (h.id as usize) < scene.triangle_count() {
                let [a, b, c] = scene.triangle(h.id as usize);
                let n = (b - a).cross(c - a).normalize_or_zero();
                let d = Vec3::from(basis.ray(x, y).dir).normalize();
                let lambert = n.dot(d).abs();
                let k = 0.12 + 0.88 * lambert;
                let alb = scene.albedo(h.id as usize);
                [alb[0] * k, alb[1] * k, alb[2] * k]
            } else {
                let s = y as f32 / height as f32;
                [0.05 + 0.05 * s, 0.06 + 0.05 * s, 0.09 + 0.06 * s]
            };
            let enc = |v: f32| (v.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0 + 0.5) as u8;
            img.put_pixel(x, y, image::Rgb([enc(rgb[0]), enc(rgb[1]), enc(rgb[2])]));
        }
    }
    img
}

pub fn write_png(img: &image::RgbImage, path: &Path) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .with_context(|| format!("{}: cannot encode the image", path.display()))?;
    crate::output::write_all(path, &bytes)
}
