//! The hybrid agent's 13 discrete actions (the paper's reduced action space): 0..=10 are the
//! longitudinal accelerations {1.0, 0.8, ..., -1.0} x a_max in the current lane, 11 and 12 a
//! change to the left / right lane at zero acceleration.

use std::fmt;

use crate::error::{Error, Result};
use crate::world::{EgoCommand, Side};

/// Number of discrete actions.
pub const ACTION_COUNT: usize = 13;
/// Number of longitudinal actions (indices 0..=10).
const LONGITUDINAL: u8 = 11;

/// One of the 13 actions, by index. Only valid indices can be held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Action(u8);

impl Action {
    /// Full acceleration (+1.0 a_max).
    pub const FULL_ACCEL: Action = Action(0);
    /// Keep the speed (0.0 a_max).
    pub const KEEP: Action = Action(5);
    /// Full braking (-1.0 a_max).
    pub const FULL_BRAKE: Action = Action(10);
    pub const LEFT: Action = Action(11);
    pub const RIGHT: Action = Action(12);

    /// Every action in index order.
    pub fn all() -> impl Iterator<Item = Action> {
        (0..ACTION_COUNT as u8).map(Action)
    }

    /// The action with this index, or None outside 0..13.
    pub fn from_index(index: usize) -> Option<Action> {
        (index < ACTION_COUNT).then_some(Action(index as u8))
    }

    /// Like [`Action::from_index`], as the library's error for user-supplied indices.
    pub fn try_from_index(index: usize) -> Result<Action> {
        Self::from_index(index).ok_or(Error::Action { index })
    }

    pub fn index(self) -> usize {
        usize::from(self.0)
    }

    /// The longitudinal acceleration as a fraction of a_max: 1.0, 0.8, ..., -1.0 for
    /// 0..=10, and 0 for the lane changes. Exact decimals (not 1.0 - 0.2 k) so that
    /// index 5 is exactly zero.
    pub fn accel_fraction(self) -> f64 {
        const FRACTIONS: [f64; LONGITUDINAL as usize] =
            [1.0, 0.8, 0.6, 0.4, 0.2, 0.0, -0.2, -0.4, -0.6, -0.8, -1.0];
        FRACTIONS.get(self.index()).copied().unwrap_or(0.0)
    }

    /// The acceleration action (0..=10) nearest to `fraction` of a_max (clamped to +-1;
    /// a non-finite fraction keeps the speed).
    pub fn nearest_accel(fraction: f64) -> Action {
        if !fraction.is_finite() {
            return Action::KEEP;
        }
        let k = ((1.0 - fraction.clamp(-1.0, 1.0)) * 5.0).round() as u8;
        Action(k.min(LONGITUDINAL - 1))
    }

    /// The action nearest to a driver's command for one physics step: its lane change,
    /// full braking for an emergency brake, else its acceleration rounded to the nearest
    /// of the 11 levels of `a_max`. How a baseline's decision becomes a demonstration.
    pub fn nearest(cmd: &EgoCommand, a_max: f64) -> Action {
        match cmd.lane_change {
            Some(Side::Left) => Action::LEFT,
            Some(Side::Right) => Action::RIGHT,
            None if cmd.emergency => Action::FULL_BRAKE,
            None => Action::nearest_accel(cmd.accel / a_max),
        }
    }

    /// The lane change this action asks for, if any.
    pub fn lateral(self) -> Option<Side> {
        match self.0 {
            11 => Some(Side::Left),
            12 => Some(Side::Right),
            _ => None,
        }
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.lateral() {
            Some(Side::Left) => write!(f, "left"),
            Some(Side::Right) => write!(f, "right"),
            None => write!(f, "{:+.1}a", self.accel_fraction()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirteen_actions_map_as_the_paper_lists_them() {
        assert_eq!(Action::all().count(), ACTION_COUNT);
        let fr: Vec<f64> = Action::all().map(Action::accel_fraction).collect();
        assert_eq!(fr[0], 1.0);
        assert_eq!(fr[5], 0.0);
        assert_eq!(fr[10], -1.0);
        assert!(
            fr[..11]
                .windows(2)
                .all(|w| (w[0] - w[1] - 0.2).abs() < 1e-12)
        );
        assert_eq!((fr[11], fr[12]), (0.0, 0.0));
        assert_eq!(Action::LEFT.lateral(), Some(Side::Left));
        assert_eq!(Action::RIGHT.lateral(), Some(Side::Right));
        assert!(Action::all().take(11).all(|a| a.lateral().is_none()));
    }

    #[test]
    fn a_command_maps_to_the_nearest_action() {
        let cmd = |accel, lane_change, emergency| EgoCommand {
            accel,
            lane_change,
            emergency,
        };
        for (accel, want) in [
            (3.0, 0),
            (9.0, 0),
            (0.0, 5),
            (0.29, 5),
            (-0.31, 6),
            (-1.2, 7),
            (-3.0, 10),
            (-50.0, 10),
            (f64::NAN, 5),
        ] {
            let got = Action::nearest(&cmd(accel, None, false), 3.0);
            assert_eq!(got.index(), want, "{accel}");
        }
        let left = Action::nearest(&cmd(1.0, Some(Side::Left), false), 3.0);
        let right = Action::nearest(&cmd(1.0, Some(Side::Right), true), 3.0);
        let brake = Action::nearest(&cmd(1.0, None, true), 3.0);
        assert_eq!(
            (left, right, brake),
            (Action::LEFT, Action::RIGHT, Action::FULL_BRAKE)
        );
    }

    #[test]
    fn indices_outside_the_space_are_rejected() {
        assert_eq!(Action::from_index(12), Some(Action::RIGHT));
        assert_eq!(Action::from_index(13), None);
        let err = Action::try_from_index(40).unwrap_err().to_string();
        assert!(err.contains("40") && err.contains("0..13"), "{err}");
    }
}
