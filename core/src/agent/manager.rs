//! The decision manager: which driver has the ego at a physics step, in the spec's order of
//! precedence — (1) emergency brake, (2) stop-in-red, (3) start-in-green, then our addition
//! (3b) queue start, and (4) the learned policy's action.
//!
//! Every test here reads only the ego's [`Perception`], so the manager is a pure state
//! machine over what the ego senses; its memory is whether start-in-green or queue start is
//! running (each is entered on an event and held until released).
//!
//! Stop-in-red comes in two variants ([`StopRule`]): the paper's, and one that lets through
//! an ego whose arrival at its current speed falls after green (GBTPA's glide).

use serde::{Deserialize, Serialize};

use crate::baselines::idm::{emergency, idm_accel};
use crate::ego::sensors::Perception;
use crate::world::{Idm, Phase, STOPPED, SignalCommit};

/// Deceleration that sizes the W_SiR trigger area, m/s^2.
pub const TRIGGER_DECEL: f64 = 2.0;
/// Distance added to the trigger area, m.
pub const TRIGGER_MARGIN: f64 = 10.0;
/// Start-in-green starts only for an ego stopped at most this far before the stop line, m.
pub const START_RANGE: f64 = 60.0;
/// Start-in-green and queue start hand back to the learned policy at this speed, m/s.
pub const START_RELEASE_SPEED: f64 = 5.0;
/// Queue start: the ego standing or crawling below this, m/s (twice [`STOPPED`]: an ego
/// creeping at 0.502 m/s behind a stop-and-go queue never counted as stopped and crawled
/// for 160 s)...
pub const QUEUE_EGO_SPEED: f64 = 1.0;
/// ...follows a leader moving at least this fast, m/s...
pub const QUEUE_LEADER_SPEED: f64 = 1.0;
/// ...once the gap to it has opened to this, m (the guarded ego stands about 3 m behind)...
pub const QUEUE_GAP: f64 = 6.0;
/// ...and while it is still within this, m: an ego standing behind a queue, not one that
/// stopped on its own with a car somewhere ahead.
pub const QUEUE_REACH: f64 = 12.0;

/// [`StopRule::Arrival`] lets an ego through in red when, at its current speed, it reaches
/// the stop line at least this far short of it when green starts, m.
pub const ARRIVAL_MARGIN: f64 = 5.0;

/// Which egos stop-in-red takes over in red (in yellow both are the paper's).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StopRule {
    /// The paper's W_SiR: anywhere in the trigger area, however soon green comes.
    #[default]
    Paper,
    /// In red, only an ego that would reach the line before green plus [`ARRIVAL_MARGIN`]
    /// at its current speed; the one let through may not speed up into an earlier arrival
    /// ([`crate::agent::safety::red_glide_cap`]). GBTPA's C0S40 glide spends 2 s of red in
    /// the trigger area and crosses 1 s after green: the paper's rule brakes it to a stop.
    Arrival,
}

impl StopRule {
    pub const ALL: [StopRule; 2] = [StopRule::Paper, StopRule::Arrival];

    pub fn name(self) -> &'static str {
        match self {
            StopRule::Paper => "paper",
            StopRule::Arrival => "arrival",
        }
    }
}

impl std::str::FromStr for StopRule {
    type Err = crate::Error;

    /// `paper` or `arrival` (the names `ecodrive train --set stop_rule=` takes).
    fn from_str(s: &str) -> crate::Result<Self> {
        Self::ALL
            .into_iter()
            .find(|r| r.name() == s)
            .ok_or_else(|| crate::Error::range("stop_rule", s, "`paper` or `arrival`"))
    }
}

/// Which driver has the ego during one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// (1) d_f < v^2 / (2 eb) + 2 m: brake at the EB deceleration.
    Emergency,
    /// (2) W_SiR: IDM toward a stopped leader at the stop line.
    StopInRed,
    /// (3) Stopped near the line when the light turned green: IDM until moving.
    StartInGreen,
    /// (3b, an addition) Stopped while the leader pulls away: IDM until moving.
    QueueStart,
    /// (4) The learned policy's action.
    Learned,
}

impl Mode {
    pub const ALL: [Mode; 5] = [
        Mode::Emergency,
        Mode::StopInRed,
        Mode::StartInGreen,
        Mode::QueueStart,
        Mode::Learned,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Mode::Emergency => "emergency",
            Mode::StopInRed => "stop_in_red",
            Mode::StartInGreen => "start_in_green",
            Mode::QueueStart => "queue_start",
            Mode::Learned => "learned",
        }
    }
}

