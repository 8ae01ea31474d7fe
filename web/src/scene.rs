//! The road view as rounded rectangles in canvas pixels: one horizontal strip per run with
//! the whole research area (entry to exit), lanes, the stop line, the signal in its colour,
//! vehicles coloured by type and the ego highlighted. Pure geometry, tested natively; the
//! wgpu view (`view`) only draws the list.
//!
//! The road is 550 m long and 17.5 m wide, so the lateral axis is stretched (each strip's
//! road fills most of its height) while the longitudinal axis keeps metres proportional —
//! distances and gaps along the road read true.

use ecodrive_core::camera::palette;
use ecodrive_core::world::{Kind, Phase, World};

/// One rounded rectangle: corners in canvas pixels (y down), straight RGBA (sRGB, 0..1),
/// corner radius in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Rect {
    pub min: [f32; 2],
    pub max: [f32; 2],
    pub color: [f32; 4],
    pub radius: f32,
}

/// Floats per [`Rect`] in the GPU's instance buffer.
pub const RECT_FLOATS: usize = 9;

impl Rect {
    fn new(min: [f32; 2], max: [f32; 2], color: [f32; 4], radius: f32) -> Self {
        Self {
            min,
            max,
            color,
            radius,
        }
    }
    pub fn floats(&self) -> [f32; RECT_FLOATS] {
        let [r, g, b, a] = self.color;
        [
            self.min[0],
            self.min[1],
            self.max[0],
            self.max[1],
            r,
            g,
            b,
            a,
            self.radius,
        ]
    }
}

/// Gap between strips and around the canvas, px.
const MARGIN: f32 = 6.0;
/// Road shown from this x (m) to the exit plus [`DOWNSTREAM`].
const UPSTREAM: f64 = -4.0;
const DOWNSTREAM: f64 = 6.0;
/// Left room for the strip's label, px.
const LABEL_ROOM: f32 = 0.0;
/// Fractions of a strip's height: the top verge (room for the page's label and the
/// signal head), the road, and the rest is the bottom verge.
const TOP_VERGE: f32 = 0.2;
const ROAD_FILL: f32 = 0.72;

/// Where strip `i` of `n` lies in a `width` x `height` canvas: (top, height) in px.
pub fn strip(i: usize, n: usize, height: f32) -> (f32, f32) {
    let n = n.max(1) as f32;
    let h = ((height - MARGIN * (n + 1.0)) / n).max(1.0);
    (MARGIN + i as f32 * (h + MARGIN), h)
}

/// Colours (sRGB 0..1) shared with the page's legend and charts.
pub fn rgb(c: [f32; 3]) -> [f32; 4] {
    [c[0] / 255.0, c[1] / 255.0, c[2] / 255.0, 1.0]
}
const WHITE: [f32; 4] = [0.93, 0.93, 0.9, 1.0];
const BRAKE: [f32; 4] = [1.0, 0.16, 0.12, 1.0];
const SHADOW: [f32; 4] = [0.0, 0.0, 0.0, 0.35];

/// The colour of the signal's lit lamp.
pub fn lamp(phase: Phase) -> [f32; 4] {
    let (lamps, lit) = palette::lamps(phase);
    rgb(lamps[lit])
}

/// Maps world metres to the strip's pixels.
struct Frame {
    x0: f32,
    sx: f32,
    road_top: f32,
    sy: f32,
}

impl Frame {
    fn px(&self, x: f64) -> f32 {
        self.x0 + (x - UPSTREAM) as f32 * self.sx
    }
    fn py(&self, y: f64) -> f32 {
        self.road_top + y as f32 * self.sy
    }
    /// A rectangle spanning [xa, xb] x [ya, yb] metres.
    fn rect(&self, xa: f64, xb: f64, ya: f64, yb: f64, color: [f32; 4], r: f32) -> Rect {
        Rect::new(
            [self.px(xa), self.py(ya)],
            [self.px(xb), self.py(yb)],
            color,
            r,
        )
    }
}

/// One run to draw: its world, the state one step earlier, and the ego's highlight colour.
pub struct StripInput<'a> {
    pub world: &'a World,
    pub prev: &'a [(u32, f64, f64)],
    pub highlight: [f32; 4],
}

