//! The Long-Short Term Reward (the paper's Algorithms 2 and 3 with its weight table), per
//! decision, every term kept apart so training curves can show each one.

use serde::{Deserialize, Serialize};

use crate::world::{DT, Phase, Signal};

/// |a| under this counts as "a = 0" in R_GP, m/s^2: the speed-limit clamp leaves float
/// residue of either sign on an ego cruising at the limit, which is not braking.
pub const ZERO_ACCEL: f64 = 1e-6;

/// The weights of the six terms (the paper's table by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardWeights {
    pub velocity: f64,
    pub energy: f64,
    pub time: f64,
    pub lanechange: f64,
    pub danger: f64,
    pub gp: f64,
    /// What R_energy counts: the decision's truncated energy in kJ (the default), or the
    /// mean power over the decision in kW, the reading of the paper's Algorithm 1 that adds
    /// the ECM's output E(t). At the paper's 0.08 s decisions kW = 12.5 x kJ.
    pub energy_unit: EnergyUnit,
    /// The share of the exit debt (what leaving below the limit still owes, see
    /// [`crate::world::ExitDebt`]) that the energy term charges (when: `debt_charge`),
    /// 0..=1. 0 is the paper's reward, which stops counting at the exit and so pays a
    /// policy for leaving slowly; 1 charges the whole debt, as if the trip went on to the
    /// limit.
    pub exit_debt: f64,
    /// When the debt is charged ([`DebtCharge`]): in one lump at the exit (the default), or
    /// as it grows and shrinks, decision by decision.
    pub debt_charge: DebtCharge,
    /// What the velocity term subtracts from v / v_limit each decision, 0..=1. 0 is the
    /// paper's term, which is positive, so every decision spent in the area earns it and
    /// the exit (a terminal state, no bootstrap) forfeits the stream a discounted return
    /// still expects: the agent is paid to leave late and slowly. 1 makes the term the
    /// shortfall v / v_limit - 1 <= 0, whose sum over a trip is -(T - L / v_limit) / tau
    /// for a trip of T s over L m in decisions of tau s: a price on travel time alone.
    pub velocity_offset: f64,
    /// A price on each second the stop-in-red rule holds the ego (an addition; 0, the
    /// default, is the paper's reward). The rule brakes the ego to the line and holds it
    /// through the red: its seconds are the price of arriving at a red, charged when they
    /// are spent, on top of what the other terms already charge for them.
    pub hold: f64,
    /// A price on each second the ego stands still (below [`crate::world::STOPPED`]),
    /// whoever drives (an addition; 0, the default, is the paper's reward): at a red, in a
    /// queue, behind the rule's hold or its own.
    pub stand: f64,
}

/// When the energy term charges the exit debt ([`RewardWeights::debt_charge`]).
///
/// `Exit` pays the whole debt on the exit's decision. Discounted from the decisions that
/// slowed the ego, that lump is worth little, and it is never paid by a trip that stands
/// still until its time limit: at gamma 0.99 waiting forever costs the time term's
/// 0.002 t / (1 - gamma), about 25-60 over a trip, while leaving from rest pays a debt of
/// about 50 (energy weight 0.35), so a policy stopped past the stop line learns to stay.
/// `Decision` charges each decision the debt's change over it, D(v_end) - D(v_start) with D
/// the debt of leaving at the current speed: braking pays for the kinetic energy it
/// destroys when it destroys it, accelerating earns back what it repays, and the charges
/// of a trip sum to D(v_final) - D(v_entry), the lump less a constant of the entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DebtCharge {
    #[default]
    Exit,
    Decision,
}

/// The unit of the energy term ([`RewardWeights::energy_unit`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EnergyUnit {
    #[default]
    Kj,
    Kw,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self {
            velocity: 2.0,
            energy: 0.1,
            time: 0.002,
            lanechange: 3.0,
            danger: 1.0,
            gp: 0.1,
            energy_unit: EnergyUnit::Kj,
            exit_debt: 0.0,
            debt_charge: DebtCharge::Exit,
            velocity_offset: 0.0,
            hold: 0.0,
            stand: 0.0,
        }
    }
}

/// `velocity=2,energy=0.5`: the named weights changed, the others the paper's (and
/// `energy_unit=kw` the energy term's unit, `debt_charge=decision` when the debt is
/// charged). Unknown names and non-finite values are errors that name them.
impl std::str::FromStr for RewardWeights {
    type Err = crate::Error;

