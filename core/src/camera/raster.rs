//! Projection, near/far clipping and exact triangle rasterisation.
//!
//! Vertices snap to 1/256 pixel and coverage is decided by integer edge functions with the
//! top-left rule, so two triangles sharing an edge never both own a pixel and never leave
//! one out. Spans are solved per row with exact integer division (the same predicate as a
//! per-pixel test, without visiting pixels outside the triangle). Depth is 1/forward
//! distance, which is affine in screen space; it is interpolated in f32 with `+`, `-`, `*`
//! and `/` only, so the bits match on every platform.

use super::{CX, CY, FAR, FOCAL, HEIGHT, NEAR, WIDTH};

const SUB_BITS: u32 = 8;
const SUB: i64 = 1 << SUB_BITS;
const HALF: i64 = SUB / 2;
/// Polygons reaching further off screen than this (pixels) are dropped rather than risk
/// overflowing the edge functions; only absurd lateral offsets get there.
const GUARD: f32 = 1_048_576.0;

/// A point in camera space, metres from the eye: forward, right, up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Cam {
    pub f: f32,
    pub r: f32,
    pub u: f32,
}

impl Cam {
    /// The quad at forward distance `f` over `r` and `u` (facing the camera).
    pub fn across(f: f32, r: (f32, f32), u: (f32, f32)) -> [Cam; 4] {
        let p = |r, u| Cam { f, r, u };
        [p(r.0, u.0), p(r.1, u.0), p(r.1, u.1), p(r.0, u.1)]
    }

    /// The quad at lateral offset `r` over `f` and `u` (a side face).
    pub fn along(r: f32, f: (f32, f32), u: (f32, f32)) -> [Cam; 4] {
        let p = |f, u| Cam { f, r, u };
        [p(f.0, u.0), p(f.1, u.0), p(f.1, u.1), p(f.0, u.1)]
    }

    /// The quad at height `u` over `f` and `r` (a top face, or the ground).
    pub fn level(u: f32, f: (f32, f32), r: (f32, f32)) -> [Cam; 4] {
        let p = |f, r| Cam { f, r, u };
        [p(f.0, r.0), p(f.1, r.0), p(f.1, r.1), p(f.0, r.1)]
    }
}

/// A projected vertex: fixed-point screen position and w = 1 / forward distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Vertex {
    pub x: i64,
    pub y: i64,
    pub w: f32,
}

/// Screen position (pixels, y down) of a camera-space point in front of the eye.
pub(super) fn screen(p: Cam) -> (f32, f32) {
    let inv = 1.0 / p.f;
    (CX + FOCAL * p.r * inv, CY - FOCAL * p.u * inv)
}

fn project(p: Cam) -> Option<Vertex> {
    let (sx, sy) = screen(p);
    // The negated comparison also rejects NaN.
    if !(sx.abs() < GUARD && sy.abs() < GUARD) {
        return None;
    }
    let snap = |v: f32| (v * SUB as f32 + 0.5).floor() as i64;
    Some(Vertex {
        x: snap(sx),
        y: snap(sy),
        w: 1.0 / p.f,
    })
}

/// A convex polygon of at most 8 camera-space points.
#[derive(Debug, Clone, Copy)]
pub(super) struct Poly {
    pts: [Cam; 8],
    n: usize,
}

impl Poly {
    pub fn quad(q: [Cam; 4]) -> Self {
        let z = Cam {
            f: 0.0,
            r: 0.0,
            u: 0.0,
        };
        Self {
            pts: [q[0], q[1], q[2], q[3], z, z, z, z],
            n: 4,
        }
    }

    /// The polygon's part with `f >= plane` (keep_far) or `f <= plane`.
    fn clip(&self, plane: f32, keep_far: bool) -> Self {
        let inside = |p: &Cam| if keep_far { p.f >= plane } else { p.f <= plane };
        let mut out = Self { n: 0, ..*self };
        for k in 0..self.n {
            let (a, b) = (self.pts[k], self.pts[(k + 1) % self.n]);
            if inside(&a) {
                out.push(a);
            }
            if inside(&a) != inside(&b) {
                out.push(crossing(a, b, plane));
            }
        }
        out
    }