/// Every rectangle of the view: the strips of `runs` in a `width` x `height` canvas, with
/// vehicles drawn `alpha` of the way from the previous step to the current one.
pub fn build(runs: &[StripInput<'_>], width: f32, height: f32, alpha: f32) -> Vec<Rect> {
    let mut out = Vec::with_capacity(runs.len() * 120);
    for (i, run) in runs.iter().enumerate() {
        let (top, h) = strip(i, runs.len(), height);
        road_strip(&mut out, run, top, h, width, alpha.clamp(0.0, 1.0));
    }
    out
}

fn road_strip(out: &mut Vec<Rect>, run: &StripInput<'_>, top: f32, h: f32, width: f32, a: f32) {
    let road = run.world.road();
    let road_w = road.lane_width * road.lanes as f64;
    let span = road.exit + DOWNSTREAM - UPSTREAM;
    let left = MARGIN + LABEL_ROOM;
    let f = Frame {
        x0: left,
        sx: (width - left - MARGIN) / span as f32,
        road_top: top + h * TOP_VERGE,
        sy: h * ROAD_FILL / road_w as f32,
    };
    let end = road.exit + DOWNSTREAM;
    let sl = road.stop_line;
    // Verge, then the cross street over the whole strip height, then the road.
    out.push(Rect::new(
        [left, top],
        [width - MARGIN, top + h],
        rgb(palette::GRASS),
        4.0,
    ));
    let cross = Rect::new(
        [f.px(sl + 5.0), top],
        [f.px(sl + 21.0), top + h],
        rgb(palette::ASPHALT),
        0.0,
    );
    out.push(f.rect(
        UPSTREAM,
        end,
        -0.6,
        road_w + 0.6,
        rgb(palette::CONCRETE),
        0.0,
    ));
    out.push(cross);
    out.push(f.rect(UPSTREAM, end, 0.0, road_w, rgb(palette::ASPHALT), 0.0));
    lane_lines(out, &f, run.world, end);
    // Stop line: at least 2 px wide so it reads at any zoom.
    let x = f.px(sl);
    out.push(Rect::new(
        [x - 2.0f32.max(0.5 * f.sx), f.py(0.0)],
        [x, f.py(road_w)],
        WHITE,
        0.0,
    ));
    signal_head(out, &f, run.world, top);
    vehicles(out, &f, run, a, (top, h));
}

fn lane_lines(out: &mut Vec<Rect>, f: &Frame, world: &World, end: f64) {
    let road = world.road();
    let road_w = road.lane_width * road.lanes as f64;
    let sl = road.stop_line;
    let solid_from = sl - road.no_change_zone;
    let thick = (0.9 / f.sy as f64).max(0.12);
    for k in 1..road.lanes {
        let y = road.lane_width * k as f64;
        let (ya, yb) = (y - thick, y + thick);
        // Dashes (3 m every 9 m), solid where lane changes are banned, dashes again past
        // the intersection.
        let mut x = 0.0;
        while x < solid_from {
            out.push(f.rect(x, (x + 3.0).min(solid_from), ya, yb, WHITE, 0.0));
            x += 9.0;
        }
        out.push(f.rect(solid_from, sl - 0.5, ya, yb, WHITE, 0.0));
        let mut x = sl + 26.0;
        while x < end {
            out.push(f.rect(x, (x + 3.0).min(end), ya, yb, WHITE, 0.0));
            x += 9.0;
        }
    }
    let edge = (1.2 / f.sy as f64).max(0.15);
    out.push(f.rect(0.0, sl, 0.05, 0.05 + edge, rgb(palette::PAINT_YELLOW), 0.0));
    out.push(f.rect(0.0, sl, road_w - 0.05 - edge, road_w - 0.05, WHITE, 0.0));
}

/// The signal head on the near verge at the stop line, lit in the phase's colour, with a
/// glow so the phase reads from across the room.
fn signal_head(out: &mut Vec<Rect>, f: &Frame, world: &World, top: f32) {
    let phase = world.spat().phase;
    let x = f.px(world.road().stop_line) + 4.0;
    let room = (f.road_top - top).max(6.0);
    let size = (room - 2.0).clamp(5.0, 14.0);
    let y = f.road_top - size - 1.0;
    let lit = lamp(phase);
    let glow = [lit[0], lit[1], lit[2], 0.35];
    out.push(Rect::new(
        [x - 3.0, y - 3.0],
        [x + 3.0 * size + 3.0, y + size + 3.0],
        glow,
        size * 0.5 + 3.0,
    ));
    out.push(Rect::new(
        [x, y],
        [x + 3.0 * size, y + size],
        rgb(palette::SIGNAL_HEAD),
        size * 0.3,
    ));
    let (lamps, _) = palette::lamps(phase);
    for (k, c) in lamps.iter().enumerate() {
        let lx = x + k as f32 * size;
        out.push(Rect::new(
            [lx + 1.5, y + 1.5],
            [lx + size - 1.5, y + size - 1.5],
            rgb(*c),
            size * 0.5,
        ));
    }
}

fn vehicles(out: &mut Vec<Rect>, f: &Frame, run: &StripInput<'_>, a: f32, (top, h): (f32, f32)) {
    let road = run.world.road();
    let (len, half_w) = (road.vehicle_length, road.vehicle_width * 0.5);
    let r = (0.5 * half_w as f32 * f.sy).min(0.3 * len as f32 * f.sx);
    let mut ego = None;
    for v in run.world.vehicles() {
        // Interpolate from the previous step's pose (a vehicle new this step has none).
        let (x, y) = match run.prev.iter().find(|p| p.0 == v.id) {
            Some(&(_, px, py)) => (px + (v.x - px) * a as f64, py + (v.y - py) * a as f64),
            None => (v.x, v.y),
        };
        let body = match v.kind {
            Kind::Ego => {
                ego = Some((x, y));
                continue;
            }
            Kind::Background(t) => rgb(palette::body(t)),
        };
        let mut shadow = f.rect(x - len, x, y - half_w, y + half_w, SHADOW, r);
        shadow.min[1] += 1.0;
        shadow.max[1] += 1.0;
        out.push(shadow);
        out.push(f.rect(x - len, x, y - half_w, y + half_w, body, r));
        if v.a < -0.5 || v.v < 0.5 {
            out.push(f.rect(x - len, x - len + 0.6, y - half_w, y + half_w, BRAKE, 0.0));
        }
    }
    // The ego last, on top, with a halo in its run's colour and a faint mark across the
    // strip, so the eye finds it among fifty cars.
    if let Some((x, y)) = ego {
        let mx = f.px(x - len * 0.5);
        let mut mark = Rect::new([mx - 1.0, top], [mx + 1.0, top + h], run.highlight, 0.0);
        mark.color[3] = 0.35;
        out.push(mark);
        let mut halo = f.rect(x - len, x, y - half_w, y + half_w, run.highlight, r + 4.0);
        halo.min = [halo.min[0] - 4.0, halo.min[1] - 4.0];
        halo.max = [halo.max[0] + 4.0, halo.max[1] + 4.0];
        halo.color[3] = 0.55;
        out.push(halo);
        out.push(f.rect(x - len, x, y - half_w, y + half_w, WHITE, r));
        let mut core_box = f.rect(
            x - len * 0.8,
            x - len * 0.2,
            y - half_w * 0.5,
            y + half_w * 0.5,
            run.highlight,
            r * 0.5,
        );
        core_box.color[3] = 1.0;
        out.push(core_box);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::Comparison;
    use ecodrive_core::baselines::IdmPolicy;
    use ecodrive_core::{Policy, WorldConfig};

    fn session() -> Comparison {
        let cfg = WorldConfig::default();
        let d: Vec<(String, Box<dyn Policy>)> = vec![
            ("a".into(), Box::new(IdmPolicy::new())),
            ("b".into(), Box::new(IdmPolicy::new())),
        ];
        let mut s = Comparison::new(&cfg, "C30S20".parse().unwrap(), 7, d).unwrap();
        s.step(100).unwrap();
        s
    }

    fn inputs(s: &Comparison) -> Vec<StripInput<'_>> {
        s.runs()
            .iter()
            .map(|r| StripInput {
                world: r.world(),
                prev: r.prev(),
                highlight: [0.2, 0.9, 0.4, 1.0],
            })
            .collect()
    }

    #[test]
    fn strips_tile_the_canvas_and_everything_stays_inside() {
        let s = session();
        let (w, h) = (1200.0, 300.0);
        let rects = build(&inputs(&s), w, h, 0.5);
        let (t0, h0) = strip(0, 2, h);
        let (t1, h1) = strip(1, 2, h);
        assert!(t0 + h0 < t1 && t1 + h1 <= h);
        for r in &rects {
            assert!(r.min[0] >= 0.0 && r.max[0] <= w, "{r:?}");
            assert!(r.min[1] >= 0.0 && r.max[1] <= h, "{r:?}");
            assert!(r.min[0] <= r.max[0] && r.min[1] <= r.max[1], "{r:?}");
            assert!(r.floats().iter().all(|x| x.is_finite()));
        }
    }

    #[test]
    fn every_vehicle_is_drawn_and_the_ego_is_highlighted() {
        let s = session();
        let rects = build(&inputs(&s), 1200.0, 300.0, 1.0);
        let highlighted = rects
            .iter()
            .filter(|r| r.color[..3] == [0.2, 0.9, 0.4])
            .count();
        // Mark, halo and core, in each of the two strips.
        assert_eq!(highlighted, 6);
        let bodies: usize = s
            .runs()
            .iter()
            .map(|r| r.world().vehicles().len() - 1)
            .sum();
        let shadows = rects.iter().filter(|r| r.color == SHADOW).count();
        assert_eq!(shadows, bodies);
    }

    #[test]
    fn the_lit_lamp_shows_the_phase() {
        assert!(lamp(Phase::Green)[1] > lamp(Phase::Green)[0]);
        assert!(lamp(Phase::Red)[0] > lamp(Phase::Red)[1]);
    }
}
