//! The paper's published results, transcribed from the tables "Numerical Testing results"
//! (per scenario) and "Average performance of different eco-driving methods" of
//! `paper/hrl-eco-driving.tex`, so that every evaluation can set its numbers beside them.
//!
//! The energy column is headed "[J]" in the paper. For a 550 m approach with a 1521 kg car
//! that cannot be joules (cruising at 50 km/h alone draws about 157 kJ over that distance
//! under VT-CPEM); the paper's energy model (Ye et al. 2016) is not public, so the numbers
//! are kept exactly as printed and compared only as ratios and improvements.

use ecodrive_core::Scenario;
use ecodrive_core::scenario::{GRID_C, GRID_S};

/// The methods of the paper's tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Idm,
    Graph,
    Hrl,
}

/// Per-scenario values, indexed [C][S] in the order of [`GRID_C`] and [`GRID_S`].
type Grid = [[f64; 5]; 6];

/// Energy as printed ("[J]", see the module docs).
const ENERGY: [Grid; 3] = [
    // IDM
    [
        [1396.70, 1225.89, 1093.93, 1061.38, 924.75], // C0
        [1366.42, 1257.27, 1063.54, 1030.99, 894.36], // C10
        [1368.93, 1237.88, 1033.03, 1000.48, 863.85], // C20
        [1334.85, 1287.27, 1047.44, 1014.63, 879.44], // C30
        [1405.08, 1380.18, 1031.00, 1004.31, 869.22], // C40
        [1380.60, 1322.42, 1070.02, 1037.36, 900.79], // C50
    ],
    // Graph
    [
        [714.02, 724.69, 760.53, 685.18, 642.84],   // C0
        [635.23, 697.34, 600.06, 535.89, 538.85],   // C10
        [746.47, 814.58, 663.77, 668.81, 519.85],   // C20
        [1038.18, 900.05, 923.07, 670.63, 632.70],  // C30
        [989.91, 1048.24, 1013.90, 681.27, 609.91], // C40
        [804.07, 958.04, 941.17, 807.88, 770.19],   // C50
    ],
    // HRL
    [
        [751.73, 704.47, 668.05, 627.46, 575.51], // C0
        [737.49, 699.46, 643.57, 593.92, 599.65], // C10
        [649.09, 680.16, 678.69, 663.96, 552.61], // C20
        [716.43, 617.21, 540.53, 541.73, 437.68], // C30
        [641.90, 632.14, 578.50, 461.55, 436.51], // C40
        [807.90, 786.62, 824.45, 769.51, 697.41], // C50
    ],
];

/// Travel time, s.
const TRAVEL_TIME: [Grid; 3] = [
    // IDM
    [
        [71.00, 65.50, 70.50, 70.50, 70.50], // C0
        [61.00, 59.00, 60.50, 60.50, 60.50], // C10
        [53.00, 50.00, 50.50, 50.50, 50.50], // C20
        [49.50, 48.00, 43.00, 43.00, 43.00], // C30
        [90.50, 90.50, 42.50, 42.50, 42.50], // C40
        [82.00, 81.00, 77.50, 77.50, 77.50], // C50
    ],
    // Graph
    [
        [76.00, 76.00, 75.00, 75.00, 75.00], // C0
        [64.00, 61.50, 63.00, 65.00, 65.00], // C10
        [49.50, 56.00, 55.50, 54.50, 51.50], // C20
        [53.00, 49.50, 50.50, 43.00, 43.00], // C30
        [87.50, 91.50, 91.50, 43.00, 43.00], // C40
        [77.50, 88.00, 81.50, 83.50, 83.50], // C50
    ],
    // HRL
    [
        [69.74, 63.90, 64.14, 67.66, 63.24], // C0
        [65.36, 58.02, 62.52, 57.18, 60.28], // C10
        [51.30, 52.30, 45.52, 49.76, 49.30], // C20
        [50.80, 45.76, 41.78, 41.28, 37.72], // C30
        [49.28, 43.78, 40.42, 39.10, 37.32], // C40
        [79.76, 81.36, 81.34, 81.32, 79.82], // C50
    ],
];

/// One row of the paper's averages table: mean improvements in percent, per entry time C
/// (or over all 30 scenarios), as (Graph vs IDM, HRL vs IDM, HRL vs Graph).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AverageRow {
    /// `C0` ... `C50`, or `Avg.`.
    pub label: &'static str,
    pub energy_pct: [f64; 3],
    pub travel_time_pct: [f64; 3],
}

/// The paper's "Average performance of different eco-driving methods", as printed.
pub const AVERAGES: [AverageRow; 7] = [
    row("C0", [37.23, 41.26, 5.71], [-8.44, 5.51, 12.82]),
    row("C10", [45.88, 41.05, -9.15], [-5.63, -0.59, 4.72]),
    row("C20", [37.68, 40.32, 4.34], [-5.04, 2.46, 6.78]),
    row("C30", [25.23, 48.72, 30.78], [-5.53, 4.23, 9.05]),
    row("C40", [23.45, 51.25, 35.69], [-23.09, 24.45, 34.79]),
    row("C50", [23.59, 30.67, 8.80], [-4.76, -2.12, 2.37]),
    row("Avg.", [32.18, 42.21, 12.70], [-8.75, 5.66, 11.75]),
];

const fn row(label: &'static str, energy_pct: [f64; 3], travel_time_pct: [f64; 3]) -> AverageRow {
    AverageRow {
        label,
        energy_pct,
        travel_time_pct,
    }
}