    fn push(&mut self, p: Cam) {
        if self.n < self.pts.len() {
            self.pts[self.n] = p;
            self.n += 1;
        }
    }

    /// Clips to [NEAR, FAR] and projects; None when nothing is left in front.
    pub fn project(&self) -> Option<ScreenPoly> {
        let mut poly = *self;
        let pts = &self.pts[..self.n];
        if pts.iter().any(|p| p.f < NEAR) {
            poly = poly.clip(NEAR, true);
        }
        if pts.iter().any(|p| p.f > FAR) {
            poly = poly.clip(FAR, false);
        }
        if poly.n < 3 {
            return None;
        }
        let mut out = ScreenPoly {
            v: [Vertex { x: 0, y: 0, w: 0.0 }; 8],
            n: poly.n,
        };
        for k in 0..poly.n {
            out.v[k] = project(poly.pts[k])?;
        }
        Some(out)
    }
}

/// Where segment a-b crosses the plane f = `plane`. The endpoints are put in a fixed order
/// first, so two faces sharing the edge get bit-identical points (no crack at the clip).
fn crossing(a: Cam, b: Cam, plane: f32) -> Cam {
    let key = |p: &Cam| (p.f, p.r, p.u);
    let (p, q) = if key(&a) <= key(&b) { (a, b) } else { (b, a) };
    let t = (plane - p.f) / (q.f - p.f);
    Cam {
        f: plane,
        r: p.r + (q.r - p.r) * t,
        u: p.u + (q.u - p.u) * t,
    }
}

/// Pixels covered by a screen-aligned rectangle: rows and columns as ranges, one depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Rect {
    pub rows: (usize, usize),
    pub cols: (usize, usize),
    pub w: f32,
}

impl Rect {
    /// The fast path for a quad at one forward distance whose edges run along r and u
    /// (rear faces, decals): it projects to an axis-aligned rectangle, and this covers
    /// exactly the pixels its two triangles would (top and left edges in, bottom and right
    /// out) at the same constant depth. None when the quad is not such a rectangle inside
    /// the depth range.
    pub fn of(q: &[Cam; 4]) -> Option<Self> {
        let f = q[0].f;
        let flat = q.iter().all(|p| p.f == f);
        let aligned = q[0].u == q[1].u && q[2].u == q[3].u && q[0].r == q[3].r && q[1].r == q[2].r;
        if !(flat && aligned && (NEAR..=FAR).contains(&f)) {
            return None;
        }
        let (a, b) = (project(q[0])?, project(q[2])?);
        // The first pixel centre at or after `lo`, up to the first at or after `hi`.
        let range = |lo: i64, hi: i64, n: usize| {
            let first = |m: i64| ceil_div(m - HALF, SUB).clamp(0, n as i64) as usize;
            (first(lo.min(hi)), first(lo.max(hi)))
        };
        Some(Self {
            rows: range(a.y, b.y, HEIGHT),
            cols: range(a.x, b.x, WIDTH),
            w: a.w,
        })
    }
}

/// A projected convex polygon, drawn as a fan of triangles.
#[derive(Debug, Clone, Copy)]
pub(super) struct ScreenPoly {
    v: [Vertex; 8],
    n: usize,
}

impl ScreenPoly {
    pub fn triangles(&self) -> impl Iterator<Item = [Vertex; 3]> + '_ {
        (1..self.n - 1).map(|k| [self.v[0], self.v[k], self.v[k + 1]])
    }
}

/// Edge function a*x + b*y + c >= 0 inside, in 1/256-pixel units, top-left bias folded in.
#[derive(Debug, Clone, Copy)]
struct Edge {
    a: i64,
    b: i64,
    c: i64,
}

