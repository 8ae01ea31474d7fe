//! The search: a forward dynamic programme over the distance stages, with branch and bound.
//!
//! A node is (stage, speed level, time). Time is implicit in the kinematics (an edge of
//! length dx from v to v' takes 2 dx / (v + v')) and bucketed: each (stage, level, bucket)
//! cell keeps two labels with their exact times, the one with the least cost plus lower
//! bound on the rest, and the earliest. Comparing by cost alone, a label that is merely
//! earlier (and so cheaper in time) would win its bucket at every stage and drift toward
//! arrivals the window does not allow; the bound prices earliness and lateness. The earliest
//! label keeps the fastest way to every cell, for plans that must hurry to make the green.
//!
//! Branch and bound: labels whose cost plus lower bound ([`super::bound`]) exceeds a limit
//! are dropped. The limit starts just above the least bound at the start and widens until a
//! plan is found, capped by the cost of the best simple plan ([`super::upper`]).

use super::bound::CostToGo;
use super::grid::{MAX_CELLS, Planner, WINDOWS_TRIED, max_time, min_time};
use super::leaders::KnownLeaders;
use super::plan::{Plan, PlanNode, Window};

/// The first edge, from the ego's exact state, is at least this long (m), so that some grid
/// speed is always within the acceleration limit of the current speed; closer to the line
/// than this there is nothing left to plan.
pub const MIN_PLAN_DISTANCE: f64 = 2.0;
/// Parent of the labels the first edge reaches.
const START: u32 = u32::MAX;
/// Relative gaps above the start's lower bound tried in turn, then no limit. GBTPA tries
/// the first [`SIGNAL_GAPS`]; behind known leaders, which can hold the ego far above the
/// bound (it knows only the signal), all of them (a pass under a finite limit is much
/// cheaper than the unbounded one).
const GAPS: [f64; 14] = [
    0.001, 0.002, 0.005, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32, 0.64, 1.28, 2.56, 5.12, 10.24,
];
const SIGNAL_GAPS: usize = 8;

/// A path to a node: cost so far (J), exact time (s from the plan's start), and the cost
/// so far plus the lower bound on the rest (at the line: plus the terminal cost).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Label {
    c: f64,
    t: f64,
    key: f64,
}

const EMPTY: Label = Label {
    c: f64::INFINITY,
    t: f64::INFINITY,
    key: f64::INFINITY,
};

/// The reusable buffers of a search.
#[derive(Debug, Clone)]
pub(super) struct Buffers {
    /// Two stage planes; per cell (level-major, then bucket) the best-keyed and the earliest
    /// label.
    planes: [Vec<[Label; 2]>; 2],
    /// Per plane and level, the touched bucket range (empty while lo > hi).
    spans: [Vec<(usize, usize)>; 2],
    /// Per stage, cell and slot: the predecessor as cell * 2 + slot, or START.
    parents: Vec<[u32; 2]>,
    /// Per level, the least and most time to the line from the stage being filled.
    fast: Vec<f64>,
    slow: Vec<f64>,
    /// Per level, the earliest time (s from the plan's start) the known leaders allow at
    /// the stage being filled (minus infinity without them).
    earliest: Vec<f64>,
    /// Levels of the best simple plan, and scratch for the next candidate.
    pub simple: Vec<usize>,
    pub scratch: Vec<usize>,
}

impl Buffers {
    pub(super) fn new(levels: usize) -> Self {
        Self {
            planes: [Vec::new(), Vec::new()],
            spans: [vec![(1, 0); levels], vec![(1, 0); levels]],
            parents: Vec::new(),
            fast: vec![0.0; levels],
            slow: vec![0.0; levels],
            earliest: vec![f64::NEG_INFINITY; levels],
            simple: Vec::new(),
            scratch: Vec::new(),
        }
    }
}

/// The shape of one search: the first edge's length, stages and time buckets.
#[derive(Debug, Clone, Copy)]
pub(super) struct Shape {
    /// The first stage's distance to the line, in stages.
    pub n_first: usize,
    /// Length of the first edge, m.
    pub first: f64,
    /// Time buckets per level.
    buckets: usize,
    /// Cells per stage plane (levels x buckets).
    cells: usize,
    stages: usize,
}

