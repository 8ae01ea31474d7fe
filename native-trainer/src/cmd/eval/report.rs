//! `summary.md`: the paper's two tables, the safety totals, and our IDM beside the
//! paper's, laid out in Markdown from a [`Summary`].

use std::fmt::Write as _;

use ecodrive_core::Scenario;

use super::summary::{Metric, Summary, Totals, axes, improvement, label};
use crate::paper::{self, AVERAGES, Method};

/// The whole report. `regen` adds the energy tables in the regen accounting.
pub fn markdown(s: &Summary, scenarios: &[Scenario], regen: bool) -> String {
    let mut out = String::from("# ecodrive eval: summary\n\n");
    let names: Vec<String> = s.policies.iter().map(|p| label(p)).collect();
    let _ = writeln!(
        out,
        "{} scenarios x {} policies ({}) x {} seeds. Every value is the mean over the seeds; \
         improvement = (base - x) / base, so positive means less energy or a shorter trip. \
         \"(paper's Imp.)\" is the same improvement computed from the paper's printed values.\n",
        scenarios.len(),
        s.policies.len(),
        names.join(", "),
        s.seeds
    );
    out += "## Energy (kJ, truncated accounting: the paper's, nothing recovered in braking)\n\n";
    out += &per_scenario(s, scenarios, Metric::Energy);
    out += "\n## Travel time (s)\n\n";
    out += &per_scenario(s, scenarios, Metric::TravelTime);
    out += "\n## Average improvement per entry time C (the paper's averages table)\n\n";
    out += &averages(s, scenarios, &[Metric::Energy, Metric::TravelTime]);
    if regen {
        out += "\n## Energy, regen accounting (kJ, full VT-CPEM with regenerative braking)\n\n";
        out += &per_scenario(s, scenarios, Metric::EnergyRegen);
        out += "\n### Average improvement per entry time C, regen accounting\n\n";
        out += &averages(s, scenarios, &[Metric::EnergyRegen]);
    }
    out += "\n## To the limit: the trips completed to a common exit speed\n\n";
    out += "The tables above stop at the exit (x = 550 m), so a trip that leaves below the \
            speed limit is credited with the energy it has yet to spend regaining it. Here \
            each trip pays its exit debt: the ego goes on under its IDM free-road law back \
            to the limit, charged the truncated energy and time of that stretch beyond \
            cruising it at the limit (docs/results.md, \"The exit-speed blind spot\").\n\n";
    out += "### Energy to the limit (kJ)\n\n";
    out += &per_scenario(s, scenarios, Metric::EnergyToLimit);
    out += "\n### Average improvement per entry time C, to the limit\n\n";
    out += &averages(s, scenarios, &[Metric::EnergyToLimit, Metric::TimeToLimit]);
    out += "\n## Safety and driving, all runs\n\n";
    out += &totals(s);
    if s.policies.contains(&"idm") {
        out += "\n## Our IDM beside the paper's IDM row\n\n";
        out += &idm_vs_paper(s, scenarios);
    }
    out
}

/// The totals table alone (also printed at the end of a run).
pub fn totals(s: &Summary) -> String {
    totals_table(&s.totals)
}

/// Counts and means per policy, one row each.
pub fn totals_table(totals: &[Totals]) -> String {
    let header = [
        "Method",
        "Runs",
        "Completed",
        "Collisions",
        "Red-light entries",
        "Stops/run",
        "Stood (s/run)",
        "Lane changes/run",
        "Energy (kJ)",
        "Energy regen (kJ)",
        "Travel time (s)",
        "Exit speed (km/h)",
        "Energy to limit (kJ)",
        "Time to limit (s)",
    ];
    let rows = totals
        .iter()
        .map(|t| {
            let per_run = |x: f64| x / t.runs.max(1) as f64;
            vec![
                label(t.policy),
                t.runs.to_string(),
                t.completed.to_string(),
                t.collisions.to_string(),
                t.red_light_entries.to_string(),
                format!("{:.2}", per_run(t.stops as f64)),
                format!("{:.2}", per_run(t.stopped_s)),
                format!("{:.2}", per_run(t.lane_changes as f64)),
                format!("{:.1}", per_run(t.sums[Metric::Energy as usize])),
                format!("{:.1}", per_run(t.sums[Metric::EnergyRegen as usize])),
                format!("{:.2}", per_run(t.sums[Metric::TravelTime as usize])),
                format!("{:.1}", per_run(t.sums[Metric::ExitSpeed as usize])),
                format!("{:.1}", per_run(t.sums[Metric::EnergyToLimit as usize])),
                format!("{:.2}", per_run(t.sums[Metric::TimeToLimit as usize])),
            ]
        })
        .collect::<Vec<_>>();
    table(&header.map(String::from), &rows, 1)
}

