//! Time of one GBTPA plan from the upstream entry (510 m before the stop line), the longest
//! plan an episode makes: for the paper's 30 entry conditions together (throughput in plans)
//! and for single ones, among them the slowest.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use ecodrive_core::baselines::graph::{GraphParams, Planner, Window, green_windows};
use ecodrive_core::world::{DT, Signal};
use ecodrive_core::{Scenario, WorldConfig};
use std::hint::black_box;

/// The entry state of a scenario: distance to the line, speed, green windows.
fn entry(cfg: &WorldConfig, s: Scenario) -> (f64, f64, Vec<Window>) {
    let signal = Signal::new(&cfg.signal, DT, s.cycle_second);
    let params = GraphParams::default();
    let windows = green_windows(&signal, 0, params.green_buffer, 4);
    (cfg.road.stop_line, s.entry().speed, windows)
}

fn bench_plan(c: &mut Criterion) {
    let cfg = WorldConfig::default();
    let mut planner = Planner::new(&cfg, &GraphParams::default()).unwrap();
    let grid: Vec<_> = Scenario::grid()
        .into_iter()
        .map(|s| entry(&cfg, s))
        .collect();
    let mut group = c.benchmark_group("graph_plan");
    group.throughput(Throughput::Elements(grid.len() as u64));
    group.bench_function("grid_entries_x30", |b| {
        b.iter(|| {
            for (d, v, w) in &grid {
                black_box(planner.plan(*d, *v, w));
            }
        })
    });
    group.throughput(Throughput::Elements(1));
    for name in ["C0S50", "C30S20", "C50S10", "C50S30"] {
        let s: Scenario = name.parse().unwrap();
        let (d, v, w) = entry(&cfg, s);
        group.bench_function(format!("entry_{name}"), |b| {
            b.iter(|| black_box(planner.plan(d, v, &w)))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_plan);
criterion_main!(benches);
