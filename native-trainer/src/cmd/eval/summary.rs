//! The evaluation's arithmetic: per-scenario means over the seeds, improvements between
//! policies, and totals. `markdown` lays them out as the paper's tables.

use ecodrive_core::Scenario;
use ecodrive_core::world::RunMetrics;

use super::runs::RunRecord;

/// (base - x) / base: positive when x spends less than the base (energy, time).
pub fn improvement(base: f64, x: f64) -> f64 {
    (base - x) / base
}

/// A per-run quantity that the tables average.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// kJ, the paper's accounting (nothing recovered while braking).
    Energy,
    /// kJ, full VT-CPEM with regenerative braking.
    EnergyRegen,
    /// s, entry to exit.
    TravelTime,
    /// kJ, the paper's accounting plus the exit debt: the trip completed to the limit.
    EnergyToLimit,
    /// s, travel time plus the exit debt's.
    TimeToLimit,
    /// km/h at the exit.
    ExitSpeed,
}

/// How many [`Metric`]s there are.
const METRICS: usize = Metric::ALL.len();

impl Metric {
    const ALL: [Metric; 6] = [
        Metric::Energy,
        Metric::EnergyRegen,
        Metric::TravelTime,
        Metric::EnergyToLimit,
        Metric::TimeToLimit,
        Metric::ExitSpeed,
    ];

    fn of(self, m: &RunMetrics) -> f64 {
        match self {
            Metric::Energy => m.energy_kj,
            Metric::EnergyRegen => m.energy_regen_kj,
            Metric::TravelTime => m.travel_time_s,
            Metric::EnergyToLimit => m.energy_to_limit_kj(),
            Metric::TimeToLimit => m.time_to_limit_s(),
            Metric::ExitSpeed => m.exit_speed * 3.6,
        }
    }

    /// A time (two decimals in the tables) rather than an energy or a speed (one).
    pub fn is_time(self) -> bool {
        matches!(self, Metric::TravelTime | Metric::TimeToLimit)
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// The runs of one policy on one scenario.
#[derive(Debug, Clone, PartialEq)]
struct Cell {
    policy: &'static str,
    scenario: Scenario,
    runs: usize,
    sums: [f64; METRICS],
}

/// Counts over every run of one policy.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Totals {
    pub policy: &'static str,
    pub runs: usize,
    pub completed: usize,
    pub collisions: u64,
    pub red_light_entries: u64,
    pub stops: u64,
    /// Seconds stood still, summed over the runs.
    pub stopped_s: f64,
    pub lane_changes: u64,
    pub sums: [f64; METRICS],
}

/// Everything the tables and plots need from the runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Policy names in the order they first appear in the records (the base first).
    pub policies: Vec<&'static str>,
    cells: Vec<Cell>,
    pub totals: Vec<Totals>,
    pub seeds: usize,
}

/// Counts and sums over every run, per policy in the order they first appear.
pub fn totals(records: &[RunRecord]) -> Vec<Totals> {
    let mut totals: Vec<Totals> = Vec::new();
    for r in records {
        let i = match totals.iter().position(|t| t.policy == r.policy) {
            Some(i) => i,
            None => {
                totals.push(Totals {
                    policy: r.policy,
                    ..Totals::default()
                });
                totals.len() - 1
            }
        };
        let (t, m) = (&mut totals[i], &r.metrics);
        t.runs += 1;
        t.completed += usize::from(m.completed);
        t.collisions += u64::from(m.collisions);
        t.red_light_entries += u64::from(m.red_light_violations);
        t.stops += u64::from(m.stops);
        t.stopped_s += m.stopped_s;
        t.lane_changes += u64::from(m.lane_changes);
        for metric in Metric::ALL {
            t.sums[metric.index()] += metric.of(m);
        }
    }
    totals
}

