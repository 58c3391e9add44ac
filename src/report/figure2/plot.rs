//! `figure2.png`: one panel per environment, as the paper draws Figure 2: each algorithm's mean
//! validation return against episodes with a ±1 std band over seeds, AggreVaTeD solid, the RL
//! baselines dotted, the expert's return a dashed horizontal line, a legend under each panel.
//! Drawn with Figure 3's embedded font and legend.

use super::curves::EnvCurves;
use crate::error::{Error, Result};
use crate::imitation::Algo;
use crate::report::figure::{draw_legend, register_font, Stroke, FONT};
use crate::report::paper::control_label;
use plotters::prelude::*;

/// Pixels of one panel, its legend included.
pub const PANEL: (u32, u32) = (680, 500);
/// Panels per row of the figure.
pub const COLUMNS: usize = 3;

/// The colour and stroke of an algorithm's curve.
pub fn style(algo: Algo) -> (RGBColor, Stroke) {
    match algo {
        Algo::Aggrevated => (RGBColor(31, 119, 180), Stroke::Solid),
        Algo::AggrevatedNatural => (RGBColor(214, 39, 40), Stroke::Solid),
        Algo::Rl => (RGBColor(44, 160, 44), Stroke::Dotted),
        Algo::Tnpg => (RGBColor(148, 103, 189), Stroke::Dotted),
        Algo::SlRl => (RGBColor(140, 86, 75), Stroke::Dotted),
        Algo::Dagger => (RGBColor(255, 127, 14), Stroke::Solid),
        Algo::Aggrevate => (RGBColor(188, 189, 34), Stroke::Solid),
        Algo::Sl => (RGBColor(23, 190, 207), Stroke::Solid),
        Algo::Cpi => (RGBColor(227, 119, 194), Stroke::Solid),
        Algo::Boosting => (RGBColor(174, 199, 232), Stroke::Solid),
        Algo::Npg => (RGBColor(199, 199, 199), Stroke::Dotted),
        Algo::Random => (RGBColor(127, 127, 127), Stroke::Dotted),
    }
}

const EXPERT: RGBColor = RGBColor(40, 40, 40);

/// Height of the legend under a panel with `entries` entries (the expert alone, then two a line).
fn legend_height(entries: usize) -> u32 {
    20 + 24 * (1 + (entries.saturating_sub(1)).div_ceil(2)) as u32
}

/// The PNG bytes of the figure.
pub fn render_png(envs: &[EnvCurves]) -> Result<Vec<u8>> {
    if envs.is_empty() {
        return Err(Error::invalid("figure 2: no environment to draw"));
    }
    register_font()?;
    let cols = envs.len().min(COLUMNS);
    let rows = envs.len().div_ceil(COLUMNS);
    let (w, h) = (PANEL.0 * cols as u32, PANEL.1 * rows as u32);
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    draw(&mut buf, (w, h), envs, (rows, cols))
        .map_err(|e| Error::invalid(format!("figure 2: drawing failed: {e}")))?;
    let img = image::RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| Error::invalid("figure 2: pixel buffer of the wrong size"))?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| Error::invalid(format!("figure 2: PNG encoding failed: {e}")))?;
    Ok(out.into_inner())
}

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// The y range of a panel: every band and the expert's line, with a margin.
fn y_range(e: &EnvCurves) -> (f64, f64) {
    let (mut lo, mut hi) = (e.expert_test, e.expert_test);
    for p in e.curves.iter().flat_map(|c| &c.points) {
        lo = lo.min(p.mean - p.std);
        hi = hi.max(p.mean + p.std);
    }
    let pad = if hi > lo { 0.06 * (hi - lo) } else { 1.0 };
    (lo - pad, hi + pad)
}

fn draw(buf: &mut [u8], size: (u32, u32), envs: &[EnvCurves], grid: (usize, usize)) -> DrawResult {
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly(grid);
    for (area, e) in areas.iter().zip(envs) {
        let legend_h = legend_height(1 + e.curves.len());
        let (plot, legend) = area.split_vertically(PANEL.1 - legend_h);
        let max_x = e
            .curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.episodes))
            .max()
            .unwrap_or(0)
            .max(1) as f64;
        let (lo, hi) = y_range(e);
        // K and H in the caption where the panel's runs share them, else K in each label.
        let k = e.curves.first().map_or(0, |c| c.episodes);
        let shared_k = e.curves.iter().all(|c| c.episodes == k);
        let mut caption = e.env.clone();
        if shared_k {
            caption.push_str(&format!(", K = {k}"));
        }
        if let [h] = e.horizons.as_slice() {
            caption.push_str(&format!(", H = {h}"));
        }
        let mut chart = ChartBuilder::on(&plot)
            .caption(caption, (FONT, 22))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(0f64..max_x, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("episodes")
            .y_desc("return (validation)")
            .x_labels(8)
            .y_labels(10)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()?;
        // Bands first, so that no band hides a mean line.
        for c in &e.curves {
            let (color, _) = style(c.algo);
            if c.points.len() > 1 && c.points.iter().any(|p| p.std > 0.0) {
                let upper = c.points.iter().map(|p| (p.episodes as f64, p.mean + p.std));
                let lower = c
                    .points
                    .iter()
                    .rev()
                    .map(|p| (p.episodes as f64, p.mean - p.std));
                let band: Vec<(f64, f64)> = upper.chain(lower).collect();
                chart.draw_series(std::iter::once(Polygon::new(
                    band,
                    color.mix(0.15).filled(),
                )))?;
            }
        }
        chart.draw_series(DashedLineSeries::new(
            [(0.0, e.expert_test), (max_x, e.expert_test)],
            8,
            6,
            EXPERT.stroke_width(2),
        ))?;
        let mut entries = vec![(
            format!("expert (test return {:.1})", e.expert_test),
            EXPERT,
            Stroke::Dashed,
        )];
        for c in &e.curves {
            let (color, stroke) = style(c.algo);
            let line: Vec<(f64, f64)> = c
                .points
                .iter()
                .map(|p| (p.episodes as f64, p.mean))
                .collect();
            let pen = color.stroke_width(2);
            match stroke {
                Stroke::Solid => {
                    chart.draw_series(LineSeries::new(line, pen))?;
                }
                Stroke::Dashed => {
                    chart.draw_series(DashedLineSeries::new(line, 6, 4, pen))?;
                }
                Stroke::Dotted => {
                    chart.draw_series(DashedLineSeries::new(line, 2, 4, pen))?;
                }
            }
            if c.points.len() == 1 {
                let p = c.points[0];
                chart.draw_series(std::iter::once(Circle::new(
                    (p.episodes as f64, p.mean),
                    3,
                    color.filled(),
                )))?;
            }
            let seeds = match c.seeds.len() {
                1 => "1 seed".to_string(),
                n => format!("{n} seeds"),
            };
            let label = if shared_k {
                format!("{}, {seeds}", control_label(c.algo))
            } else {
                format!("{}, K = {}, {seeds}", control_label(c.algo), c.episodes)
            };
            entries.push((label, color, stroke));
        }
        draw_legend(&legend, &entries)?;
    }
    root.present()?;
    Ok(())
}
