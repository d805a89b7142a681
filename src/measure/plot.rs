//! PNG line plots (plotters) for sweeps and scaling runs. Labels use a system TrueType font
//! (scripts/deps.sh installs fonts-dejavu-core).

use anyhow::{anyhow, bail, Result};
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

const FONTS: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let path = FONTS.iter().find(|p| Path::new(p).exists()).copied().ok_or_else(|| {
                format!("no TrueType font for plot labels (looked for {}); install fonts-dejavu-core", FONTS.join(", "))
            })?;
            let bytes = std::fs::read(path).map_err(|e| format!("{path}: cannot read: {e}"))?;
            // plotters keeps the font for the life of the process.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| format!("{path}: not a usable TrueType font"))
        })
        .clone()
        .map_err(|e| anyhow!(e))
}

/// A tick label: integers without a fraction, large values as powers of ten, others with about
/// three significant digits.
fn tick(v: f64) -> String {
    let a = v.abs();
    if a >= 1e5 {
        let e = a.log10();
        if (e - e.round()).abs() < 1e-9 {
            return format!("1e{}", e.round() as i32);
        }
        return format!("{v:.1e}");
    }
    if (v - v.round()).abs() < 1e-9 * a.max(1.0) {
        return format!("{}", v.round() as i64);
    }
    match a {
        a if a >= 100.0 => format!("{v:.0}"),
        a if a >= 10.0 => format!("{v:.1}"),
        a if a >= 1.0 => format!("{v:.2}"),
        a if a >= 0.01 => format!("{v:.3}"),
        _ => format!("{v:.1e}"),
    }
}

pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// The axes' ranges over every finite point, widened for log axes; a linear y axis starts at 0.
fn ranges(series: &[Series], log_x: bool, log_y: bool) -> Result<[f64; 4]> {
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    if pts.is_empty() {
        bail!("nothing to plot");
    }
    let (mut x0, mut x1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (mut y0, mut y1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    if log_x {
        x0 = x0.max(1e-12) * 0.8;
        x1 *= 1.25;
    }
    if log_y {
        y0 = y0.max(1e-12) * 0.8;
        y1 *= 1.25;
    } else {
        y0 = 0.0;
        y1 *= 1.1;
    }
    Ok([x0, x1, y0, y1])
}

/// A line plot with points; `log_x`/`log_y` use logarithmic axes.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_x: bool,
    log_y: bool,
) -> Result<()> {
    register_font()?;
    let [x0, x1, y0, y1] = ranges(series, log_x, log_y)?;
    // The legend goes to the right of the chart, where it covers no line: as wide as its longest
    // name, the image as tall as the legend needs.
    let longest = series
        .iter()
        .map(|s| s.name.chars().count())
        .max()
        .unwrap_or(0) as u32;
    let legend_w = 70 + 9 * longest;
    let (chart_w, h) = (
        1000u32,
        640u32.max(LEGEND_TOP + LEGEND_ROW * series.len() as u32),
    );
    let w = chart_w + legend_w;
    let mut pixels = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("plot: {e}"))?;
        let (chart, legend) = root.split_horizontally(chart_w);
        draw(
            &chart,
            (title, x_label, y_label),
            series,
            [x0, x1, y0, y1],
            (log_x, log_y),
        )?;
        draw_legend(&legend, series)?;
        root.present().map_err(|e| anyhow!("plot: {e}"))?;
    }
    let img = image::RgbImage::from_raw(w, h, pixels).ok_or_else(|| anyhow!("plot: bad buffer"))?;
    crate::render::write_png(&img, path)
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Pixels per legend row, and above the first.
const LEGEND_ROW: u32 = 24;
const LEGEND_TOP: u32 = 60;

/// One row per series, in the series' colour, top to bottom in their order.
fn draw_legend(area: &Area<'_>, series: &[Series]) -> Result<()> {
    for (i, s) in series.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let y = (LEGEND_TOP + LEGEND_ROW * i as u32) as i32;
        area.draw(&PathElement::new(
            vec![(10, y), (40, y)],
            colour.stroke_width(2),
        ))
        .map_err(|e| anyhow!("plot: {e}"))?;
        area.draw(&Circle::new((25, y), 3, colour.filled()))
            .map_err(|e| anyhow!("plot: {e}"))?;
        area.draw(&Text::new(s.name.clone(), (50, y - 9), ("sans-serif", 16)))
            .map_err(|e| anyhow!("plot: {e}"))?;
    }
    Ok(())
}

/// Draws the chart: mesh with tick labels, one line with points per series (the legend is drawn
/// beside it).
fn draw(
    root: &Area<'_>,
    (title, x_label, y_label): (&str, &str, &str),
    series: &[Series],
    [x0, x1, y0, y1]: [f64; 4],
    (log_x, log_y): (bool, bool),
) -> Result<()> {
    let mut b = ChartBuilder::on(root);
    b.caption(title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80);
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_labels(8)
                .y_labels(8)
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style(("sans-serif", 16))
                .draw()
                .map_err(|e| anyhow!("plot: {e}"))?;
            for (i, s) in series.iter().enumerate() {
                let colour = Palette99::pick(i).to_rgba();
                chart
                    .draw_series(LineSeries::new(
                        s.points.iter().copied(),
                        colour.stroke_width(2),
                    ))
                    .map_err(|e| anyhow!("plot: {e}"))?;
                chart
                    .draw_series(s.points.iter().map(|p| Circle::new(*p, 3, colour.filled())))
                    .map_err(|e| anyhow!("plot: {e}"))?;
            }
        }};
    }
    match (log_x, log_y) {
        (false, false) => finish!(b
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| anyhow!("plot: {e}"))?),
        (true, false) => finish!(b
            .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
            .map_err(|e| anyhow!("plot: {e}"))?),
        (false, true) => finish!(b
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(|e| anyhow!("plot: {e}"))?),
        (true, true) => finish!(b
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| anyhow!("plot: {e}"))?),
    }
    Ok(())
}
