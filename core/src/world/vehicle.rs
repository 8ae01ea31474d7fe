//! Vehicles, the paper's IDM, and the ballistic integration step.

use crate::config::VehicleParams;

/// The five background types of the paper's table (named by their letter in
/// configuration files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum VehicleType {
    A,
    B,
    C,
    D,
    F,
}

impl VehicleType {
    pub const ALL: [VehicleType; 5] = [Self::A, Self::B, Self::C, Self::D, Self::F];

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == s)
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::A => "A",
            Self::B => "B",
            Self::C => "C",
            Self::D => "D",
            Self::F => "F",
        }
    }

    pub fn index(self) -> usize {
        self as usize
    }
}

/// Who drives a vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    Ego,
    Background(VehicleType),
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Ego => "ego",
            Kind::Background(t) => t.name(),
        }
    }
}

/// What a vehicle decided at the last yellow/red onset: stop at the line, or go through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SignalCommit {
    #[default]
    Undecided,
    Stop,
    Go,
}

/// IDM parameters in the form the hot loop uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Idm {
    pub a: f64,
    pub b: f64,
    pub s0: f64,
    pub t: f64,
    pub v_tar: f64,
    /// 2 sqrt(a b), precomputed.
    two_sqrt_ab: f64,
}

impl Idm {
    pub fn new(a: f64, b: f64, s0: f64, t: f64, v_tar: f64) -> Self {
        Self {
            a,
            b,
            s0,
            t,
            v_tar,
            two_sqrt_ab: 2.0 * (a * b).sqrt(),
        }
    }

    pub fn from_params(p: &VehicleParams) -> Self {
        Self::new(p.a, p.b, p.s0, p.t, p.v_tar)
    }

    /// The paper's free-road acceleration, exponent 2.
    pub fn free(&self, v: f64) -> f64 {
        let r = v / self.v_tar;
        self.a * (1.0 - r * r)
    }

    /// The paper's interaction acceleration (exponent 4) toward a leader at bumper gap `s`
    /// moving at `v_lead`. The dynamic part of the desired gap is floored at 0, as in
    /// Treiber's IDM, so a fast leader never makes the follower brake.
    pub fn interact(&self, v: f64, v_lead: f64, s: f64) -> f64 {
        let r = v / self.v_tar;
        let r2 = r * r;
        let dynamic = v * self.t + v * (v - v_lead) / self.two_sqrt_ab;
        let s_star = self.s0 + dynamic.max(0.0);
        let q = s_star / s.max(1e-3);
        self.a * (1.0 - r2 * r2 - q * q)
    }

    /// Distance needed to stop from `v` at the comfortable deceleration b.
    pub fn stopping_distance(&self, v: f64) -> f64 {
        v * v / (2.0 * self.b)
    }
}

/// One vehicle on the road. `x` is the front bumper, `y` the lateral centre from the left
/// road edge.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    pub id: u32,
    pub kind: Kind,
    pub idm: Idm,
    /// Lane-change rate per second (0 for the ego and pinned vehicles).
    pub r_lat: f64,
    pub x: f64,
    pub y: f64,
    pub v: f64,
    /// The acceleration applied during the last step.
    pub a: f64,
    /// The lane the vehicle is in, or leaving while it changes.
    pub lane: usize,
    /// The lane it is moving into during a change.
    pub target: Option<usize>,
    pub commit: SignalCommit,
    /// Seed of this vehicle's own lane-change draws.
    pub seed: u64,
}

/// Where and how fast a vehicle is put on the road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub lane: usize,
    /// Front bumper, m from the entry.
    pub x: f64,
    pub v: f64,
}

impl Vehicle {
    /// A vehicle centred in its lane, not changing lanes, undecided at the signal.
    pub fn new(
        id: u32,
        kind: Kind,
        idm: Idm,
        r_lat: f64,
        seed: u64,
        at: Placement,
        lane_width: f64,
    ) -> Self {
        Self {
            id,
            kind,
            idm,
            r_lat,
            x: at.x,
            y: lane_width * (at.lane as f64 + 0.5),
            v: at.v,
            a: 0.0,
            lane: at.lane,
            target: None,
            commit: SignalCommit::Undecided,
            seed,
        }
    }

    /// True when the vehicle occupies `lane` (both lanes during a change).
    pub fn in_lane(&self, lane: usize) -> bool {
        self.lane == lane || self.target == Some(lane)
    }

