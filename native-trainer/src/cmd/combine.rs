//! `ecodrive average` and `ecodrive ensemble`: one policy folder from several. `average`
//! takes the mean of one run's snapshots' parameters (one network, as cheap to run as
//! any); `ensemble` keeps every network and acts on the mean of their Q-values (networks
//! of several runs, a forward pass each per decision).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use candle_core::{Device, Tensor};
use ecodrive_core::network::weights::{EnsembleMember, Learning, tensors_to_safetensors};
use ecodrive_core::network::{Manifest, Weights};
use indicatif::MultiProgress;

use super::export::{MANIFEST, WEIGHTS};
use super::train as train_cmd;
use crate::train::recipe::{EnsembleRecipe, Member};
use crate::train::{Trainer, checkpoint};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Policy folders (policy.safetensors + manifest.json) of one network shape, trained
    /// for one task; at least two.
    #[arg(required_unless_present_any = ["recipe", "split"], num_args = 2..)]
    pub policies: Vec<PathBuf>,
    /// An ensemble recipe (`recipes/shipped.json`) instead: train its member runs in
    /// OUT/member{i}/train (continuing any that stopped, skipping finished ones), average
    /// each run's last snapshots into OUT/member{i}/average, and ensemble the averages
    /// into OUT/policy.
    #[arg(long, value_name = "ENSEMBLE.json", conflicts_with = "policies")]
    pub recipe: Option<PathBuf>,
    /// Member runs trained at once, each on one thread (so their bits do not depend on
    /// this number or the machine's cores); the cores by default.
    #[arg(long, requires = "recipe")]
    pub jobs: Option<usize>,
    /// An ensemble's policy folder (`www/policy`) to take apart instead: each member's
    /// network as a policy folder of its own, OUT/member1, OUT/member2... (numbered as
    /// `--recipe` numbers its runs), under its own training seed, steps and averaged
    /// snapshots.
    #[arg(long, value_name = "ENSEMBLE", conflicts_with_all = ["policies", "recipe"])]
    pub split: Option<PathBuf>,
    /// Folder for the ensemble's policy.safetensors and manifest.json, or with `--recipe`
    /// for the member runs and the policy, or with `--split` for the members' folders.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, clap::Args)]
pub struct AverageArgs {
    /// Snapshot folders (`RUN/snapshots/STEP/`) of one training run.
    #[arg(conflicts_with = "snapshots")]
    pub policies: Vec<PathBuf>,
    /// A training run folder: average its last `--last` snapshots instead.
    #[arg(long, value_name = "RUN")]
    pub snapshots: Option<PathBuf>,
    /// How many of the run's last snapshots `--snapshots` averages.
    #[arg(long, default_value_t = 5, requires = "snapshots")]
    pub last: usize,
    /// Folder for the averaged policy.safetensors and manifest.json.
    #[arg(long)]
    pub out: PathBuf,
}

impl AverageArgs {
    /// The folders to average: as given, or the run's last snapshots in step order.
    fn folders(&self) -> Result<Vec<PathBuf>> {
        let folders = match &self.snapshots {
            None => self.policies.clone(),
            Some(run) => {
                let all = super::front::snapshot_folders(std::slice::from_ref(run))?;
                if self.last < 2 || self.last > all.len() {
                    bail!(
                        "--last {}: {} has {} snapshots; average 2 to all of them",
                        self.last,
                        run.display(),
                        all.len()
                    );
                }
                all[all.len() - self.last..]
                    .iter()
                    .map(|f| f.path.clone())
                    .collect()
            }
        };
        if folders.len() < 2 {
            bail!("average wants two snapshot folders or more, or --snapshots RUN");
        }
        Ok(folders)
    }
}

type Tensors = HashMap<String, Tensor>;

#[derive(Clone)]
struct Loaded {
    dir: PathBuf,
    manifest: Manifest,
    tensors: Tensors,
}

pub fn run_average(args: AverageArgs) -> Result<()> {
    run(&args.folders()?, &args.out, average, None)
}

pub fn run_ensemble(args: Args) -> Result<()> {
    match (&args.recipe, &args.split) {
        (Some(recipe), _) => run_recipe(recipe, args.jobs, &args.out),
        (None, Some(dir)) => run_split(dir, &args.out),
        (None, None) => run(&args.policies, &args.out, ensemble, None),
    }
}

