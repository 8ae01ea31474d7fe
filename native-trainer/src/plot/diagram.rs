//! The paper's spatial-temporal figure for one scenario: time-speed above, time-distance
//! below, one line per policy, the signal's phases as tinted bands (speed panel) and as a
//! coloured bar at the stop line (distance panel).

use std::path::Path;

use anyhow::Result;
use ecodrive_core::world::Phase;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{render, text};

/// One policy's ego trajectory: (t s since entry, x m, v m/s).
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Legend text.
    pub label: String,
    pub points: Vec<(f64, f64, f64)>,
}

/// A stretch of one signal phase, seconds since the ego's entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseSpan {
    pub start: f64,
    pub end: f64,
    pub phase: Phase,
}

/// Line colours by policy order; none of them green, yellow or red, which are the signal's.
const LINES: [RGBColor; 4] = [
    RGBColor(31, 90, 200),
    RGBColor(20, 20, 20),
    RGBColor(190, 40, 190),
    RGBColor(240, 120, 0),
];

fn phase_colour(p: Phase) -> RGBColor {
    match p {
        Phase::Green => RGBColor(40, 170, 60),
        Phase::Yellow => RGBColor(240, 200, 0),
        Phase::Red => RGBColor(220, 40, 40),
    }
}

/// Where the road's stop line and exit are, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Road {
    pub stop_line: f64,
    pub exit: f64,
    pub speed_limit_kph: f64,
}

pub fn diagram(
    path: &Path,
    title: &str,
    traces: &[Trace],
    phases: &[PhaseSpan],
    road: Road,
) -> Result<()> {
    let t_end = traces
        .iter()
        .filter_map(|t| t.points.last().map(|p| p.0))
        .fold(10.0, f64::max);
    let t_max = (t_end / 10.0).ceil() * 10.0;
    render(path, (1200, 1000), |root| {
        let root = root.titled(title, text(26))?;
        let (top, bottom) = root.split_vertically(470);
        let v_max = (road.speed_limit_kph / 10.0).ceil() * 10.0 + 5.0;
        let mut speed = panel(&top, t_max, v_max, "speed (km/h)")?;
        speed.draw_series(phases.iter().filter(|s| s.start < t_max).map(|s| {
            let c = phase_colour(s.phase).mix(0.18);
            Rectangle::new([(s.start, 0.0), (s.end.min(t_max), v_max)], c.filled())
        }))?;
        for (i, tr) in traces.iter().enumerate() {
            let colour = LINES[i % LINES.len()];
            speed.draw_series(LineSeries::new(
                thin(&tr.points).map(|&(t, _, v)| (t, v * 3.6)),
                colour.stroke_width(2),
            ))?;
        }

        let x_max = road.exit + 20.0;
        let mut dist = panel(&bottom, t_max, x_max, "distance from entry (m)")?;
        dist.draw_series(LineSeries::new(
            [(0.0, road.exit), (t_max, road.exit)],
            BLACK.mix(0.35).stroke_width(1),
        ))?;
        let left = |v| text(16).pos(Pos::new(HPos::Left, v));
        dist.draw_series([
            Text::new(
                format!("exit {:.0} m", road.exit),
                (0.5, road.exit + 3.0),
                left(VPos::Bottom),
            ),
            Text::new(
                format!("stop line {:.0} m: signal", road.stop_line),
                (0.5, road.stop_line - 9.0),
                left(VPos::Top),
            ),
        ])?;
        dist.draw_series(phases.iter().filter(|s| s.start < t_max).map(|s| {
            let c = phase_colour(s.phase);
            let h = 6.0;
            Rectangle::new(
                [
                    (s.start, road.stop_line - h),
                    (s.end.min(t_max), road.stop_line + h),
                ],
                c.filled(),
            )
        }))?;
        for (i, tr) in traces.iter().enumerate() {
            let colour = LINES[i % LINES.len()];
            dist.draw_series(LineSeries::new(
                thin(&tr.points).map(|&(t, x, _)| (t, x)),
                colour.stroke_width(2),
            ))?
            .label(tr.label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], colour.stroke_width(3)));
        }
        for phase in [Phase::Green, Phase::Yellow, Phase::Red] {
            let c = phase_colour(phase);
            dist.draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
                .label(format!("signal {}", phase.name()))
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], c.filled()));
        }
        dist.configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.4))
            .label_font(text(18))
            .draw()?;
        Ok(())
    })
}

/// A chart over time since entry [0, t_max] and [0, y_max], its axes drawn.
fn panel<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    t_max: f64,
    y_max: f64,
    y_desc: &str,
) -> Result<ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
    let mut chart = ChartBuilder::on(area)
        .margin(14)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_max, 0.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc("time since entry (s)")
        .y_desc(y_desc)
        .axis_desc_style(text(20))
        .label_style(text(16))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .light_line_style(BLACK.mix(0.05))
        .draw()?;
    Ok(chart)
}

/// Every 5th sample (10 Hz) and the last: 50 Hz is more than a line needs, and wide lines
/// through thousands of points draw ragged.
fn thin(points: &[(f64, f64, f64)]) -> impl Iterator<Item = &(f64, f64, f64)> {
    let last = points.len().saturating_sub(1);
    points
        .iter()
        .enumerate()
        .filter(move |(i, _)| i % 5 == 0 || *i == last)
        .map(|(_, p)| p)
}
