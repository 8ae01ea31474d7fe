//! The fixed-time signal and its SPaT, on integer physics steps so phase edges are exact.

use crate::config::SignalConfig;

/// Signal phase for the approach (all-red counts as red).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Phase {
    Green,
    Yellow,
    Red,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Green => "green",
            Phase::Yellow => "yellow",
            Phase::Red => "red",
        }
    }
}

/// Signal phase and timing as broadcast over V2I: the phase and the seconds left in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spat {
    pub phase: Phase,
    pub remaining: f64,
}

/// A fixed-time plan; cycle second 0 is the start of green.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    green: u64,
    yellow: u64,
    cycle: u64,
    /// Cycle step at world step 0.
    offset: u64,
    dt: f64,
}

impl Signal {
    /// `cycle_second_at_zero` is the cycle second at world time 0.
    pub fn new(cfg: &SignalConfig, dt: f64, cycle_second_at_zero: f64) -> Self {
        let steps = |s: f64| (s / dt).round() as u64;
        let cycle = steps(cfg.green + cfg.yellow + cfg.red + cfg.all_red);
        let offset = steps(cycle_second_at_zero.rem_euclid(cycle as f64 * dt)) % cycle;
        Self {
            green: steps(cfg.green),
            yellow: steps(cfg.yellow),
            cycle,
            offset,
            dt,
        }
    }

    /// Cycle length in seconds.
    pub fn cycle(&self) -> f64 {
        self.cycle as f64 * self.dt
    }

    /// Green and yellow durations in seconds.
    pub fn green(&self) -> f64 {
        self.green as f64 * self.dt
    }
    pub fn yellow(&self) -> f64 {
        self.yellow as f64 * self.dt
    }

    fn cycle_step(&self, step: u64) -> u64 {
        (step + self.offset) % self.cycle
    }

    /// The cycle second at a world step.
    pub fn cycle_second(&self, step: u64) -> f64 {
        self.cycle_step(step) as f64 * self.dt
    }

    pub fn phase(&self, step: u64) -> Phase {
        self.spat(step).phase
    }

    /// Phase and remaining time at a world step.
    pub fn spat(&self, step: u64) -> Spat {
        let c = self.cycle_step(step);
        let (phase, end) = if c < self.green {
            (Phase::Green, self.green)
        } else if c < self.green + self.yellow {
            (Phase::Yellow, self.green + self.yellow)
        } else {
            (Phase::Red, self.cycle)
        };
        Spat {
            phase,
            remaining: (end - c) as f64 * self.dt,
        }
    }

    /// World steps from `step` until the next start of green (0 when green starts now).
    pub fn steps_to_green(&self, step: u64) -> u64 {
        (self.cycle - self.cycle_step(step)) % self.cycle
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::DT;

    fn at(s: &Signal, second: f64) -> Spat {
        s.spat((second / DT).round() as u64)
    }

    #[test]
    fn timeline_follows_the_paper() {
        let s = Signal::new(&SignalConfig::default(), DT, 0.0);
        assert_eq!(s.cycle(), 64.0);
        assert_eq!(
            at(&s, 0.0),
            Spat {
                phase: Phase::Green,
                remaining: 20.0
            }
        );
        assert_eq!(at(&s, 19.98).phase, Phase::Green);
        assert_eq!(
            at(&s, 20.0),
            Spat {
                phase: Phase::Yellow,
                remaining: 3.0
            }
        );
        assert_eq!(
            at(&s, 23.0),
            Spat {
                phase: Phase::Red,
                remaining: 41.0
            }
        );
        // All-red [63, 64) is red for the approach.
        assert_eq!(at(&s, 63.5).phase, Phase::Red);
        assert_eq!(at(&s, 64.0).phase, Phase::Green);
        assert_eq!(at(&s, 64.0 * 10.0 + 21.0).phase, Phase::Yellow);
    }

    #[test]
    fn offset_sets_the_cycle_second() {
        let s = Signal::new(&SignalConfig::default(), DT, 30.0);
        assert_eq!(s.cycle_second(0), 30.0);
        assert_eq!(
            at(&s, 0.0),
            Spat {
                phase: Phase::Red,
                remaining: 34.0
            }
        );
        assert_eq!(s.steps_to_green(0), 1700);
        // Negative offsets wrap (warm-up before an entry at cycle second 10).
        let s = Signal::new(&SignalConfig::default(), DT, 10.0 - 120.0);
        assert_eq!(s.cycle_second(6000), 10.0);
    }
}
