//! Many episodes of the hybrid agent stepped together, one physics step each per round, so
//! that the decisions due in a round go to the action source in one call (one batched
//! forward pass of the network instead of one per decision).
//!
//! Decisions of different runs need not coincide: each run's [`Observer`] keeps its own
//! decision clock (from the run's first step on the road), and runs end at different
//! steps. A round therefore steps every run that is still going: those at a decision hand
//! in their observation, one [`BatchSource::pick_all`] answers them, and each run then
//! commands and steps its own world. Every run does exactly what [`run_episode`] does with
//! a [`HybridAgent`](super::HybridAgent) on the same world, so when the source answers
//! each observation as it would alone, each run's world is bit for bit the one-at-a-time
//! run's (the test below; the evaluation's lockstep test checks it with the network).
//!
//! [`run_episode`]: crate::policy::run_episode

use super::action::Action;
use super::hybrid::Pilot;
use super::manager::{DecisionManager, Mode};
use super::obs::{Obs, Observer};
use super::source::BatchSource;
use crate::ego::sensors::Perception;
use crate::error::{Error, Result};
use crate::policy::ego_drives;
use crate::world::{EgoCommand, World};

/// One run: its world, its agent without a source, and the caller's name for it.
struct Run<T> {
    tag: T,
    world: World,
    pilot: Pilot,
    over: bool,
    /// The latest decision's action is not picked yet (see [`Run::begin`]).
    unpicked: Option<Unpicked>,
}

/// Where an unpicked decision stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Unpicked {
    /// Its first step is about to run: the action, with its lane change, starts now.
    FirstStep,
    /// Its first steps ran in rule modes: the action holds from the step it is picked
    /// on, its lane change dropped (as the rules drop it).
    Later,
}

impl<T> Run<T> {
    /// A run whose pilot starts as `pilot` (fresh, with the source's rules).
    fn new(tag: T, world: World, pilot: &Pilot) -> Self {
        Self {
            tag,
            over: finished(&world),
            world,
            pilot: pilot.clone(),
            unpicked: None,
        }
    }

    /// The start of a physics step (as `step_with` and `HybridAgent::act`): the command,
    /// or the perception and mode to command in once the action is in. The action is
    /// picked lazily: only in the first step of a decision that the learned policy drives
    /// (a step in a rule mode ignores it), so a decision spent wholly under the rules (one
    /// in ten of a stress sweep's) costs no forward pass, with the commands unchanged.
    fn begin(&mut self) -> Result<std::result::Result<EgoCommand, (Perception, Mode)>> {
        if !ego_drives(&self.world) {
            return Ok(Ok(EgoCommand::default()));
        }
        let Some((p, decides)) = self.pilot.perceive(&self.world)? else {
            return Ok(Ok(EgoCommand::default()));
        };
        if decides {
            self.unpicked = Some(Unpicked::FirstStep);
        }
        let mode = self.pilot.mode(&self.world, &p);
        if self.unpicked.is_some() {
            if mode == Mode::Learned {
                return Ok(Err((p, mode)));
            }
            self.unpicked = Some(Unpicked::Later);
        }
        Ok(Ok(self.pilot.command_in(mode, &self.world, &p).cmd))
    }

    /// The step's command once its pending decision's action is in.
    fn picked(&mut self, action: Action, mode: Mode, p: &Perception) -> EgoCommand {
        match self.unpicked.take() {
            Some(Unpicked::FirstStep) => self.pilot.decide(action),
            _ => self.pilot.decide_late(action),
        }
        self.pilot.command_in(mode, &self.world, p).cmd
    }

    /// The physics step, and whether the run is over after it (as `run_episode` stops).
    fn step(&mut self, cmd: &EgoCommand) {
        self.world.step(cmd);
        self.over = self.world.ego_entry_step().is_none() || finished(&self.world);
    }
}

/// `run_episode`'s end: the ego's run is done.
fn finished(world: &World) -> bool {
    world.ego_run().is_some_and(|r| r.done())
}

/// Runs every world's episode to its end with hybrid agents that share `source`, and
/// returns the worlds as they end, in the order given; `ended(i)` is called when run i
/// ends (a progress bar). The first error (of any run, or of the source) ends them all.
pub fn run_lockstep<S: BatchSource>(
    source: &mut S,
    worlds: Vec<World>,
    mut ended: impl FnMut(usize),
) -> Result<Vec<World>> {
    let width = worlds.len();
    let mut out: Vec<Option<World>> = vec![None; width];
    let mut given = worlds.into_iter().enumerate();
    run_lockstep_fed(
        source,
        width,
        || Ok(given.next()),
        |i, world| {
            ended(i);
            out[i] = Some(world);
            Ok(())
        },
    )?;
    out.into_iter()
        .map(|w| w.ok_or_else(|| Error::Env("a lockstep run did not end".into())))
        .collect()
}