fn value(metric: Metric, x: Option<f64>) -> String {
    match (metric, x) {
        (_, None) => "–".into(),
        (m, Some(x)) if m.is_time() => format!("{x:.2}"),
        (_, Some(x)) => format!("{x:.1}"),
    }
}

fn pct(x: Option<f64>) -> String {
    x.map_or("–".into(), |x| format!("{:.2}%", 100.0 * x))
}

fn c_label(c: f64) -> String {
    format!("C{c}")
}

/// The paper's per-scenario table for one metric: a block per entry time C with a row per
/// policy and, after each policy but the base, its improvement over the base.
fn per_scenario(s: &Summary, scenarios: &[Scenario], metric: Metric) -> String {
    let (cs, ss) = axes(scenarios);
    let mut header = vec!["C".to_string(), "Method".to_string()];
    header.extend(ss.iter().map(|v| format!("S{v}")));
    let present = |c: f64, v: f64| {
        let sc = Scenario::new(c, v);
        scenarios.contains(&sc).then_some(sc)
    };
    let base = s.policies.first().copied();
    let mut rows = Vec::new();
    for &c in &cs {
        for (i, &p) in s.policies.iter().enumerate() {
            let first = if i == 0 { c_label(c) } else { String::new() };
            let mut row = vec![first, label(p)];
            row.extend(
                ss.iter()
                    .map(|&v| value(metric, present(c, v).and_then(|sc| s.mean(p, sc, metric)))),
            );
            rows.push(row);
            if let (true, Some(b)) = (i > 0, base) {
                let mut row = vec![String::new(), format!("Imp. vs {}", label(b))];
                row.extend(
                    ss.iter().map(|&v| {
                        pct(present(c, v).and_then(|sc| s.improvement((p, b), sc, metric)))
                    }),
                );
                rows.push(row);
                if let Some(method) = paper_method(p).filter(|_| b == "idm") {
                    let mut row = vec![String::new(), "(paper's Imp.)".to_string()];
                    row.extend(ss.iter().map(|&v| {
                        pct(present(c, v).and_then(|sc| paper_improvement(method, sc, metric)))
                    }));
                    rows.push(row);
                }
            }
        }
    }
    table(&header, &rows, 2)
}

/// The paper's averages table: for each pair, the mean per-scenario improvement for each
/// entry time C and over every scenario; beside it the paper's figure where the pair and
/// the scenario set are the paper's.
fn averages(s: &Summary, scenarios: &[Scenario], metrics: &[Metric]) -> String {
    if s.pairs().is_empty() {
        return "Improvements need at least two policies.\n".into();
    }
    let (cs, _) = axes(scenarios);
    let full_grid = scenarios.len() == Scenario::grid().len()
        && Scenario::grid().iter().all(|g| scenarios.contains(g));
    let mut header = vec!["C".to_string()];
    let mut columns = Vec::new();
    for &metric in metrics {
        let what = match metric {
            Metric::TravelTime => "Time",
            Metric::TimeToLimit => "Time to limit",
            Metric::EnergyToLimit => "Energy to limit",
            _ => "Energy",
        };
        for (p, b) in s.pairs() {
            header.push(format!("{what}: {} vs {}", label(p), label(b)));
            let paper_col =
                paper_pair(p, b).filter(|_| matches!(metric, Metric::Energy | Metric::TravelTime));
            if paper_col.is_some() {
                header.push("(paper)".into());
            }
            columns.push((metric, (p, b), paper_col));
        }
    }
    let mut rows = Vec::new();
    let groups = cs
        .iter()
        .map(|&c| (c_label(c), Some(c)))
        .chain([("Avg.".to_string(), None)]);
    for (name, c) in groups {
        let subset: Vec<Scenario> = scenarios
            .iter()
            .copied()
            .filter(|sc| c.is_none_or(|c| sc.cycle_second == c))
            .collect();
        let printed = AVERAGES
            .iter()
            .find(|r| r.label == name)
            .filter(|_| full_grid);
        let mut row = vec![name];
        for &(metric, pair, paper_col) in &columns {
            row.push(pct(s.mean_improvement(pair, &subset, metric)));
            if let Some(k) = paper_col {
                let fig = printed.map(|r| match metric {
                    Metric::TravelTime => r.travel_time_pct[k],
                    _ => r.energy_pct[k],
                });
                row.push(fig.map_or("–".into(), |x| format!("{x:.2}%")));
            }
        }
        rows.push(row);
    }
    table(&header, &rows, 1)
}

