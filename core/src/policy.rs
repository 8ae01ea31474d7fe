//! The one interface every ego driver implements: IDM, GBTPA, and the hybrid agent around
//! any action source, so evaluation, training and the page treat them alike.

use crate::error::Result;
use crate::world::{EgoCommand, World};

/// A driver of the ego.
pub trait Policy {
    /// Short name used in tables and file names (`idm`, `graph`, `hrl`).
    fn name(&self) -> &'static str;

    /// The ego's command for the next physics step. Called once per physics step while the
    /// ego is on the road; a policy that decides less often holds its last decision. An
    /// error (a trained network that fails or does not fit the world) ends the run.
    fn act(&mut self, world: &World) -> Result<EgoCommand>;
}

/// Runs one episode: steps `world` with `policy` driving the ego until the ego's run ends
/// (exit, collision or time limit), calling `observe` after every step; stops at the
/// policy's first error.
pub fn run_episode(
    world: &mut World,
    policy: &mut dyn Policy,
    mut observe: impl FnMut(&World),
) -> Result<()> {
    while world.ego_run().is_none_or(|r| !r.done()) {
        step_with(world, policy)?;
        observe(world);
        if world.ego_entry_step().is_none() {
            break;
        }
    }
    Ok(())
}

/// One physics step of an episode: `policy` drives the ego while it is on the road, the
/// ego coasts on a default command otherwise. [`run_episode`] is a loop of these; the page
/// calls it directly to run several episodes in lockstep with the same results.
pub fn step_with(world: &mut World, policy: &mut dyn Policy) -> Result<()> {
    let cmd = if ego_drives(world) {
        policy.act(world)?
    } else {
        EgoCommand::default()
    };
    world.step(&cmd);
    Ok(())
}

/// Whether the policy drives the ego in the step about to run: from its entry, while it is
/// on the road (the lockstep evaluation asks the same as [`step_with`]).
pub fn ego_drives(world: &World) -> bool {
    let entry = world.ego_entry_step().unwrap_or(0);
    world.step_count() >= entry && world.ego_vehicle().is_some()
}
