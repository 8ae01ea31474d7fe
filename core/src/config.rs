//! World configuration: raw serde/TOML values with the spec's defaults, validated before use.
//!
//! Every section and key is optional (an empty file means the spec's defaults); unknown keys
//! are rejected, and so is any value outside its range, with an error naming the field.

use serde::{Deserialize, Serialize};

use crate::ego::energy::EnergyParams;
use crate::error::{Error, Result};

/// The whole world: road, signal, traffic, vehicle parameters, the ego, initial vehicles.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    pub road: RoadConfig,
    pub signal: SignalConfig,
    pub traffic: TrafficConfig,
    pub vehicles: VehicleTypes,
    pub ego: EgoConfig,
    /// The ego's VT-CPEM constants.
    pub energy: EnergyParams,
    /// Vehicles on the road at time 0, for hand-made situations.
    pub initial: Vec<InitialVehicle>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoadConfig {
    pub lanes: usize,
    /// m
    pub lane_width: f64,
    /// x of the stop line, m from the upstream entry.
    pub stop_line: f64,
    /// x of the end of the research area, m.
    pub exit: f64,
    /// m/s
    pub speed_limit: f64,
    /// Vehicle length and width, m (all vehicles).
    pub vehicle_length: f64,
    pub vehicle_width: f64,
    /// No lane changes from this many metres before the stop line onwards.
    pub no_change_zone: f64,
}

impl Default for RoadConfig {
    fn default() -> Self {
        Self {
            lanes: 5,
            lane_width: 3.5,
            stop_line: 510.0,
            exit: 550.0,
            speed_limit: 50.0 / 3.6,
            vehicle_length: 4.5,
            vehicle_width: 1.8,
            no_change_zone: 30.0,
        }
    }
}

/// Fixed-time plan in seconds; the cycle starts with green.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SignalConfig {
    pub green: f64,
    pub yellow: f64,
    pub red: f64,
    pub all_red: f64,
}

impl Default for SignalConfig {
    fn default() -> Self {
        Self {
            green: 20.0,
            yellow: 3.0,
            red: 40.0,
            all_red: 1.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrafficConfig {
    /// Poisson arrival rate per lane, veh/h (one value per lane).
    pub demand: Vec<f64>,
    /// Relative weights of the types A, B, C, D, F in arrivals.
    pub type_mix: [f64; 5],
    /// Seconds of background traffic before the ego enters.
    pub warmup: f64,
    /// A vehicle further ahead than this (bumper to bumper, m) is not a leader.
    pub leader_range: f64,
    /// An arrival waits while the gap to the vehicle ahead is under s0 + this, m.
    pub entry_margin: f64,
    /// Lateral speed of background lane changes, m/s.
    pub lateral_speed: f64,
    /// Arrivals in the ego's lane are held back this many seconds before its entry.
    pub ego_hold: f64,
}

impl Default for TrafficConfig {
    fn default() -> Self {
        Self {
            demand: vec![360.0; 5],
            type_mix: [1.0; 5],
            warmup: 120.0,
            leader_range: 100.0,
            entry_margin: 5.0,
            lateral_speed: 1.0,
            ego_hold: 10.0,
        }
    }
}

/// IDM parameters and lane-change rate of one background vehicle type.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Maximum acceleration, m/s^2.
    pub a: f64,
    /// Comfortable deceleration, m/s^2.
    pub b: f64,
    /// Minimum gap, m.
    pub s0: f64,
    /// Time headway, s.
    #[serde(rename = "T")]
    pub t: f64,
    /// Target speed, m/s.
    pub v_tar: f64,
    /// Lane-change rate R_lat (probability per second).
    pub r_lat: f64,
}

/// The paper's table of the five background types.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleTypes {
    #[serde(rename = "A")]
    pub a: VehicleParams,
    #[serde(rename = "B")]
    pub b: VehicleParams,
    #[serde(rename = "C")]
    pub c: VehicleParams,
    #[serde(rename = "D")]
    pub d: VehicleParams,
    #[serde(rename = "F")]
    pub f: VehicleParams,
}

const fn vp(a: f64, b: f64, s0: f64, t: f64, v_tar: f64, r_lat: f64) -> VehicleParams {
    VehicleParams {
        a,
        b,
        s0,
        t,
        v_tar,
        r_lat,
    }
}

impl Default for VehicleTypes {
    fn default() -> Self {
        Self {
            a: vp(6.0, 6.0, 3.0, 1.5, 13.8, 0.3),
            b: vp(5.0, 4.5, 3.0, 1.5, 12.5, 0.2),
            c: vp(3.0, 5.0, 2.0, 1.2, 11.1, 0.2),
            d: vp(3.0, 3.0, 3.0, 1.5, 9.72, 0.1),
            f: vp(2.0, 1.5, 5.0, 1.5, 8.33, 0.1),
        }
    }
}

impl VehicleTypes {
    pub fn all(&self) -> [VehicleParams; 5] {
        [self.a, self.b, self.c, self.d, self.f]
    }
}

/// The ego: its limits and the IDM it drives with under the rules and the IDM baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EgoConfig {
    /// The lane the ego enters in (the middle lane by default).
    pub lane: usize,
    /// |a| limit of ordinary driving, m/s^2.
    pub max_accel: f64,
    /// Emergency-brake deceleration, m/s^2.
    pub eb_decel: f64,
    /// Lateral speed of the ego's lane changes, m/s.
    pub lateral_speed: f64,
    /// The ego's IDM (v_tar is the road's speed limit).
    pub idm_a: f64,
    pub idm_b: f64,
    pub idm_s0: f64,
    #[serde(rename = "idm_T")]
    pub idm_t: f64,
    /// Seconds after entry at which an episode is truncated.
    pub time_limit: f64,
    /// Physics steps per agent decision (the paper's N_select).
    pub decision_every: usize,
}