/// The paper's method of the same name.
fn paper_method(policy: &str) -> Option<Method> {
    match policy {
        "graph" => Some(Method::Graph),
        "hrl" => Some(Method::Hrl),
        _ => None,
    }
}

/// The paper's improvement of a method over its IDM on a grid scenario (none for the regen
/// accounting, which the paper reports only as an overall figure, nor for the measures to
/// the limit, which it does not have).
fn paper_improvement(method: Method, sc: Scenario, metric: Metric) -> Option<f64> {
    let of = match metric {
        Metric::Energy => paper::energy,
        Metric::TravelTime => paper::travel_time,
        _ => return None,
    };
    Some(improvement(of(Method::Idm, sc)?, of(method, sc)?))
}

/// The column of the paper's averages table that compares `policy` with `base`.
fn paper_pair(policy: &str, base: &str) -> Option<usize> {
    match (policy, base) {
        ("graph", "idm") => Some(0),
        ("hrl", "idm") => Some(1),
        ("hrl", "graph") => Some(2),
        _ => None,
    }
}

/// Our IDM travel time and energy beside the paper's IDM row, scenario by scenario. The
/// paper's energy unit is unclear (see `paper`), so energy is compared as a ratio: a
/// steady ratio means the same shape across scenarios.
fn idm_vs_paper(s: &Summary, scenarios: &[Scenario]) -> String {
    let header = [
        "Scenario",
        "Travel time (s)",
        "Paper (s)",
        "Difference",
        "Energy (kJ)",
        "Paper (as printed)",
        "Ratio",
    ];
    let mut rows = Vec::new();
    for &sc in scenarios {
        let (Some(t_paper), Some(e_paper)) = (
            paper::travel_time(Method::Idm, sc),
            paper::energy(Method::Idm, sc),
        ) else {
            continue;
        };
        let t = s.mean("idm", sc, Metric::TravelTime);
        let e = s.mean("idm", sc, Metric::Energy);
        rows.push(vec![
            sc.to_string(),
            value(Metric::TravelTime, t),
            format!("{t_paper:.2}"),
            t.map_or("–".into(), |t| {
                format!("{:+.1}%", 100.0 * (t - t_paper) / t_paper)
            }),
            value(Metric::Energy, e),
            format!("{e_paper:.2}"),
            e.map_or("–".into(), |e| format!("{:.3}", e / e_paper)),
        ]);
    }
    if rows.is_empty() {
        return "No scenario of the paper's grid was run.\n".into();
    }
    table(&header.map(String::from), &rows, 1)
}

/// A Markdown table: the first `left` columns (names) left-aligned, numbers right-aligned.
fn table(header: &[String], rows: &[Vec<String>], left: usize) -> String {
    let mut out = format!("| {} |\n|", header.join(" | "));
    for (i, _) in header.iter().enumerate() {
        out += if i < left { " --- |" } else { " ---: |" };
    }
    out.push('\n');
    for row in rows {
        let _ = writeln!(out, "| {} |", row.join(" | "));
    }
    out
}
