//! Speed against error for images (`gridray converge`): a reference image (rendered at many
//! samples with its own seed, or read from an EXR), then renders at 1, 2, 4, ... samples per
//! pixel, each with its GPU time and its relative mean squared error against the reference. For an
//! unbiased renderer the error falls as 1/time: a slope of -1 in log-log.

use crate::backend::gpu_grid::GpuGridBackend;
use crate::render::path::{render_path, PathOptions};
use crate::scene::{Camera, Scene};
use crate::vk::Context;
use anyhow::{bail, Result};
use serde::Serialize;
use std::path::PathBuf;

/// Pixels darker than this count their error against it (the usual relMSE guard).
pub const REL_MSE_EPSILON: f64 = 1e-2;

#[derive(Clone, Debug)]
pub struct ConvergeOptions {
    /// The renders' options (their spp is set per point).
    pub path: PathOptions,
    /// Samples per pixel of the reference render.
    pub reference_spp: u32,
    /// A linear EXR to use as the reference instead.
    pub reference: Option<PathBuf>,
    /// The largest sample count (a power of two; every power of two up to it is rendered).
    pub max_spp: u32,
}

#[derive(Clone, Debug, Serialize)]
pub struct ConvergePoint {
    pub spp: u32,
    pub gpu_ms: f64,
    pub rel_mse: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct ConvergeResult {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    /// Where the reference came from: its sample count, or the file.
    pub reference: String,
    pub points: Vec<ConvergePoint>,
    /// Least-squares slope of log relMSE against log GPU time (expected close to -1).
    pub slope_time: f64,
    /// The same against log samples per pixel.
    pub slope_spp: f64,
}

/// Mean over pixels and channels of (x - r)^2 / (r^2 + REL_MSE_EPSILON).
pub fn rel_mse(image: &[[f32; 3]], reference: &[[f32; 3]]) -> f64 {
    let mut sum = 0.0;
    for (a, r) in image.iter().zip(reference) {
        for c in 0..3 {
            let (x, y) = (a[c] as f64, r[c] as f64);
            sum += (x - y) * (x - y) / (y * y + REL_MSE_EPSILON);
        }
    }
    sum / (3 * image.len().max(1)) as f64
}

/// Least-squares slope of log y against log x.
pub fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = p.len() as f64;
    let (mx, my) = (
        p.iter().map(|q| q.0).sum::<f64>() / n,
        p.iter().map(|q| q.1).sum::<f64>() / n,
    );
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    let sxx: f64 = p.iter().map(|q| (q.0 - mx) * (q.0 - mx)).sum();
    sxy / sxx
}

pub fn run(
    ctx: &Context,
    backend: &mut GpuGridBackend<'_>,
    scene: &Scene,
    camera: &Camera,
    o: &ConvergeOptions,
    mut progress: impl FnMut(&str),
) -> Result<ConvergeResult> {
    if o.max_spp < 2 || !o.max_spp.is_power_of_two() {
        bail!(
            "--max-spp {} must be a power of two of at least 2",
            o.max_spp
        );
    }
    let (w, h) = (o.path.width, o.path.height);
    let (reference, what) = match &o.reference {
        Some(p) => {
            let (rw, rh, rgb) = crate::render::image_out::read_exr(p)?;
            if (rw, rh) != (w, h) {
                bail!(
                    "{}: the reference is {rw}x{rh}, the renders {w}x{h}",
                    p.display()
                );
            }
            (rgb, p.display().to_string())
        }
        None => {
            progress(&format!("reference, {} samples", o.reference_spp));
            let r = PathOptions {
                spp: o.reference_spp,
                seed: o.path.seed.wrapping_add(0x9e37_79b9),
                ..o.path.clone()
            };
            let img = render_path(ctx, backend, scene, camera, &r, |_| {})?;
            (img.rgb, format!("{} samples per pixel", o.reference_spp))
        }
    };
    let mut points = Vec::new();
    let mut spp = 1;
    while spp <= o.max_spp {
        progress(&format!("{spp} samples"));
        let r = PathOptions {
            spp,
            ..o.path.clone()
        };
        let img = render_path(ctx, backend, scene, camera, &r, |_| {})?;
        points.push(ConvergePoint {
            spp,
            gpu_ms: img.report.frame_ms,
            rel_mse: rel_mse(&img.rgb, &reference),
        });
        spp *= 2;
    }
    let slope_time = log_log_slope(
        &points
            .iter()
            .map(|p| (p.gpu_ms, p.rel_mse))
            .collect::<Vec<_>>(),
    );
    let slope_spp = log_log_slope(
        &points
            .iter()
            .map(|p| (p.spp as f64, p.rel_mse))
            .collect::<Vec<_>>(),
    );
    Ok(ConvergeResult {
        scene: scene.name.clone(),
        width: w,
        height: h,
        reference: what,
        points,
        slope_time,
        slope_spp,
    })
}

impl ConvergeResult {
    /// The table and the fitted slopes, as `converge` prints them.
    pub fn markdown(&self, device: &str) -> String {
        let mut o = format!(
            "{} at {}x{} against a reference of {} on {device}\n| spp | GPU ms | relative MSE |\n|---|---|---|\n",
            self.scene, self.width, self.height, self.reference
        );
        for p in &self.points {
            o += &format!("| {} | {:.3} | {:.3e} |\n", p.spp, p.gpu_ms, p.rel_mse);
        }
        o + &format!(
            "slope of log relMSE: {:.3} against log GPU time, {:.3} against log samples (expected -1)\n",
            self.slope_time, self.slope_spp
        )
    }

    /// Relative MSE against GPU time, log-log, as a PNG.
    pub fn plot(&self, path: &std::path::Path, device: &str) -> Result<()> {
        let series = [super::plot::Series {
            name: "relative MSE".into(),
            points: self.points.iter().map(|p| (p.gpu_ms, p.rel_mse)).collect(),
        }];
        let title = format!(
            "{}: relative MSE against GPU time, slope {:.2} ({device})",
            self.scene, self.slope_time
        );
        super::plot::line_plot(path, &title, "GPU ms", "relative MSE", &series, true, true)
    }
}
