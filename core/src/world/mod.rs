//! The world: road, signal, background traffic and the ego, advanced in physics steps.
//!
//! A step is a pure function of (state, ego command): accelerations are computed from the
//! state at the start of the step for every vehicle, then every vehicle is integrated. All
//! randomness was drawn from the caller's RNG when the world was made.

mod ego_run;
mod gaps;
mod neighbours;
mod signal;
mod traffic;
mod vehicle;

use rand::Rng;

pub use ego_run::{EgoCommand, EgoRun, EgoStatus, ExitDebt, RunMetrics, exit_debt};
pub use gaps::{Approaching, entry_acceptable, gaps_in_lane, lane_change_acceptable};
pub use neighbours::{Lanes, Neighbours, Place, nearest_ahead, nearest_behind, neighbours};
pub use signal::{Phase, Signal, Spat};
pub use traffic::{Arrival, LaneArrivals, Side, lane_change_draw};
pub use vehicle::{Idm, Kind, Placement, SignalCommit, Vehicle, VehicleType, integrate};

use crate::config::{RoadConfig, ValidConfig, WorldConfig};
use crate::error::{Error, Result};

/// Physics step, s (50 Hz; the agent decides and its camera renders every
/// `ego.decision_every`-th, 4 by default).
pub const DT: f64 = 0.02;
/// Physics steps per simulated second (lane-change draws happen on whole seconds).
const STEPS_PER_SECOND: u64 = 50;
/// Speed under which a vehicle counts as stopped, m/s.
pub const STOPPED: f64 = 0.5;
/// Id of the ego in trajectories.
pub const EGO_ID: u32 = 0;

/// When and how the ego enters at x = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoEntry {
    /// Cycle second at the ego's entry (the scenario's C).
    pub cycle_second: f64,
    /// Entry speed, m/s.
    pub speed: f64,
}

/// The world's state.
#[derive(Debug, Clone)]
pub struct World {
    cfg: WorldConfig,
    /// Per-type IDM, indexed by [`VehicleType::index`].
    types: [Idm; 5],
    signal: Signal,
    step: u64,
    /// Every vehicle on the road, sorted by x, front-most first.
    vehicles: Vec<Vehicle>,
    arrivals: Vec<LaneArrivals>,
    next_id: u32,
    /// The step at which the ego enters next (moved on while its entry gap is refused) and
    /// its entry speed.
    ego_entry: Option<(u64, f64)>,
    /// The step the ego was scheduled to enter at.
    ego_scheduled: u64,
    ego: Option<EgoRun>,
    /// Overlapping pairs (ids) seen at the end of the last step, to count each collision once.
    overlaps: Vec<(u32, u32)>,
    /// Scratch for the next step's overlaps.
    scratch_overlaps: Vec<(u32, u32)>,
    collisions: u64,
    red_light_entries: u64,
    /// Scratch: per lane, the index of the nearest vehicle ahead seen so far in a pass.
    ahead: Vec<Option<usize>>,
    accel: Vec<f64>,
}

/// The ego's own IDM under `cfg`, v_tar = the speed limit.
fn ego_idm(cfg: &WorldConfig) -> Idm {
    let e = &cfg.ego;
    Idm::new(e.idm_a, e.idm_b, e.idm_s0, e.idm_t, cfg.road.speed_limit)
}

impl World {
    /// Builds a world from a configuration (validated first), drawing every seed it will
    /// ever need from `rng`. With an ego entry, the signal is timed so that the ego enters at
    /// its cycle second after the warm-up; without one, cycle second 0 is world time 0.
    pub fn new<R: Rng + ?Sized>(
        cfg: &WorldConfig,
        ego: Option<EgoEntry>,
        rng: &mut R,
    ) -> Result<Self> {
        cfg.validate()?;
        Self::build(cfg, ego, rng)
    }

    /// [`World::new`] from a configuration validated once beforehand.
    pub fn from_valid<R: Rng + ?Sized>(
        cfg: &ValidConfig,
        ego: Option<EgoEntry>,
        rng: &mut R,
    ) -> Result<Self> {
        Self::build(cfg.get(), ego, rng)
    }