impl Summary {
    pub fn new(records: &[RunRecord]) -> Self {
        let mut cells: Vec<Cell> = Vec::new();
        let mut seeds: Vec<u64> = Vec::new();
        for r in records {
            if !seeds.contains(&r.job.seed) {
                seeds.push(r.job.seed);
            }
            let idx = cells
                .iter()
                .position(|c| c.policy == r.policy && c.scenario == r.job.scenario);
            let cell = match idx {
                Some(i) => &mut cells[i],
                None => {
                    cells.push(Cell {
                        policy: r.policy,
                        scenario: r.job.scenario,
                        runs: 0,
                        sums: [0.0; METRICS],
                    });
                    let last = cells.len() - 1;
                    &mut cells[last]
                }
            };
            cell.runs += 1;
            for metric in Metric::ALL {
                cell.sums[metric.index()] += metric.of(&r.metrics);
            }
        }
        let totals = totals(records);
        Self {
            policies: totals.iter().map(|t| t.policy).collect(),
            cells,
            totals,
            seeds: seeds.len(),
        }
    }

    /// Mean of a metric over the seeds of one policy on one scenario.
    pub fn mean(&self, policy: &str, scenario: Scenario, metric: Metric) -> Option<f64> {
        self.cells
            .iter()
            .find(|c| c.policy == policy && c.scenario == scenario && c.runs > 0)
            .map(|c| c.sums[metric.index()] / c.runs as f64)
    }

    /// Improvement of `policy` over `base` on one scenario, from their means.
    pub fn improvement(
        &self,
        (policy, base): (&str, &str),
        scenario: Scenario,
        metric: Metric,
    ) -> Option<f64> {
        let b = self.mean(base, scenario, metric)?;
        let x = self.mean(policy, scenario, metric)?;
        Some(improvement(b, x))
    }

    /// Mean of the per-scenario improvements over `scenarios` (how the paper's averages
    /// table is made: its rows are the plain means of the per-scenario "Imp." cells).
    pub fn mean_improvement(
        &self,
        pair: (&str, &str),
        scenarios: &[Scenario],
        metric: Metric,
    ) -> Option<f64> {
        let imps: Vec<f64> = scenarios
            .iter()
            .filter_map(|&s| self.improvement(pair, s, metric))
            .collect();
        (!imps.is_empty()).then(|| imps.iter().sum::<f64>() / imps.len() as f64)
    }

    /// Every (policy, base) pair with the base earlier in the order: with IDM, Graph, HRL
    /// these are the paper's Graph vs IDM, HRL vs IDM and HRL vs Graph.
    pub fn pairs(&self) -> Vec<(&'static str, &'static str)> {
        let p = &self.policies;
        (0..p.len())
            .flat_map(|j| (0..j).map(move |i| (p[j], p[i])))
            .collect()
    }
}

/// The paper's names for the policies.
pub fn label(policy: &str) -> String {
    match policy {
        "idm" => "IDM".into(),
        "graph" => "Graph".into(),
        "hrl" => "HRL".into(),
        "oracle" => "Oracle".into(),
        other => other.into(),
    }
}

/// The distinct entry times and speeds of `scenarios`, each ascending: the axes of the
/// paper's table and heat maps.
pub fn axes(scenarios: &[Scenario]) -> (Vec<f64>, Vec<f64>) {
    let mut cs: Vec<f64> = scenarios.iter().map(|s| s.cycle_second).collect();
    let mut ss: Vec<f64> = scenarios.iter().map(|s| s.speed_kph).collect();
    for v in [&mut cs, &mut ss] {
        v.sort_by(f64::total_cmp);
        v.dedup();
    }
    (cs, ss)
}

#[cfg(test)]
mod tests {
    use super::super::runs::{Job, RunRecord};
    use super::*;
    use crate::cmd::policies::PolicyName;