/// The far edge of the W_SiR trigger area before the stop line: v^2 / (2 * 2 m/s^2) + 10 m.
pub fn trigger_distance(v: f64) -> f64 {
    v * v / (2.0 * TRIGGER_DECEL) + TRIGGER_MARGIN
}

/// True when the ego reaches the stop line before red at its current speed: always in
/// green, when d_r <= v * (yellow left) in yellow, never in red.
pub fn clears_before_red(p: &Perception) -> bool {
    match p.phase {
        Phase::Green => true,
        Phase::Yellow => p.d_r <= p.v * p.remaining,
        Phase::Red => false,
    }
}

/// How far short of the stop line the ego is when green starts, if it holds its speed
/// through the rest of the red, m; None outside red.
pub fn red_slack(p: &Perception) -> Option<f64> {
    (p.phase == Phase::Red).then_some(p.d_r - p.v * p.remaining)
}

/// True when the ego, holding its speed, reaches the line after green with
/// [`ARRIVAL_MARGIN`] to spare: the egos [`StopRule::Arrival`] lets through.
pub fn arrives_after_green(p: &Perception) -> bool {
    red_slack(p).is_some_and(|slack| slack > ARRIVAL_MARGIN)
}

/// The Stop-in-Red warning: inside the trigger area (0 < d_r <= trigger distance), the phase
/// yellow or red, and the line not reachable before red at the current speed; under
/// [`StopRule::Arrival`], not for an ego that [`arrives_after_green`].
pub fn w_sir(p: &Perception, rule: StopRule) -> bool {
    p.d_r > 0.0
        && p.d_r <= trigger_distance(p.v)
        && p.phase != Phase::Green
        && !clears_before_red(p)
        && !(rule == StopRule::Arrival && arrives_after_green(p))
}

/// The queue-start trigger: the ego below [`QUEUE_EGO_SPEED`] before the line, its leader
/// moving away at [`QUEUE_LEADER_SPEED`] or more, the gap opened to [`QUEUE_GAP`] but not
/// past [`QUEUE_REACH`] (a departing leader passes through that window while the ego
/// stands).
pub fn leader_pulls_away(p: &Perception) -> bool {
    p.v < QUEUE_EGO_SPEED
        && p.d_r > 0.0
        && (QUEUE_GAP..=QUEUE_REACH).contains(&p.radar.d_f)
        && p.radar.v_f >= QUEUE_LEADER_SPEED
}

/// The decision manager's memory, whether rule (3b) runs at all, and which stop-in-red.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionManager {
    /// Queue start is part of the agent; off only to train as the agents before it were
    /// trained (`queue_start=false` in a training config).
    queue_rule: bool,
    /// A network trained under one stop rule drives under it (its manifest says which).
    stop_rule: StopRule,
    start_in_green: bool,
    queue_start: bool,
    last_phase: Option<Phase>,
}

impl Default for DecisionManager {
    fn default() -> Self {
        Self::with_queue_start(true)
    }
}

impl DecisionManager {
    pub fn new() -> Self {
        Self::default()
    }

    /// The manager with queue start on or off (the other rules always run).
    pub fn with_queue_start(on: bool) -> Self {
        Self {
            queue_rule: on,
            stop_rule: StopRule::Paper,
            start_in_green: false,
            queue_start: false,
            last_phase: None,
        }
    }

    /// The manager with this stop-in-red variant (the paper's in [`DecisionManager::new`]).
    pub fn with_stop_rule(self, stop_rule: StopRule) -> Self {
        Self { stop_rule, ..self }
    }

    /// The same rules with no memory of an episode.
    pub fn fresh(&self) -> Self {
        Self::with_queue_start(self.queue_rule).with_stop_rule(self.stop_rule)
    }

    /// Whether queue start runs.
    pub fn queue_rule(&self) -> bool {
        self.queue_rule
    }

    pub fn stop_rule(&self) -> StopRule {
        self.stop_rule
    }

    /// The mode for this physics step. Call it once per physics step, in order: the
    /// start-in-green rule needs to see the phase change to green.
    pub fn mode(&mut self, p: &Perception, eb_decel: f64) -> Mode {
        let turned_green =
            p.phase == Phase::Green && self.last_phase.is_some_and(|ph| ph != Phase::Green);
        self.last_phase = Some(p.phase);
        if turned_green && p.v < STOPPED && p.d_r > 0.0 && p.d_r <= START_RANGE {
            self.start_in_green = true;
        }
        // Both IDM starts end once the ego is moving or past the line.
        let started = p.v >= START_RELEASE_SPEED || p.d_r <= 0.0;
        if started || p.phase != Phase::Green {
            self.start_in_green = false;
        }
        if self.queue_rule && leader_pulls_away(p) {
            self.queue_start = true;
        }
        // Queue start also ends when the ego stops again behind a stopped leader (the queue
        // halted: the learned policy has the ego until the queue moves again).
        let halted = p.v < STOPPED && p.radar.v_f < STOPPED;
        if started || halted {
            self.queue_start = false;
        }
        if emergency(p, eb_decel) {
            Mode::Emergency
        } else if w_sir(p, self.stop_rule) {
            Mode::StopInRed
        } else if self.start_in_green {
            Mode::StartInGreen
        } else if self.queue_start {
            Mode::QueueStart
        } else {
            Mode::Learned
        }
    }