/// A triangle ready to rasterise: its edges, rows, and its depth plane.
#[derive(Debug, Clone, Copy)]
pub(super) struct Triangle {
    edges: [Edge; 3],
    rows: (usize, usize),
    cols: (i64, i64),
    /// w at pixel (px, py) = w0 + dwdx * px + dwdy * py, pixel units.
    w0: f32,
    dwdx: f32,
    dwdy: f32,
}

impl Triangle {
    /// None for degenerate triangles and those entirely off screen.
    pub fn new(v: [Vertex; 3]) -> Option<Self> {
        let area = |v: &[Vertex; 3]| {
            (v[1].x - v[0].x) * (v[2].y - v[0].y) - (v[1].y - v[0].y) * (v[2].x - v[0].x)
        };
        let mut v = v;
        let det = area(&v);
        if det == 0 {
            return None;
        }
        if det < 0 {
            v.swap(1, 2);
        }
        let min_x = v.iter().map(|p| p.x).min()?;
        let max_x = v.iter().map(|p| p.x).max()?;
        let min_y = v.iter().map(|p| p.y).min()?;
        let max_y = v.iter().map(|p| p.y).max()?;
        // Pixel i's centre is at i*SUB + HALF: the first centre at or after min, last at or before max.
        let first = |m: i64| ceil_div(m - HALF, SUB);
        let last = |m: i64| (m - HALF).div_euclid(SUB);
        let rows = (first(min_y).max(0), last(max_y).min(HEIGHT as i64 - 1));
        let cols = (first(min_x).max(0), last(max_x).min(WIDTH as i64 - 1));
        if rows.0 > rows.1 || cols.0 > cols.1 {
            return None;
        }
        let edge = |p: Vertex, q: Vertex| {
            let a = p.y - q.y;
            let b = q.x - p.x;
            let top_left = a > 0 || (a == 0 && b > 0);
            Edge {
                a,
                b,
                c: -(a * p.x + b * p.y) - i64::from(!top_left),
            }
        };
        let edges = [edge(v[0], v[1]), edge(v[1], v[2]), edge(v[2], v[0])];
        // The depth plane through the snapped vertices, set up in f64 for accuracy.
        let px = |p: &Vertex| p.x as f64 / SUB as f64;
        let py = |p: &Vertex| p.y as f64 / SUB as f64;
        let (x0, y0, w0) = (px(&v[0]), py(&v[0]), v[0].w as f64);
        let (x1, y1) = (px(&v[1]) - x0, py(&v[1]) - y0);
        let (x2, y2) = (px(&v[2]) - x0, py(&v[2]) - y0);
        let (w1, w2) = (v[1].w as f64 - w0, v[2].w as f64 - w0);
        let d = x1 * y2 - x2 * y1;
        let dwdx = (w1 * y2 - w2 * y1) / d;
        let dwdy = (w2 * x1 - w1 * x2) / d;
        Some(Self {
            edges,
            rows: (rows.0 as usize, rows.1 as usize + 1),
            cols,
            w0: (w0 - dwdx * x0 - dwdy * y0) as f32,
            dwdx: dwdx as f32,
            dwdy: dwdy as f32,
        })
    }

