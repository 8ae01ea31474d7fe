//! Training curves: one panel per quantity over the journeys, raw values and a moving
//! average (as the paper's training figure).

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use super::{render, text};

/// Journeys in the moving average.
const WINDOW: usize = 20;

/// One panel's series, one value per journey.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub label: String,
    pub values: Vec<f64>,
}

impl Curve {
    pub fn new(label: &str, values: Vec<f64>) -> Self {
        Self {
            label: label.to_string(),
            values,
        }
    }
}

/// Trailing mean over up to [`WINDOW`] values.
pub fn moving_average(v: &[f64]) -> Vec<f64> {
    (0..v.len())
        .map(|i| {
            let w = &v[i.saturating_sub(WINDOW - 1)..=i];
            w.iter().sum::<f64>() / w.len() as f64
        })
        .collect()
}

/// Panels in a grid of two columns.
pub fn curves(path: &Path, title: &str, panels: &[Curve]) -> Result<()> {
    let rows = panels.len().div_ceil(2).max(1);
    let size = (1000, 40 + 260 * rows as u32);
    render(path, size, |root| {
        let (head, body) = root.split_vertically(40);
        head.draw(&Text::new(title.to_string(), (10, 8), text(22)))?;
        let areas = body.split_evenly((rows, 2));
        for (area, c) in areas.iter().zip(panels) {
            let finite: Vec<f64> = c.values.iter().copied().filter(|v| v.is_finite()).collect();
            let (lo, hi) = finite
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let (lo, hi) = if lo.is_finite() && hi > lo {
                (lo, hi)
            } else if lo.is_finite() {
                (lo - 1.0, lo + 1.0)
            } else {
                (0.0, 1.0)
            };
            let n = c.values.len().max(2) as f64;
            let mut chart = ChartBuilder::on(area)
                .caption(&c.label, text(16))
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(56)
                .build_cartesian_2d(0f64..n, lo..hi)?;
            chart
                .configure_mesh()
                .x_desc("journey")
                .label_style(text(12))
                .draw()?;
            let pts = |v: &[f64]| -> Vec<(f64, f64)> {
                v.iter()
                    .enumerate()
                    .filter(|(_, y)| y.is_finite())
                    .map(|(i, &y)| (i as f64, y))
                    .collect()
            };
            chart.draw_series(LineSeries::new(pts(&c.values), RGBColor(170, 190, 230)))?;
            chart.draw_series(LineSeries::new(
                pts(&moving_average(&c.values)),
                RGBColor(20, 60, 160).stroke_width(2),
            ))?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_moving_average_trails_over_the_window() {
        let v: Vec<f64> = (0..30).map(f64::from).collect();
        let m = moving_average(&v);
        assert_eq!(m[0], 0.0);
        assert_eq!(m[1], 0.5);
        // Values 10..=29 at index 29.
        assert_eq!(m[29], 19.5);
    }
}
