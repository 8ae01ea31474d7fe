//! A sum tree over f64 priorities: O(log n) update and proportional sampling.

/// A complete binary tree whose leaves are the priorities and whose inner nodes hold the
/// sums of their children.
#[derive(Debug, Clone, PartialEq)]
pub struct SumTree {
    capacity: usize,
    /// `nodes[1]` is the root; leaves start at `nodes[leaf0]`.
    nodes: Vec<f64>,
    leaf0: usize,
}

impl SumTree {
    pub fn new(capacity: usize) -> Self {
        let leaf0 = capacity.max(1).next_power_of_two();
        Self {
            capacity,
            nodes: vec![0.0; 2 * leaf0],
            leaf0,
        }
    }

    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    pub fn get(&self, i: usize) -> f64 {
        self.nodes[self.leaf0 + i]
    }

    /// Sets leaf `i` to `p` (>= 0) and fixes the sums above it.
    pub fn set(&mut self, i: usize, p: f64) {
        debug_assert!(i < self.capacity && p >= 0.0);
        let mut n = self.leaf0 + i;
        self.nodes[n] = p;
        while n > 1 {
            n /= 2;
            self.nodes[n] = self.nodes[2 * n] + self.nodes[2 * n + 1];
        }
    }

    /// The leaf where the running sum of priorities passes `mass` (in [0, total)); a leaf
    /// is found with probability proportional to its priority.
    pub fn find(&self, mass: f64) -> usize {
        let mut n = 1;
        let mut mass = mass.max(0.0);
        while n < self.leaf0 {
            let left = self.nodes[2 * n];
            if mass < left || self.nodes[2 * n + 1] <= 0.0 {
                n *= 2;
            } else {
                mass -= left;
                n = 2 * n + 1;
            }
        }
        (n - self.leaf0).min(self.capacity.saturating_sub(1))
    }

    /// All leaves, in order (checkpoints).
    pub fn leaves(&self) -> &[f64] {
        &self.nodes[self.leaf0..self.leaf0 + self.capacity]
    }

    /// Rebuilds a tree from its leaves.
    pub fn from_leaves(leaves: &[f64]) -> Self {
        let mut t = Self::new(leaves.len());
        t.nodes[t.leaf0..t.leaf0 + leaves.len()].copy_from_slice(leaves);
        for n in (1..t.leaf0).rev() {
            t.nodes[n] = t.nodes[2 * n] + t.nodes[2 * n + 1];
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn sampling_follows_the_priorities_and_updates_move_it() {
        let mut t = SumTree::new(5);
        for (i, p) in [1.0, 0.0, 3.0, 4.0, 2.0].into_iter().enumerate() {
            t.set(i, p);
        }
        assert_eq!(t.total(), 10.0);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = 200_000;
        let mut counts = [0usize; 5];
        for _ in 0..n {
            counts[t.find(rng.random_range(0.0..t.total()))] += 1;
        }
        assert_eq!(counts[1], 0, "a zero priority is never drawn");
        for (i, want) in [0.1, 0.0, 0.3, 0.4, 0.2].into_iter().enumerate() {
            let got = counts[i] as f64 / n as f64;
            assert!((got - want).abs() < 0.01, "leaf {i}: {got} vs {want}");
        }
        t.set(3, 0.0);
        t.set(1, 4.0);
        assert_eq!(t.total(), 10.0);
        let mut counts = [0usize; 5];
        for _ in 0..n {
            counts[t.find(rng.random_range(0.0..t.total()))] += 1;
        }
        assert_eq!(counts[3], 0);
        assert!((counts[1] as f64 / n as f64 - 0.4).abs() < 0.01);
        assert_eq!(SumTree::from_leaves(t.leaves()), t);
    }

    #[test]
    fn boundaries_land_on_the_right_leaves() {
        let mut t = SumTree::new(3);
        t.set(0, 1.0);
        t.set(2, 1.0);
        assert_eq!(t.find(0.0), 0);
        assert_eq!(t.find(0.999), 0);
        assert_eq!(t.find(1.0), 2);
        // Mass at (or rounding past) the total still gives a leaf with priority.
        assert_eq!(t.find(2.0), 2);
        assert_eq!(t.find(5.0), 2);
    }
}