    /// Calls `span(row, first, end, depth)` for each row's run of covered pixels
    /// `first..end`.
    pub fn spans(&self, mut span: impl FnMut(usize, usize, usize, DepthRow)) {
        // Each sloped edge bounds the run on one side at floor(V / D) for a V that grows by
        // a constant per row: stepped exactly as quotient and remainder, no division per row.
        let py = self.rows.0 as i64 * SUB + HALF;
        let mut left: [Option<Stepper>; 3] = [None; 3];
        let mut right: [Option<Stepper>; 3] = [None; 3];
        // Horizontal edges bound rows: inside where b*py + c >= 0.
        let mut flat: [Option<(i64, i64)>; 3] = [None; 3];
        for (n, e) in self.edges.iter().enumerate() {
            // Inside at column i: a*SUB*i + k >= 0, k = a*HALF + b*py + c.
            let k = e.a * HALF + e.b * py + e.c;
            let d = e.a.abs() * SUB;
            if e.a > 0 {
                // i >= ceil(-k / d) = floor((d - 1 - k) / d)
                left[n] = Some(Stepper::new(d - 1 - k, -e.b * SUB, d));
            } else if e.a < 0 {
                // i <= floor(k / d)
                right[n] = Some(Stepper::new(k, e.b * SUB, d));
            } else {
                flat[n] = Some((e.b, e.c));
            }
        }
        for row in self.rows.0..self.rows.1 {
            let (mut lo, mut hi) = self.cols;
            let py = row as i64 * SUB + HALF;
            if flat.iter().flatten().any(|&(b, c)| b * py + c < 0) {
                hi = lo - 1;
            }
            for s in left.iter_mut().flatten() {
                lo = lo.max(s.q);
                s.step();
            }
            for s in right.iter_mut().flatten() {
                hi = hi.min(s.q);
                s.step();
            }
            if lo <= hi {
                let depth = DepthRow {
                    base: self.w0 + self.dwdy * (row as f32 + 0.5),
                    dwdx: self.dwdx,
                };
                span(row, lo as usize, hi as usize + 1, depth);
            }
        }
    }
}

/// floor(V / d) for V = v0 + n * dv at n = 0, 1, 2, ..., kept as quotient and remainder.
#[derive(Debug, Clone, Copy)]
struct Stepper {
    q: i64,
    r: i64,
    dq: i64,
    dr: i64,
    d: i64,
}

impl Stepper {
    fn new(v0: i64, dv: i64, d: i64) -> Self {
        Self {
            q: v0.div_euclid(d),
            r: v0.rem_euclid(d),
            dq: dv.div_euclid(d),
            dr: dv.rem_euclid(d),
            d,
        }
    }

    #[inline]
    fn step(&mut self) {
        self.q += self.dq;
        self.r += self.dr;
        if self.r >= self.d {
            self.r -= self.d;
            self.q += 1;
        }
    }
}

/// The depth plane along one row.
#[derive(Debug, Clone, Copy)]
pub(super) struct DepthRow {
    base: f32,
    dwdx: f32,
}

impl DepthRow {
    #[inline]
    pub fn at(&self, col: usize) -> f32 {
        self.base + self.dwdx * (col as f32 + 0.5)
    }
}