    fn build<R: Rng + ?Sized>(
        cfg: &WorldConfig,
        ego: Option<EgoEntry>,
        rng: &mut R,
    ) -> Result<Self> {
        let warmup_steps = (cfg.traffic.warmup / DT).round() as u64;
        let offset = match ego {
            Some(e) => {
                if !(e.speed.is_finite() && (0.0..=cfg.road.speed_limit).contains(&e.speed)) {
                    return Err(Error::range(
                        "ego entry speed",
                        e.speed,
                        &format!("[0, {}] m/s", cfg.road.speed_limit),
                    ));
                }
                if !e.cycle_second.is_finite() {
                    return Err(Error::range(
                        "ego entry cycle second",
                        e.cycle_second,
                        "finite",
                    ));
                }
                e.cycle_second - cfg.traffic.warmup
            }
            None => 0.0,
        };
        let types = cfg.vehicles.all().map(|p| Idm::from_params(&p));
        let arrivals = cfg
            .traffic
            .demand
            .iter()
            .map(|&d| LaneArrivals::new(rng.next_u64(), d, &cfg.traffic.type_mix))
            .collect();
        let lane_width = cfg.road.lane_width;
        let mut vehicles = Vec::with_capacity(cfg.initial.len() + 64);
        let mut next_id = EGO_ID + 1;
        for init in &cfg.initial {
            let t = init.kind;
            let r_lat = cfg.vehicles.all()[t.index()].r_lat;
            let r_lat = if init.lane_changes { r_lat } else { 0.0 };
            let at = Placement {
                lane: init.lane,
                x: init.x,
                v: init.v,
            };
            let (kind, idm) = (Kind::Background(t), types[t.index()]);
            let seed = rng.next_u64();
            vehicles.push(Vehicle::new(
                next_id, kind, idm, r_lat, seed, at, lane_width,
            ));
            next_id += 1;
        }
        vehicles.sort_by(|a, b| b.x.total_cmp(&a.x));
        let mut world = Self {
            signal: Signal::new(&cfg.signal, DT, offset),
            types,
            step: 0,
            vehicles,
            arrivals,
            next_id,
            ego_entry: ego.map(|e| (warmup_steps, e.speed)),
            ego_scheduled: warmup_steps,
            ego: None,
            overlaps: Vec::new(),
            scratch_overlaps: Vec::new(),
            collisions: 0,
            red_light_entries: 0,
            ahead: vec![None; cfg.road.lanes],
            accel: Vec::new(),
            cfg: cfg.clone(),
        };
        let mut overlaps = Vec::new();
        world.find_overlaps(&mut overlaps);
        world.overlaps = overlaps;
        Ok(world)
    }

    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }
    pub fn road(&self) -> &RoadConfig {
        &self.cfg.road
    }
    pub fn signal(&self) -> &Signal {
        &self.signal
    }
    /// Physics steps done so far.
    pub fn step_count(&self) -> u64 {
        self.step
    }
    /// World time, s.
    pub fn time(&self) -> f64 {
        self.step as f64 * DT
    }
    /// The phase during the step just done (the one trajectories record).
    pub fn last_phase(&self) -> Phase {
        self.signal.phase(self.step.saturating_sub(1))
    }
    /// The signal during the next step.
    pub fn spat(&self) -> Spat {
        self.signal.spat(self.step)
    }
    /// Every vehicle on the road, front-most first (the ego included once it has entered).
    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }
    /// The ego vehicle while it is on the road.
    pub fn ego_vehicle(&self) -> Option<&Vehicle> {
        self.vehicles.iter().find(|v| v.kind == Kind::Ego)
    }
    /// The ego's run record (after it has entered).
    pub fn ego_run(&self) -> Option<&EgoRun> {
        self.ego.as_ref()
    }
    /// World step at which the ego enters, if any: the scheduled one until its entry gap
    /// is refused ([`entry_acceptable`]), then the next step it tries.
    pub fn ego_entry_step(&self) -> Option<u64> {
        self.ego_entry.map(|(s, _)| s)
    }
    /// Physics steps the ego's entry waited for a safe gap (0 before its entry is due).
    pub fn ego_entry_delay(&self) -> u64 {
        self.ego_entry
            .map_or(0, |(s, _)| s.saturating_sub(self.ego_scheduled))
    }
    /// Collisions between any two vehicles so far (each overlap counted once).
    pub fn collisions(&self) -> u64 {
        self.collisions
    }
    /// Entries past the stop line on red by any vehicle so far.
    pub fn red_light_entries(&self) -> u64 {
        self.red_light_entries
    }
    /// Arrivals waiting for an entry gap, per lane.
    pub fn waiting(&self) -> Vec<usize> {
        self.arrivals.iter().map(|a| a.pending.len()).collect()
    }

    /// The IDM of a background type.
    pub fn idm_of(&self, t: VehicleType) -> Idm {
        self.types[t.index()]
    }

    /// The ego's own IDM (the rules' and the IDM baseline's), v_tar = speed limit.
    pub fn ego_idm(&self) -> Idm {
        ego_idm(&self.cfg)
    }

    /// The nearest vehicle ahead of vehicle `i` in any lane it occupies, as
    /// (bumper gap, speed, index), regardless of range.
    pub fn leader_of(&self, i: usize) -> Option<(f64, f64, usize)> {
        let me = &self.vehicles[i];
        let len = self.cfg.road.vehicle_length;
        nearest_ahead(&self.vehicles, Lanes::of(me), Place::Vehicle(i)).map(|j| {
            let o = &self.vehicles[j];
            (o.x - len - me.x, o.v, j)
        })
    }

    /// Advances one physics step with the ego (if on the road) driven by `cmd`.
    pub fn step(&mut self, cmd: &EgoCommand) {
        let t = self.time();
        self.spawn_ego();
        // The ego's change starts before arrivals are placed and before the background's
        // decisions, which then see it in its new lane: otherwise an arrival could appear
        // beside it at x = 0 (traffic seed 20144), or a car beside it take the same lane, in
        // the same step.
        self.start_ego_lane_change(cmd);
        self.spawn_arrivals(t);
        if self.step.is_multiple_of(STEPS_PER_SECOND) {
            self.lane_change_decisions(self.step / STEPS_PER_SECOND);
        }
        let spat = self.spat();
        self.compute_accelerations(cmd, spat.phase);
        self.integrate_all(spat.phase);
        self.step += 1;
        resort(&mut self.vehicles);
        self.count_collisions();
        self.remove_exited();
    }

    /// Puts the ego on the road at its entry step if the gap ahead in its lane, vehicles
    /// changing into it included, is safe at its entry speed; otherwise the entry waits a
    /// step (its lane stays held). After waiting as long as the ego's time limit the entry
    /// is refused: the run ends truncated without the ego on the road.
    fn spawn_ego(&mut self) {
        let Some((entry, speed)) = self.ego_entry else {
            return;
        };
        if self.step != entry || self.ego.is_some() {
            return;
        }
        let (lane, idm) = (self.cfg.ego.lane, self.ego_idm());
        let len = self.cfg.road.vehicle_length;
        if !entry_acceptable(&self.vehicles, lane, speed, &idm, len) {
            let waited = (entry - self.ego_scheduled) as f64 * DT;
            if waited < self.cfg.ego.time_limit - 1e-9 {
                self.ego_entry = Some((entry + 1, speed));
            } else {
                let mut run = EgoRun::new(entry, speed, &self.cfg);
                run.refuse();
                self.ego = Some(run);
            }
            return;
        }
        let at = Placement {
            lane,
            x: 0.0,
            v: speed,
        };
        let width = self.cfg.road.lane_width;
        let ego = Vehicle::new(EGO_ID, Kind::Ego, idm, 0.0, 0, at, width);
        self.vehicles.push(ego);
        self.ego = Some(EgoRun::new(entry, speed, &self.cfg));
    }

    /// The ego as a follower in its lane before it enters (see [`Approaching`]).
    fn approaching_ego(&self) -> Option<Approaching> {
        let (entry, speed) = self.ego_entry?;
        if self.ego.is_some() || self.step >= entry {
            return None;
        }
        Some(Approaching {
            lane: self.cfg.ego.lane,
            x: -speed * (entry - self.step) as f64 * DT,
            v: speed,
            idm: self.ego_idm(),
        })
    }

    /// Starts the lane change `cmd` asks for (none during one, or toward no lane).
    fn start_ego_lane_change(&mut self, cmd: &EgoCommand) {
        let lanes = self.cfg.road.lanes;
        let Some(ego) = self.vehicles.iter_mut().find(|v| v.kind == Kind::Ego) else {
            return;
        };
        if ego.target.is_none()
            && let Some(side) = cmd.lane_change
            && let Some(t) = side.of(ego.lane, lanes)
        {
            ego.target = Some(t);
            if let Some(run) = self.ego.as_mut() {
                run.lane_changes += 1;
            }
        }
    }

    /// True while arrivals in `lane` are held back for the ego's entry.
    fn held(&self, lane: usize) -> bool {
        match self.ego_entry {
            Some((entry, _)) if lane == self.cfg.ego.lane => {
                let hold = (self.cfg.traffic.ego_hold / DT).round() as u64;
                self.step + hold >= entry && self.step < entry
            }
            _ => false,
        }
    }

    fn spawn_arrivals(&mut self, t: f64) {
        let len = self.cfg.road.vehicle_length;
        let range = self.cfg.traffic.leader_range;
        let margin = self.cfg.traffic.entry_margin;
        for lane in 0..self.arrivals.len() {
            self.arrivals[lane].advance(t);
            let Some(&next) = self.arrivals[lane].pending.front() else {
                continue;
            };
            if self.held(lane) {
                continue;
            }
            let idm = self.types[next.kind.index()];
            // The rear-most vehicle occupying the lane is the one the arrival would follow.
            let last = nearest_ahead(&self.vehicles, Lanes::one(lane), Place::At(0.0))
                .map(|j| &self.vehicles[j]);
            let v = match last {
                Some(o) if o.x - len < idm.s0 + margin => continue,
                Some(o) if o.x - len <= range => idm.v_tar.min(o.v),
                _ => idm.v_tar,
            };
            self.arrivals[lane].pending.pop_front();
            let r_lat = self.cfg.vehicles.all()[next.kind.index()].r_lat;
            let (kind, at) = (Kind::Background(next.kind), Placement { lane, x: 0.0, v });
            let width = self.cfg.road.lane_width;
            let id = self.next_id;
            self.vehicles
                .push(Vehicle::new(id, kind, idm, r_lat, next.seed, at, width));
            self.next_id += 1;
        }
        // Arrivals enter at x = 0, behind everyone: the order stays sorted.
    }

    /// The R_lat draws of one simulated second, front-most vehicle first; a change starts
    /// only on an acceptable gap ([`lane_change_acceptable`]) and then occupies both lanes at
    /// once, so the decisions after it see it.
    fn lane_change_decisions(&mut self, second: u64) {
        let road = &self.cfg.road;
        let (len, lanes) = (road.vehicle_length, road.lanes);
        let no_change_from = road.stop_line - road.no_change_zone;
        let ego = self.approaching_ego();
        for i in 0..self.vehicles.len() {
            let me = &self.vehicles[i];
            if me.kind == Kind::Ego || me.target.is_some() || me.r_lat <= 0.0 {
                continue;
            }
            if me.x >= no_change_from || me.v < STOPPED {
                continue;
            }
            let draw = lane_change_draw(me.seed, second);
            let Some(lane) = Side::from_draw(draw, me.r_lat).and_then(|s| s.of(me.lane, lanes))
            else {
                continue;
            };
            if lane_change_acceptable(&self.vehicles, i, lane, len, ego) {
                self.vehicles[i].target = Some(lane);
            }
        }
    }

    /// Every vehicle's acceleration for this step, after the background's stop-or-go
    /// decision for its phase (a vehicle's decision feeds only its own acceleration, so
    /// one pass does both).
    fn compute_accelerations(&mut self, cmd: &EgoCommand, phase: Phase) {
        let n = self.vehicles.len();
        self.accel.clear();
        self.accel.resize(n, 0.0);
        self.ahead.iter_mut().for_each(|a| *a = None);
        let road = &self.cfg.road;
        let (len, range, stop) = (
            road.vehicle_length,
            self.cfg.traffic.leader_range,
            road.stop_line,
        );
        for i in 0..n {
            let me = &self.vehicles[i];
            // The nearest vehicle ahead over the lanes this one occupies.
            let mut lead: Option<usize> = self.ahead[me.lane];
            if let Some(t) = me.target {
                lead = match (lead, self.ahead[t]) {
                    (Some(a), Some(b)) => Some(a.max(b)),
                    (a, b) => a.or(b),
                };
            }
            // The sweep form of `nearest_ahead` (one pass instead of a search per vehicle).
            debug_assert_eq!(
                lead,
                nearest_ahead(&self.vehicles, Lanes::of(me), Place::Vehicle(i))
            );
            self.ahead[me.lane] = Some(i);
            if let Some(t) = me.target {
                self.ahead[t] = Some(i);
            }
            if me.kind == Kind::Ego {
                self.accel[i] = self.ego_accel(me, cmd);
                continue;
            }
            let d = stop - me.x;
            // The stopping distance matters only on yellow; skip its division otherwise.
            let stopping = match phase {
                Phase::Yellow => me.idm.stopping_distance(me.v),
                _ => 0.0,
            };
            let commit = signal_commit(me.commit, phase, d, stopping);
            let gap = lead.map(|j| (self.vehicles[j].x - len - me.x, self.vehicles[j].v));
            let mut a = match gap {
                Some((s, vl)) if s <= range => me.idm.interact(me.v, vl, s),
                _ => me.idm.free(me.v),
            };
            if commit == SignalCommit::Stop && d > 0.0 && d <= range {
                a = a.min(me.idm.interact(me.v, 0.0, d));
            }
            self.accel[i] = a;
            self.vehicles[i].commit = commit;
        }
    }

    /// The ego's command within its limits: |a| <= max_accel (eb_decel for an emergency
    /// brake), zero during a lane change unless braking in an emergency, never above the
    /// speed limit.
    fn ego_accel(&self, ego: &Vehicle, cmd: &EgoCommand) -> f64 {
        let e = &self.cfg.ego;
        let a = if cmd.emergency {
            -e.eb_decel
        } else if ego.target.is_some() {
            0.0
        } else if cmd.accel.is_finite() {
            cmd.accel.clamp(-e.max_accel, e.max_accel)
        } else {
            0.0
        };
        a.min((self.cfg.road.speed_limit - ego.v) / DT)
    }

    fn integrate_all(&mut self, phase: Phase) {
        let road = &self.cfg.road;
        let (stop, lane_width) = (road.stop_line, road.lane_width);
        let ego_lat = self.cfg.ego.lateral_speed;
        let bg_lat = self.cfg.traffic.lateral_speed;
        let mut ego_energy = None;
        for (i, veh) in self.vehicles.iter_mut().enumerate() {
            let is_ego = veh.kind == Kind::Ego;
            let (x0, v0) = (veh.x, veh.v);
            let (x, v, a) = integrate(x0, v0, self.accel[i], DT);
            veh.x = x;
            veh.v = v;
            veh.a = a;
            if let Some(t) = veh.target {
                let goal = lane_width * (t as f64 + 0.5);
                let dy = (if is_ego { ego_lat } else { bg_lat }) * DT;
                if (goal - veh.y).abs() <= dy {
                    veh.y = goal;
                    veh.lane = t;
                    veh.target = None;
                } else {
                    veh.y += dy * (goal - veh.y).signum();
                }
            }
            let entered_on_red = x0 < stop && x >= stop && phase == Phase::Red;
            if entered_on_red {
                self.red_light_entries += 1;
            }
            if is_ego {
                ego_energy = Some((x0, v0, x, v, a, entered_on_red));
            }
        }
        if let (Some(run), Some((x0, v0, x, v, a, red))) = (self.ego.as_mut(), ego_energy) {
            run.record_step(x0, v0, x, v, a, red);
        }
    }

    /// Pairs of vehicles that overlap in a lane (bumper gap < 0), into `out`.
    fn find_overlaps(&mut self, out: &mut Vec<(u32, u32)>) {
        let len = self.cfg.road.vehicle_length;
        out.clear();
        self.ahead.fill(None);
        // Vehicle i against the last one seen in `lane`, inlined at both calls: an iterator
        // over [lane, target], or a closure, cost a third of this pass.
        #[inline(always)]
        fn check(
            vehicles: &[Vehicle],
            ahead: &mut [Option<usize>],
            out: &mut Vec<(u32, u32)>,
            (i, lane, len): (usize, usize, f64),
        ) {
            if let Some(j) = ahead[lane] {
                let (me, o) = (&vehicles[i], &vehicles[j]);
                if o.x - len - me.x < 0.0 {
                    let pair = (o.id.min(me.id), o.id.max(me.id));
                    if !out.contains(&pair) {
                        out.push(pair);
                    }
                }
            }
            ahead[lane] = Some(i);
        }
        let (vehicles, ahead) = (&self.vehicles, &mut self.ahead);
        for (i, me) in vehicles.iter().enumerate() {
            check(vehicles, ahead, out, (i, me.lane, len));
            if let Some(t) = me.target {
                check(vehicles, ahead, out, (i, t, len));
            }
        }
    }

    fn count_collisions(&mut self) {
        let mut now = std::mem::take(&mut self.scratch_overlaps);
        self.find_overlaps(&mut now);
        for pair in &now {
            if !self.overlaps.contains(pair) {
                self.collisions += 1;
                if pair.0 == EGO_ID
                    && let Some(run) = self.ego.as_mut()
                {
                    run.collide();
                }
            }
        }
        // The old list becomes the next step's buffer: no allocation per step.
        self.scratch_overlaps = std::mem::replace(&mut self.overlaps, now);
    }

    fn remove_exited(&mut self) {
        let exit = self.cfg.road.exit;
        let gone = self.vehicles.iter().take_while(|v| v.x >= exit).count();
        if gone == 0 {
            return;
        }
        self.vehicles.drain(..gone);
    }
}