    fn record(policy: &'static str, scenario: Scenario, seed: u64, e: f64, t: f64) -> RunRecord {
        RunRecord {
            job: Job::grid(scenario, PolicyName::Idm, seed),
            policy,
            entry_delay_s: 0.0,
            metrics: RunMetrics {
                energy_kj: e,
                energy_regen_kj: e / 2.0,
                travel_time_s: t,
                stops: 1,
                stopped_s: 2.5,
                lane_changes: 0,
                collisions: 0,
                red_light_violations: 0,
                completed: true,
                exit_speed: 10.0,
                exit_debt: ecodrive_core::world::ExitDebt {
                    energy_kj: e / 10.0,
                    seconds: 1.0,
                },
            },
        }
    }

    #[test]
    fn improvement_is_relative_saving() {
        assert_eq!(improvement(200.0, 150.0), 0.25);
        assert_eq!(improvement(50.0, 60.0), -0.2);
        assert_eq!(improvement(80.0, 80.0), 0.0);
    }

    #[test]
    fn means_over_seeds_then_improvements_then_their_mean() {
        let (a, b) = (Scenario::new(0.0, 10.0), Scenario::new(10.0, 10.0));
        let records = [
            record("idm", a, 1, 300.0, 60.0),
            record("idm", a, 2, 100.0, 40.0),
            record("graph", a, 1, 150.0, 55.0),
            record("graph", a, 2, 150.0, 55.0),
            record("idm", b, 1, 400.0, 80.0),
            record("graph", b, 1, 100.0, 100.0),
        ];
        let s = Summary::new(&records);
        assert_eq!(s.policies, ["idm", "graph"]);
        assert_eq!(s.seeds, 2);
        assert_eq!(s.mean("idm", a, Metric::Energy), Some(200.0));
        assert_eq!(s.mean("idm", a, Metric::EnergyRegen), Some(100.0));
        assert_eq!(s.mean("idm", a, Metric::TravelTime), Some(50.0));
        // The exit debt (a tenth of the energy, 1 s) completes each trip to the limit.
        assert_eq!(s.mean("idm", a, Metric::EnergyToLimit), Some(220.0));
        assert_eq!(s.mean("idm", a, Metric::TimeToLimit), Some(51.0));
        assert_eq!(s.mean("idm", a, Metric::ExitSpeed), Some(36.0));
        let pair = ("graph", "idm");
        // a: (200 - 150) / 200 = 0.25; b: (400 - 100) / 400 = 0.75.
        assert_eq!(s.improvement(pair, a, Metric::Energy), Some(0.25));
        assert_eq!(s.improvement(pair, b, Metric::Energy), Some(0.75));
        assert_eq!(s.mean_improvement(pair, &[a, b], Metric::Energy), Some(0.5));
        // Travel time: a (50 - 55) / 50 = -0.1, b (80 - 100) / 80 = -0.25.
        let t = s
            .mean_improvement(pair, &[a, b], Metric::TravelTime)
            .unwrap();
        assert!((t + 0.175).abs() < 1e-12, "{t}");
        assert_eq!(s.pairs(), [("graph", "idm")]);
        assert_eq!(s.totals[0].runs, 3);
        assert_eq!((s.totals[1].stops, s.totals[1].stopped_s), (3, 7.5));
    }

    #[test]
    fn three_policies_compare_like_the_paper() {
        let a = Scenario::new(0.0, 10.0);
        let records = [
            record("idm", a, 1, 1.0, 1.0),
            record("graph", a, 1, 1.0, 1.0),
            record("hrl", a, 1, 1.0, 1.0),
        ];
        let s = Summary::new(&records);
        assert_eq!(
            s.pairs(),
            [("graph", "idm"), ("hrl", "idm"), ("hrl", "graph")]
        );
        // A missing policy gives no number rather than a made-up one.
        assert_eq!(s.improvement(("x", "idm"), a, Metric::Energy), None);
    }

    #[test]
    fn axes_are_sorted_and_distinct() {
        let list = [
            Scenario::new(30.0, 20.0),
            Scenario::new(0.0, 50.0),
            Scenario::new(30.0, 10.0),
        ];
        assert_eq!(axes(&list), (vec![0.0, 30.0], vec![10.0, 20.0, 50.0]));
    }
}