/// Writes an ensemble's members as policy folders `out/member1`, `out/member2`...
fn run_split(dir: &Path, out: &Path) -> Result<()> {
    let loaded = load(&[dir.to_path_buf()])?;
    let members = split(&loaded[0])?;
    for (i, (manifest, tensors)) in members.iter().enumerate() {
        write(&out.join(format!("member{}", i + 1)), manifest, tensors)?;
    }
    eprintln!(
        "{} members of {} -> {}/member1..{}",
        members.len(),
        dir.display(),
        out.display(),
        members.len()
    );
    Ok(())
}

/// Trains, averages and ensembles an ensemble recipe's members under `out`.
fn run_recipe(path: &Path, jobs: Option<usize>, out: &Path) -> Result<()> {
    let (recipe, members) = EnsembleRecipe::read(path)?;
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, members.len());
    let runs: Vec<PathBuf> = (1..=members.len())
        .map(|i| out.join(format!("member{i}")))
        .collect();
    // A checkpoint of another run is refused before anything trains, not when its turn
    // comes.
    for (member, run) in members.iter().zip(&runs) {
        checkpoint_step(member, &run.join("train"))?;
    }
    let stop = train_cmd::stop_on_ctrl_c()?;
    let bars = MultiProgress::new();
    let next = AtomicUsize::new(0);
    let failures: Vec<anyhow::Error> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..jobs)
            .map(|_| {
                scope.spawn(|| -> Result<()> {
                    // One thread per run: the learner's shards follow the thread count.
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
                    loop {
                        let i = next.fetch_add(1, Ordering::SeqCst);
                        if i >= members.len() || stop.load(Ordering::SeqCst) {
                            return Ok(());
                        }
                        let label = format!("member{} ", i + 1);
                        let progress = train_cmd::Progress::new(&label)?;
                        bars.add(progress.bar.clone());
                        let run = runs[i].join("train");
                        let trained =
                            pool.install(|| train_member(&members[i], &run, &stop, &progress));
                        if let Err(e) = trained {
                            // The other runs save and stop too: the error is reported now.
                            stop.store(true, Ordering::SeqCst);
                            return Err(e.context(format!("{label}({})", runs[i].display())));
                        }
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .filter_map(|w| w.join().expect("a member's training thread panicked").err())
            .collect()
    });
    if let Some(e) = failures.into_iter().next() {
        return Err(e);
    }
    if stop.load(Ordering::SeqCst) {
        bail!("interrupted: every run saved its checkpoint; the same command continues them");
    }
    let mut averages = Vec::with_capacity(runs.len());
    for (run, member) in runs.iter().zip(&members) {
        let folders: Vec<PathBuf> = member
            .averaged_steps(recipe.average_last)
            .iter()
            .map(|step| {
                run.join("train")
                    .join(train_cmd::SNAPSHOTS)
                    .join(step.to_string())
            })
            .collect();
        let average = run.join("average");
        self::run(&folders, &average, self::average, None)?;
        averages.push(average);
    }
    self::run(&averages, &out.join("policy"), ensemble, Some(path))
}

/// The step the member's checkpoint reached (None: not started), read without its replay
/// memory; refused when the checkpoint is another run's.
fn checkpoint_step(member: &Member, run: &Path) -> Result<Option<u64>> {
    let ckpt = run.join(train_cmd::CHECKPOINT);
    if !ckpt.exists() {
        return Ok(None);
    }
    let bytes = std::fs::read(&ckpt).with_context(|| format!("reading {}", ckpt.display()))?;
    let part =
        checkpoint::read_policy(&bytes).with_context(|| format!("loading {}", ckpt.display()))?;
    if part.cfg != member.cfg || part.seed != member.seed {
        bail!(
            "{} is another run (other settings or seed) than the recipe's: move it away",
            ckpt.display()
        );
    }
    Ok(Some(part.step))
}

/// One member run to its end: a fresh run or its checkpoint continued; a finished run is
/// left as it is.
fn train_member(
    member: &Member,
    run: &Path,
    stop: &AtomicBool,
    progress: &train_cmd::Progress,
) -> Result<()> {
    let mut trainer = match checkpoint_step(member, run)? {
        Some(step) if step >= member.cfg.steps => {
            progress.bar.finish_and_clear();
            eprintln!("{} trained already", run.display());
            return Ok(());
        }
        Some(_) => checkpoint::load(&run.join(train_cmd::CHECKPOINT), &Device::Cpu)?,
        None => Trainer::new(member.cfg.clone(), member.seed, &Device::Cpu)?,
    };
    train_cmd::run_to_end(&mut trainer, run, stop, progress)
}

type Combine = fn(&[Loaded]) -> Result<(Manifest, Tensors)>;

/// Combines the policy folders into `out`, its manifest naming the recipe it was built
/// from, if any.
fn run(folders: &[PathBuf], out: &Path, combine: Combine, recipe: Option<&Path>) -> Result<()> {
    let loaded = load(folders)?;
    let (mut manifest, tensors) = combine(&loaded)?;
    manifest.recipe = recipe.map(|r| r.display().to_string());
    write(out, &manifest, &tensors)?;
    let what = match &manifest.averaged {
        Some(steps) => format!("the mean of the snapshots at steps {steps:?}"),
        None => format!("an ensemble of {} networks", loaded.len()),
    };
    eprintln!("{what} -> {}", out.display());
    Ok(())
}

fn load(dirs: &[PathBuf]) -> Result<Vec<Loaded>> {
    dirs.iter()
        .map(|dir| {
            let path = dir.join(MANIFEST);
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            let path = dir.join(WEIGHTS);
            let bytes =
                std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            // Loaded as `eval` loads it: the manifest fits this build, the weights fit the
            // manifest and are finite.
            let weights = Weights::from_bytes(&text, &bytes, &Device::Cpu)
                .with_context(|| format!("loading {}", path.display()))?;
            let tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
                .with_context(|| format!("reading {}", path.display()))?;
            Ok(Loaded {
                dir: dir.clone(),
                manifest: weights.manifest,
                tensors,
            })
        })
        .collect()
}

fn write(out: &Path, manifest: &Manifest, tensors: &Tensors) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::io::write_atomic(&out.join(WEIGHTS), &tensors_to_safetensors(tensors)?)?;
    crate::io::write_atomic(&out.join(MANIFEST), manifest.to_json()?.as_bytes())
}

/// The learning settings with the training trips' queue start left out (members trained
/// with and without it act in the same task), an unrecorded stop rule read as the paper's.
fn task_learning(m: &Manifest) -> Option<Learning> {
    m.learning.clone().map(|l| Learning {
        queue_start: None,
        stop_rule: Some(m.stop_rule()),
        ..l
    })
}

/// Checks that every network is one shape, fed the same way and trained for the same
/// task (reward, decision period, discount...): a mean over different tasks' networks
/// means nothing. `same_run` also asks for the same training seed and settings.
fn check_alike(loaded: &[Loaded], same_run: bool) -> Result<()> {
    let first = &loaded[0];
    let (m0, names0) = (&first.manifest, sorted_names(&first.tensors));
    for l in loaded {
        let m = &l.manifest;
        if m.ensemble.is_some() {
            bail!("{} is an ensemble already", l.dir.display());
        }
        // One agent drives every member's actions, so they must share its stop rule.
        if m.stop_rule() != m0.stop_rule() {
            bail!(
                "{} was trained under the `{}` stop-in-red rule and {} under `{}`: the \
                 networks of one policy share one",
                l.dir.display(),
                m.stop_rule().name(),
                first.dir.display(),
                m0.stop_rule().name()
            );
        }
        if same_run && m.averaged.is_some() {
            bail!(
                "{} is an average already: average the snapshots",
                l.dir.display()
            );
        }
        let alike = m.preset == m0.preset
            && m.net == m0.net
            && m.obs_scales == m0.obs_scales
            && m.obs_offsets == m0.obs_offsets
            && m.reward == m0.reward
            && m.decision_every == m0.decision_every
            && task_learning(m) == task_learning(m0);
        if !alike {
            bail!(
                "{} is not the same network as {}: preset, net, observation scaling, reward, \
                 decision period and learning settings must all match",
                l.dir.display(),
                first.dir.display()
            );
        }
        if same_run && (m.seed != m0.seed || m.learning != m0.learning) {
            bail!(
                "{} is not from the run of {} (another training seed or queue start): \
                 average one run's snapshots, or make an ensemble",
                l.dir.display(),
                first.dir.display()
            );
        }
        if sorted_names(&l.tensors) != names0 {
            bail!(
                "{} holds other tensors than {}",
                l.dir.display(),
                first.dir.display()
            );
        }
    }
    Ok(())
}

fn sorted_names(t: &Tensors) -> Vec<&String> {
    let mut names: Vec<&String> = t.keys().collect();
    names.sort();
    names
}

/// The mean parameters of one run's snapshots, under the latest one's manifest with the
/// averaged steps recorded.
fn average(loaded: &[Loaded]) -> Result<(Manifest, Tensors)> {
    check_alike(loaded, true)?;
    let n = loaded.len() as f64;
    let mut mean = HashMap::with_capacity(loaded[0].tensors.len());
    for (name, t) in &loaded[0].tensors {
        let mut sum = t.clone();
        for l in &loaded[1..] {
            sum = sum
                .add(&l.tensors[name])
                .with_context(|| format!("{name} in {}", l.dir.display()))?;
        }
        mean.insert(name.clone(), (sum / n)?);
    }
    let latest = loaded
        .iter()
        .map(|l| &l.manifest)
        .max_by_key(|m| m.steps)
        .expect("at least one network");
    let mut steps: Vec<u64> = loaded.iter().map(|l| l.manifest.steps).collect();
    steps.sort_unstable();
    let manifest = Manifest {
        averaged: Some(steps),
        ..latest.clone()
    };
    Ok((manifest, mean))
}

/// Every network under `member{i}.`, with a manifest naming the members (their queue
/// start in training recorded where all agree, not known otherwise).
fn ensemble(loaded: &[Loaded]) -> Result<(Manifest, Tensors)> {
    if loaded.len() > ecodrive_core::network::weights::MAX_ENSEMBLE {
        bail!(
            "{} networks: an ensemble holds at most {}",
            loaded.len(),
            ecodrive_core::network::weights::MAX_ENSEMBLE
        );
    }
    check_alike(loaded, false)?;
    let mut tensors = HashMap::new();
    for (i, l) in loaded.iter().enumerate() {
        for (name, t) in &l.tensors {
            tensors.insert(format!("member{i}.{name}"), t.clone());
        }
    }
    let first = &loaded[0].manifest;
    let queue_start = loaded
        .iter()
        .map(|l| l.manifest.learning.as_ref().and_then(|l| l.queue_start))
        .reduce(|a, b| if a == b { a } else { None })
        .flatten();
    let manifest = Manifest {
        steps: loaded.iter().map(|l| l.manifest.steps).max().unwrap_or(0),
        learning: first
            .learning
            .clone()
            .map(|l| Learning { queue_start, ..l }),
        averaged: None,
        ensemble: Some(
            loaded
                .iter()
                .map(|l| EnsembleMember {
                    seed: l.manifest.seed,
                    steps: l.manifest.steps,
                    averaged: l.manifest.averaged.clone(),
                    queue_start: l.manifest.learning.as_ref().and_then(|l| l.queue_start),
                })
                .collect(),
        ),
        ..first.clone()
    };
    Ok((manifest, tensors))
}

/// An ensemble's members, each as the policy it was before `ensemble` joined them: its
/// tensors without the `member{i}.` prefix, under the ensemble's manifest with the
/// member's own seed, steps, averaged snapshots and queue start (and no recipe: a member
/// alone is not the recipe's policy).
fn split(l: &Loaded) -> Result<Vec<(Manifest, Tensors)>> {
    let Some(members) = &l.manifest.ensemble else {
        bail!(
            "{} is one network, not an ensemble: nothing to split",
            l.dir.display()
        );
    };
    Ok(members
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let prefix = format!("member{i}.");
            let tensors: Tensors = l
                .tensors
                .iter()
                .filter_map(|(name, t)| Some((name.strip_prefix(&prefix)?.to_string(), t.clone())))
                .collect();
            let manifest = Manifest {
                seed: m.seed,
                steps: m.steps,
                averaged: m.averaged.clone(),
                ensemble: None,
                recipe: None,
                learning: l.manifest.learning.clone().map(|learning| Learning {
                    queue_start: m.queue_start,
                    ..learning
                }),
                ..l.manifest.clone()
            };
            (manifest, tensors)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecodrive_core::agent::obs::Obs;
    use ecodrive_core::config::WorldConfig;
    use ecodrive_core::ego::sensors::ObsScaling;
    use ecodrive_core::network::weights::named_tensors;
    use ecodrive_core::network::{Preset, QNetwork};

    /// A seeded `preset` network as a snapshot of the run with training seed `run` at
    /// `steps`.
    fn snapshot(preset: Preset, seed: u64, run: u64, steps: u64) -> Loaded {
        let (_, map) = QNetwork::init(&preset.net(), seed, &Device::Cpu).unwrap();
        let tensors = named_tensors(&map).unwrap();
        let scaling = ObsScaling::for_world(&WorldConfig::default());
        Loaded {
            dir: PathBuf::from(format!("s{seed}")),
            manifest: Manifest::new(preset.name(), preset.net(), &scaling, steps, run, "x"),
            tensors,
        }
    }

    fn values(t: &Tensor) -> Vec<f32> {
        t.flatten_all().unwrap().to_vec1().unwrap()
    }

    /// As the page and `eval --weights` load it.
    fn travelled(manifest: &Manifest, tensors: &Tensors) -> Weights {
        let bytes = tensors_to_safetensors(tensors).unwrap();
        Weights::from_bytes(&manifest.to_json().unwrap(), &bytes, &Device::Cpu).unwrap()
    }

    fn obs() -> Obs {
        Obs {
            vectors: std::array::from_fn(|i| std::array::from_fn(|j| (i * 3 + j) as f32 * 0.1)),
            image: None,
        }
    }

    #[test]
    fn the_mean_is_taken_parameter_by_parameter_under_the_latest_manifest() {
        let loaded: Vec<Loaded> = [(7, 300), (8, 500), (9, 400)]
            .into_iter()
            .map(|(seed, steps)| snapshot(Preset::Smoke, seed, 1, steps))
            .collect();
        let (manifest, mean) = average(&loaded).unwrap();
        assert_eq!(manifest.steps, 500);
        assert_eq!(manifest.averaged, Some(vec![300, 400, 500]));
        assert_eq!(mean.len(), loaded[0].tensors.len());
        for (name, t) in &mean {
            let parts: Vec<Vec<f32>> = loaded.iter().map(|l| values(&l.tensors[name])).collect();
            for (i, got) in values(t).into_iter().enumerate() {
                let want = (parts[0][i] + parts[1][i] + parts[2][i]) / 3.0;
                assert!(
                    (got - want).abs() <= 1e-6 * (1.0 + want.abs()),
                    "{name}[{i}]"
                );
            }
        }
        let loaded = travelled(&manifest, &mean);
        assert_eq!(loaded.manifest.averaged, Some(vec![300, 400, 500]));
    }

    #[test]
    fn an_ensemble_acts_on_its_members_mean_q_values() {
        let mut loaded: Vec<Loaded> = [(3, 1, 500), (4, 2, 450)]
            .into_iter()
            .map(|(seed, run, steps)| snapshot(Preset::Vector, seed, run, steps))
            .collect();
        loaded[1].manifest.averaged = Some(vec![400, 450]);
        let (manifest, tensors) = ensemble(&loaded).unwrap();
        let members = manifest.ensemble.clone().unwrap();
        assert_eq!(
            members
                .iter()
                .map(|m| (m.seed, m.steps))
                .collect::<Vec<_>>(),
            [(1, 500), (2, 450)]
        );
        assert_eq!(members[1].averaged, Some(vec![400, 450]));
        assert_eq!(manifest.steps, 500);
        let o = obs();
        let q_of = |w: Weights| w.batch.clone().q_values(&[&o]).unwrap()[0];
        let each: Vec<_> = loaded
            .iter()
            .map(|l| q_of(travelled(&l.manifest, &l.tensors)))
            .collect();
        let q = q_of(travelled(&manifest, &tensors));
        for k in 0..q.len() {
            let want = (each[0][k] + each[1][k]) / 2.0;
            assert!((q[k] - want).abs() <= 1e-6 * (1.0 + want.abs()), "Q[{k}]");
        }
        assert_ne!(
            each[0], each[1],
            "the members differ, so the mean is a test"
        );
        // Split, each member is the policy it was: its manifest and tensors, Q-values alike.
        let ens = Loaded {
            dir: PathBuf::from("e"),
            manifest: manifest.clone(),
            tensors: tensors.clone(),
        };
        let parts = split(&ens).unwrap();
        assert_eq!(parts.len(), 2);
        for ((m, t), l) in parts.iter().zip(&loaded) {
            assert_eq!(m, &l.manifest);
            assert_eq!(sorted_names(t), sorted_names(&l.tensors));
            for (name, v) in t {
                assert_eq!(values(v), values(&l.tensors[name]), "{name}");
            }
            assert_eq!(
                q_of(travelled(m, t)),
                q_of(travelled(&l.manifest, &l.tensors))
            );
        }
        let err = split(&loaded[0]).unwrap_err();
        assert!(err.to_string().contains("not an ensemble"), "{err}");
        // An ensemble does not nest, and averaging wants one run's snapshots.
        let nested = Loaded {
            dir: PathBuf::from("e"),
            manifest,
            tensors,
        };
        let err = ensemble(&[nested, snapshot(Preset::Vector, 5, 1, 500)]).unwrap_err();
        assert!(err.to_string().contains("an ensemble already"), "{err}");
        let mut other_run = loaded.clone();
        other_run[1].manifest.averaged = None;
        let err = average(&other_run).unwrap_err();
        assert!(err.to_string().contains("not from the run of s3"), "{err}");
        let mut same_run = loaded.clone();
        same_run[1].manifest.seed = 1;
        let err = average(&same_run).unwrap_err();
        assert!(
            err.to_string().contains("s4 is an average already"),
            "{err}"
        );
    }

    #[test]
    fn networks_of_other_shapes_or_rewards_are_refused() {
        let a = || snapshot(Preset::Smoke, 1, 1, 100);
        let mut other_reward = snapshot(Preset::Smoke, 2, 1, 200);
        other_reward.manifest.reward.energy += 0.1;
        for other in [other_reward, snapshot(Preset::Vector, 2, 1, 200)] {
            for combine in [average, ensemble] {
                let err = combine(&[a(), other.clone()]).unwrap_err();
                let msg = err.to_string();
                assert!(msg.contains("s2 is not the same network as s1"), "{msg}");
            }
        }
        let mut missing = snapshot(Preset::Smoke, 2, 1, 200);
        let name = missing.tensors.keys().next().unwrap().clone();
        missing.tensors.remove(&name);
        let err = average(&[a(), missing]).unwrap_err();
        assert!(err.to_string().contains("other tensors"), "{err}");
    }

    #[test]
    fn networks_trained_under_other_stop_rules_are_refused_and_an_unrecorded_one_is_the_papers() {
        use ecodrive_core::agent::manager::StopRule;
        let learned = |seed, rule| {
            let mut s = snapshot(Preset::Smoke, seed, seed, 100);
            s.manifest.learning = Some(Learning {
                gamma: 0.99,
                n_step: 1,
                demo: 0.0,
                demo_driver: "graph".into(),
                demo_price: None,
                imitation: 0.0,
                queue_start: Some(true),
                stop_rule: rule,
                shaping: None,
                dagger: None,
            });
            s
        };
        let (paper, arrival) = (Some(StopRule::Paper), Some(StopRule::Arrival));
        let err = ensemble(&[learned(1, paper), learned(2, arrival)]).unwrap_err();
        assert!(
            err.to_string().contains(
                "s2 was trained under the `arrival` stop-in-red rule and s1 under `paper`"
            ),
            "{err}"
        );
        let (m, _) = ensemble(&[learned(1, None), learned(2, paper)]).unwrap();
        assert_eq!(m.stop_rule(), StopRule::Paper);
        let (m, _) = ensemble(&[learned(1, arrival), learned(2, arrival)]).unwrap();
        assert_eq!(m.stop_rule(), StopRule::Arrival);
    }
}
