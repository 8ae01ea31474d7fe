//! Background traffic: Poisson arrivals per lane and the R_lat lane-change draws.

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::VehicleType;

/// A uniform draw in [0, 1) from 64 random bits (53 bits of mantissa).
pub fn unit(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// SplitMix64's finaliser: a cheap, well-mixed hash of one word.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The lane-change draw r ~ U(0,1) of a vehicle in a given simulated second. Keyed by the
/// vehicle's own seed and the second, so a vehicle's draws do not depend on how many other
/// vehicles exist or in which order they are visited (the ego's policy cannot shift them).
pub fn lane_change_draw(vehicle_seed: u64, second: u64) -> f64 {
    unit(mix(vehicle_seed ^ mix(second)))
}

/// Which way a lane-change draw sends a vehicle with rate `r_lat`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// The paper's rule: r <= R_lat/2 left, r > 1 - R_lat/2 right, else keep the lane.
    pub fn from_draw(r: f64, r_lat: f64) -> Option<Side> {
        if r <= r_lat / 2.0 {
            Some(Side::Left)
        } else if r > 1.0 - r_lat / 2.0 {
            Some(Side::Right)
        } else {
            None
        }
    }

    /// The lane on this side of `lane`, if the road has one.
    pub fn of(self, lane: usize, lanes: usize) -> Option<usize> {
        match self {
            Side::Left => lane.checked_sub(1),
            Side::Right => (lane + 1 < lanes).then_some(lane + 1),
        }
    }
}

/// A vehicle that has arrived at the entry but may still be waiting for a gap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrival {
    pub kind: VehicleType,
    pub seed: u64,
}

/// One lane's Poisson arrival process. Arrival times and types depend only on the seed, so
/// every policy meets the same traffic; only the waiting for an entry gap depends on state.
#[derive(Debug, Clone)]
pub struct LaneArrivals {
    rng: ChaCha8Rng,
    /// Arrivals per second.
    rate: f64,
    /// Cumulative weights of the type mix, normalised to end at 1.
    cumulative: [f64; 5],
    next_time: f64,
    pub pending: VecDeque<Arrival>,
}

impl LaneArrivals {
    pub fn new(seed: u64, veh_per_hour: f64, type_mix: &[f64; 5]) -> Self {
        let total: f64 = type_mix.iter().sum();
        let mut cumulative = [0.0; 5];
        let mut acc = 0.0;
        for (c, w) in cumulative.iter_mut().zip(type_mix) {
            acc += w / total;
            *c = acc;
        }
        cumulative[4] = 1.0;
        let mut lane = Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            rate: veh_per_hour / 3600.0,
            cumulative,
            next_time: f64::INFINITY,
            pending: VecDeque::new(),
        };
        lane.next_time = lane.gap();
        lane
    }

    /// An exponential inter-arrival time (libm's log, for the same bits in wasm).
    fn gap(&mut self) -> f64 {
        if self.rate <= 0.0 {
            return f64::INFINITY;
        }
        -libm::log(1.0 - unit(self.rng.next_u64())) / self.rate
    }

    /// Moves every arrival due by time `t` into the pending queue.
    pub fn advance(&mut self, t: f64) {
        while self.next_time <= t {
            let u = unit(self.rng.next_u64());
            let kind = VehicleType::ALL[self.cumulative.iter().position(|&c| u < c).unwrap_or(4)];
            let seed = self.rng.next_u64();
            self.pending.push_back(Arrival { kind, seed });
            self.next_time += self.gap();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrivals_follow_the_demand_and_the_mix() {
        let mut lane = LaneArrivals::new(7, 360.0, &[1.0, 1.0, 1.0, 1.0, 1.0]);
        let hours = 50.0;
        lane.advance(hours * 3600.0);
        let n = lane.pending.len() as f64;
        // Poisson: mean 360 per hour, standard deviation sqrt(18000) ~ 134 over 50 h.
        assert!(
            (n - 360.0 * hours).abs() < 4.0 * (360.0 * hours).sqrt(),
            "n = {n}"
        );
        for t in VehicleType::ALL {
            let share = lane.pending.iter().filter(|a| a.kind == t).count() as f64 / n;
            assert!((share - 0.2).abs() < 0.02, "{t:?}: {share}");
        }
    }

    #[test]
    fn a_type_mix_can_exclude_types() {
        let mut lane = LaneArrivals::new(1, 3600.0, &[0.0, 0.0, 1.0, 0.0, 3.0]);
        lane.advance(3600.0);
        let c = lane
            .pending
            .iter()
            .filter(|a| a.kind == VehicleType::C)
            .count() as f64;
        let f = lane
            .pending
            .iter()
            .filter(|a| a.kind == VehicleType::F)
            .count() as f64;
        assert_eq!(c + f, lane.pending.len() as f64);
        assert!((f / (c + f) - 0.75).abs() < 0.03);
    }

    #[test]
    fn same_seed_same_arrivals_and_zero_demand_none() {
        let mut a = LaneArrivals::new(3, 500.0, &[1.0; 5]);
        let mut b = LaneArrivals::new(3, 500.0, &[1.0; 5]);
        a.advance(600.0);
        b.advance(600.0);
        assert_eq!(a.pending, b.pending);
        let mut z = LaneArrivals::new(3, 0.0, &[1.0; 5]);
        z.advance(1e6);
        assert!(z.pending.is_empty());
    }

    #[test]
    fn lane_change_draws_are_uniform_and_split_by_rate() {
        let n = 100_000u64;
        let (mut left, mut right) = (0, 0);
        for s in 0..n {
            match Side::from_draw(lane_change_draw(42, s), 0.3) {
                Some(Side::Left) => left += 1,
                Some(Side::Right) => right += 1,
                None => {}
            }
        }
        assert!((left as f64 / n as f64 - 0.15).abs() < 0.005);
        assert!((right as f64 / n as f64 - 0.15).abs() < 0.005);
        assert_eq!(Side::Left.of(0, 5), None);
        assert_eq!(Side::Right.of(4, 5), None);
        assert_eq!(Side::Right.of(2, 5), Some(3));
    }
}
