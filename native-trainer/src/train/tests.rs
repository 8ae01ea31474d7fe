//! Trainer tests on the `smoke` preset: replay frames against the camera, the learner,
//! checkpoints and resume, and a short training run.

use candle_core::Device;
use ecodrive_core::network::Preset;

use super::checkpoint;
use super::config::{Teacher, TrainConfig};
use super::replay::Transition;
use super::run::{Trainer, episode_seed, is_demo};

fn smoke(steps: u64) -> TrainConfig {
    TrainConfig::preset(Preset::Smoke).with_steps(steps)
}

fn params(t: &Trainer) -> Vec<f32> {
    let (tensors, _) = t.learner().state().unwrap();
    let mut names: Vec<&String> = tensors.keys().collect();
    names.sort();
    names
        .into_iter()
        .flat_map(|n| tensors[n].flatten_all().unwrap().to_vec1::<f32>().unwrap())
        .collect()
}

/// Steps `t` to the end of its run.
fn finish(t: &mut Trainer) {
    while !t.done() {
        t.step_once().unwrap();
    }
}

/// A run resumed from a checkpoint ended where the uninterrupted one did: the same
/// journeys, replay memory and bit-identical weights.
fn assert_same_run(resumed: &Trainer, straight: &Trainer) {
    assert_eq!(resumed.journeys, straight.journeys);
    assert_eq!(resumed.replay(), straight.replay());
    assert_eq!(params(resumed), params(straight), "bit-identical weights");
}

#[test]
fn stored_stacks_equal_the_ones_the_camera_produced() {
    let mut t = Trainer::new(smoke(400), 5, &Device::Cpu).unwrap();
    let mut seen = Vec::new();
    for _ in 0..60 {
        let cam = t.obs.image.as_deref().unwrap().to_vec();
        t.step_once().unwrap();
        seen.push(cam);
    }
    for (slot, cam) in seen.iter().enumerate() {
        let tr = t.replay().get(slot).clone();
        assert_eq!(
            &t.replay().stack_bytes(&tr.frames).unwrap(),
            cam,
            "slot {slot}"
        );
        if slot + 1 < seen.len() {
            let next = t.replay().stack_bytes(&tr.next_frames).unwrap();
            assert_eq!(&next, &seen[slot + 1], "next of slot {slot}");
            assert_eq!(tr.next_frames, t.replay().get(slot + 1).frames);
            assert_eq!(
                tr.next_frames[..3],
                tr.frames[1..],
                "stacks overlap by three"
            );
        }
    }
    // 60 transitions hold 120 stacks of 4 frames but only the 61 distinct frames.
    assert_eq!(t.replay().frame_count(), 61);
}

#[test]
fn the_target_network_follows_the_online_one_only_at_sync() {
    let mut t = Trainer::new(smoke(2_000), 1, &Device::Cpu).unwrap();
    while t.learner().updates() < 3 {
        t.step_once().unwrap();
    }
    let slots: Vec<usize> = (0..8).collect();
    let b = t.batch(&slots, vec![1.0; 8]).unwrap();
    let online = |t: &mut Trainer| {
        t.learner
            .q_values(&b.next_images, &b.next_vectors, 8)
            .unwrap()
    };
    let (state, _) = t.learner().state().unwrap();
    let differs = |s: &std::collections::HashMap<String, candle_core::Tensor>| {
        s.keys().filter(|k| k.starts_with("online.")).any(|k| {
            let tk = k.replacen("online.", "target.", 1);
            let d: f32 = (&s[k] - &s[&tk])
                .unwrap()
                .abs()
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar()
                .unwrap();
            d > 0.0
        })
    };
    assert!(
        differs(&state),
        "updates moved the online net away from the target"
    );
    t.learner.sync_target().unwrap();
    let (state, _) = t.learner().state().unwrap();
    assert!(!differs(&state));
    let before = online(&mut t);
    assert_eq!(before, online(&mut t));
}

