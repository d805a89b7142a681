//! Writing rendered images, chosen by the output's extension: `.png` (sRGB, tone-mapped with a
//! filmic curve) or `.exr` (linear float RGB). Written whole through `output::write_all`, so a
//! failed run never leaves half an image; any other extension is an error.

use anyhow::{bail, Context as _, Result};
use std::path::Path;

/// The fitted ACES filmic curve (Narkowicz 2015), then sRGB encoding.
fn tone_map(x: f32) -> u8 {
    let x = x.max(0.0);
    let y = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14);
    let y = y.clamp(0.0, 1.0);
    let s = if y <= 0.0031308 {
        12.92 * y
    } else {
        1.055 * y.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// What the extension of `path` asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageKind {
    Png,
    Exr,
}

pub fn kind_of(path: &Path) -> Result<ImageKind> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Ok(ImageKind::Png),
        Some("exr") => Ok(ImageKind::Exr),
        _ => bail!(
            "{}: unknown image type; use .png (tone-mapped sRGB) or .exr (linear float)",
            path.display()
        ),
    }
}

/// Encodes a linear RGB image (rows from the top) for `path`'s extension and writes it.
pub fn write_image(path: &Path, width: u32, height: u32, rgb: &[[f32; 3]]) -> Result<()> {
    let mut bytes = Vec::new();
    let mut cursor = std::io::Cursor::new(&mut bytes);
    match kind_of(path)? {
        ImageKind::Png => {
            let img = image::RgbImage::from_fn(width, height, |x, y| {
                let c = rgb[(y * width + x) as usize];
                image::Rgb([tone_map(c[0]), tone_map(c[1]), tone_map(c[2])])
            });
            img.write_to(&mut cursor, image::ImageFormat::Png)
        }
        ImageKind::Exr => {
            let img = image::Rgb32FImage::from_fn(width, height, |x, y| {
                image::Rgb(rgb[(y * width + x) as usize])
            });
            img.write_to(&mut cursor, image::ImageFormat::OpenExr)
        }
    }
    .with_context(|| format!("{}: cannot encode the image", path.display()))?;
    crate::output::write_all(path, &bytes)
}

/// Writes an 8-bit RGB image (charts) as PNG.
pub fn write_png(img: &image::RgbImage, path: &Path) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .with_context(|| format!("{}: cannot encode the image", path.display()))?;
    crate::output::write_all(path, &bytes)
}

/// Reads a linear RGB EXR back (the `converge` reference and the tests).
pub fn read_exr(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let img = image::open(path)
        .with_context(|| format!("{}: cannot read the image", path.display()))?
        .into_rgb32f();
    let (w, h) = img.dimensions();
    Ok((w, h, img.pixels().map(|p| p.0).collect()))
}