/// Where a scenario sits in the paper's grid, if it is one of its 30.
fn cell(scenario: Scenario) -> Option<(usize, usize)> {
    let c = GRID_C
        .iter()
        .position(|&c| f64::from(c) == scenario.cycle_second)?;
    let s = GRID_S
        .iter()
        .position(|&s| f64::from(s) == scenario.speed_kph)?;
    Some((c, s))
}

/// The paper's energy for a method on a grid scenario, as printed (see the module docs).
pub fn energy(method: Method, scenario: Scenario) -> Option<f64> {
    cell(scenario).map(|(c, s)| ENERGY[method as usize][c][s])
}

/// The paper's travel time (s) for a method on a grid scenario.
pub fn travel_time(method: Method, scenario: Scenario) -> Option<f64> {
    cell(scenario).map(|(c, s)| TRAVEL_TIME[method as usize][c][s])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's printed "Imp." rows (percent vs IDM), energy then travel time, for Graph
    /// and HRL: recomputing them from the transcribed values catches a mistyped digit.
    const GRAPH_IMP: [Grid; 2] = [
        [
            [48.88, 40.88, 30.48, 35.45, 30.49],
            [53.51, 44.54, 43.58, 48.02, 39.75],
            [45.47, 34.20, 35.75, 33.15, 39.82],
            [22.23, 30.08, 11.87, 33.90, 28.06],
            [29.55, 24.05, 1.66, 32.17, 29.83],
            [41.76, 27.55, 12.04, 22.12, 14.50],
        ],
        [
            [-7.04, -16.03, -6.38, -6.38, -6.38],
            [-4.92, -4.24, -4.13, -7.44, -7.44],
            [6.60, -12.00, -9.90, -7.92, -1.98],
            [-7.07, -3.13, -17.44, 0.00, 0.00],
            [3.31, -1.10, -115.29, -1.18, -1.18],
            [5.49, -8.64, -5.16, -7.74, -7.74],
        ],
    ];
    const HRL_IMP: [Grid; 2] = [
        [
            [46.18, 42.53, 38.93, 40.88, 37.77],
            [46.03, 44.37, 39.49, 42.39, 32.95],
            [52.58, 45.05, 34.30, 33.64, 36.03],
            [46.33, 52.05, 48.40, 46.61, 50.23],
            [54.32, 54.20, 43.89, 54.04, 49.78],
            [41.48, 40.52, 22.95, 25.82, 22.58],
        ],
        [
            [1.77, 2.44, 9.02, 4.03, 10.30],
            [-7.15, 1.66, -3.34, 5.49, 0.36],
            [3.21, -4.60, 9.86, 1.47, 2.38],
            [-2.63, 4.67, 2.84, 4.00, 12.28],
            [45.55, 51.62, 4.89, 8.00, 12.19],
            [2.73, -0.44, -4.95, -4.93, -2.99],
        ],
    ];

    fn pct(base: f64, x: f64) -> f64 {
        100.0 * (base - x) / base
    }

    #[test]
    fn transcribed_values_reproduce_the_printed_improvements() {
        for (q, table) in [ENERGY, TRAVEL_TIME].iter().enumerate() {
            for (method, printed) in [(Method::Graph, GRAPH_IMP[q]), (Method::Hrl, HRL_IMP[q])] {
                for c in 0..6 {
                    for s in 0..5 {
                        let got = pct(table[0][c][s], table[method as usize][c][s]);
                        let want = printed[c][s];
                        // Printed to two decimals; the paper rounded from unrounded values
                        // (C0S40 Graph: 35.444 from the printed values, 35.45 printed), so
                        // allow 0.01 points: a wrong digit in the tenths of a joule or
                        // above moves the figure by more.
                        assert!(
                            (got - want).abs() <= 0.01,
                            "{method:?} q{q} C{} S{}: {got:.4} vs printed {want}",
                            GRID_C[c],
                            GRID_S[s]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn averages_table_is_the_mean_of_the_per_scenario_improvements() {
        let mean = |f: &dyn Fn(usize, usize) -> f64, cs: &[usize]| {
            let n = cs.len() * 5;
            cs.iter()
                .map(|&c| (0..5).map(|s| f(c, s)).sum::<f64>())
                .sum::<f64>()
                / n as f64
        };
        for (r, avg) in AVERAGES.iter().enumerate() {
            let cs: Vec<usize> = if r < 6 { vec![r] } else { (0..6).collect() };
            for (q, (table, printed)) in
                [(ENERGY, avg.energy_pct), (TRAVEL_TIME, avg.travel_time_pct)]
                    .iter()
                    .enumerate()
            {
                let pairs = [(0, 1), (0, 2), (1, 2)];
                for (k, &(base, m)) in pairs.iter().enumerate() {
                    let got = mean(&|c, s| pct(table[base][c][s], table[m][c][s]), &cs);
                    // Two roundings (the cells, then the mean) stay within 0.011.
                    assert!(
                        (got - printed[k]).abs() <= 0.011,
                        "{} q{q} pair {k}: {got:.4} vs printed {}",
                        avg.label,
                        printed[k]
                    );
                }
            }
        }
    }

    #[test]
    fn lookups_follow_the_grid() {
        let s = Scenario::new(40.0, 10.0);
        assert_eq!(travel_time(Method::Idm, s), Some(90.5));
        assert_eq!(energy(Method::Graph, s), Some(989.91));
        assert_eq!(
            travel_time(Method::Hrl, Scenario::new(50.0, 50.0)),
            Some(79.82)
        );
        assert_eq!(energy(Method::Idm, Scenario::new(12.5, 10.0)), None);
    }
}