/// The stage plane being filled, with what decides whether a path may enter it.
struct Filling<'a> {
    /// Per cell (level-major, then bucket) the best-keyed and the earliest label.
    cells: &'a mut [[Label; 2]],
    /// Per level, the touched bucket range.
    spans: &'a mut [(usize, usize)],
    /// Per cell and slot, the predecessor.
    parents: &'a mut [[u32; 2]],
    /// Per level, the least and most time from this stage to the line.
    fast: &'a [f64],
    slow: &'a [f64],
    /// Per level, the earliest time the known leaders allow here.
    earliest: &'a [f64],
    ctg: &'a CostToGo,
    terminal: &'a [f64],
    window: Window,
    /// This stage's distance to the line, in stages (0: the line).
    stages_left: usize,
    buckets: usize,
    /// Buckets per second.
    per_bucket: f64,
    /// Labels keyed above this are dropped.
    limit: f64,
    /// Whether the limit dropped any label (if not, a wider limit finds nothing more).
    cut: &'a mut bool,
}

impl Filling<'_> {
    /// Offers a path reaching `level` of this stage at time `t` with cost `cost`, coming
    /// from `parent` (a cell * 2 + slot of the stage before, or START). It is dropped when
    /// it can no longer arrive inside the window or cannot beat the limit; otherwise it
    /// takes its cell's best-keyed slot, its earliest slot, both or neither.
    fn offer(&mut self, level: usize, t: f64, cost: f64, parent: u32) {
        let w = self.window;
        if t + self.fast[level] > w.close
            || t + self.slow[level] < w.open
            || t < self.earliest[level]
        {
            return;
        }
        let key = if self.stages_left == 0 {
            cost + self.terminal[level]
        } else {
            let fast = self.fast[level];
            cost + self
                .ctg
                .lower(self.stages_left, level, t, fast, w.open, w.close)
        };
        if key > self.limit {
            *self.cut = true;
            return;
        }
        let bucket = ((t * self.per_bucket) as usize).min(self.buckets - 1);
        let index = level * self.buckets + bucket;
        let cell = &mut self.cells[index];
        let label = Label { c: cost, t, key };
        let mut taken = false;
        if key < cell[0].key {
            cell[0] = label;
            self.parents[index][0] = parent;
            taken = true;
        }
        if t < cell[1].t || (t == cell[1].t && key < cell[1].key) {
            cell[1] = label;
            self.parents[index][1] = parent;
            taken = true;
        }
        if taken {
            let span = &mut self.spans[level];
            *span = (span.0.min(bucket), span.1.max(bucket));
        }
    }
}

/// The two planes (or span tables) of the search as (the one filled at the last stage, the
/// one to fill now, `both[fill]`).
fn pair<T>(both: &mut [T; 2], fill: usize) -> (&T, &mut T) {
    let [first, second] = both;
    if fill == 1 {
        (&*first, second)
    } else {
        (&*second, first)
    }
}

/// Every distinct label of one level of a filled plane, bucket by bucket within `span`, as
/// (its id as a parent: cell * 2 + slot, label); the earliest slot only where it differs
/// from the best-keyed one.
fn labels(
    cells: &[[Label; 2]],
    level: usize,
    (lo, hi): (usize, usize),
    buckets: usize,
) -> impl Iterator<Item = (u32, Label)> + '_ {
    (level * buckets + lo..=level * buckets + hi).flat_map(move |index| {
        let [best, earliest] = cells[index];
        let id = (index * 2) as u32;
        let first = (best.c != f64::INFINITY).then_some((id, best));
        let second =
            (earliest.c != f64::INFINITY && earliest != best).then_some((id + 1, earliest));
        first.into_iter().chain(second)
    })
}

impl Planner {
    /// The cheapest plan from `d0` metres before the line at speed `v0` that arrives inside
    /// one of `windows` (earliest reachable first), or None when none is reachable.
    pub fn plan(&mut self, d0: f64, v0: f64, windows: &[Window]) -> Option<Plan> {
        self.plan_among(d0, v0, windows, None)
    }