#[test]
fn the_loss_decreases_on_a_fixed_batch() {
    let mut t = Trainer::new(smoke(1_000), 2, &Device::Cpu).unwrap();
    for _ in 0..64 {
        t.step_once().unwrap();
    }
    let slots: Vec<usize> = (0..32).collect();
    let b = t.batch(&slots, vec![1.0; 32]).unwrap();
    let first = t.learner.eval_loss(&b).unwrap();
    for _ in 0..30 {
        t.learner.update(&b).unwrap();
    }
    let last = t.learner.eval_loss(&b).unwrap();
    assert!(last < 0.5 * first, "loss {first} -> {last}");
}

#[test]
fn a_checkpoint_round_trips_and_resume_ends_where_an_uninterrupted_run_does() {
    let cfg = smoke(700);
    let dev = Device::Cpu;
    let mut straight = Trainer::new(cfg.clone(), 9, &dev).unwrap();
    finish(&mut straight);
    let mut first = Trainer::new(cfg, 9, &dev).unwrap();
    while first.step < 450 {
        first.step_once().unwrap();
    }
    let bytes = checkpoint::to_bytes(&first).unwrap();
    let mut resumed = checkpoint::from_bytes(&bytes, &dev).unwrap();
    assert_eq!(checkpoint::to_bytes(&resumed).unwrap(), bytes, "round trip");
    assert_eq!(params(&resumed), params(&first));
    drop(first);
    finish(&mut resumed);
    assert_same_run(&resumed, &straight);
    assert!(checkpoint::from_bytes(&bytes[..bytes.len() / 2], &dev).is_err());
    let mut old = bytes.clone();
    old[..16].copy_from_slice(b"ecodrive-ckpt-1\n");
    let err = format!("{:#}", checkpoint::from_bytes(&old, &dev).err().unwrap());
    assert!(err.contains("earlier format"), "{err}");
}