/// Restores the front-most-first order after a step. Vehicles seldom pass one another in
/// a step, so an insertion sort is linear here (a general sort took 9 % of a congested
/// sweep); being stable, it gives the order any stable sort by x would.
fn resort(vehicles: &mut [Vehicle]) {
    for i in 1..vehicles.len() {
        let mut j = i;
        while j > 0 && before(vehicles[j - 1].x, vehicles[j].x) {
            vehicles.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// `a.total_cmp(&b).is_lt()`, with the float comparison first: it decides every pair of
/// distinct numbers, and total_cmp's bit juggling was 6 % of a step.
fn before(a: f64, b: f64) -> bool {
    if a < b {
        true
    } else if a > b {
        false
    } else {
        a.total_cmp(&b).is_lt()
    }
}

/// Signal obedience, shared by background vehicles and the rule-driven ego: on yellow, a
/// vehicle that can stop at its comfortable deceleration before the line (`d` ahead) commits
/// to stopping and treats the line as a stopped leader; one that cannot (the yellow dilemma)
/// commits to going. The commitment holds through the yellow, so a vehicle never flips from
/// stopping to going. On red, every vehicle still before the line stops, so none ever enters
/// on red. Green, or a vehicle past the line, clears it.
pub fn signal_commit(
    commit: SignalCommit,
    phase: Phase,
    d: f64,
    stopping_distance: f64,
) -> SignalCommit {
    if d <= 0.0 {
        return SignalCommit::Undecided;
    }
    match (phase, commit) {
        (Phase::Green, _) => SignalCommit::Undecided,
        (Phase::Red, _) => SignalCommit::Stop,
        (Phase::Yellow, SignalCommit::Undecided) if stopping_distance <= d => SignalCommit::Stop,
        (Phase::Yellow, SignalCommit::Undecided) => SignalCommit::Go,
        (Phase::Yellow, c) => c,
    }
}

#[cfg(test)]
mod tests;
