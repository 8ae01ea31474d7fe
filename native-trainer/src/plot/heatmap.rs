//! A heat map of improvements over a grid (rows x columns), each cell labelled with its
//! value, with a colour bar: blue for improvement, red for worsening, white for none.

use std::path::Path;

use anyhow::Result;
use plotters::coord::ranged1d::SegmentValue;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{render, text};

/// What to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Column names, left to right.
    pub columns: Vec<String>,
    /// Row names, top to bottom.
    pub rows: Vec<String>,
    /// Improvements as fractions (0.25 = 25 %), `[row][column]`; `None` = not run.
    pub values: Vec<Vec<Option<f64>>>,
}

const POSITIVE: (f64, f64, f64) = (33.0, 102.0, 172.0);
const NEGATIVE: (f64, f64, f64) = (178.0, 24.0, 43.0);

/// Colour of a value on a scale of +-`span`.
fn colour(v: f64, span: f64) -> RGBColor {
    let f = (v.abs() / span).clamp(0.0, 1.0);
    let (r, g, b) = if v >= 0.0 { POSITIVE } else { NEGATIVE };
    let mix = |c: f64| (255.0 + (c - 255.0) * f).round() as u8;
    RGBColor(mix(r), mix(g), mix(b))
}

/// The colour scale's half-width: the largest |value| rounded up to 5 %, at least 5 %.
fn span(values: &[Vec<Option<f64>>]) -> f64 {
    let max = values
        .iter()
        .flatten()
        .flatten()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    ((max / 0.05).ceil() * 0.05).max(0.05)
}

pub fn heatmap(path: &Path, h: &Heatmap) -> Result<()> {
    let (nx, ny) = (h.columns.len(), h.rows.len());
    anyhow::ensure!(
        nx > 0 && ny > 0,
        "a heat map needs at least one row and column"
    );
    let span = span(&h.values);
    render(path, (900, 140 + 90 * ny.max(1) as u32), |root| {
        let (main, bar) = root.split_horizontally(760);
        let mut chart = ChartBuilder::on(&main)
            .caption(&h.title, text(24))
            .margin(12)
            .x_label_area_size(60)
            .y_label_area_size(80)
            .build_cartesian_2d(
                // A segmented 0..n-1 has n segments, one per cell.
                (0..nx - 1).into_segmented(),
                (0..ny - 1).into_segmented(),
            )?;
        let name = |names: &[String], v: &SegmentValue<usize>, flip: bool| match v {
            SegmentValue::CenterOf(i) if *i < names.len() => {
                names[if flip { names.len() - 1 - i } else { *i }].clone()
            }
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&h.x_label)
            .y_desc(&h.y_label)
            .axis_desc_style(text(20))
            .label_style(text(18))
            .x_labels(nx)
            .y_labels(ny)
            .x_label_formatter(&|v| name(&h.columns, v, false))
            .y_label_formatter(&|v| name(&h.rows, v, true))
            .draw()?;
        for (r, row) in h.values.iter().enumerate() {
            // Row 0 is drawn at the top.
            let y = ny - 1 - r;
            for (c, v) in row.iter().enumerate().take(nx) {
                let fill = v.map_or(RGBColor(220, 220, 220), |v| colour(v, span));
                let corners = [
                    (SegmentValue::Exact(c), SegmentValue::Exact(y)),
                    (SegmentValue::Exact(c + 1), SegmentValue::Exact(y + 1)),
                ];
                chart.draw_series([Rectangle::new(corners.clone(), fill.filled())])?;
                chart.draw_series([Rectangle::new(corners, BLACK.mix(0.3))])?;
                let label = v.map_or("not run".to_string(), |v| format!("{:.1}%", 100.0 * v));
                let dark = v.is_some_and(|v| v.abs() / span > 0.6);
                let style = text(20)
                    .color(if dark { &WHITE } else { &BLACK })
                    .pos(Pos::new(HPos::Center, VPos::Center));
                let at = (SegmentValue::CenterOf(c), SegmentValue::CenterOf(y));
                chart.draw_series([Text::new(label, at, style)])?;
            }
        }
        colour_bar(&bar, span)
    })
}

/// A vertical colour bar from -span to +span, labelled in percent.
fn colour_bar(area: &DrawingArea<BitMapBackend, plotters::coord::Shift>, span: f64) -> Result<()> {
    let pct = 100.0 * span;
    let mut chart = ChartBuilder::on(area)
        .margin_top(60)
        .margin_bottom(72)
        .margin_right(10)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, -pct..pct)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(9)
        .y_label_formatter(&|v| format!("{v:+.0}%"))
        .label_style(text(16))
        .draw()?;
    let steps = 100;
    chart.draw_series((0..steps).map(|i| {
        let lo = -pct + 2.0 * pct * i as f64 / steps as f64;
        let hi = lo + 2.0 * pct / steps as f64;
        let c = colour((lo + hi) / 200.0, span);
        Rectangle::new([(0.0, lo), (1.0, hi)], c.filled())
    }))?;
    chart.draw_series([Rectangle::new([(0.0, -pct), (1.0, pct)], BLACK.mix(0.5))])?;
    area.draw(&Text::new(
        "better ↑",
        (8, 30),
        text(16).color(&RGBColor(33, 102, 172)),
    ))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_diverge_around_zero() {
        assert_eq!(colour(0.0, 0.2), RGBColor(255, 255, 255));
        let (r, g, b) = POSITIVE;
        assert_eq!(colour(0.2, 0.2), RGBColor(r as u8, g as u8, b as u8));
        assert_eq!(colour(-0.5, 0.2), RGBColor(178, 24, 43));
        let half = colour(0.1, 0.2);
        assert!(half.2 > half.0, "improvement is blue: {half:?}");
        assert!((span(&[vec![Some(0.12), None, Some(-0.31)]]) - 0.35).abs() < 1e-12);
        assert_eq!(span(&[vec![None]]), 0.05);
    }

    #[test]
    fn draws_a_grid_with_both_signs() {
        let dir = std::env::temp_dir().join(format!("ecodrive-heatmap-{}", std::process::id()));
        let path = dir.join("h.png");
        let map = Heatmap {
            title: "Improvement in energy, Graph vs IDM".into(),
            x_label: "entry speed S (km/h)".into(),
            y_label: "entry cycle second C (s)".into(),
            columns: vec!["S10".into(), "S20".into(), "S30".into()],
            rows: vec!["C0".into(), "C10".into()],
            values: vec![
                vec![Some(0.3), Some(0.1), None],
                vec![Some(-0.2), Some(0.0), Some(0.05)],
            ],
        };
        heatmap(&path, &map).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (900, 140 + 90 * 2));
        let px: Vec<&[u8]> = buf.chunks(3).collect();
        assert!(
            px.iter().any(|p| p == &[33, 102, 172]),
            "a full-scale blue cell"
        );
        assert!(
            px.iter().any(|p| p == &[220, 220, 220]),
            "a grey cell not run"
        );
        assert!(
            px.iter().any(|p| p[0] > 200 && p[1] < 120 && p[2] < 130),
            "a red cell"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