    fn from_str(s: &str) -> crate::Result<Self> {
        let bad = |m: String| crate::Error::Config(format!("reward weights `{s}`: {m}"));
        let mut toml = String::new();
        for pair in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| bad(format!("`{pair}` is not NAME=VALUE")))?;
            let (key, value) = (key.trim(), value.trim());
            if key == "energy_unit" || key == "debt_charge" {
                toml.push_str(&format!("{key} = {value:?}\n"));
                continue;
            }
            let v: f64 = value
                .parse()
                .map_err(|_| bad(format!("{key} = `{value}` is not a number")))?;
            if !v.is_finite() {
                return Err(bad(format!("{key} = {v} is not finite")));
            }
            if !key.chars().all(|c| c.is_ascii_lowercase() || c == '_') {
                return Err(bad(format!("unknown weight `{key}`")));
            }
            toml.push_str(&format!("{key} = {v:?}\n"));
        }
        toml::from_str(&toml).map_err(|e| bad(e.message().to_string()))
    }
}

/// What happened over one decision, as the reward reads it. The state (speed, distance to
/// the line, phase) is the one at the decision's end, when the reward is handed out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecisionOutcome {
    /// Speed, m/s.
    pub v: f64,
    pub v_limit: f64,
    /// Mean acceleration actually applied over the decision, m/s^2.
    pub a: f64,
    /// Distance to the stop line, m (0 past it).
    pub d_r: f64,
    pub phase: Phase,
    /// Seconds left in the current phase.
    pub remaining: f64,
    /// Truncated energy of the decision, J.
    pub energy_j: f64,
    /// The exit debt this decision is charged, J: with [`DebtCharge::Exit`] the run's debt
    /// when the ego left the area during the decision, else 0; with
    /// [`DebtCharge::Decision`] the debt's change over the decision (negative when the ego
    /// gained speed).
    pub exit_debt_j: f64,
    /// The decision's length, s.
    pub seconds: f64,
    /// Seconds since the ego's entry.
    pub since_entry: f64,
    /// Seconds of the decision the stop-in-red rule drove.
    pub held_s: f64,
    /// Seconds of the decision the ego stood still.
    pub stood_s: f64,
    /// A lane change started during the decision.
    pub lane_change_started: bool,
    /// A safety rule overrode the policy's action.
    pub overridden: bool,
    pub collided: bool,
}

/// The six terms and the two prices on waiting (unweighted), and the weighted total.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RewardTerms {
    pub velocity: f64,
    pub energy: f64,
    pub time: f64,
    pub lanechange: f64,
    pub danger: f64,
    pub gp: f64,
    /// -seconds held by the stop-in-red rule ([`RewardWeights::hold`]).
    pub hold: f64,
    /// -seconds stood still ([`RewardWeights::stand`]).
    pub stand: f64,
    pub total: f64,
}

/// The green-pass reward (Algorithm 3, its second `if` read as `d_prediction <= d_r`):
/// d_prediction = v T_r, and while the line is ahead,
///
/// | phase     | d_prediction | a > 0 | a = 0 | a < 0 |
/// |-----------|--------------|-------|-------|-------|
/// | green     | > d_r        |  0.2  |  0.5  | -1.0  |
/// | green     | <= d_r       |  1.0  |  0.5  | -1.0  |
/// | not green | > d_r        | -1.0  |  0.5  |  0.2  |
/// | not green | <= d_r       |  0.5  |  0.5  | -0.5  |
///
/// Past the stop line it is 0.
pub fn r_gp(phase: Phase, v: f64, remaining: f64, d_r: f64, a: f64) -> f64 {
    if d_r <= 0.0 {
        return 0.0;
    }
    let reaches = v * remaining > d_r;
    // (a > 0, a = 0, a < 0)
    let (up, hold, down) = match (phase == Phase::Green, reaches) {
        (true, true) => (0.2, 0.5, -1.0),
        (true, false) => (1.0, 0.5, -1.0),
        (false, true) => (-1.0, 0.5, 0.2),
        (false, false) => (0.5, 0.5, -0.5),
    };
    if a > ZERO_ACCEL {
        up
    } else if a < -ZERO_ACCEL {
        down
    } else {
        hold
    }
}

