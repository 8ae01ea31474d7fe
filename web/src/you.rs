//! "Drive it yourself": a fourth ego whose pedal and indicator are the keyboard. It gets
//! no rules and no safety net — what it does is scored exactly like the agents.

use std::cell::Cell;
use std::rc::Rc;

use ecodrive_core::Policy;
use ecodrive_core::world::{EgoCommand, Side, World};

/// What the keys ask for now.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pedals {
    /// Pedal in [-1, 1]: +1 full acceleration, -1 full braking, 0 hold the speed.
    pub pedal: f64,
    /// A lane change asked for and not yet started.
    pub lane_change: Option<Side>,
}

/// The keyboard-driven ego. The page writes [`Pedals`] through the shared cell between
/// steps; the session reads them at every physics step.
#[derive(Debug, Clone, Default)]
pub struct KeyboardDriver {
    pedals: Rc<Cell<Pedals>>,
}

impl KeyboardDriver {
    /// A driver and the cell its keys go into.
    pub fn new() -> (Self, Rc<Cell<Pedals>>) {
        let d = Self::default();
        let cell = d.pedals.clone();
        (d, cell)
    }
}

impl Policy for KeyboardDriver {
    fn name(&self) -> &'static str {
        "you"
    }

    fn act(&mut self, world: &World) -> ecodrive_core::Result<EgoCommand> {
        let mut p = self.pedals.get();
        let lane_change = p.lane_change.take();
        self.pedals.set(p);
        let pedal = if p.pedal.is_finite() {
            p.pedal.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        Ok(EgoCommand {
            accel: pedal * world.config().ego.max_accel,
            lane_change,
            emergency: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::Comparison;
    use ecodrive_core::{Scenario, WorldConfig};

    #[test]
    fn keys_drive_the_ego_and_a_lane_change_is_asked_once() {
        let cfg = WorldConfig::default();
        let (driver, keys) = KeyboardDriver::new();
        let scenario: Scenario = "C0S30".parse().unwrap();
        let mut s =
            Comparison::new(&cfg, scenario, 1, vec![("You".into(), Box::new(driver))]).unwrap();
        s.step(2).unwrap();
        let v0 = s.runs()[0].world().ego_vehicle().unwrap().v;
        keys.set(Pedals {
            pedal: -1.0,
            lane_change: Some(Side::Left),
        });
        s.step(25).unwrap();
        let run = s.runs()[0].world().ego_run().unwrap();
        assert_eq!(run.lane_changes, 1);
        assert!(keys.get().lane_change.is_none());
        // During the lane change the ego holds its speed; after it, the brake bites.
        s.step(100).unwrap();
        let v1 = s.runs()[0].world().ego_vehicle().unwrap().v;
        assert!(v1 < v0 - 1.0, "{v0} -> {v1}");
    }
}