impl Default for EgoConfig {
    fn default() -> Self {
        Self {
            lane: 2,
            max_accel: 3.0,
            eb_decel: 5.0,
            lateral_speed: 1.75,
            idm_a: 3.0,
            idm_b: 3.0,
            idm_s0: 2.0,
            idm_t: 1.5,
            time_limit: 300.0,
            decision_every: 4,
        }
    }
}

/// A vehicle placed on the road at time 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialVehicle {
    /// One of A, B, C, D, F.
    pub kind: crate::world::VehicleType,
    pub lane: usize,
    /// Front bumper position, m.
    pub x: f64,
    /// m/s
    pub v: f64,
    /// false pins the vehicle to its lane.
    #[serde(default = "yes")]
    pub lane_changes: bool,
}

fn yes() -> bool {
    true
}

/// Checks `lo <= v <= hi` and finiteness, naming the field on failure.
fn check(field: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(Error::range(field, v, &format!("[{lo}, {hi}]")))
    }
}

/// Like [`check`] but excludes the lower bound.
fn check_pos(field: &str, v: f64, hi: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 && v <= hi {
        Ok(())
    } else {
        Err(Error::range(field, v, &format!("(0, {hi}]")))
    }
}

/// Seconds that must be a whole number of physics steps.
fn check_steps(field: &str, v: f64, lo: f64, hi: f64, dt: f64) -> Result<()> {
    check(field, v, lo, hi)?;
    let steps = v / dt;
    if (steps - steps.round()).abs() > 1e-6 {
        return Err(Error::range(
            field,
            v,
            &format!("a multiple of the physics step {dt} s"),
        ));
    }
    Ok(())
}

/// A [`WorldConfig`] that passed [`WorldConfig::validate`]: checked once, then shared by every
/// world built from it ([`crate::World::from_valid`]), so a training run's thousands of
/// resets do not check it again.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidConfig(WorldConfig);

impl ValidConfig {
    pub fn get(&self) -> &WorldConfig {
        &self.0
    }
}

impl TryFrom<WorldConfig> for ValidConfig {
    type Error = Error;

    fn try_from(cfg: WorldConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Self(cfg))
    }
}

