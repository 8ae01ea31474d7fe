//! The energy-time front: mean energy against mean travel time, one colour per family,
//! the paper's claimed points as hollow diamonds.

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use super::{render, text};

/// One family's points: (travel time s, energy kJ, label), joined by a line when the
/// family is a curve (a time price sweep).
#[derive(Debug, Clone, PartialEq)]
pub struct FrontSeries {
    pub name: String,
    pub joined: bool,
    pub points: Vec<(f64, f64, String)>,
}

/// A point claimed elsewhere (the paper's), at (travel time s, energy kJ).
#[derive(Debug, Clone, PartialEq)]
pub struct FrontMark {
    pub label: String,
    pub at: (f64, f64),
}

const COLOURS: [RGBColor; 5] = [
    RGBColor(30, 90, 200),
    RGBColor(20, 150, 60),
    RGBColor(210, 60, 40),
    RGBColor(20, 20, 20),
    RGBColor(150, 60, 170),
];

/// The range of `values` with a margin of `pad` of its width on each side.
fn span(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let w = (hi - lo).max(1.0);
    (lo - pad * w, hi + pad * w)
}

/// Draws the front into `path` (PNG, written atomically).
pub fn front(path: &Path, title: &str, series: &[FrontSeries], marks: &[FrontMark]) -> Result<()> {
    let times = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .chain(marks.iter().map(|m| m.at.0));
    let energies = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .chain(marks.iter().map(|m| m.at.1));
    let (x0, x1) = span(times, 0.08);
    let (y0, y1) = span(energies, 0.08);
    render(path, (1100, 760), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, text(22))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("mean travel time (s)")
            .y_desc("mean energy (kJ, truncated)")
            .label_style(text(14))
            .axis_desc_style(text(16))
            .draw()?;
        for (k, s) in series.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let mut pts: Vec<(f64, f64)> = s.points.iter().map(|p| (p.0, p.1)).collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            if s.joined && pts.len() > 1 {
                chart.draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))?;
            }
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 5, colour.filled())))?
                .label(s.name.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
            // Labels a few pixels right of and above their markers, not on them.
            for (t, e, label) in &s.points {
                chart.draw_series(std::iter::once(
                    EmptyElement::at((*t, *e))
                        + Text::new(
                            label.clone(),
                            (7, -16),
                            text(13).color(&colour).transform(FontTransform::None),
                        ),
                ))?;
            }
        }
        let paper = RGBColor(120, 120, 120);
        for (k, m) in marks.iter().enumerate() {
            let drawn = chart.draw_series(std::iter::once(Polygon::new(
                diamond(m.at, (x1 - x0) / 140.0, (y1 - y0) / 100.0),
                paper.stroke_width(2),
            )))?;
            if k == 0 {
                drawn
                    .label("the paper's averages, placed at our IDM")
                    .legend(move |(x, y)| Circle::new((x + 10, y), 5, paper.stroke_width(2)));
            }
            chart.draw_series(std::iter::once(Text::new(
                m.label.clone(),
                (m.at.0, m.at.1 - (y1 - y0) / 40.0),
                text(13).color(&paper),
            )))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(text(14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        Ok(())
    })
}

/// The corners of a diamond around `c`, half-widths `dx`, `dy`.
fn diamond(c: (f64, f64), dx: f64, dy: f64) -> Vec<(f64, f64)> {
    vec![
        (c.0 - dx, c.1),
        (c.0, c.1 + dy),
        (c.0 + dx, c.1),
        (c.0, c.1 - dy),
    ]
}
