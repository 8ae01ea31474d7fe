//! Gap acceptance: whether a vehicle may appear in a lane, by changing into it or by
//! entering the road, next to the vehicles that occupy it (those moving into it included).

use super::neighbours::{Lanes, Place, nearest_ahead, neighbours};
use super::{Idm, Vehicle};

/// A follower that is not on the road yet: the ego before its entry, counted as if it were
/// already driving toward the entry at its entry speed, so that background vehicles do not
/// change into its lane just ahead of where it will appear.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approaching {
    pub lane: usize,
    /// Front bumper, m (negative: before the entry).
    pub x: f64,
    pub v: f64,
    /// The IDM it is judged by as a follower (the ego's own).
    pub idm: Idm,
}

/// How close (m) a follower may come while braking to its leader's speed.
const MARGIN: f64 = 1.0;

/// True when a follower at `v_back`, `gap` metres behind a leader at `v_front`, has at least
/// `min_gap` and matches speeds braking at `b` before closing to [`MARGIN`]: closing at dv
/// over a gap g needs dv^2 / (2 (g - margin)) of braking.
fn can_follow(gap: f64, v_back: f64, v_front: f64, b: f64, min_gap: f64) -> bool {
    let dv = v_back - v_front;
    gap >= min_gap && (dv <= 0.0 || dv * dv <= 2.0 * b * (gap - MARGIN))
}

/// [`can_follow`] for a follower driving `idm`, and its IDM would not brake harder than its
/// b behind the leader (MOBIL's safety criterion). The kinematic test alone let a car cut
/// in 9 m ahead of one 5 m/s faster (1.4 m/s^2 to match speeds), to which the follower's
/// IDM answered with -56 m/s^2, and the ego 5 m behind that follower could not stop.
fn safe_behind(idm: &Idm, gap: f64, v_back: f64, v_front: f64, min_gap: f64) -> bool {
    can_follow(gap, v_back, v_front, idm.b, min_gap) && idm.interact(v_back, v_front, gap) >= -idm.b
}

/// The smaller of the bumper gaps to the new leader and the new follower that vehicle `i`
/// would have in `lane` (negative when it overlaps someone there).
pub fn gaps_in_lane(vehicles: &[Vehicle], i: usize, lane: usize, len: f64) -> f64 {
    let n = neighbours(vehicles, Lanes::one(lane), Place::Vehicle(i));
    let me = &vehicles[i];
    let ahead = n
        .ahead
        .map_or(f64::INFINITY, |j| vehicles[j].x - len - me.x);
    let behind = n
        .behind
        .map_or(f64::INFINITY, |j| me.x - len - vehicles[j].x);
    ahead.min(behind)
}

/// Gap acceptance of a background lane change: both new gaps at least s0 + 2 m (the spec),
/// and neither the changer behind its new leader nor the new follower behind the changer
/// needs more than its comfortable deceleration b to match speeds before closing the gap
/// to 1 m, nor would brake harder than b by its IDM ([`safe_behind`]). Without these a car
/// could cut in a few metres ahead of a much faster follower, a collision no follower
/// braking at 5 m/s^2 can avoid. With no follower
/// on the road in `lane`, an `approaching` one there (the ego before its entry) is the
/// follower, like any other.
pub fn lane_change_acceptable(
    vehicles: &[Vehicle],
    i: usize,
    lane: usize,
    len: f64,
    approaching: Option<Approaching>,
) -> bool {
    let me = &vehicles[i];
    let min_gap = me.idm.s0 + 2.0;
    let n = neighbours(vehicles, Lanes::one(lane), Place::Vehicle(i));
    let leader_ok = n
        .ahead
        .map(|j| &vehicles[j])
        .is_none_or(|o| safe_behind(&me.idm, o.x - len - me.x, me.v, o.v, min_gap));
    let follower_ok = match n.behind.map(|j| &vehicles[j]) {
        Some(o) => safe_behind(&o.idm, me.x - len - o.x, o.v, me.v, min_gap),
        None => approaching
            .filter(|f| f.lane == lane)
            .is_none_or(|f| safe_behind(&f.idm, me.x - len - f.x, f.v, me.v, min_gap)),
    };
    leader_ok && follower_ok
}

/// True when a vehicle driving `idm` can enter `lane` at x = 0 at speed `v`: the nearest
/// vehicle ahead occupying the lane, one changing into it included, is at least s0 + 2 m
/// away and the entrant can match its speed braking at b, the lane-change rule's test.
pub fn entry_acceptable(vehicles: &[Vehicle], lane: usize, v: f64, idm: &Idm, len: f64) -> bool {
    nearest_ahead(vehicles, Lanes::one(lane), Place::At(0.0))
        .map(|j| &vehicles[j])
        .is_none_or(|o| can_follow(o.x - len, v, o.v, idm.b, idm.s0 + 2.0))
}