impl WorldConfig {
    /// This world with `demand` veh/h arriving in every lane.
    pub fn with_demand(&self, demand: f64) -> WorldConfig {
        let mut out = self.clone();
        out.traffic.demand = vec![demand; self.road.lanes];
        out
    }

    /// Parses TOML (an empty string gives the defaults) and validates it.
    pub fn from_toml(text: &str) -> Result<Self> {
        let cfg: WorldConfig = toml::from_str(text).map_err(|e| Error::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Rejects every value outside its range, naming the field and the range.
    pub fn validate(&self) -> Result<()> {
        let dt = crate::world::DT;
        let r = &self.road;
        if !(1..=8).contains(&r.lanes) {
            return Err(Error::range("road.lanes", r.lanes, "1..=8"));
        }
        check("road.lane_width", r.lane_width, 2.5, 5.0)?;
        check("road.stop_line", r.stop_line, 50.0, 5000.0)?;
        check(
            "road.exit",
            r.exit,
            r.stop_line + 10.0,
            r.stop_line + 1000.0,
        )?;
        check("road.speed_limit", r.speed_limit, 1.0, 40.0)?;
        check("road.vehicle_length", r.vehicle_length, 2.0, 20.0)?;
        check("road.vehicle_width", r.vehicle_width, 1.0, r.lane_width)?;
        check("road.no_change_zone", r.no_change_zone, 0.0, r.stop_line)?;

        let s = &self.signal;
        check_steps("signal.green", s.green, 1.0, 300.0, dt)?;
        check_steps("signal.yellow", s.yellow, 0.0, 30.0, dt)?;
        check_steps("signal.red", s.red, 1.0, 300.0, dt)?;
        check_steps("signal.all_red", s.all_red, 0.0, 30.0, dt)?;

        let t = &self.traffic;
        if t.demand.len() != r.lanes {
            return Err(Error::range(
                "traffic.demand",
                format!("{} values", t.demand.len()),
                &format!("one value per lane ({})", r.lanes),
            ));
        }
        for (i, &d) in t.demand.iter().enumerate() {
            check(&format!("traffic.demand[{i}]"), d, 0.0, 5000.0)?;
        }
        for (name, &w) in ["A", "B", "C", "D", "F"].iter().zip(&t.type_mix) {
            check(&format!("traffic.type_mix.{name}"), w, 0.0, 1e6)?;
        }
        if t.type_mix.iter().sum::<f64>() <= 0.0 {
            return Err(Error::range(
                "traffic.type_mix",
                "all zero",
                "at least one positive weight",
            ));
        }
        check_steps("traffic.warmup", t.warmup, 0.0, 3600.0, dt)?;
        check("traffic.leader_range", t.leader_range, 10.0, 1000.0)?;
        check("traffic.entry_margin", t.entry_margin, 0.0, 100.0)?;
        check_pos("traffic.lateral_speed", t.lateral_speed, 10.0)?;
        check("traffic.ego_hold", t.ego_hold, 0.0, 120.0)?;

        for (name, p) in ["A", "B", "C", "D", "F"].iter().zip(self.vehicles.all()) {
            check_pos(&format!("vehicles.{name}.a"), p.a, 20.0)?;
            check_pos(&format!("vehicles.{name}.b"), p.b, 20.0)?;
            check(&format!("vehicles.{name}.s0"), p.s0, 0.5, 50.0)?;
            check(&format!("vehicles.{name}.T"), p.t, 0.0, 10.0)?;
            check(&format!("vehicles.{name}.v_tar"), p.v_tar, 1.0, 60.0)?;
            check(&format!("vehicles.{name}.r_lat"), p.r_lat, 0.0, 1.0)?;
        }

        let e = &self.ego;
        if e.lane >= r.lanes {
            return Err(Error::range("ego.lane", e.lane, &format!("0..{}", r.lanes)));
        }
        check_pos("ego.max_accel", e.max_accel, 20.0)?;
        check("ego.eb_decel", e.eb_decel, e.max_accel, 20.0)?;
        check_pos("ego.lateral_speed", e.lateral_speed, 10.0)?;
        check_pos("ego.idm_a", e.idm_a, 20.0)?;
        check_pos("ego.idm_b", e.idm_b, 20.0)?;
        check("ego.idm_s0", e.idm_s0, 0.5, 50.0)?;
        check("ego.idm_T", e.idm_t, 0.0, 10.0)?;
        check("ego.time_limit", e.time_limit, 1.0, 36000.0)?;
        if !(1..=1000).contains(&e.decision_every) {
            return Err(Error::range(
                "ego.decision_every",
                e.decision_every,
                "1..=1000",
            ));
        }

        let p = &self.energy;
        check_pos("energy.mass", p.mass, 1e5)?;
        check_pos("energy.gravity", p.gravity, 100.0)?;
        for (name, v) in [
            ("cr", p.cr),
            ("c1", p.c1),
            ("c2", p.c2),
            ("rho", p.rho),
            ("area", p.area),
            ("cd", p.cd),
            ("regen_alpha", p.regen_alpha),
        ] {
            check(&format!("energy.{name}"), v, 0.0, 1e3)?;
        }
        check_pos("energy.driveline_eff", p.driveline_eff, 1.0)?;
        check_pos("energy.motor_eff", p.motor_eff, 1.0)?;
        check("energy.aux_w", p.aux_w, 0.0, 1e5)?;

        for (i, v) in self.initial.iter().enumerate() {
            if v.lane >= r.lanes {
                return Err(Error::range(
                    format!("initial[{i}].lane"),
                    v.lane,
                    &format!("0..{}", r.lanes),
                ));
            }
            check(&format!("initial[{i}].x"), v.x, 0.0, r.exit)?;
            check(&format!("initial[{i}].v"), v.v, 0.0, 60.0)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_is_the_default() {
        assert_eq!(WorldConfig::from_toml("").unwrap(), WorldConfig::default());
    }

    #[test]
    fn unknown_key_is_rejected_by_name() {
        let err = WorldConfig::from_toml("[road]\nlanez = 3\n").unwrap_err();
        assert!(err.to_string().contains("lanez"), "{err}");
    }

    #[test]
    fn out_of_range_names_field_and_range() {
        let err = WorldConfig::from_toml("[signal]\ngreen = -4\n").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("signal.green") && msg.contains("[1, 300]"),
            "{msg}"
        );
        let err = WorldConfig::from_toml(
            "[vehicles.A]\na = 6\nb = 6\ns0 = 3\nT = 1.5\nv_tar = 13.8\nr_lat = 1.5\n",
        )
        .unwrap_err();
        assert!(err.to_string().contains("vehicles.A.r_lat"), "{err}");
    }

    #[test]
    fn demand_needs_one_value_per_lane() {
        let err = WorldConfig::from_toml("[traffic]\ndemand = [100, 100]\n").unwrap_err();
        assert!(err.to_string().contains("traffic.demand"), "{err}");
    }

    #[test]
    fn a_valid_config_is_only_made_from_one_that_validates() {
        let mut cfg = WorldConfig::default();
        assert_eq!(ValidConfig::try_from(cfg.clone()).unwrap().get(), &cfg);
        cfg.road.lanes = 0;
        let err = ValidConfig::try_from(cfg).unwrap_err().to_string();
        assert!(err.contains("road.lanes"), "{err}");
    }

    #[test]
    fn initial_vehicles_are_checked() {
        let ok = "[traffic]\ndemand = [0,0,0,0,0]\n[[initial]]\nkind = \"C\"\nlane = 2\nx = 100\nv = 0\nlane_changes = false\n";
        let cfg = WorldConfig::from_toml(ok).unwrap();
        assert_eq!(cfg.initial.len(), 1);
        assert!(!cfg.initial[0].lane_changes);
        assert_eq!(cfg.initial[0].kind, crate::world::VehicleType::C);
        // The kind is parsed with the file: a bad letter names itself and the choices.
        let bad = ok.replace("kind = \"C\"", "kind = \"Z\"");
        let err = WorldConfig::from_toml(&bad).unwrap_err().to_string();
        assert!(err.contains("`Z`") && err.contains("`F`"), "{err}");
    }
}
