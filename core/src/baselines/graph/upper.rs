//! Simple plans for the search's upper bound (and its fallback when bucketing merged the
//! bounding plan away): steer one level per stage to a level and hold it, for every level;
//! and follow the minimiser of each dual bound.

use super::grid::Planner;
use super::plan::Window;
use super::search::Shape;

impl Planner {
    /// Arrival time and total cost of the path that starts at the reachable level that
    /// `pick(level, time, cost)` of the first edge rates lowest and then moves to
    /// `next(n, level)` from each stage n stages before the line (None when out of
    /// reach), writing its levels into `out`.
    fn follow(
        &self,
        v0: f64,
        s: &Shape,
        pick: impl Fn(usize, f64, f64) -> f64,
        mut next: impl FnMut(usize, usize) -> Option<usize>,
        out: &mut Vec<usize>,
    ) -> Option<(f64, f64)> {
        let ns = self.speeds.len();
        out.clear();
        let (mut j, mut t, mut c) = self
            .first_edges(v0, s.first)
            .min_by(|a, b| pick(a.0, a.1, a.2).total_cmp(&pick(b.0, b.1, b.2)))?;
        out.push(j);
        for n in (0..s.n_first).rev() {
            let j2 = next(n + 1, j)?;
            let (lo, hi) = self.reach[j];
            if j2 < lo || j2 > hi {
                return None;
            }
            t += self.edge_t[j * ns + j2];
            c += self.edge_c[j * ns + j2];
            j = j2;
            out.push(j);
        }
        Some((t, c + self.terminal[j]))
    }

    /// The cheapest of the simple plans that arrive inside the window (its levels left in
    /// the buffers): steering one level per stage to a level and holding it, for every
    /// level, and following each bound's minimiser.
    pub(super) fn simple_plans(&mut self, v0: f64, w: Window, s: &Shape) -> Option<f64> {
        let ns = self.speeds.len();
        let mut scratch = std::mem::take(&mut self.buf.scratch);
        let mut simple = std::mem::take(&mut self.buf.simple);
        let mut best: Option<f64> = None;
        let mut consider =
            |found: Option<(f64, f64)>, candidate: &mut Vec<usize>, kept: &mut Vec<usize>| {
                if let Some((t, c)) = found
                    && (w.open..=w.close).contains(&t)
                    && best.is_none_or(|b| c < b)
                {
                    best = Some(c);
                    std::mem::swap(candidate, kept);
                }
            };
        for target in 0..ns {
            let found = self.follow(
                v0,
                s,
                |j, _, _| j.abs_diff(target) as f64,
                |_, j| {
                    Some(if j < target {
                        j + 1
                    } else if j > target {
                        j - 1
                    } else {
                        j
                    })
                },
                &mut scratch,
            );
            consider(found, &mut scratch, &mut simple);
        }
        let lambda = self.params.time_weight;
        for k in 0..self.ctg.count() {
            let shift = self.ctg.price(k, lambda) - lambda;
            let n_first = s.n_first;
            let found = self.follow(
                v0,
                s,
                |j, t, c| c + shift * t + self.ctg.h(k, n_first, j),
                |n, j| {
                    let (lo, hi) = self.reach[j];
                    (lo..=hi).min_by(|&a, &b| {
                        let g = |j2: usize| {
                            self.edge_c[j * ns + j2]
                                + shift * self.edge_t[j * ns + j2]
                                + self.ctg.h(k, n - 1, j2)
                        };
                        g(a).total_cmp(&g(b))
                    })
                },
                &mut scratch,
            );
            consider(found, &mut scratch, &mut simple);
        }
        self.buf.scratch = scratch;
        self.buf.simple = simple;
        best
    }
}
