//! The front's table: each point's means and safety counts, and the share of the oracle's
//! saving over IDM it reaches.

use std::fmt::Write as _;

use ecodrive_core::world::RunMetrics;

/// The families of points on the front.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    Idm,
    Graph,
    Oracle,
    Hrl,
}

impl Family {
    pub fn name(self) -> &'static str {
        match self {
            Family::Idm => "IDM",
            Family::Graph => "Graph",
            Family::Oracle => "Oracle",
            Family::Hrl => "HRL",
        }
    }
}

/// One point: a policy over the whole set of runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub family: Family,
    /// What tells it from the others of its family: the time price (`4000 J/s`) or the
    /// HRL label; empty for IDM.
    pub label: String,
    /// The time price of Graph and the oracle, J/s.
    pub price: Option<f64>,
    pub runs: usize,
    pub completed: usize,
    pub collisions: u32,
    pub red_light_entries: u32,
    /// In the front's [`Measure`].
    pub energy_kj: f64,
    pub travel_time_s: f64,
    pub stops: f64,
    /// Seconds stood still per run.
    pub stopped_s: f64,
    pub exit_speed_kph: f64,
}

/// What the front's axes count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// Each trip plus its exit debt: every policy leaves at the limit (the default).
    ToLimit,
    /// The paper's: entry to exit, whatever the exit speed.
    Trip,
}

impl Measure {
    fn energy(self, m: &RunMetrics) -> f64 {
        match self {
            Measure::ToLimit => m.energy_to_limit_kj(),
            Measure::Trip => m.energy_kj,
        }
    }

    fn time(self, m: &RunMetrics) -> f64 {
        match self {
            Measure::ToLimit => m.time_to_limit_s(),
            Measure::Trip => m.travel_time_s,
        }
    }

    /// The axes' and the table's words for it.
    pub fn describe(self) -> &'static str {
        match self {
            Measure::ToLimit => "to the limit (trip + exit debt)",
            Measure::Trip => "entry to exit (the paper's)",
        }
    }
}

impl Point {
    /// The means over `runs` (all of them, in a fixed order: the sums do not depend on
    /// the thread count).
    pub fn new(
        family: Family,
        label: String,
        price: Option<f64>,
        runs: &[RunMetrics],
        measure: Measure,
    ) -> Self {
        let n = runs.len().max(1) as f64;
        let mean = |f: &dyn Fn(&RunMetrics) -> f64| runs.iter().map(f).sum::<f64>() / n;
        Self {
            family,
            label,
            price,
            runs: runs.len(),
            completed: runs.iter().filter(|m| m.completed).count(),
            collisions: runs.iter().map(|m| m.collisions).sum(),
            red_light_entries: runs.iter().map(|m| m.red_light_violations).sum(),
            energy_kj: mean(&|m| measure.energy(m)),
            travel_time_s: mean(&|m| measure.time(m)),
            stops: mean(&|m| f64::from(m.stops)),
            stopped_s: mean(&|m| m.stopped_s),
            exit_speed_kph: mean(&|m| m.exit_speed * 3.6),
        }
    }

    /// `Graph 4000 J/s`, `HRL e=0.1`, `IDM`.
    pub fn name(&self) -> String {
        if self.label.is_empty() {
            self.family.name().to_string()
        } else {
            format!("{} {}", self.family.name(), self.label)
        }
    }
}

/// The oracle's energy at `time` on its curve: linear between the two oracle points
/// whose times bracket it, the nearer end's energy outside them; and whether it was
/// inside. None without oracle points.
pub fn oracle_energy_at(oracle: &[(f64, f64)], time: f64) -> Option<(f64, bool)> {
    let mut curve: Vec<(f64, f64)> = oracle.to_vec();
    curve.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (first, last) = (*curve.first()?, *curve.last()?);
    if time <= first.0 {
        return Some((first.1, time == first.0));
    }
    if time >= last.0 {
        return Some((last.1, time == last.0));
    }
    let i = curve.partition_point(|p| p.0 <= time);
    let (a, b) = (curve[i - 1], curve[i]);
    let f = (time - a.0) / (b.0 - a.0);
    Some((a.1 + f * (b.1 - a.1), true))
}

/// The share of the oracle's saving over IDM that `point` reaches at its own travel
/// time: (IDM - point) / (IDM - oracle at that time). None where the oracle saves
/// nothing there (or there is no IDM or oracle).
pub fn share(idm: Option<&Point>, oracle: &[(f64, f64)], point: &Point) -> Option<f64> {
    let idm = idm?.energy_kj;
    let (bound, _) = oracle_energy_at(oracle, point.travel_time_s)?;
    let saving = idm - bound;
    (saving > 1e-9).then(|| (idm - point.energy_kj) / saving)
}

/// The oracle's (time, energy) points.
pub fn oracle_curve(points: &[Point]) -> Vec<(f64, f64)> {
    points
        .iter()
        .filter(|p| p.family == Family::Oracle)
        .map(|p| (p.travel_time_s, p.energy_kj))
        .collect()
}