    /// True while start-in-green holds the ego (whether or not a higher rule overrides it).
    pub fn starting_in_green(&self) -> bool {
        self.start_in_green
    }
}

/// The longitudinal acceleration of the IDM-driven modes: toward the front vehicle and, in
/// stop-in-red and in queue start outside green, toward a stopped leader at the stop line.
/// None for the other modes.
pub fn rule_accel(mode: Mode, idm: &Idm, p: &Perception) -> Option<f64> {
    match mode {
        Mode::StopInRed => Some(idm_accel(idm, p, SignalCommit::Stop)),
        Mode::StartInGreen => Some(idm_accel(idm, p, SignalCommit::Undecided)),
        Mode::QueueStart => {
            let commit = match p.phase {
                Phase::Green => SignalCommit::Undecided,
                Phase::Yellow | Phase::Red => SignalCommit::Stop,
            };
            Some(idm_accel(idm, p, commit))
        }
        Mode::Emergency | Mode::Learned => None,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::ego::sensors::{RADAR_RANGE, Radar, Warnings};

    const LIMIT: f64 = 50.0 / 3.6;

    /// An ego alone on the road: v m/s, d_r m before the line, in `phase` with `remaining` s.
    pub(crate) fn perception(phase: Phase, remaining: f64, d_r: f64, v: f64) -> Perception {
        Perception {
            phase,
            remaining,
            radar: Radar {
                d_f: RADAR_RANGE,
                v_f: LIMIT,
                gap_left: RADAR_RANGE,
                gap_right: RADAR_RANGE,
                has_left: true,
                has_right: true,
            },
            warnings: Warnings::default(),
            d_r,
            v,
            a: 0.0,
            lane: 2,
        }
    }

    fn ego_idm() -> Idm {
        Idm::new(3.0, 3.0, 2.0, 1.5, LIMIT)
    }

    #[test]
    fn emergency_brake_has_precedence_over_everything() {
        let mut m = DecisionManager::new();
        // v = 10: threshold 100 / 10 + 2 = 12 m.
        let mut p = perception(Phase::Red, 30.0, 20.0, 10.0);
        p.radar.d_f = 11.9;
        assert!(w_sir(&p, StopRule::Paper));
        assert_eq!(m.mode(&p, 5.0), Mode::Emergency);
        p.radar.d_f = 12.0;
        assert_eq!(m.mode(&p, 5.0), Mode::StopInRed);
        let mut p = perception(Phase::Green, 10.0, 300.0, 10.0);
        p.radar.d_f = 11.0;
        assert_eq!(m.mode(&p, 5.0), Mode::Emergency);
    }

    #[test]
    fn stop_in_red_needs_the_trigger_area_a_red_or_yellow_light_and_no_way_through() {
        let mut m = DecisionManager::new();
        // v = 10: trigger distance 100 / 4 + 10 = 35 m.
        assert_eq!(trigger_distance(10.0), 35.0);
        let red = |d_r| perception(Phase::Red, 20.0, d_r, 10.0);
        assert_eq!(m.mode(&red(35.0), 5.0), Mode::StopInRed);
        assert_eq!(m.mode(&red(35.1), 5.0), Mode::Learned);
        assert_eq!(m.mode(&red(0.0), 5.0), Mode::Learned, "past the line");
        let green = perception(Phase::Green, 1.0, 30.0, 10.0);
        assert_eq!(m.mode(&green, 5.0), Mode::Learned);
        // Yellow with 2 s left: 20 m reachable at 10 m/s, 25 m not.
        let yellow = |d_r| perception(Phase::Yellow, 2.0, d_r, 10.0);
        assert_eq!(m.mode(&yellow(20.0), 5.0), Mode::Learned);
        assert_eq!(m.mode(&yellow(25.0), 5.0), Mode::StopInRed);
    }

    #[test]
    fn the_arrival_rule_lets_through_an_ego_that_reaches_the_line_after_green() {
        let mut paper = DecisionManager::new();
        let mut arrival = DecisionManager::new().with_stop_rule(StopRule::Arrival);
        // 10 m/s with 2 s of red left: 20 m covered by green; the trigger area is 35 m.
        let red = |d_r| perception(Phase::Red, 2.0, d_r, 10.0);
        assert_eq!(red_slack(&red(30.0)), Some(10.0));
        assert_eq!(paper.mode(&red(30.0), 5.0), Mode::StopInRed);
        assert_eq!(arrival.mode(&red(30.0), 5.0), Mode::Learned);
        // 5 m short at green is the margin itself: not enough.
        assert_eq!(arrival.mode(&red(25.0), 5.0), Mode::StopInRed);
        assert_eq!(arrival.mode(&red(25.1), 5.0), Mode::Learned);
        // Long before green every ego in the area is stopped, as by the paper's rule.
        let early = perception(Phase::Red, 30.0, 30.0, 10.0);
        assert_eq!(arrival.mode(&early, 5.0), Mode::StopInRed);
        // An ego standing far back is left to the policy; one at the line is not.
        let standing = |d_r| perception(Phase::Red, 30.0, d_r, 0.0);
        assert_eq!(arrival.mode(&standing(8.0), 5.0), Mode::Learned);
        assert_eq!(paper.mode(&standing(8.0), 5.0), Mode::StopInRed);
        assert_eq!(arrival.mode(&standing(4.0), 5.0), Mode::StopInRed);
        // Yellow is the paper's under both.
        let yellow = perception(Phase::Yellow, 2.0, 25.0, 10.0);
        assert_eq!(arrival.mode(&yellow, 5.0), Mode::StopInRed);
        assert_eq!(red_slack(&yellow), None);
        // The rule survives the episode's reset; it parses from its name, and only that.
        assert_eq!(arrival.fresh().stop_rule(), StopRule::Arrival);
        for rule in StopRule::ALL {
            assert_eq!(rule.name().parse::<StopRule>().unwrap(), rule);
        }
        let err = "Arrival".parse::<StopRule>().unwrap_err().to_string();
        assert!(
            err.contains("stop_rule") && err.contains("`paper` or `arrival`"),
            "{err}"
        );
    }

    #[test]
    fn stop_in_red_drives_idm_toward_the_stop_line() {
        let idm = ego_idm();
        let p = perception(Phase::Red, 20.0, 30.0, 10.0);
        let a = rule_accel(Mode::StopInRed, &idm, &p).unwrap();
        assert_eq!(a, idm.interact(10.0, 0.0, 30.0));
        assert!(a < -1.0, "brakes for the line: {a}");
        // A nearer front vehicle binds instead of the line.
        let mut q = p;
        q.radar.d_f = 15.0;
        q.radar.v_f = 0.0;
        assert_eq!(
            rule_accel(Mode::StopInRed, &idm, &q).unwrap(),
            idm.interact(10.0, 0.0, 15.0)
        );
        assert_eq!(rule_accel(Mode::Learned, &idm, &p), None);
    }

    #[test]
    fn start_in_green_starts_on_the_green_onset_and_ends_at_5_m_s() {
        let mut m = DecisionManager::new();
        let stopped_red = perception(Phase::Red, 0.02, 8.0, 0.0);
        assert_eq!(m.mode(&stopped_red, 5.0), Mode::StopInRed);
        let mut p = perception(Phase::Green, 20.0, 8.0, 0.0);
        assert_eq!(m.mode(&p, 5.0), Mode::StartInGreen);
        let idm = ego_idm();
        assert_eq!(
            rule_accel(Mode::StartInGreen, &idm, &p),
            Some(idm.free(0.0))
        );
        p.v = 4.9;
        p.d_r = 2.0;
        assert_eq!(m.mode(&p, 5.0), Mode::StartInGreen);
        p.v = 5.0;
        assert_eq!(m.mode(&p, 5.0), Mode::Learned);
        // Released for good: slowing again does not bring it back.
        p.v = 1.0;
        assert_eq!(m.mode(&p, 5.0), Mode::Learned);
    }

    /// A stopped ego 150 m before the line in red, its leader `gap` m ahead at `v_f` m/s.
    fn queued(gap: f64, v_f: f64) -> Perception {
        let mut p = perception(Phase::Red, 30.0, 150.0, 0.0);
        p.radar.d_f = gap;
        p.radar.v_f = v_f;
        p
    }

    #[test]
    fn queue_start_follows_a_leader_pulling_away_and_only_then() {
        // Standing behind a stopped leader, a creeping one, a close one or none: the
        // learned policy keeps the ego.
        for (gap, v_f) in [
            (3.0, 0.0),
            (10.0, 0.9),
            (5.9, 2.0),
            (12.1, 2.0),
            (RADAR_RANGE, LIMIT),
        ] {
            let mut m = DecisionManager::new();
            assert_eq!(m.mode(&queued(gap, v_f), 5.0), Mode::Learned, "{gap} {v_f}");
        }
        let p = queued(6.0, 1.0);
        let mut off = DecisionManager::with_queue_start(false);
        assert_eq!(off.mode(&p, 5.0), Mode::Learned, "the rule switched off");
        let mut m = DecisionManager::new();
        assert_eq!(m.mode(&p, 5.0), Mode::QueueStart);
        // A crawling ego counts as standing in the queue, a rolling one does not.
        for (v, mode) in [(0.9, Mode::QueueStart), (1.0, Mode::Learned)] {
            let mut crawling = p;
            crawling.v = v;
            assert_eq!(DecisionManager::new().mode(&crawling, 5.0), mode, "{v}");
        }
        // IDM toward the leader, and toward the stop line outside green.
        let idm = ego_idm();
        let a = rule_accel(Mode::QueueStart, &idm, &p).unwrap();
        assert_eq!(a, idm.interact(0.0, 1.0, 6.0));
        assert!(a > 0.0, "pulls up behind the leader: {a}");
        let mut near = queued(30.0, 3.0);
        near.d_r = 20.0;
        assert_eq!(
            rule_accel(Mode::QueueStart, &idm, &near),
            Some(idm.interact(0.0, 0.0, 20.0))
        );
        near.phase = Phase::Green;
        assert_eq!(
            rule_accel(Mode::QueueStart, &idm, &near),
            Some(idm.interact(0.0, 3.0, 30.0))
        );
        // Held while rolling behind it, whatever the leader does, until 5 m/s...
        let mut rolling = queued(20.0, 0.0);
        rolling.v = 3.0;
        assert_eq!(m.mode(&rolling, 5.0), Mode::QueueStart);
        rolling.v = 5.0;
        assert_eq!(m.mode(&rolling, 5.0), Mode::Learned);
        rolling.v = 3.0;
        assert_eq!(m.mode(&rolling, 5.0), Mode::Learned, "released for good");
        // ...or until the queue halts again, or the line is passed.
        let mut m = DecisionManager::new();
        m.mode(&queued(6.0, 1.0), 5.0);
        assert_eq!(m.mode(&queued(3.0, 0.0), 5.0), Mode::Learned);
        let mut m = DecisionManager::new();
        m.mode(&queued(6.0, 1.0), 5.0);
        let mut past = queued(20.0, 2.0);
        (past.d_r, past.v) = (0.0, 1.0);
        assert_eq!(m.mode(&past, 5.0), Mode::Learned);
    }

    #[test]
    fn the_light_and_the_brake_rules_outrank_queue_start() {
        let mut m = DecisionManager::new();
        // 8 m before the line in red: inside the trigger area, stop-in-red drives.
        let mut p = queued(8.0, 3.0);
        p.d_r = 8.0;
        assert_eq!(m.mode(&p, 5.0), Mode::StopInRed);
        let mut p = queued(6.0, 1.0);
        p.v = 0.4;
        p.radar.d_f = 2.0;
        assert_eq!(m.mode(&p, 5.0), Mode::Emergency);
    }

    #[test]
    fn start_in_green_ends_past_the_line_and_needs_a_stopped_ego_near_it() {
        let mut m = DecisionManager::new();
        m.mode(&perception(Phase::Red, 0.02, 3.0, 0.0), 5.0);
        assert_eq!(
            m.mode(&perception(Phase::Green, 20.0, 3.0, 0.0), 5.0),
            Mode::StartInGreen
        );
        assert_eq!(
            m.mode(&perception(Phase::Green, 19.0, 0.0, 3.0), 5.0),
            Mode::Learned
        );
        // Too far from the line, or still rolling, at the onset: the learned policy drives.
        for (d_r, v) in [(60.5, 0.0), (30.0, 0.6)] {
            let mut m = DecisionManager::new();
            m.mode(&perception(Phase::Red, 0.02, d_r, v), 5.0);
            assert_eq!(
                m.mode(&perception(Phase::Green, 20.0, d_r, v), 5.0),
                Mode::Learned,
                "d_r {d_r} v {v}"
            );
        }
        // Stopped in green without having seen the onset: not a start.
        let mut m = DecisionManager::new();
        assert_eq!(
            m.mode(&perception(Phase::Green, 15.0, 30.0, 0.0), 5.0),
            Mode::Learned
        );
    }
}