fn ceil_div(a: i64, b: i64) -> i64 {
    -(-a).div_euclid(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f32, y: f32) -> Vertex {
        let s = |c: f32| (c * SUB as f32).floor() as i64;
        Vertex {
            x: s(x),
            y: s(y),
            w: 1.0,
        }
    }

    fn coverage(tris: &[[Vertex; 3]]) -> Vec<u32> {
        let mut count = vec![0u32; WIDTH * HEIGHT];
        for &t in tris {
            if let Some(t) = Triangle::new(t) {
                t.spans(|row, a, b, _| {
                    for c in a..b {
                        count[row * WIDTH + c] += 1;
                    }
                });
            }
        }
        count
    }

    #[test]
    fn a_shared_mesh_covers_every_pixel_exactly_once() {
        // A jittered grid of vertices over (and past) the screen, two triangles per cell
        // with alternating diagonals: every pixel centre belongs to exactly one triangle.
        let (nx, ny) = (13, 7);
        let mut seed = 0x9e37_79b9_u32;
        let mut jitter = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed % 1000) as f32 / 1000.0 * 9.0 - 4.5
        };
        let mut grid = vec![vec![v(0.0, 0.0); nx + 1]; ny + 1];
        for (j, row) in grid.iter_mut().enumerate() {
            for (i, p) in row.iter_mut().enumerate() {
                let x = -20.0 + i as f32 * 360.0 / nx as f32;
                let y = -15.0 + j as f32 * 190.0 / ny as f32;
                let inner = i > 0 && i < nx && j > 0 && j < ny;
                let (dx, dy) = if inner {
                    (jitter(), jitter())
                } else {
                    (0.0, 0.0)
                };
                *p = v(x + dx, y + dy);
            }
        }
        let mut tris = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let (a, b, c, d) = (
                    grid[j][i],
                    grid[j][i + 1],
                    grid[j + 1][i + 1],
                    grid[j + 1][i],
                );
                if (i + j) % 2 == 0 {
                    tris.push([a, b, c]);
                    tris.push([a, c, d]);
                } else {
                    tris.push([a, b, d]);
                    tris.push([b, c, d]);
                }
            }
        }
        let count = coverage(&tris);
        let holes = count.iter().filter(|&&c| c == 0).count();
        let doubles = count.iter().filter(|&&c| c > 1).count();
        assert_eq!((holes, doubles), (0, 0));
    }

    #[test]
    fn pixel_centres_on_edges_follow_the_top_left_rule() {
        // A square exactly on pixel centres 10.5..20.5: its top and left edges own their
        // centres, its bottom and right edges do not, so it covers 10x10 pixels.
        let (a, b, c, d) = (v(10.5, 10.5), v(20.5, 10.5), v(20.5, 20.5), v(10.5, 20.5));
        let count = coverage(&[[a, b, c], [a, c, d]]);
        let covered: Vec<usize> = (0..WIDTH * HEIGHT).filter(|&k| count[k] == 1).collect();
        assert_eq!(covered.len(), 100);
        assert_eq!(covered[0], 10 * WIDTH + 10);
        assert_eq!(*covered.last().unwrap(), 19 * WIDTH + 19);
    }

    #[test]
    fn the_rectangle_fast_path_covers_what_its_triangles_cover() {
        let mut seed = 12345u32;
        let mut next = |lo: f32, hi: f32| {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            lo + (seed >> 8) as f32 / (1 << 24) as f32 * (hi - lo)
        };
        for _ in 0..200 {
            let f = next(NEAR, 60.0);
            let (r0, r1) = (next(-30.0, 30.0), next(-30.0, 30.0));
            let (u0, u1) = (next(-1.2, 6.0), next(-1.2, 6.0));
            let q = [
                Cam { f, r: r0, u: u0 },
                Cam { f, r: r1, u: u0 },
                Cam { f, r: r1, u: u1 },
                Cam { f, r: r0, u: u1 },
            ];
            let rect = Rect::of(&q).unwrap();
            let tris: Vec<[Vertex; 3]> = Poly::quad(q)
                .project()
                .map(|p| p.triangles().collect())
                .unwrap_or_default();
            let mut want = coverage(&tris);
            for row in rect.rows.0..rect.rows.1 {
                for col in rect.cols.0..rect.cols.1 {
                    want[row * WIDTH + col] += 10;
                }
            }
            assert!(want.iter().all(|&c| c == 0 || c == 11), "{q:?}");
        }
    }

    #[test]
    fn clipping_keeps_the_part_between_near_and_far() {
        let p = |f: f32| Cam { f, r: 1.0, u: -1.0 };
        let q = |f: f32| Cam { f, r: 2.0, u: -1.0 };
        let quad = Poly::quad([p(-5.0), p(300.0), q(300.0), q(-5.0)]);
        let s = quad.project().unwrap();
        assert_eq!(s.n, 4);
        let ws: Vec<f32> = s.v[..4].iter().map(|v| v.w).collect();
        assert!(
            ws.iter().all(|&w| w == 1.0 / NEAR || w == 1.0 / FAR),
            "{ws:?}"
        );
        let behind = Poly::quad([p(-5.0), p(-1.0), q(-1.0), q(-5.0)]);
        assert!(behind.project().is_none());
    }
}
