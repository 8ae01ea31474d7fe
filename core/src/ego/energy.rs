//! VT-CPEM (Fiori, Ahn, Rakha 2016) calibrated for the 2013 Nissan Leaf, flat road, with the
//! two accountings of the spec: `truncated` (the paper's: only while a >= 0, nothing
//! recovered) and `regen` (full VT-CPEM with regenerative braking).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Vehicle and powertrain constants of the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnergyParams {
    /// kg
    pub mass: f64,
    /// m/s^2
    pub gravity: f64,
    /// Rolling resistance constants: Cr, c1 (per km/h), c2.
    pub cr: f64,
    pub c1: f64,
    pub c2: f64,
    /// Air density, kg/m^3.
    pub rho: f64,
    /// Frontal area, m^2.
    pub area: f64,
    pub cd: f64,
    pub driveline_eff: f64,
    pub motor_eff: f64,
    /// Regenerative braking parameter alpha.
    pub regen_alpha: f64,
    /// Auxiliary load, W.
    pub aux_w: f64,
}

impl Default for EnergyParams {
    fn default() -> Self {
        Self {
            mass: 1521.0,
            gravity: 9.8066,
            cr: 1.75,
            c1: 0.0328,
            c2: 4.575,
            rho: 1.2256,
            area: 2.3316,
            cd: 0.28,
            driveline_eff: 0.92,
            motor_eff: 0.91,
            regen_alpha: 0.0411,
            aux_w: 0.0,
        }
    }
}

impl EnergyParams {
    /// Power at the wheels, W, at speed `v` (m/s) and acceleration `a` (m/s^2).
    pub fn wheel_power(&self, v: f64, a: f64) -> f64 {
        if v <= 0.0 {
            return 0.0;
        }
        let rolling = self.mass * self.gravity * self.cr / 1000.0 * (self.c1 * v * 3.6 + self.c2);
        let aero = 0.5 * self.rho * self.area * self.cd * v * v;
        (self.mass * a + rolling + aero) * v
    }

    /// Power drawn from the battery, W, with regenerative braking (negative when charging).
    pub fn battery_power(&self, v: f64, a: f64) -> f64 {
        let wheel = self.wheel_power(v, a);
        let eff = self.driveline_eff * self.motor_eff;
        let drive = if wheel >= 0.0 {
            wheel / eff
        } else if a < 0.0 {
            // libm's exp so that the same bits come out natively and in wasm.
            wheel * eff * libm::exp(-self.regen_alpha / a.abs())
        } else {
            0.0
        };
        drive + self.aux_w
    }
}

/// Energy of one interval in both accountings, J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepEnergy {
    pub truncated: f64,
    pub regen: f64,
}

/// Energy over `dt` seconds at speed `v` and acceleration `a`.
pub fn step_energy(p: &EnergyParams, v: f64, a: f64, dt: f64) -> StepEnergy {
    let regen = p.battery_power(v, a) * dt;
    StepEnergy {
        truncated: if a >= 0.0 { regen.max(0.0) } else { 0.0 },
        regen,
    }
}

/// Energy and distance over a whole speed trace.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct TraceEnergy {
    pub distance_m: f64,
    pub truncated_j: f64,
    pub regen_j: f64,
    /// Energy regenerative braking gave back (the negative part of `regen_j`).
    pub recovered_j: f64,
}

/// Energy over a trace of (t, v) samples: over each interval, a_i = (v_{i+1} - v_i) / dt_i
/// applied at v_i. Time must increase strictly and speeds be finite and non-negative; the
/// error names the offending sample (1-based, as lines of a file without header).
pub fn trace_energy(p: &EnergyParams, trace: &[(f64, f64)]) -> Result<TraceEnergy> {
    for (i, &(t, v)) in trace.iter().enumerate() {
        let line = i + 1;
        if !t.is_finite() {
            return Err(Error::Trace {
                line,
                reason: format!("time {t} is not finite"),
            });
        }
        if !v.is_finite() || v < 0.0 {
            return Err(Error::Trace {
                line,
                reason: format!("speed {v} is not a finite non-negative number"),
            });
        }
        if i > 0 && t <= trace[i - 1].0 {
            return Err(Error::Trace {
                line,
                reason: format!("time {t} does not increase (previous {})", trace[i - 1].0),
            });
        }
    }
    let mut out = TraceEnergy::default();
    for w in trace.windows(2) {
        let ((t0, v0), (t1, v1)) = (w[0], w[1]);
        let dt = t1 - t0;
        let a = (v1 - v0) / dt;
        let e = step_energy(p, v0, a, dt);
        out.truncated_j += e.truncated;
        out.regen_j += e.regen;
        out.recovered_j += (-e.regen).max(0.0);
        out.distance_m += v0 * dt + 0.5 * a * dt * dt;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cruise_at_50_kph_draws_about_3_97_kw() {
        let p = EnergyParams::default();
        let kw = p.battery_power(50.0 / 3.6, 0.0) / 1000.0;
        assert!((kw - 3.97).abs() < 0.01, "{kw} kW");
        assert_eq!(p.battery_power(0.0, 0.0), 0.0);
    }

    #[test]
    fn braking_recovers_less_than_a_fraction_of_traction() {
        let p = EnergyParams::default();
        let wheel = p.wheel_power(10.0, -2.0);
        let batt = p.battery_power(10.0, -2.0);
        assert!(wheel < 0.0 && batt < 0.0 && batt > wheel * 0.92 * 0.91);
        // Truncated accounting ignores braking entirely.
        assert_eq!(step_energy(&p, 10.0, -2.0, 1.0).truncated, 0.0);
    }

    #[test]
    fn regen_recovers_less_than_traction_spends_on_stop_and_go() {
        let p = EnergyParams::default();
        // 0 -> 12 m/s at 1.5 m/s^2, 5 s cruise, 12 -> 0 at -2 m/s^2, repeated.
        let mut trace = vec![];
        let mut t = 0.0;
        for _ in 0..3 {
            for k in 0..80 {
                trace.push((t, 1.5 * k as f64 * 0.1));
                t += 0.1;
            }
            for _ in 0..50 {
                trace.push((t, 12.0));
                t += 0.1;
            }
            for k in 0..60 {
                trace.push((t, 12.0 - 2.0 * k as f64 * 0.1));
                t += 0.1;
            }
        }
        trace.push((t, 0.0));
        let e = trace_energy(&p, &trace).unwrap();
        assert!(e.regen_j > 0.0, "regen total {}", e.regen_j);
        assert!(e.regen_j < e.truncated_j);
        let spent: f64 = trace
            .windows(2)
            .map(|w| step_energy(&p, w[0].1, (w[1].1 - w[0].1) / 0.1, 0.1).regen)
            .filter(|&e| e < 0.0)
            .sum();
        assert!(
            -spent < e.truncated_j,
            "recovered {} of {}",
            -spent,
            e.truncated_j
        );
        assert!(
            (e.distance_m - 3.0 * (48.0 + 60.0 + 36.0)).abs() < 3.0,
            "{}",
            e.distance_m
        );
    }

    #[test]
    fn bad_traces_name_the_line() {
        let p = EnergyParams::default();
        let err = trace_energy(&p, &[(0.0, 1.0), (0.0, 2.0)]).unwrap_err();
        assert!(err.to_string().contains("line 2"), "{err}");
        let err = trace_energy(&p, &[(0.0, 1.0), (1.0, -2.0)]).unwrap_err();
        assert!(err.to_string().contains("line 2"), "{err}");
        assert!(trace_energy(&p, &[(0.0, f64::NAN)]).is_err());
    }
}
