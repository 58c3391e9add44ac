//! Figure 3: validation and test UAS against iteration, regular against natural gradient
//! AggreVaTeD, with the expert's line (UAS 1). One panel per dataset, mean over seeds.

use super::aggregate::mean_curve;
use super::runs::{Inputs, Run};
use crate::error::{Error, Result};
use crate::imitation::Algo;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// One averaged curve pair of one algorithm.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub algo: Algo,
    /// Seeds averaged.
    pub runs: usize,
    /// (iteration, mean validation UAS, mean test UAS).
    pub points: Vec<(usize, f64, f64)>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub dataset: String,
    pub series: Vec<Series>,
}

/// The panels of Figure 3 for one policy and feature set: every dataset with a regular or a
/// natural AggreVaTeD run of them.
pub fn panels(runs: &[Run], policy: &str, features: Inputs) -> Vec<Panel> {
    let mut datasets: Vec<&str> = runs.iter().map(|r| r.key.row.dataset.as_str()).collect();
    datasets.sort_unstable();
    datasets.dedup();
    datasets
        .into_iter()
        .filter_map(|d| {
            let series: Vec<Series> = [Algo::Aggrevated, Algo::AggrevatedNatural]
                .into_iter()
                .filter_map(|algo| {
                    let group: Vec<&Run> = runs
                        .iter()
                        .filter(|r| {
                            r.key.row.dataset == d
                                && r.key.row.algo == algo
                                && r.key.row.policy == policy
                                && r.key.row.features == features
                        })
                        .collect();
                    let points = mean_curve(&group);
                    (!points.is_empty()).then_some(Series {
                        algo,
                        runs: group.len(),
                        points,
                    })
                })
                .collect();
            (!series.is_empty()).then(|| Panel {
                dataset: d.to_string(),
                series,
            })
        })
        .collect()
}

/// The numbers behind the figure, one line per (dataset, algorithm, iteration).
pub fn csv(panels: &[Panel]) -> Vec<u8> {
    let mut s = String::from("dataset,algo,runs,iteration,validation,test\n");
    for p in panels {
        for se in &p.series {
            for (i, v, t) in &se.points {
                s.push_str(&format!(
                    "{},{},{},{i},{v},{t}\n",
                    p.dataset,
                    se.algo.name(),
                    se.runs
                ));
            }
        }
    }
    s.into_bytes()
}

/// The family name the embedded font is registered under ([`register_font`]).
pub(crate) const FONT: &str = "sans-serif";

/// DejaVu Sans, embedded: the figure needs no font installed on the machine. Figure 2 draws with
/// it too.
pub(crate) fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(
            "figure: the embedded DejaVu Sans font is unreadable",
        ))
    }
}

/// Pixels of one panel.
pub const PANEL_SIZE: (u32, u32) = (760, 520);

/// Draws the panels side by side and writes them as a PNG (atomically).
pub fn write_png(panels: &[Panel], policy: &str, features: Inputs, path: &Path) -> Result<()> {
    let png = render_png(panels, policy, features)?;
    crate::io::write_atomic(path, &png)
}

/// The PNG bytes of the figure.
pub fn render_png(panels: &[Panel], policy: &str, features: Inputs) -> Result<Vec<u8>> {
    if panels.is_empty() {
        return Err(Error::invalid(format!(
            "figure 3: no aggrevated or aggrevated-natural runs with policy {policy} and features {}",
            features.name()
        )));
    }
    register_font()?;
    let (w, h) = (PANEL_SIZE.0 * panels.len() as u32, PANEL_SIZE.1);
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    draw(&mut buf, (w, h), panels, policy, features)
        .map_err(|e| Error::invalid(format!("figure 3: drawing failed: {e}")))?;
    let img = image::RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| Error::invalid("figure 3: pixel buffer of the wrong size"))?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| Error::invalid(format!("figure 3: PNG encoding failed: {e}")))?;
    Ok(out.into_inner())
}

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