    /// [`Planner::plan`] behind known leaders: no node closer to a leader's rear than the
    /// ego IDM's gap at standstill plus its time headway at the node's speed, as the
    /// leaders of `known` (recorded runs, [`KnownLeaders`]) were at the node's time;
    /// `known.1` is the world time of the plan's start. Every reachable window may be
    /// tried (a queue can hold the ego past more than one), and the simple plans are no
    /// upper bound (they ignore the leaders).
    pub fn plan_among(
        &mut self,
        d0: f64,
        v0: f64,
        windows: &[Window],
        known: Option<(&KnownLeaders, f64)>,
    ) -> Option<Plan> {
        if !(d0.is_finite() && v0.is_finite()) || d0 < MIN_PLAN_DISTANCE {
            return None;
        }
        let v0 = v0.clamp(0.0, self.v_limit);
        let v_min = self.speeds[0];
        let fastest = min_time(d0, v0, self.a_max, self.v_limit);
        let slowest = if v0 >= v_min {
            max_time(d0, v0, self.a_max, v_min)
        } else {
            f64::INFINITY
        };
        windows
            .iter()
            .filter(|w| w.close >= fastest && w.open <= slowest)
            .take(if known.is_some() {
                windows.len()
            } else {
                WINDOWS_TRIED
            })
            .find_map(|&w| self.search(d0, v0, w, known))
    }

    fn search(
        &mut self,
        d0: f64,
        v0: f64,
        w: Window,
        known: Option<(&KnownLeaders, f64)>,
    ) -> Option<Plan> {
        let n_first = ((d0 - MIN_PLAN_DISTANCE) / self.params.dx).floor() as usize;
        let buckets = (w.close / self.params.bucket) as usize + 1;
        let s = Shape {
            n_first,
            first: d0 - n_first as f64 * self.params.dx,
            buckets,
            cells: self.speeds.len() * buckets,
            stages: n_first + 1,
        };
        if s.stages * s.cells > MAX_CELLS || n_first > self.ctg.stages() {
            return None;
        }
        let upper = match known {
            None => self.simple_plans(v0, w, &s).unwrap_or(f64::INFINITY),
            Some(_) => f64::INFINITY,
        };
        // Widen the bound step by step from the least lower bound at the start: labels
        // above it are dropped, so the first passes are cheap, and a plan found under
        // (1 + gap) times the lower bound is within that gap of the optimum.
        let lower = self.start_bound(v0, w, &s);
        let mut found = None;
        let finite = if known.is_some() {
            &GAPS[..]
        } else {
            &GAPS[..SIGNAL_GAPS]
        };
        for gap in finite.iter().copied().chain([f64::INFINITY]) {
            let limit = (lower * (1.0 + gap)).min(upper);
            let cut = self.programme(v0, w, &s, limit, known);
            found = self.best_at_line(&s);
            // Nothing dropped by the limit: a wider one would fill the same labels.
            if found.is_some() || limit >= upper || !cut {
                break;
            }
        }
        // The programme can miss the bounding plan itself when bucketing merged it away.
        let (cost, levels) = match found {
            Some(best) => best,
            None if upper < f64::INFINITY => (upper, self.buf.simple.clone()),
            None => return None,
        };
        Some(self.to_plan(d0, v0, &s, &levels, cost))
    }