/// Truncated and bit-flipped checkpoints are errors (or, where a flip only changes a
/// value, a trainer), never a panic or an allocation sized by a corrupt length.
#[test]
fn corrupt_checkpoints_are_errors_not_panics() {
    use rand::{RngExt, SeedableRng};
    let dev = Device::Cpu;
    let mut t = Trainer::new(smoke(60), 2, &dev).unwrap();
    while !t.done() {
        t.step_once().unwrap();
    }
    let bytes = checkpoint::to_bytes(&t).unwrap();
    for k in 1..40 {
        let cut = bytes.len() * k / 40;
        assert!(
            checkpoint::from_bytes(&bytes[..cut], &dev).is_err(),
            "{cut}"
        );
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    for _ in 0..150 {
        let mut flipped = bytes.clone();
        // Half the flips in the header (state and tensors), where lengths and names live.
        let end = if rng.random::<bool>() {
            4096
        } else {
            flipped.len()
        };
        let at = rng.random_range(0..end.min(flipped.len()));
        flipped[at] ^= 1 << rng.random_range(0..8);
        let _ = checkpoint::from_bytes(&flipped, &dev);
        let _ = checkpoint::read_policy(&flipped);
    }
}

/// Mean LSTR reward per decision of the trained network's greedy actions on a fixed
/// scenario and traffic seed.
fn greedy_return(t: &mut Trainer, scenario: ecodrive_core::Scenario, seed: u64) -> f64 {
    use ecodrive_core::agent::Env;
    let mut env = Env::new(t.cfg.env()).unwrap();
    let mut obs = env.reset(seed, Some(scenario)).unwrap();
    let (mut ret, mut n) = (0.0, 0.0);
    loop {
        let s = env.step(t.learner.greedy(&obs).unwrap()).unwrap();
        (ret, n) = (ret + s.reward, n + 1.0);
        if s.terminated || s.truncated {
            return ret / n;
        }
        obs = s.obs;
    }
}

/// The same for uniformly random actions.
fn random_return(scenario: ecodrive_core::Scenario, seed: u64) -> f64 {
    use ecodrive_core::agent::{ActionSource, Env, EnvConfig, RandomActions};
    let mut env = Env::new(EnvConfig::default()).unwrap();
    let mut obs = env.reset(seed, Some(scenario)).unwrap();
    let mut src = RandomActions::new(seed);
    let (mut ret, mut n) = (0.0, 0.0);
    loop {
        let s = env.step(src.pick(&obs).unwrap().index()).unwrap();
        (ret, n) = (ret + s.reward, n + 1.0);
        if s.terminated || s.truncated {
            return ret / n;
        }
        obs = s.obs;
    }
}

/// A smoke run end to end: journeys logged, weights exported, and the hybrid agent around
/// the exported network drives a scenario with no collision and no red-light entry (a
/// smoke-sized network may well dawdle into the time limit: the rules guarantee safety,
/// not progress).
#[test]
fn a_smoke_run_trains_exports_and_drives_safely() {
    use ecodrive_core::ego::sensors::ObsScaling;
    use ecodrive_core::network::{Manifest, Weights};
    use ecodrive_core::{Scenario, World, WorldConfig};
    let mut t = Trainer::new(smoke(2_500), 4, &Device::Cpu).unwrap();
    while !t.done() {
        t.step_once().unwrap();
    }
    assert!(!t.journeys.is_empty());
    assert!(t.last_loss.is_some_and(f32::is_finite));
    let map = t.learner.online_map().unwrap();
    let bytes = ecodrive_core::network::weights::tensors_to_safetensors(&map).unwrap();
    let cfg = WorldConfig::default();
    let scaling = ObsScaling::for_world(&cfg);
    let manifest = Manifest::new("smoke", t.cfg.net.clone(), &scaling, t.step, 4, "test");
    let w = Weights::from_bytes(&manifest.to_json().unwrap(), &bytes, &Device::Cpu).unwrap();
    let scenario: Scenario = "C30S20".parse().unwrap();
    let mut world = World::new(
        &cfg,
        Some(scenario.entry()),
        &mut crate::cmd::policies::seeded(3),
    )
    .unwrap();
    let mut agent = w.agent(&cfg).unwrap();
    ecodrive_core::policy::run_episode(&mut world, &mut agent, |_| {}).unwrap();
    let m = world.ego_run().unwrap().metrics();
    assert_eq!((m.collisions, m.red_light_violations), (0, 0));
    assert!(agent.decisions() > 0);
}

/// A short `cpu`-preset run beats uniformly random actions over six fixed runs (three
/// scenarios x two seeds), in mean reward per decision (the undiscounted episode return favours whoever dawdles longest:
/// the velocity term is paid every decision). About 2.5 minutes on two cores; the figures:
/// `cargo test --release -p ecodrive-trainer beats_random -- --nocapture`.
#[test]
fn a_short_cpu_training_beats_random_actions() {
    let cfg = TrainConfig::preset(Preset::Cpu).with_steps(6_000);
    let mut t = Trainer::new(cfg, 1, &Device::Cpu).unwrap();
    while !t.done() {
        t.step_once().unwrap();
    }
    // Several scenarios and seeds: one episode is too narrow a test (the network's float
    // bits, and so the 6,000-decision policy, differ between CPUs' gemm kernels).
    let (mut trained, mut random) = (0.0, 0.0);
    for name in ["C10S30", "C30S20", "C50S40"] {
        for seed in [5, 6] {
            let scenario = name.parse().unwrap();
            let (g, r) = (
                greedy_return(&mut t, scenario, seed),
                random_return(scenario, seed),
            );
            println!("{name} seed {seed}: trained {g:.4}, random {r:.4}");
            (trained, random) = (trained + g / 6.0, random + r / 6.0);
        }
    }
    println!("mean reward per decision: trained {trained:.4}, random {random:.4}");
    assert!(trained > random, "trained {trained} vs random {random}");
}

/// With n-step returns every decision is stored once, as the discounted return of the
/// next n decisions from its state, and resume is still exact with decisions pending.
#[test]
fn n_step_returns_store_each_decision_once_and_resume_exactly() {
    let dev = Device::Cpu;
    let cfg = smoke(700)
        .with_sets(&["n_step=3,learn.gamma=0.9".into()])
        .unwrap();
    assert_eq!((cfg.n_step, cfg.learn.gamma), (3, 0.9));
    let one_step = smoke(700).with_sets(&["learn.gamma=0.9".into()]).unwrap();
    let mut straight = Trainer::new(cfg.clone(), 9, &dev).unwrap();
    let mut single = Trainer::new(one_step, 9, &dev).unwrap();
    // Before learning starts both act alike: the same one-step decisions.
    while single.step < cfg.observe {
        single.step_once().unwrap();
        straight.step_once().unwrap();
    }
    for k in 0..cfg.observe as usize - 3 {
        let run: Vec<_> = (k..k + 3).map(|i| single.replay().get(i).clone()).collect();
        let want = Transition::n_step(&run, 0.9);
        assert_eq!(straight.replay().get(k), &want, "slot {k}");
        assert_eq!(want.steps, 3);
        let r = run[0].reward as f64 + 0.9 * run[1].reward as f64 + 0.81 * run[2].reward as f64;
        assert!((f64::from(want.reward) - r).abs() < 1e-4 * r.abs().max(1.0));
    }
    let mut first = Trainer::new(cfg, 9, &dev).unwrap();
    while first.step < 450 {
        first.step_once().unwrap();
    }
    assert_eq!(
        first.ep.pending.len(),
        2,
        "two decisions wait for their returns"
    );
    let mut resumed = checkpoint::from_bytes(&checkpoint::to_bytes(&first).unwrap(), &dev).unwrap();
    finish(&mut straight);
    finish(&mut resumed);
    assert_same_run(&resumed, &straight);
    let stored = straight.replay().len() + straight.ep.pending.len();
    assert_eq!(stored as u64, straight.step, "each decision stored once");
    // Episode ends store shorter returns: a terminal one has nothing to bootstrap.
    let slots: Vec<usize> = (0..straight.replay().len()).collect();
    let b = straight.batch(&slots, vec![1.0; slots.len()]).unwrap();
    for (i, &s) in slots.iter().enumerate() {
        let t = straight.replay().get(s);
        let want = if t.terminal {
            0.0
        } else {
            0.9f32.powi(i32::from(t.steps) - 1)
        };
        assert!((b.not_done[i] - want).abs() < 1e-6, "slot {s}");
    }
}

#[test]
fn settings_are_set_by_name_and_bad_ones_are_refused_by_name() {
    let c = smoke(100)
        .with_sets(&["alpha=0".into(), "decision_every=12, learn.lr=0.001".into()])
        .unwrap();
    assert_eq!((c.alpha, c.decision_every, c.learn.lr), (0.0, 12, 0.001));
    assert_eq!(c.env().world.ego.decision_every, 12);
    let d = smoke(100)
        .with_sets(&["demo=0.25,demo_driver=idm".into()])
        .unwrap();
    assert_eq!((d.demo, d.demo_driver), (0.25, Teacher::Idm));
    let o = smoke(100)
        .with_sets(&["demo_driver=oracle,demo_price=6000".into()])
        .unwrap();
    assert_eq!(
        (o.demo_driver, o.demo_price),
        (Teacher::Oracle, Some(6000.0))
    );
    for (set, want) in [
        ("gamma=0.9", "no training setting `gamma`"),
        ("learn=1", "group"),
        ("n_step", "KEY=VALUE"),
        ("n_step=x", "n_step"),
        ("n_step=0", "n_step = 0"),
        ("learn.gamma=1.5", "learn.gamma"),
        ("batch=0", "batch"),
        ("decision_every=0", "decision_every"),
        ("learn.lr=NaN", "learn.lr"),
        ("demo=1.5", "demo = 1.5"),
        ("demo=-0.1", "demo = -0.1"),
        ("demo_driver=gbtpa", "demo_driver"),
        ("demo_price=-1", "demo_price = -1"),
        ("demo_price=NaN", "demo_price"),
        ("demo_driver=idm,demo_price=4000", "IDM plans nothing"),
        ("dagger=1.5", "dagger = 1.5"),
        ("dagger=0.5", "learn.imitation > 0"),
    ] {
        let err = format!("{:#}", smoke(100).with_sets(&[set.into()]).unwrap_err());
        assert!(err.contains(want), "{set}: {err}");
    }
}

#[test]
fn the_demonstration_share_is_drawn_per_episode() {
    let share = |p: f64| (0..4_000).filter(|&s| is_demo(s, p)).count() as f64 / 4_000.0;
    assert_eq!((share(0.0), share(1.0)), (0.0, 1.0));
    let quarter = share(0.25);
    assert!((quarter - 0.25).abs() < 0.03, "{quarter}");
}

/// A demonstration is the baseline's trip through the hybrid agent (its command at each
/// decision, as the nearest action), stored like the learner's own decisions; a run
/// resumed in the middle of one re-drives the baseline to where it was and ends exactly
/// where an uninterrupted run does.
#[test]
fn demonstrations_drive_like_their_baseline_and_resume_exactly() {
    demonstrations_like("graph", None);
}

/// The oracle teaches the same way, at the time price asked (0 J/s: its most frugal
/// trips, about 28 % slower than at the default): it plans against the replayed future
/// once, at its first decision, so a resumed demonstration re-plans to the same trip.
#[test]
fn oracle_demonstrations_drive_like_the_oracle_at_their_price_and_resume_exactly() {
    demonstrations_like("oracle", Some(0.0));
}

fn demonstrations_like(teacher: &str, price: Option<f64>) {
    use ecodrive_core::baselines::graph::GraphParams;
    use ecodrive_core::baselines::{GraphPolicy, OraclePolicy};
    use ecodrive_core::config::ValidConfig;
    use ecodrive_core::policy::{Policy, run_episode};
    use ecodrive_core::world::World;
    use rand::SeedableRng;

    let dev = Device::Cpu;
    let cfg = smoke(800)
        .with_sets(&[format!("decision_every=12,demo=1,demo_driver={teacher}")])
        .unwrap();
    let cfg = TrainConfig {
        demo_price: price,
        ..cfg
    };
    let params = GraphParams {
        time_weight: price.unwrap_or(GraphParams::default().time_weight),
        ..GraphParams::default()
    };
    let mut straight = Trainer::new(cfg.clone(), 3, &dev).unwrap();
    finish(&mut straight);
    assert!(straight.journeys.len() >= 2, "{}", straight.journeys.len());
    for (k, j) in straight.journeys.iter().enumerate() {
        assert!(j.demo && j.completed, "journey {k}: {j:?}");
        assert_eq!((j.collisions, j.red_light), (0, 0), "journey {k}");
        // GBTPA itself on the same traffic and entry.
        let seed = super::run::episode_seed(3, k as u64);
        let entry = straight.env.random_entry(seed);
        let valid = ValidConfig::try_from(cfg.env().world).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut world = World::from_valid(&valid, Some(entry.entry()), &mut rng).unwrap();
        let mut baseline: Box<dyn Policy> = match teacher {
            "oracle" => Box::new(OraclePolicy::with_params(world.config(), &params).unwrap()),
            _ => Box::new(GraphPolicy::with_params(world.config(), &params).unwrap()),
        };
        run_episode(&mut world, baseline.as_mut(), |_| {}).unwrap();
        let g = world.ego_run().unwrap().metrics();
        let (dt, de) = (
            j.travel_time_s / g.travel_time_s - 1.0,
            j.energy_kj / g.energy_kj - 1.0,
        );
        assert!(
            dt.abs() < 0.05 && de.abs() < 0.1,
            "journey {k}: {j:?} vs {g:?}"
        );
    }
    let mut first = Trainer::new(cfg, 3, &dev).unwrap();
    while first.step < 450 {
        first.step_once().unwrap();
    }
    assert!(
        first.ep.demo && !first.ep.actions.is_empty(),
        "inside a demonstration"
    );
    let bytes = checkpoint::to_bytes(&first).unwrap();
    let mut resumed = checkpoint::from_bytes(&bytes, &dev).unwrap();
    finish(&mut resumed);
    assert_same_run(&resumed, &straight);
    // A checkpoint whose demonstration the baseline would not have driven is refused.
    let mut tampered = first;
    let a = &mut tampered.ep.actions[0];
    *a = if *a == 0 { 1 } else { 0 };
    let err = format!(
        "{:#}",
        checkpoint::from_bytes(&checkpoint::to_bytes(&tampered).unwrap(), &dev)
            .err()
            .unwrap()
    );
    assert!(err.contains("demonstration"), "{err}");
}

/// Each journey logs how long each of the manager's rules drove: never more than the trip,
/// and an exploring learner meets the rules (it brakes toward stopped queues and starts
/// from the line); the log holds them as named columns.
#[test]
fn journeys_log_the_seconds_each_rule_drove() {
    use super::run::RULES;
    let mut t = Trainer::new(smoke(2_500), 4, &Device::Cpu).unwrap();
    finish(&mut t);
    let mut total = [0.0; RULES.len()];
    for j in &t.journeys {
        let ruled: f64 = j.rule_s.iter().sum();
        assert!(j.rule_s.iter().all(|&s| s >= 0.0), "{j:?}");
        assert!(ruled <= j.travel_time_s + 1e-9, "{j:?}");
        for (sum, s) in total.iter_mut().zip(j.rule_s) {
            *sum += s;
        }
    }
    assert!(total.iter().sum::<f64>() > 0.0, "{total:?}");
    let path = std::env::temp_dir().join(format!("ecodrive-rules-{}.csv", std::process::id()));
    crate::cmd::train::log::write_csv(&path, &t.journeys).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header[header.len() - RULES.len()..],
        [
            "emergency_s",
            "stop_in_red_s",
            "start_in_green_s",
            "queue_start_s"
        ]
    );
    let last = header.len() - 1;
    for (line, j) in lines.zip(&t.journeys) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), header.len(), "{line}");
        assert_eq!(
            fields[last].parse::<f64>().unwrap(),
            (j.rule_s[3] * 100.0).round() / 100.0
        );
    }
}