    /// The lane whose centre is nearest the vehicle's lateral position.
    pub fn nearest_lane(&self, lane_width: f64) -> usize {
        match self.target {
            Some(t) if (self.y - lane_width * (t as f64 + 0.5)).abs() < lane_width / 2.0 => t,
            _ => self.lane,
        }
    }
}

/// Ballistic update over `dt`: v' = max(0, v + a dt), x' = x + v dt + a dt^2 / 2, stopping
/// where v reaches 0 mid-step. Returns (x', v', the average acceleration actually applied).
pub fn integrate(x: f64, v: f64, a: f64, dt: f64) -> (f64, f64, f64) {
    let v_next = v + a * dt;
    if v_next >= 0.0 {
        (x + v * dt + 0.5 * a * dt * dt, v_next, a)
    } else {
        // a < 0 here; the vehicle stops after v / |a| seconds and stays.
        (x + v * v / (-2.0 * a), 0.0, -v / dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::VehicleTypes;

    fn type_c() -> Idm {
        Idm::from_params(&VehicleTypes::default().c)
    }

    #[test]
    fn free_road_accelerates_to_target_speed() {
        let idm = type_c();
        assert_eq!(idm.free(0.0), 3.0);
        assert!(idm.free(idm.v_tar).abs() < 1e-12);
        assert!(idm.free(idm.v_tar + 1.0) < 0.0);
        // Exponent 2: at half the target speed, 3/4 of a.
        assert!((idm.free(idm.v_tar / 2.0) - 2.25).abs() < 1e-12);
        let (mut x, mut v) = (0.0, 0.0);
        for _ in 0..(60.0 / 0.02) as usize {
            let (x2, v2, _) = integrate(x, v, idm.free(v), 0.02);
            (x, v) = (x2, v2);
        }
        assert!((v - idm.v_tar).abs() < 0.05 && x > 500.0, "v = {v}");
    }

    #[test]
    fn following_settles_at_the_equilibrium_gap() {
        let idm = type_c();
        let v_lead = 8.0;
        let (mut gap, mut v) = (60.0, 11.0);
        for _ in 0..(120.0 / 0.02) as usize {
            let a = idm.interact(v, v_lead, gap);
            let (dx, v2, _) = integrate(0.0, v, a, 0.02);
            gap += v_lead * 0.02 - dx;
            v = v2;
        }
        // Equilibrium: s = s* / sqrt(1 - (v/v0)^4) at v = v_lead.
        let r = v_lead / idm.v_tar;
        let s_eq = (idm.s0 + v_lead * idm.t) / (1.0 - r.powi(4)).sqrt();
        assert!((v - v_lead).abs() < 1e-3, "v = {v}");
        assert!((gap - s_eq).abs() < 0.05, "gap {gap} vs {s_eq}");
    }

    #[test]
    fn approaching_a_stopped_leader_stops_short_of_it() {
        let idm = type_c();
        let (mut gap, mut v) = (80.0, idm.v_tar);
        let mut min_gap = gap;
        for _ in 0..(60.0 / 0.02) as usize {
            let a = idm.interact(v, 0.0, gap);
            let (dx, v2, _) = integrate(0.0, v, a, 0.02);
            gap -= dx;
            v = v2;
            min_gap = min_gap.min(gap);
        }
        assert!(v < 1e-3, "v = {v}");
        assert!(min_gap > 0.0 && (gap - idm.s0).abs() < 0.2, "gap {gap}");
    }

    #[test]
    fn a_fast_leader_does_not_brake_the_follower() {
        let idm = type_c();
        assert!(idm.interact(5.0, 13.0, 20.0) > 0.0);
    }

    #[test]
    fn integration_stops_mid_step() {
        let (x, v, a) = integrate(10.0, 0.05, -5.0, 0.02);
        assert_eq!(v, 0.0);
        assert!((x - (10.0 + 0.05 * 0.05 / 10.0)).abs() < 1e-15);
        assert!((a + 2.5).abs() < 1e-12);
        let (x, v, a) = integrate(0.0, 10.0, 1.0, 0.02);
        assert_eq!((x, v, a), (10.0 * 0.02 + 0.5 * 0.02 * 0.02, 10.02, 1.0));
    }
}
