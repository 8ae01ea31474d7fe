//! The paper's test grid: scenario `C{c}S{s}` = the ego enters at cycle second c with
//! s km/h.

use std::fmt;
use std::str::FromStr;

use crate::error::{Error, Result};
use crate::world::EgoEntry;

/// Entry cycle seconds of the grid.
pub const GRID_C: [u32; 6] = [0, 10, 20, 30, 40, 50];
/// Entry speeds of the grid, km/h.
pub const GRID_S: [u32; 5] = [10, 20, 30, 40, 50];

/// One entry condition of the ego.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// Cycle second at which the ego enters at x = 0, in [0, 64).
    pub cycle_second: f64,
    /// Entry speed, km/h.
    pub speed_kph: f64,
}

impl Scenario {
    pub fn new(cycle_second: f64, speed_kph: f64) -> Self {
        Self {
            cycle_second,
            speed_kph,
        }
    }

    /// The 30 scenarios of the paper's grid, C-major (C0S10, C0S20, ..., C50S50).
    pub fn grid() -> Vec<Scenario> {
        GRID_C
            .iter()
            .flat_map(|&c| {
                GRID_S
                    .iter()
                    .map(move |&s| Scenario::new(c as f64, s as f64))
            })
            .collect()
    }

    /// The ego's entry for the world.
    pub fn entry(&self) -> EgoEntry {
        EgoEntry {
            cycle_second: self.cycle_second,
            speed: self.speed_kph / 3.6,
        }
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "C{}S{}", self.cycle_second, self.speed_kph)
    }
}

impl FromStr for Scenario {
    type Err = Error;

    /// Parses `C30S20` (numbers may have decimals: `C12.5S33`).
    fn from_str(name: &str) -> Result<Self> {
        let bad = |reason: &str| Error::Scenario {
            name: name.to_string(),
            reason: reason.to_string(),
        };
        let rest = name
            .strip_prefix('C')
            .ok_or_else(|| bad("expected C<cycle second>S<km/h>, e.g. C30S20"))?;
        let (c, s) = rest
            .split_once('S')
            .ok_or_else(|| bad("expected C<cycle second>S<km/h>, e.g. C30S20"))?;
        let c: f64 = c
            .parse()
            .map_err(|_| bad("the cycle second is not a number"))?;
        let s: f64 = s.parse().map_err(|_| bad("the speed is not a number"))?;
        if !(0.0..64.0).contains(&c) {
            return Err(bad("the cycle second must be in [0, 64)"));
        }
        if !(0.0..=50.0).contains(&s) {
            return Err(bad("the entry speed must be in [0, 50] km/h"));
        }
        Ok(Scenario::new(c, s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_grid_has_30() {
        let grid = Scenario::grid();
        assert_eq!(grid.len(), 30);
        assert_eq!(grid[0].to_string(), "C0S10");
        assert_eq!(grid[29].to_string(), "C50S50");
        for s in grid {
            assert_eq!(s.to_string().parse::<Scenario>().unwrap(), s);
        }
        assert_eq!(
            "C30S20".parse::<Scenario>().unwrap(),
            Scenario::new(30.0, 20.0)
        );
    }

    #[test]
    fn bad_names_are_explained() {
        for bad in ["", "30S20", "C30", "CxS20", "C64S20", "C30S80", "C-1S10"] {
            let err = bad.parse::<Scenario>().unwrap_err().to_string();
            assert!(err.contains("invalid scenario"), "{bad}: {err}");
        }
    }
}