    /// The least lower bound on the total cost over the first edges.
    fn start_bound(&self, v0: f64, w: Window, s: &Shape) -> f64 {
        let d = s.n_first as f64 * self.params.dx;
        self.first_edges(v0, s.first)
            .map(|(j, t, c)| {
                let fast = min_time(d, self.speeds[j], self.a_max, self.v_limit);
                c + self.ctg.lower(s.n_first, j, t, fast, w.open, w.close)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The dynamic programme over all stages, dropping labels that cannot beat `upper`;
    /// true when that dropped any.
    fn programme(
        &mut self,
        v0: f64,
        w: Window,
        s: &Shape,
        upper: f64,
        known: Option<(&KnownLeaders, f64)>,
    ) -> bool {
        let mut cut = false;
        let levels = self.speeds.len();
        // Rounding must never drop the bounding plan's own labels.
        let limit = upper + 1e-9 * upper.abs();
        let (a_max, v_limit, v_min, dx) =
            (self.a_max, self.v_limit, self.speeds[0], self.params.dx);
        let first_edges: Vec<(usize, f64, f64)> = self.first_edges(v0, s.first).collect();
        let buf = &mut self.buf;
        buf.parents.resize(s.stages * s.cells, [START; 2]);
        for side in 0..2 {
            buf.planes[side].clear();
            buf.planes[side].resize(s.cells, [EMPTY; 2]);
            buf.spans[side].fill((s.buckets, 0));
        }
        for stage in 0..s.stages {
            let stages_left = s.n_first - stage;
            let d = stages_left as f64 * dx;
            for (level, &v) in self.speeds.iter().enumerate() {
                self.buf.fast[level] = min_time(d, v, a_max, v_limit);
                self.buf.slow[level] = max_time(d, v, a_max, v_min);
                self.buf.earliest[level] = match known {
                    Some((leaders, now)) => {
                        let front = self.stop_line - d;
                        leaders.earliest(front + self.follow_s0 + self.follow_t * v) - now
                    }
                    None => f64::NEG_INFINITY,
                };
            }
            let Buffers {
                planes,
                spans,
                parents,
                fast,
                slow,
                earliest,
                ..
            } = &mut self.buf;
            // The two planes alternate: the one filled at the last stage is expanded now.
            let fill = stage % 2;
            let (expanded, filling) = pair(planes, fill);
            let (expanded_spans, filling_spans) = pair(spans, fill);
            let mut into = Filling {
                cells: filling,
                spans: filling_spans,
                parents: &mut parents[stage * s.cells..(stage + 1) * s.cells],
                fast,
                slow,
                earliest,
                ctg: &self.ctg,
                terminal: &self.terminal,
                window: w,
                stages_left,
                buckets: s.buckets,
                per_bucket: 1.0 / self.params.bucket,
                limit,
                cut: &mut cut,
            };
            if stage == 0 {
                for &(level, t, c) in &first_edges {
                    into.offer(level, t, c, START);
                }
                continue;
            }
            for (level, &span) in expanded_spans.iter().enumerate() {
                if span.0 > span.1 {
                    continue;
                }
                let (lo, hi) = self.reach[level];
                let row = level * levels;
                let times = &self.edge_t[row + lo..=row + hi];
                let costs = &self.edge_c[row + lo..=row + hi];
                for (parent, label) in labels(expanded, level, span, s.buckets) {
                    for (next, (&dt, &dc)) in (lo..=hi).zip(times.iter().zip(costs)) {
                        into.offer(next, label.t + dt, label.c + dc, parent);
                    }
                }
            }
            // The expanded plane becomes the next stage's target: clear what it held.
            let (plane, spans) = (
                &mut self.buf.planes[1 - fill],
                &mut self.buf.spans[1 - fill],
            );
            for (level, span) in spans.iter_mut().enumerate() {
                if span.0 <= span.1 {
                    plane[level * s.buckets + span.0..=level * s.buckets + span.1].fill([EMPTY; 2]);
                }
                *span = (s.buckets, 0);
            }
        }
        cut
    }

    /// The cheapest label at the line (only labels inside the window get there, keyed by
    /// their total), and its levels walked back.
    fn best_at_line(&self, s: &Shape) -> Option<(f64, Vec<usize>)> {
        let last = (s.stages - 1) % 2;
        let plane = &self.buf.planes[last];
        let mut best: Option<(f64, usize, usize)> = None;
        for (j, &(klo, khi)) in self.buf.spans[last].iter().enumerate() {
            for k in klo..=khi {
                let cell = j * s.buckets + k;
                for (slot, lab) in plane[cell].iter().enumerate() {
                    if lab.key < best.map_or(f64::INFINITY, |b| b.0) {
                        best = Some((lab.key, cell, slot));
                    }
                }
            }
        }
        let (total, mut cell, mut slot) = best?;
        let mut levels = vec![0; s.stages];
        for st in (0..s.stages).rev() {
            levels[st] = cell / s.buckets;
            let p = self.buf.parents[st * s.cells + cell][slot];
            if p == START {
                break;
            }
            (cell, slot) = (p as usize / 2, p as usize % 2);
        }
        Some((total, levels))
    }

    /// The plan through `levels` (one per stage). Times are re-added in the search's order,
    /// so they equal the labels' bit for bit.
    fn to_plan(&self, d0: f64, v0: f64, s: &Shape, levels: &[usize], cost: f64) -> Plan {
        let ns = self.speeds.len();
        let mut nodes = Vec::with_capacity(levels.len() + 1);
        nodes.push(PlanNode {
            t: 0.0,
            d: d0,
            v: v0,
        });
        let mut t = self.edge(v0, self.speeds[levels[0]], s.first).0;
        for (st, &j) in levels.iter().enumerate() {
            if st > 0 {
                t += self.edge_t[levels[st - 1] * ns + j];
            }
            nodes.push(PlanNode {
                t,
                d: (s.n_first - st) as f64 * self.params.dx,
                v: self.speeds[j],
            });
        }
        Plan { nodes, cost }
    }
}