/// The earliest the ego could cross the stop line with the road to itself, s from world
/// step `step`: flat out (`a_max` up to `v_limit`) and, when that arrival falls in red,
/// the next green's onset (it can always arrive later by slowing down). 0 past the line.
/// Traffic is ignored, so a queue can make it optimistic: as a potential
/// ([`crate::agent::Env::crossing_eta`]) it only has to be a function of the state.
pub fn earliest_crossing(
    signal: &Signal,
    step: u64,
    d_r: f64,
    v: f64,
    v_limit: f64,
    a_max: f64,
) -> f64 {
    if d_r <= 0.0 {
        return 0.0;
    }
    let v = v.clamp(0.0, v_limit);
    let d_accel = (v_limit * v_limit - v * v) / (2.0 * a_max);
    let t = if d_accel >= d_r {
        ((v * v + 2.0 * a_max * d_r).sqrt() - v) / a_max
    } else {
        (v_limit - v) / a_max + (d_r - d_accel) / v_limit
    };
    let at = step + (t / DT).ceil() as u64;
    if signal.phase(at) == Phase::Red {
        (at - step + signal.steps_to_green(at)) as f64 * DT
    } else {
        t
    }
}

/// The LSTR reward of one decision.
pub fn lstr(o: &DecisionOutcome, w: &RewardWeights) -> RewardTerms {
    let mut t = RewardTerms {
        velocity: o.v / o.v_limit - w.velocity_offset,
        energy: {
            let kj = (o.energy_j + w.exit_debt * o.exit_debt_j) / 1000.0;
            match w.energy_unit {
                EnergyUnit::Kj => -kj,
                EnergyUnit::Kw => -kj / o.seconds.max(DT),
            }
        },
        time: -o.since_entry,
        lanechange: if o.lane_change_started { -0.1 } else { 0.0 },
        danger: if o.overridden || o.collided {
            -0.5
        } else {
            0.0
        },
        gp: r_gp(o.phase, o.v, o.remaining, o.d_r, o.a),
        hold: -o.held_s,
        stand: -o.stood_s,
        total: 0.0,
    };
    t.total = w.velocity * t.velocity
        + w.energy * t.energy
        + w.time * t.time
        + w.lanechange * t.lanechange
        + w.danger * t.danger
        + w.gp * t.gp
        + w.hold * t.hold
        + w.stand * t.stand;
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reward_weights_parse_by_name_and_refuse_what_is_not_a_weight() {
        let w: RewardWeights = "energy=0.5, velocity = 1".parse().unwrap();
        let paper = RewardWeights::default();
        assert_eq!((w.energy, w.velocity, w.gp), (0.5, 1.0, paper.gp));
        assert_eq!("".parse::<RewardWeights>().unwrap(), paper);
        let w: RewardWeights = "exit_debt=1,debt_charge=decision".parse().unwrap();
        assert_eq!((w.exit_debt, w.debt_charge), (1.0, DebtCharge::Decision));
        assert_eq!(paper.debt_charge, DebtCharge::Exit);
        for (bad, names) in [
            ("debt_charge=later", "debt_charge"),
            ("speed=1", "speed"),
            ("energy", "NAME=VALUE"),
            ("energy=x", "not a number"),
            ("energy=inf", "not finite"),
            ("energy=NaN", "not finite"),
            ("energy=1,energy=2", "energy"),
        ] {
            let e = bad.parse::<RewardWeights>().unwrap_err().to_string();
            assert!(e.contains(names), "{bad}: {e}");
        }
    }

    #[test]
    fn r_gp_green_and_reaching_the_line_in_green() {
        // 10 m/s x 5 s = 50 m > 40 m.
        let g = |a| r_gp(Phase::Green, 10.0, 5.0, 40.0, a);
        assert_eq!((g(1.0), g(0.0), g(-1.0)), (0.2, 0.5, -1.0));
    }

    #[test]
    fn r_gp_green_and_not_reaching_the_line_in_green() {
        // 50 m is not more than 50 m: the `<=` branch.
        let g = |a| r_gp(Phase::Green, 10.0, 5.0, 50.0, a);
        assert_eq!((g(1.0), g(0.0), g(-1.0)), (1.0, 0.5, -1.0));
    }

    #[test]
    fn r_gp_not_green_and_reaching_the_line_in_this_phase() {
        for phase in [Phase::Yellow, Phase::Red] {
            let g = |a| r_gp(phase, 10.0, 5.0, 40.0, a);
            assert_eq!((g(1.0), g(0.0), g(-1.0)), (-1.0, 0.5, 0.2), "{phase:?}");
        }
    }

    #[test]
    fn r_gp_not_green_and_not_reaching_the_line_in_this_phase() {
        for phase in [Phase::Yellow, Phase::Red] {
            let g = |a| r_gp(phase, 10.0, 5.0, 60.0, a);
            assert_eq!((g(1.0), g(0.0), g(-1.0)), (0.5, 0.5, -0.5), "{phase:?}");
        }
    }

    #[test]
    fn r_gp_is_zero_past_the_line_and_ignores_float_residue() {
        for a in [1.0, 0.0, -1.0] {
            assert_eq!(r_gp(Phase::Red, 10.0, 5.0, 0.0, a), 0.0);
        }
        assert_eq!(r_gp(Phase::Green, 10.0, 5.0, 40.0, -1e-12), 0.5);
        assert_eq!(r_gp(Phase::Green, 10.0, 5.0, 40.0, 1e-12), 0.5);
    }

    fn outcome() -> DecisionOutcome {
        DecisionOutcome {
            v: 10.0,
            v_limit: 12.5,
            a: 0.0,
            d_r: 0.0,
            phase: Phase::Green,
            remaining: 10.0,
            energy_j: 2500.0,
            exit_debt_j: 0.0,
            seconds: 0.08,
            since_entry: 12.0,
            held_s: 0.0,
            stood_s: 0.0,
            lane_change_started: false,
            overridden: false,
            collided: false,
        }
    }

    #[test]
    fn terms_follow_the_spec_and_the_total_weights_them() {
        let w = RewardWeights::default();
        let t = lstr(&outcome(), &w);
        assert_eq!(t.velocity, 0.8);
        assert_eq!(t.energy, -2.5);
        assert_eq!(t.time, -12.0);
        assert_eq!((t.lanechange, t.danger, t.gp), (0.0, 0.0, 0.0));
        assert!((t.total - (2.0 * 0.8 - 0.1 * 2.5 - 0.002 * 12.0)).abs() < 1e-12);

        let o = DecisionOutcome {
            lane_change_started: true,
            overridden: true,
            d_r: 40.0,
            a: 1.0,
            ..outcome()
        };
        let t = lstr(&o, &w);
        assert_eq!((t.lanechange, t.danger, t.gp), (-0.1, -0.5, 0.2));
        let expected = 2.0 * 0.8 - 0.25 - 0.024 - 0.3 - 0.5 + 0.02;
        assert!((t.total - expected).abs() < 1e-12, "{}", t.total);
    }

    #[test]
    fn the_energy_term_in_kw_is_the_decisions_mean_power() {
        let w: RewardWeights = "energy_unit=kw".parse().unwrap();
        assert_eq!((w.energy_unit, w.energy), (EnergyUnit::Kw, 0.1));
        let t = lstr(&outcome(), &w);
        assert!((t.energy - -2.5 / 0.08).abs() < 1e-9, "{}", t.energy);
        let kj = lstr(&outcome(), &RewardWeights::default());
        assert!((t.total - kj.total - 0.1 * (t.energy - kj.energy)).abs() < 1e-9);
        let err = "energy_unit=mw".parse::<RewardWeights>().unwrap_err();
        assert!(err.to_string().contains("energy_unit"), "{err}");
    }

    #[test]
    fn the_exit_debt_is_charged_at_the_exit_only_when_asked_and_in_the_energy_unit() {
        let exit = DecisionOutcome {
            exit_debt_j: 40_000.0,
            ..outcome()
        };
        // The paper's reward ignores it.
        assert_eq!(lstr(&exit, &RewardWeights::default()).energy, -2.5);
        let w: RewardWeights = "exit_debt=1".parse().unwrap();
        assert_eq!(lstr(&exit, &w).energy, -42.5);
        assert_eq!(lstr(&outcome(), &w).energy, -2.5);
        let half: RewardWeights = "exit_debt=0.5,energy_unit=kw".parse().unwrap();
        assert!((lstr(&exit, &half).energy - -22.5 / 0.08).abs() < 1e-9);
    }

    #[test]
    fn the_velocity_offset_makes_the_term_a_shortfall_that_sums_to_the_trips_lost_time() {
        let w: RewardWeights = "velocity_offset=1".parse().unwrap();
        let paper = lstr(&outcome(), &RewardWeights::default());
        let t = lstr(&outcome(), &w);
        assert_eq!(t.velocity, 0.8 - 1.0);
        assert!((paper.total - t.total - 2.0).abs() < 1e-12);
        // 100 m at 10 m/s (limit 12.5) in 0.08 s decisions: 125 decisions, 2 s lost.
        let lost: f64 = (0..125).map(|_| lstr(&outcome(), &w).velocity).sum();
        assert!(
            (lost - -(10.0 - 100.0 / 12.5) / 0.08).abs() < 1e-9,
            "{lost}"
        );
        let at_limit = DecisionOutcome {
            v: 12.5,
            ..outcome()
        };
        assert_eq!(lstr(&at_limit, &w).velocity, 0.0);
    }

    #[test]
    fn the_prices_on_waiting_charge_their_seconds_and_are_off_by_default() {
        let held = DecisionOutcome {
            held_s: 0.2,
            ..outcome()
        };
        let paper = RewardWeights::default();
        let t = lstr(&held, &paper);
        assert_eq!(t.hold, -0.2);
        assert_eq!(t.total, lstr(&outcome(), &paper).total);
        let w: RewardWeights = "hold=4.8".parse().unwrap();
        let priced = lstr(&held, &w);
        assert!(
            (t.total - priced.total - 0.96).abs() < 1e-12,
            "{}",
            priced.total
        );
        assert_eq!(lstr(&outcome(), &w).total, lstr(&outcome(), &paper).total);
        let stood = DecisionOutcome {
            stood_s: 0.12,
            ..outcome()
        };
        assert_eq!(lstr(&stood, &paper).total, lstr(&outcome(), &paper).total);
        let w: RewardWeights = "stand=10".parse().unwrap();
        let t = lstr(&stood, &w);
        assert_eq!((t.stand, t.hold), (-0.12, 0.0));
        assert!((lstr(&outcome(), &w).total - t.total - 1.2).abs() < 1e-12);
    }

    #[test]
    fn a_collision_is_dangerous_once_per_decision() {
        let o = DecisionOutcome {
            collided: true,
            overridden: true,
            ..outcome()
        };
        assert_eq!(lstr(&o, &RewardWeights::default()).danger, -0.5);
    }

    #[test]
    fn the_earliest_crossing_is_flat_out_to_the_line_or_the_next_green_onset() {
        use crate::config::SignalConfig;
        // Green [0, 20), yellow [20, 23), red [23, 64); the clock starts at cycle second 0.
        let signal = Signal::new(&SignalConfig::default(), DT, 0.0);
        let (limit, a) = (50.0 / 3.6, 3.0);
        let eta = |second: f64, d: f64, v: f64| {
            earliest_crossing(&signal, (second / DT).round() as u64, d, v, limit, a)
        };
        // At the limit, 10 s out, in green with 20 s left: 10 s.
        assert!((eta(0.0, 10.0 * limit, limit) - 10.0).abs() < 1e-9);
        // From rest 6 m out, accelerating the whole way: sqrt(2 d / a) = 2 s.
        assert!((eta(0.0, 6.0, 0.0) - 2.0).abs() < 1e-9);
        // From rest 100 m out: 4.63 s to the limit (32.15 m), then 67.85 m at it.
        let t = limit / a + (100.0 - limit * limit / (2.0 * a)) / limit;
        assert!((eta(0.0, 100.0, 0.0) - t).abs() < 1e-9);
        // Arriving flat out in yellow still crosses: 10 s from cycle second 11.
        assert!((eta(11.0, 10.0 * limit, limit) - 10.0).abs() < 1e-9);
        // Arriving in red waits for the next green: from cycle second 14, at 10 s out the
        // ego would arrive at 24 (red), so the earliest is 64 - 14 = 50 s.
        assert!((eta(14.0, 10.0 * limit, limit) - 50.0).abs() < 1e-9);
        // Slowing down only ever delays it, and a missed green costs a whole red.
        assert!(eta(5.0, 200.0, 8.0) > eta(5.0, 200.0, 12.0));
        assert!(eta(10.0, 150.0, 0.0) - eta(10.0, 150.0, limit) > 40.0);
        assert_eq!(eta(30.0, 0.0, 5.0), 0.0);
    }
}