/// The crossing shaping adds `k (eta - gamma eta')` to each stored reward: along every trip
/// that ends at the exit the additions telescope to k times the earliest crossing of its
/// first state, and it changes nothing else (the actions, the journeys and their returns,
/// which stay the reward's own).
#[test]
fn the_crossing_shaping_telescopes_along_each_trip_and_changes_nothing_else() {
    let dev = Device::Cpu;
    let (k, gamma) = (2.0, 0.9);
    let plain_cfg = smoke(4000)
        .with_sets(&["learn.gamma=0.9,observe=4000,replay=4000,decision_every=12".into()])
        .unwrap();
    let shaped_cfg = plain_cfg.clone().with_sets(&["shaping=2".into()]).unwrap();
    let mut plain = Trainer::new(plain_cfg.clone(), 9, &dev).unwrap();
    let mut shaped = Trainer::new(shaped_cfg, 9, &dev).unwrap();
    finish(&mut plain);
    finish(&mut shaped);
    assert_eq!(plain.journeys, shaped.journeys);
    let mut env = ecodrive_core::agent::Env::new(plain_cfg.env()).unwrap();
    let (mut first, mut checked) = (0, 0);
    for j in &plain.journeys {
        let last = j.step as usize;
        let (mut sum, mut discount) = (0.0, 1.0);
        for i in first..last {
            let (a, b) = (plain.replay().get(i), shaped.replay().get(i));
            assert_eq!(a.action, b.action);
            sum += discount * f64::from(b.reward - a.reward);
            discount *= gamma;
        }
        if j.completed {
            env.reset(episode_seed(9, j.episode), None).unwrap();
            let want = k * env.crossing_eta();
            assert!(want > 0.0);
            assert!(
                (sum - want).abs() < 1e-3 * want,
                "trip {}: {sum} vs {want}",
                j.episode
            );
            checked += 1;
        }
        first = last;
    }
    assert!(checked >= 3, "{checked} trips checked");
    // The exported manifest records the weight (absent without shaping).
    let dir = std::env::temp_dir().join(format!("ecodrive-shaping-{}", std::process::id()));
    for (t, want) in [(&plain, None), (&shaped, Some(k))] {
        crate::cmd::export::write_policy(t, &dir).unwrap();
        let text = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
        let m = ecodrive_core::network::Manifest::from_json(&text).unwrap();
        assert_eq!(m.learning.unwrap().shaping, want);
    }
    std::fs::remove_dir_all(&dir).ok();
    let err = plain_cfg.with_sets(&["shaping=-1".into()]).unwrap_err();
    assert!(format!("{err:#}").contains("shaping"), "{err:#}");
}