/// Runs episodes as [`run_lockstep`] does, up to `width` of them at a time, taking the
/// next world from `next` (None: there are no more) whenever fewer are going, and handing
/// each run to `ended` with its tag as it ends. A run's result does not depend on the runs
/// beside it, so a long sweep keeps its batches full (and every thread that runs one of
/// these busy) until the last worlds are handed in. The first error of `next`, `ended`, a
/// run or the source ends them all.
pub fn run_lockstep_fed<S: BatchSource, T, E: From<Error>>(
    source: &mut S,
    width: usize,
    mut next: impl FnMut() -> std::result::Result<Option<(T, World)>, E>,
    mut ended: impl FnMut(T, World) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    let observer = Observer::new(source.trained_scaling(), source.uses_camera())
        .deciding_every(source.trained_decision_every());
    let rules = DecisionManager::new().with_stop_rule(source.trained_stop_rule());
    let pilot = Pilot::new(observer).with_rules(rules);
    let width = width.max(1);
    let trained_every = source.trained_decision_every();
    let mut runs: Vec<Run<T>> = Vec::with_capacity(width);
    let mut more = true;
    let mut deciding: Vec<(usize, (Perception, Mode))> = Vec::new();
    // A world taken in but waiting for its round (see below).
    let mut waiting: Option<(T, World)> = None;
    let mut round = 0u64;
    loop {
        while more && runs.len() < width {
            let taken = match waiting.take() {
                Some(w) => Some(w),
                None => next()?,
            };
            let Some((tag, world)) = taken else {
                more = false;
                break;
            };
            // A world handed in at the ego's entry decides at once and then every `every`
            // steps: started only on rounds that are multiples of `every`, all such runs
            // decide in the same rounds, so a batch holds every run rather than one in
            // `every` (results do not depend on it).
            let every = trained_every.unwrap_or(world.config().ego.decision_every as u64);
            if !round.is_multiple_of(every.max(1)) {
                waiting = Some((tag, world));
                break;
            }
            let run = Run::new(tag, world, &pilot);
            if run.over {
                ended(run.tag, run.world)?;
            } else {
                runs.push(run);
            }
        }
        if runs.is_empty() && waiting.is_none() {
            return Ok(());
        }
        deciding.clear();
        for (i, run) in runs.iter_mut().enumerate() {
            match run.begin()? {
                Ok(cmd) => run.step(&cmd),
                Err(p) => deciding.push((i, p)),
            }
        }
        if !deciding.is_empty() {
            let obs = deciding
                .iter()
                .map(|(i, _)| runs[*i].pilot.obs())
                .collect::<Result<Vec<&Obs>>>()?;
            let actions = source.pick_all(&obs)?;
            if actions.len() != deciding.len() {
                return Err(Error::Env(format!(
                    "the batch source answered {} of {} decisions",
                    actions.len(),
                    deciding.len()
                ))
                .into());
            }
            for ((i, (p, mode)), action) in deciding.drain(..).zip(actions) {
                let run = &mut runs[i];
                let cmd = run.picked(action, mode, &p);
                run.step(&cmd);
            }
        }
        // The runs that ended this round leave; the order of the others does not matter.
        let mut i = 0;
        while i < runs.len() {
            if runs[i].over {
                let run = runs.swap_remove(i);
                ended(run.tag, run.world)?;
            } else {
                i += 1;
            }
        }
        round += 1;
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::agent::action::{ACTION_COUNT, Action};
    use crate::agent::hybrid::HybridAgent;
    use crate::config::WorldConfig;
    use crate::digest::Digest;
    use crate::policy::run_episode;
    use crate::scenario::Scenario;

    /// An action that depends on the whole observation, so that answers given to the
    /// wrong run would show.
    fn hashed(obs: &Obs) -> Action {
        let mut d = Digest::default();
        for x in obs.vectors.iter().flatten() {
            d.u64(u64::from(x.to_bits()));
        }
        Action::try_from_index((d.value() % ACTION_COUNT as u64) as usize).expect("in range")
    }

    #[derive(Default)]
    struct Hashed {
        calls: usize,
        largest: usize,
        /// Observations answered, over all calls.
        answered: usize,
    }

    impl BatchSource for Hashed {
        fn pick_all(&mut self, obs: &[&Obs]) -> Result<Vec<Action>> {
            self.calls += 1;
            self.answered += obs.len();
            self.largest = self.largest.max(obs.len());
            Ok(obs.iter().map(|o| hashed(o)).collect())
        }
    }

    fn world(scenario: &str, seed: u64) -> World {
        let scenario: Scenario = scenario.parse().expect("a scenario");
        let cfg = WorldConfig::default();
        World::new(
            &cfg,
            Some(scenario.entry()),
            &mut ChaCha8Rng::seed_from_u64(seed),
        )
        .expect("a world")
    }

    fn fingerprint(world: &World) -> (u64, String) {
        let mut d = Digest::default();
        d.world_rows(world);
        let run = world.ego_run().expect("the ego entered");
        (
            world.step_count(),
            format!("{:?} {}", run.metrics(), d.hex()),
        )
    }

    /// Runs of different lengths and decision clocks (entries at different steps, one run
    /// started before warm-up and one mid-way) end in the worlds the one-at-a-time runs
    /// end in, bit for bit, and decisions were answered together.
    #[test]
    fn lockstep_runs_end_in_the_worlds_of_runs_made_one_at_a_time() {
        let mut worlds = vec![
            world("C30S20", 1),
            world("C50S10", 2),
            world("C0S50", 3),
            world("C12.5S33.3", 4),
        ];
        // Start one run a few steps into its episode: its decisions fall between the others'.
        let entry = worlds[1].ego_entry_step().expect("an entry");
        while worlds[1].step_count() < entry + 3 {
            let mut agent = HybridAgent::new(hashed);
            crate::policy::step_with(&mut worlds[1], &mut agent).expect("a step");
        }
        let mut decisions = 0;
        let alone: Vec<_> = worlds
            .iter()
            .map(|w| {
                let mut w = w.clone();
                let mut agent = HybridAgent::new(hashed);
                run_episode(&mut w, &mut agent, |_| {}).expect("a run");
                decisions += agent.decisions();
                fingerprint(&w)
            })
            .collect();
        let mut source = Hashed::default();
        let mut order = Vec::new();
        let ended = run_lockstep(&mut source, worlds.clone(), |i| order.push(i)).expect("lockstep");
        let together: Vec<_> = ended.iter().map(fingerprint).collect();
        assert_eq!(together, alone);
        order.sort_unstable();
        assert_eq!(order, [0, 1, 2, 3], "each run ends once");
        assert!(source.largest >= 2, "decisions were batched");
        // Decisions the rules drove throughout were never asked of the source, and every
        // run still ended as it does alone.
        assert!(
            (source.answered as u64) < decisions,
            "{} of {decisions} decisions picked",
            source.answered
        );

        // Fed two at a time: the third world joins when the first run ends, mid-way
        // through the other's episode, and every run still ends as it does alone.
        let mut source = Hashed::default();
        let mut given = worlds.into_iter().enumerate();
        let mut fed = vec![None; alone.len()];
        run_lockstep_fed(
            &mut source,
            2,
            || Ok::<_, Error>(given.next()),
            |i, world| {
                assert!(fed[i].is_none(), "run {i} ends once");
                fed[i] = Some(fingerprint(&world));
                Ok(())
            },
        )
        .expect("fed lockstep");
        let fed: Vec<_> = fed
            .into_iter()
            .map(|f| f.expect("every run ended"))
            .collect();
        assert_eq!(fed, alone);
        assert!(source.largest <= 2, "at most two runs at a time");
    }

    /// Worlds handed in at the ego's entry, two at a time, decide in the same rounds: a run
    /// that joins when another ends waits for the next round on the decision clock, so
    /// every batch holds both runs while two are going.
    #[test]
    fn runs_fed_in_decide_together() {
        let worlds: Vec<World> = [("C30S20", 1), ("C50S10", 2), ("C0S50", 3), ("C40S40", 4)]
            .into_iter()
            .map(|(scenario, seed)| {
                let mut w = world(scenario, seed);
                let entry = w.ego_entry_step().expect("an entry");
                while w.step_count() < entry {
                    w.step(&EgoCommand::default());
                }
                w
            })
            .collect();
        let mut source = Hashed::default();
        let mut given = worlds.into_iter().enumerate();
        run_lockstep_fed(
            &mut source,
            2,
            || Ok::<_, Error>(given.next()),
            |_, _| Ok(()),
        )
        .expect("fed lockstep");
        // Two runs are going for most of the rounds, so aligned batches need little more
        // than one call per two picks (3,155 for these 5,552); started whenever a slot
        // frees, the joining runs' clocks are offset and most batches hold one (4,224).
        assert!(
            source.calls * 5 <= source.answered * 3,
            "{} calls for {} decisions",
            source.calls,
            source.answered
        );
    }
}
