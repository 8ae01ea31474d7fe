//! The one search for a lane's neighbours: among the vehicles occupying a lane (driving in
//! it, or moving into or out of it during a change), the nearest ahead of and behind a place
//! on the road. Leaders, radar gaps, lane-change gaps, entry gaps and the ego's lane rule
//! all ask this one question.

use super::Vehicle;

/// Where a search stands in the vehicle list (sorted front-most first).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Place {
    /// Vehicle `i` of the list: the vehicles before it are ahead, those after it behind (so
    /// a tie in x is broken by the list's order, as the world's step does).
    Vehicle(usize),
    /// A point x on the road no listed vehicle stands for (an entry): vehicles at x or
    /// beyond are ahead, the others behind.
    At(f64),
}

/// The lanes a search looks in: one lane, or both lanes of a vehicle changing lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lanes {
    lane: usize,
    also: Option<usize>,
}

impl Lanes {
    pub fn one(lane: usize) -> Self {
        Self { lane, also: None }
    }

    /// Every lane `v` occupies: its own and, during a change, the one it moves into.
    pub fn of(v: &Vehicle) -> Self {
        Self {
            lane: v.lane,
            also: v.target,
        }
    }

    /// True when `o` occupies one of these lanes.
    pub fn hold(self, o: &Vehicle) -> bool {
        o.in_lane(self.lane) || self.also.is_some_and(|t| o.in_lane(t))
    }
}

/// Indices (into the searched list) of the nearest neighbours ahead and behind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Neighbours {
    pub ahead: Option<usize>,
    pub behind: Option<usize>,
}

/// The split of the list at `place`: (end of the vehicles ahead, start of those behind).
fn split(vehicles: &[Vehicle], place: Place) -> (usize, usize) {
    match place {
        Place::Vehicle(i) => (i, i + 1),
        Place::At(x) => {
            let k = vehicles.partition_point(|o| o.x >= x);
            (k, k)
        }
    }
}

/// The nearest vehicle ahead of `place` occupying any of `lanes`.
pub fn nearest_ahead(vehicles: &[Vehicle], lanes: Lanes, place: Place) -> Option<usize> {
    let (end, _) = split(vehicles, place);
    vehicles[..end].iter().rposition(|o| lanes.hold(o))
}

/// The nearest vehicle behind `place` occupying any of `lanes`.
pub fn nearest_behind(vehicles: &[Vehicle], lanes: Lanes, place: Place) -> Option<usize> {
    let (_, start) = split(vehicles, place);
    let k = vehicles.get(start..)?.iter().position(|o| lanes.hold(o))?;
    Some(start + k)
}

/// Both neighbours of `place` in `lanes`.
pub fn neighbours(vehicles: &[Vehicle], lanes: Lanes, place: Place) -> Neighbours {
    Neighbours {
        ahead: nearest_ahead(vehicles, lanes, place),
        behind: nearest_behind(vehicles, lanes, place),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Idm, Kind, Placement, VehicleType};

    /// Vehicles as (lane, target, x), listed front-most first as the world keeps them.
    fn road(cars: &[(usize, Option<usize>, f64)]) -> Vec<Vehicle> {
        let idm = Idm::new(3.0, 5.0, 2.0, 1.5, 13.0);
        cars.iter()
            .enumerate()
            .map(|(k, &(lane, target, x))| {
                let at = Placement { lane, x, v: 10.0 };
                let kind = Kind::Background(VehicleType::C);
                let mut v = Vehicle::new(k as u32 + 1, kind, idm, 0.0, 0, at, 3.5);
                v.target = target;
                v
            })
            .collect()
    }

    #[test]
    fn a_car_moving_into_the_lane_is_a_neighbour_there() {
        // 0: lane 1 -> 2 at 80 m; 1: lane 3 at 60 m; 2: lane 2 at 40 m; 3: lane 1 at 20 m.
        let cars = road(&[
            (1, Some(2), 80.0),
            (3, None, 60.0),
            (2, None, 40.0),
            (1, None, 20.0),
        ]);
        let n = neighbours(&cars, Lanes::one(2), Place::Vehicle(2));
        assert_eq!(
            n,
            Neighbours {
                ahead: Some(0),
                behind: None
            }
        );
        // From the entry, the changer is the nearest ahead in lane 2 once the lane-2 car has
        // gone; in lane 1 the rear-most car is.
        assert_eq!(nearest_ahead(&cars, Lanes::one(2), Place::At(0.0)), Some(2));
        assert_eq!(
            nearest_ahead(&cars[..2], Lanes::one(2), Place::At(0.0)),
            Some(0)
        );
        assert_eq!(nearest_ahead(&cars, Lanes::one(1), Place::At(0.0)), Some(3));
        // A point between cars splits the list by x.
        let n = neighbours(&cars, Lanes::one(1), Place::At(50.0));
        assert_eq!(
            n,
            Neighbours {
                ahead: Some(0),
                behind: Some(3)
            }
        );
    }

    #[test]
    fn a_changing_car_searches_both_its_lanes() {
        let cars = road(&[(3, None, 90.0), (2, None, 70.0), (2, Some(3), 50.0)]);
        let both = Lanes::of(&cars[2]);
        assert_eq!(nearest_ahead(&cars, both, Place::Vehicle(2)), Some(1));
        assert_eq!(
            nearest_ahead(&cars, Lanes::one(3), Place::Vehicle(2)),
            Some(0)
        );
        assert_eq!(nearest_behind(&cars, both, Place::Vehicle(0)), Some(1));
        assert_eq!(
            nearest_behind(&cars, Lanes::one(3), Place::Vehicle(0)),
            Some(2)
        );
        assert_eq!(nearest_behind(&cars, both, Place::Vehicle(2)), None);
        assert_eq!(neighbours(&[], both, Place::At(0.0)), Neighbours::default());
    }
}