/// DAgger: in a watched episode the learner drives (while nothing is learned its actions
/// are an unwatched run's) and each stored decision carries the teacher's action at the
/// learner's own state, the label a GBTPA riding along the same trip gives; demonstrations
/// carry none; a run resumed inside a watched episode ends exactly where an uninterrupted
/// one does; the exported manifest records the share.
#[test]
fn a_watching_teacher_labels_the_learners_own_decisions_and_resumes_exactly() {
    use ecodrive_core::agent::{Action, Env};
    use ecodrive_core::baselines::GraphPolicy;
    use ecodrive_core::policy::Policy;

    let dev = Device::Cpu;
    let plain_cfg = smoke(1200)
        .with_sets(&["decision_every=12,observe=1200,replay=2000,n_step=3".into()])
        .unwrap()
        .with_sets(&["learn.imitation=1".into()])
        .unwrap();
    let watched_cfg = plain_cfg.clone().with_sets(&["dagger=1".into()]).unwrap();
    let mut plain = Trainer::new(plain_cfg, 6, &dev).unwrap();
    let mut watched = Trainer::new(watched_cfg.clone(), 6, &dev).unwrap();
    finish(&mut plain);
    finish(&mut watched);
    assert_eq!(plain.journeys, watched.journeys);
    assert!(watched.journeys.len() >= 2, "{}", watched.journeys.len());
    // The labels, re-derived by a GBTPA watching each trip decision by decision.
    let mut env = Env::new(watched_cfg.env()).unwrap();
    let (mut i, mut differ) = (0, 0);
    for j in &watched.journeys {
        env.reset(episode_seed(6, j.episode), None).unwrap();
        let world = env.world().unwrap();
        let mut teacher = GraphPolicy::new(world.config()).unwrap();
        let max_accel = world.config().ego.max_accel;
        while i < j.step as usize {
            let (a, b) = (plain.replay().get(i), watched.replay().get(i));
            assert_eq!((a.action, a.expert, b.demo), (b.action, None, false));
            let cmd = teacher.act(env.world().unwrap()).unwrap();
            let label = Action::nearest(&cmd, max_accel).index() as u8;
            assert_eq!(b.expert, Some(label), "decision {i}");
            differ += usize::from(label != b.action);
            env.step(usize::from(b.action)).unwrap();
            i += 1;
        }
    }
    assert!(
        differ > 0,
        "the labels are the teacher's, not the actions taken"
    );
    // Resumed inside a watched episode (with labelled decisions still pending).
    let mut first = Trainer::new(watched_cfg.clone(), 6, &dev).unwrap();
    while first.step < 500 || first.ep.pending.is_empty() {
        first.step_once().unwrap();
    }
    assert!(first.watched() && first.ep.pending.iter().all(|t| t.expert.is_some()));
    let bytes = checkpoint::to_bytes(&first).unwrap();
    let mut resumed = checkpoint::from_bytes(&bytes, &dev).unwrap();
    finish(&mut resumed);
    assert_same_run(&resumed, &watched);
    // Demonstrations are the teacher's own decisions: nothing to label.
    let demo_cfg = watched_cfg.clone().with_sets(&["demo=1".into()]).unwrap();
    let mut demo = Trainer::new(demo_cfg.with_steps(200), 6, &dev).unwrap();
    finish(&mut demo);
    assert!((0..demo.replay().len()).all(|i| {
        let t = demo.replay().get(i);
        t.demo && t.expert.is_none()
    }));
    let dir = std::env::temp_dir().join(format!("ecodrive-dagger-{}", std::process::id()));
    crate::cmd::export::write_policy(&watched, &dir).unwrap();
    let text = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let m = ecodrive_core::network::Manifest::from_json(&text).unwrap();
    assert_eq!(m.learning.unwrap().dagger, Some(1.0));
}