/// `front.csv`.
pub fn csv(points: &[Point]) -> String {
    let idm = points.iter().find(|p| p.family == Family::Idm);
    let oracle = oracle_curve(points);
    let mut out = String::from(
        "family,label,time_price_j_s,runs,completed,collisions,red_light_entries,energy_kj,\
         travel_time_s,stops,stopped_s,exit_speed_kph,oracle_energy_at_time_kj,oracle_inside,\
         oracle_saving_share\n",
    );
    for p in points {
        let at = oracle_energy_at(&oracle, p.travel_time_s);
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{:.4},{:.3},{:.3},{:.3},{:.3},{},{},{}",
            p.family.name(),
            p.label,
            p.price.map_or(String::new(), |x| x.to_string()),
            p.runs,
            p.completed,
            p.collisions,
            p.red_light_entries,
            p.energy_kj,
            p.travel_time_s,
            p.stops,
            p.stopped_s,
            p.exit_speed_kph,
            at.map_or(String::new(), |a| format!("{:.4}", a.0)),
            at.map_or(String::new(), |a| a.1.to_string()),
            share(idm, &oracle, p).map_or(String::new(), |s| format!("{s:.4}")),
        );
    }
    out
}

/// `front.md`: the same table for people.
pub fn markdown(points: &[Point], runs_per_point: usize, measure: Measure) -> String {
    let idm = points.iter().find(|p| p.family == Family::Idm);
    let oracle = oracle_curve(points);
    let mut out = format!(
        "Energy and travel time {}.\n\n\
         | point | runs | completed | collisions | red-light entries | energy (kJ) | travel \
         time (s) | stops/run | stood (s/run) | exit (km/h) | oracle at that time (kJ) | share of the \
         oracle's saving |\n\
         | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        measure.describe()
    );
    for p in points {
        let at = oracle_energy_at(&oracle, p.travel_time_s);
        let at = at.map_or("-".to_string(), |(e, inside)| {
            format!("{e:.1}{}", if inside { "" } else { " (end)" })
        });
        let share =
            share(idm, &oracle, p).map_or("-".to_string(), |s| format!("{:.0} %", 100.0 * s));
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {:.1} | {:.2} | {:.2} | {:.2} | {:.1} | {at} | {share} |",
            p.name(),
            p.runs,
            p.completed,
            p.collisions,
            p.red_light_entries,
            p.energy_kj,
            p.travel_time_s,
            p.stops,
            p.stopped_s,
            p.exit_speed_kph,
        );
    }
    let _ = writeln!(
        out,
        "\n{runs_per_point} runs per point. \"oracle at that time\": the oracle's energy \
         interpolated linearly on its curve at the point's mean travel time (\"(end)\": \
         outside the curve, the nearer end's energy); share = (IDM - point) / (IDM - oracle \
         at that time)."
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(family: Family, energy_kj: f64, travel_time_s: f64) -> Point {
        Point {
            family,
            label: String::new(),
            price: None,
            runs: 1,
            completed: 1,
            collisions: 0,
            red_light_entries: 0,
            energy_kj,
            travel_time_s,
            stops: 0.0,
            stopped_s: 0.0,
            exit_speed_kph: 50.0,
        }
    }

    #[test]
    fn the_oracle_curve_is_interpolated_between_its_points_and_held_beyond() {
        let curve = [(80.0, 200.0), (60.0, 260.0)];
        // Halfway between 60 s (260 kJ) and 80 s (200 kJ).
        assert_eq!(oracle_energy_at(&curve, 70.0), Some((230.0, true)));
        assert_eq!(oracle_energy_at(&curve, 50.0), Some((260.0, false)));
        assert_eq!(oracle_energy_at(&curve, 90.0), Some((200.0, false)));
        assert_eq!(oracle_energy_at(&[], 70.0), None);
    }

    #[test]
    fn to_the_limit_each_trip_pays_its_exit_debt() {
        use ecodrive_core::world::ExitDebt;
        let run = |energy_kj, exit_speed, debt_kj, debt_s| RunMetrics {
            energy_kj,
            travel_time_s: 60.0,
            completed: true,
            exit_speed,
            exit_debt: ExitDebt {
                energy_kj: debt_kj,
                seconds: debt_s,
            },
            ..RunMetrics::default()
        };
        let runs = [run(200.0, 5.0, 80.0, 2.0), run(260.0, 50.0 / 3.6, 0.0, 0.0)];
        let p = |m| Point::new(Family::Hrl, "x".into(), None, &runs, m);
        let (limit, trip) = (p(Measure::ToLimit), p(Measure::Trip));
        assert_eq!((trip.energy_kj, trip.travel_time_s), (230.0, 60.0));
        assert_eq!((limit.energy_kj, limit.travel_time_s), (270.0, 61.0));
        assert!((limit.exit_speed_kph - (18.0 + 50.0) / 2.0).abs() < 1e-9);
    }

    #[test]
    fn the_share_counts_the_saving_at_the_points_own_time() {
        let idm = point(Family::Idm, 300.0, 60.0);
        let curve = [(60.0, 260.0), (80.0, 200.0)];
        // At 70 s the oracle saves 70 kJ over IDM; 35 kJ saved is half of it.
        let p = point(Family::Graph, 265.0, 70.0);
        assert_eq!(share(Some(&idm), &curve, &p), Some(0.5));
        // IDM itself reaches none of the 40 kJ the oracle saves at its time.
        assert_eq!(share(Some(&idm), &curve, &idm), Some(0.0));
        assert_eq!(share(None, &curve, &p), None);
    }
}