fn draw(
    buf: &mut [u8],
    size: (u32, u32),
    panels: &[Panel],
    policy: &str,
    features: Inputs,
) -> DrawResult {
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len()));
    let regular = RGBColor(31, 119, 180);
    let natural = RGBColor(214, 39, 40);
    let expert = RGBColor(40, 40, 40);
    let feat = features.name();
    for (area, p) in areas.iter().zip(panels) {
        // The legend goes under the plot so that it never hides a curve.
        let (plot, legend) = area.split_vertically(PANEL_SIZE.1 - LEGEND_HEIGHT);
        let max_iter = p
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|q| q.0))
            .max()
            .unwrap_or(1)
            .max(1) as i32;
        let mut chart = ChartBuilder::on(&plot)
            .caption(
                format!("{} — {policy}, features {feat}", p.dataset),
                (FONT, 22),
            )
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0i32..max_iter, 0f64..1.05f64)?;
        chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc("UAS")
            .x_labels((max_iter as usize + 1).min(11))
            .y_labels(12)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()?;
        chart.draw_series(DashedLineSeries::new(
            [(0, 1.0), (max_iter, 1.0)],
            8,
            6,
            expert.stroke_width(2),
        ))?;
        let mut entries: Vec<(String, RGBColor, Stroke)> =
            vec![("expert (UAS 1.0)".to_string(), expert, Stroke::Dashed)];
        for s in &p.series {
            let (color, name) = match s.algo {
                Algo::AggrevatedNatural => (natural, "natural"),
                _ => (regular, "regular"),
            };
            let seeds = if s.runs == 1 {
                "1 seed".to_string()
            } else {
                format!("mean of {} seeds", s.runs)
            };
            let val: Vec<(i32, f64)> = s.points.iter().map(|q| (q.0 as i32, q.1)).collect();
            let test: Vec<(i32, f64)> = s.points.iter().map(|q| (q.0 as i32, q.2)).collect();
            chart.draw_series(LineSeries::new(val, color.stroke_width(2)))?;
            chart.draw_series(DashedLineSeries::new(test, 5, 4, color.stroke_width(2)))?;
            entries.push((
                format!("{name} gradient, validation ({seeds})"),
                color,
                Stroke::Solid,
            ));
            entries.push((
                format!("{name} gradient, test ({seeds})"),
                color,
                Stroke::Dashed,
            ));
        }
        draw_legend(&legend, &entries)?;
    }
    root.present()?;
    Ok(())
}

/// Height of the legend strip under each plot.
const LEGEND_HEIGHT: u32 = 84;

/// How a curve is stroked, in the plot and in its legend sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stroke {
    Solid,
    /// Dashes of 6 px (the legend) or the series' own dash.
    Dashed,
    /// Dots of 2 px.
    Dotted,
}

/// Entries in two columns: a short line sample and the label. The first entry (the expert) sits
/// alone on the first line, then two per line, 24 px apart.
pub(crate) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    entries: &[(String, RGBColor, Stroke)],
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, _) = area.dim_in_pixel();
    let col = (w as i32 - 80) / 2;
    for (i, (label, color, stroke)) in entries.iter().enumerate() {
        let (row, c) = if i == 0 {
            (0, 0)
        } else {
            (1 + (i as i32 - 1) / 2, (i as i32 - 1) % 2)
        };
        let x = 70 + c * col;
        let y = 10 + row * 24;
        let style = color.stroke_width(2);
        let (dash, period, count) = match stroke {
            Stroke::Solid => (26, 26, 1),
            Stroke::Dashed => (6, 10, 3),
            Stroke::Dotted => (2, 5, 6),
        };
        for k in 0..count {
            area.draw(&PathElement::new(
                [(x + k * period, y), (x + k * period + dash, y)],
                style,
            ))?;
        }
        area.draw(&Text::new(
            label.clone(),
            (x + 34, y - 8),
            (FONT, 15).into_font().color(&BLACK),
        ))?;
    }
    Ok(())
}
