//! The evaluation's list arguments: seeds and scenarios, parsed by clap through `FromStr`.

use std::str::FromStr;

use anyhow::{Context, Result, anyhow, bail};
use clap::ValueEnum;
use ecodrive_core::Scenario;

use crate::cmd::policies::PolicyName;

/// Traffic seeds, in the order given, without repeats.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seeds(pub Vec<u64>);

/// The most seeds one evaluation takes: a typo such as `1..10000000` should be an error,
/// not hours of work.
const MAX_SEEDS: u64 = 100_000;

impl FromStr for Seeds {
    type Err = anyhow::Error;

    /// `a..b` (inclusive), `a`, or a comma list of either: `1..10`, `1,4,7`, `1..3,9`.
    fn from_str(text: &str) -> Result<Self> {
        let mut seeds = Vec::new();
        for item in text.split(',').map(str::trim) {
            let number = |s: &str| {
                s.trim()
                    .parse::<u64>()
                    .with_context(|| format!("seed {s:?} in {text:?} is not a whole number >= 0"))
            };
            match item.split_once("..") {
                Some((a, b)) => {
                    let (a, b) = (number(a)?, number(b)?);
                    if b < a {
                        bail!("seed range {item:?} is empty: write it low..high (inclusive)");
                    }
                    if b - a >= MAX_SEEDS {
                        bail!("seed range {item:?} has more than {MAX_SEEDS} seeds");
                    }
                    seeds.extend(a..=b);
                }
                None => seeds.push(number(item)?),
            }
        }
        let seeds = super::dedup(&seeds);
        if seeds.len() as u64 > MAX_SEEDS {
            bail!("more than {MAX_SEEDS} seeds");
        }
        Ok(Seeds(seeds))
    }
}

/// Scenarios to evaluate, in the order given, without repeats.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioList(pub Vec<Scenario>);

impl FromStr for ScenarioList {
    type Err = anyhow::Error;

    /// `all` (the paper's grid, C-major), `none`, or a comma list of names such as
    /// `C0S10,C30S20`.
    fn from_str(text: &str) -> Result<Self> {
        match text.trim() {
            "all" => return Ok(ScenarioList(Scenario::grid())),
            "none" => return Ok(ScenarioList(Vec::new())),
            _ => {}
        }
        let list = text
            .split(',')
            .map(|s| s.trim().parse::<Scenario>().map_err(|e| anyhow!(e)))
            .collect::<Result<Vec<_>>>()?;
        Ok(ScenarioList(super::dedup(&list)))
    }
}

/// The paper's order of its methods, then the full-knowledge bound: each is compared with
/// those before it.
const PAPER_ORDER: [&str; 4] = ["idm", "graph", "hrl", "oracle"];

/// The policies without repeats in the paper's order (IDM, then Graph, then HRL; any other
/// after them in the order given), so that the base of every comparison comes first
/// whatever order the user typed.
pub fn canonical_order(given: &[PolicyName]) -> Vec<PolicyName> {
    let rank = |p: &PolicyName| {
        let name = p.to_possible_value().map(|v| v.get_name().to_string());
        PAPER_ORDER
            .iter()
            .position(|&n| name.as_deref() == Some(n))
            .unwrap_or(PAPER_ORDER.len())
    };
    let mut out = super::dedup(given);
    out.sort_by_key(rank);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seeds(s: &str) -> Vec<u64> {
        s.parse::<Seeds>().unwrap().0
    }

    #[test]
    fn seed_ranges_are_inclusive_and_lists_keep_order() {
        assert_eq!(seeds("1..10"), (1..=10).collect::<Vec<_>>());
        assert_eq!(seeds("7"), [7]);
        assert_eq!(seeds("5..5"), [5]);
        assert_eq!(seeds("9,2,4"), [9, 2, 4]);
        assert_eq!(seeds("1..3, 8"), [1, 2, 3, 8]);
        // Repeats are dropped so that no run is counted twice.
        assert_eq!(seeds("1..3,2,3"), [1, 2, 3]);
    }

    #[test]
    fn bad_seeds_are_explained() {
        for (bad, why) in [
            ("", "not a whole number"),
            ("a", "not a whole number"),
            ("-1", "not a whole number"),
            ("1..", "not a whole number"),
            ("1,,2", "not a whole number"),
            ("10..1", "is empty"),
            ("0..1000000", "more than"),
        ] {
            let err = bad.parse::<Seeds>().unwrap_err().to_string();
            assert!(err.contains(why), "{bad:?}: {err}");
        }
    }

    #[test]
    fn idm_comes_first_and_repeats_go() {
        use PolicyName::{Graph, Hrl, Idm};
        assert_eq!(canonical_order(&[Hrl, Idm, Hrl, Graph]), [Idm, Graph, Hrl]);
        assert_eq!(canonical_order(&[Graph, Idm]), [Idm, Graph]);
    }

    #[test]
    fn scenario_lists() {
        assert_eq!("all".parse::<ScenarioList>().unwrap().0.len(), 30);
        let list = "C30S20, C0S10,C30S20".parse::<ScenarioList>().unwrap().0;
        assert_eq!(list, [Scenario::new(30.0, 20.0), Scenario::new(0.0, 10.0)]);
        let err = "C0S10,C99S10".parse::<ScenarioList>().unwrap_err();
        assert!(err.to_string().contains("C99S10"), "{err}");
    }
}
