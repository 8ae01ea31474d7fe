//! The fast path against candle's composition of the same network, on random inputs.

use std::collections::HashMap;

use candle_core::{Device, Tensor};
use ecodrive_core::agent::ACTION_COUNT;
use ecodrive_core::network::{NetConfig, Preset};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::FastLearner;
use super::layout::VECTOR_LEN;
use crate::train::candle::CandleLearner;
use crate::train::learner::{Batch, IMAGE_LEN, LearnConfig};

fn batch(n: usize, camera: bool, seed: u64) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let img = if camera { n * IMAGE_LEN } else { 0 };
    let mut bytes = |len: usize| -> Vec<u8> { (0..len).map(|_| rng.random()).collect() };
    let (images, next_images) = (bytes(img), bytes(img));
    let mut floats = |len: usize, lo: f32, hi: f32| -> Vec<f32> {
        (0..len).map(|_| rng.random_range(lo..hi)).collect()
    };
    Batch {
        images,
        next_images,
        vectors: floats(n * VECTOR_LEN, -1.5, 1.5),
        next_vectors: floats(n * VECTOR_LEN, -1.5, 1.5),
        // Every action, and rewards large enough that some TD errors pass the Huber knee.
        actions: (0..n as u32)
            .map(|i| (i * 5) % ACTION_COUNT as u32)
            .collect(),
        rewards: floats(n, -3.0, 3.0),
        not_done: (0..n).map(|i| if i % 4 == 0 { 0.0 } else { 1.0 }).collect(),
        weights: floats(n, 0.2, 1.0),
        demo: (0..n).map(|i| if i % 3 == 1 { 1.0 } else { 0.0 }).collect(),
        // Every other imitated decision is labelled with another action than its own (a
        // watching teacher's, DAgger). Some offsets walk the three Adam steps below onto a
        // ReLU's kink in the smoke network, where the learners' roundings fall either side.
        labels: (0..n as u32)
            .map(|i| (i * 5 + if i % 6 == 4 { 5 } else { 0 }) % ACTION_COUNT as u32)
            .collect(),
    }
}

fn learn() -> LearnConfig {
    LearnConfig {
        lr: 1e-3,
        lr_end: None,
        gamma: 0.99,
        double: true,
        imitation: 0.0,
        margin: 0.8,
    }
}

fn max_abs(v: &[f32]) -> f32 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `a` equals `b` up to float rounding: within `tol` of b's largest magnitude.
fn close(what: &str, a: &[f32], b: &[f32], tol: f32) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = max_abs(b).max(1e-3);
    let worst = a
        .iter()
        .zip(b)
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        worst <= tol * scale,
        "{what}: differs by {worst} (scale {scale})"
    );
}

fn flat(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1().unwrap()
}

fn both(net: &NetConfig, cfg: LearnConfig) -> (FastLearner, CandleLearner) {
    (
        FastLearner::new(net, cfg, 9).unwrap(),
        CandleLearner::new(net, cfg, 9, &Device::Cpu).unwrap(),
    )
}

/// Every preset's shape family (camera + LSTM, and the vector-only network): the same
/// Q-values, loss and per-parameter gradients as candle's autograd, plain and Double DQN,
/// with and without the imitation loss, and still the same network after several Adam
/// steps.
#[test]
fn the_fast_path_equals_candles_composition() {
    let small_cpu = NetConfig {
        conv: Some([8, 16, 16]),
        lstm: 24,
        dense: vec![48, 24],
    };
    for (net, camera) in [
        (Preset::Smoke.net(), true),
        (small_cpu, true),
        (Preset::Vector.net(), false),
    ] {
        // Plain and Double DQN, and Double DQN with DQfD's margin loss on a third of it.
        for (double, imitation) in [(true, 0.0), (false, 0.0), (true, 1.5)] {
            let cfg = LearnConfig {
                double,
                imitation,
                ..learn()
            };
            let (mut fast, mut slow) = both(&net, cfg);
            let b = batch(6, camera, 3);
            let q = fast.q_values(&b.images, &b.vectors, 6);
            let want: Vec<f32> = slow.q_values(&b.images, &b.vectors, 6).unwrap().concat();
            close("q-values", &q, &want, 1e-5);
            let (lf, ls) = (fast.eval_loss(&b).unwrap(), slow.eval_loss(&b).unwrap());
            close("loss", &[lf], &[ls], 1e-5);
            let gf = fast.gradients_map(&b).unwrap();
            let gs: HashMap<String, Tensor> = slow.gradients(&b).unwrap();
            assert_eq!(gf.len(), gs.len());
            for (name, g) in &gs {
                close(name, &flat(&gf[name]), &flat(g), 1e-4);
            }
            for _ in 0..3 {
                let (uf, us) = (fast.update(&b).unwrap(), slow.update(&b).unwrap());
                close("td", &uf.td, &us.td, 1e-4);
            }
            let after = fast.q_values(&b.next_images, &b.next_vectors, 6);
            let want: Vec<f32> = slow
                .q_values(&b.next_images, &b.next_vectors, 6)
                .unwrap()
                .concat();
            close("q-values after updates", &after, &want, 1e-4);
        }
    }
}

/// Checkpoint state written by one learner loads into the other, for a network whose
/// matrices are stored unpadded (smoke) and one whose rows are padded (vector).
#[test]
fn the_state_is_the_candle_learners() {
    for (net, camera) in [(Preset::Smoke.net(), true), (Preset::Vector.net(), false)] {
        let (mut fast, mut slow) = both(&net, learn());
        let b = batch(4, camera, 5);
        slow.update(&b).unwrap();
        let (state, t) = slow.state().unwrap();
        fast.load_state(&state, t).unwrap();
        let (back, t2) = fast.state().unwrap();
        assert_eq!(t2, t);
        assert_eq!(back.len(), state.len());
        for (k, v) in &state {
            assert_eq!(flat(&back[k]), flat(v), "{k}");
        }
    }
    let net = Preset::Smoke.net();
    let (mut fast, mut slow) = both(&net, learn());
    slow.update(&batch(4, true, 5)).unwrap();
    let (state, t) = slow.state().unwrap();
    let mut missing = state.clone();
    missing.remove("online.lstm.weight_hh_l0");
    let e = fast.load_state(&missing, t).unwrap_err().to_string();
    assert!(e.contains("online.lstm.weight_hh_l0"), "{e}");
}

/// Malformed batches are errors naming the problem, and leave the weights alone.
#[test]
fn malformed_batches_are_refused() {
    let (mut fast, _) = both(&Preset::Smoke.net(), learn());
    let before = fast.online_map().unwrap();
    let mut refused = |spoil: fn(&mut Batch), says: &str| {
        let mut b = batch(4, true, 1);
        spoil(&mut b);
        let err = fast.update(&b).unwrap_err().to_string();
        assert!(err.contains(says), "{says}: {err}");
    };
    refused(
        |b| {
            b.images.pop();
        },
        "image values",
    );
    refused(|b| b.actions[2] = 13, "action 13");
    refused(|b| b.demo.push(1.0), "demonstration flags");
    refused(|b| b.labels.push(1), "imitation labels");
    refused(|b| b.labels[1] = 13, "action 13");
    refused(|b| b.rewards[0] = f32::NAN, "not finite");
    let after = fast.online_map().unwrap();
    for (k, v) in &before {
        assert_eq!(flat(&after[k]), flat(v), "{k}");
    }
}

/// DQfD's margin loss teaches the labelled actions: on imitated terminal decisions worth
/// nothing, the greedy action becomes the label in every state (the demonstrated action,
/// or a watching teacher's where it differs from the action taken), by at least most of
/// the margin; without the loss the other actions are never pushed down.
#[test]
fn the_margin_loss_makes_the_labelled_action_greedy() {
    let net = Preset::Vector.net();
    let mut b = batch(16, false, 7);
    b.rewards.fill(0.0);
    b.not_done.fill(0.0);
    b.weights.fill(1.0);
    b.demo.fill(1.0);
    b.labels = (0..16)
        .map(|k| (b.actions[k] + (k as u32 % 2) * (1 + k as u32 % 5)) % ACTION_COUNT as u32)
        .collect();
    assert!((0..16).any(|k| b.label(k) != b.actions[k]));
    let imitated = |imitation: f64| {
        let cfg = LearnConfig {
            imitation,
            ..learn()
        };
        let mut fast = FastLearner::new(&net, cfg, 4).unwrap();
        for _ in 0..300 {
            fast.update(&b).unwrap();
        }
        let q = fast.q_values(&b.images, &b.vectors, 16);
        (0..16)
            .filter(|&k| {
                let row = &q[k * ACTION_COUNT..(k + 1) * ACTION_COUNT];
                let a = b.label(k) as usize;
                (0..ACTION_COUNT).all(|j| j == a || row[j] < row[a] - 0.5)
            })
            .count()
    };
    assert_eq!(imitated(1.0), 16);
    assert!(imitated(0.0) < 16);
}

/// `set_lr` is the step size of the next update on both learners: Adam's first step moves
/// every parameter by about lr (its moments are then g and g^2), so twice the rate moves
/// each twice as far.
#[test]
fn set_lr_scales_the_next_step_on_both_learners() {
    let net = Preset::Vector.net();
    let b = batch(8, false, 11);
    let flat = |map: HashMap<String, Tensor>| -> Vec<f32> {
        let mut names: Vec<_> = map.keys().cloned().collect();
        names.sort();
        names
            .iter()
            .flat_map(|n| map[n].flatten_all().unwrap().to_vec1::<f32>().unwrap())
            .collect()
    };
    let moved = |lr: f64, candle: bool| -> Vec<f32> {
        let (before, after) = if candle {
            let mut l = CandleLearner::new(&net, learn(), 3, &Device::Cpu).unwrap();
            let before = flat(l.online_map().unwrap());
            l.set_lr(lr);
            l.update(&b).unwrap();
            (before, flat(l.online_map().unwrap()))
        } else {
            let mut l = FastLearner::new(&net, learn(), 3).unwrap();
            let before = flat(l.online_map().unwrap());
            l.set_lr(lr);
            l.update(&b).unwrap();
            (before, flat(l.online_map().unwrap()))
        };
        after.iter().zip(&before).map(|(a, b)| a - b).collect()
    };
    for candle in [false, true] {
        let (one, two) = (moved(1e-3, candle), moved(2e-3, candle));
        let (mut n, mut big) = (0, 0);
        for (x, y) in one.iter().zip(&two) {
            if x.abs() > 5e-4 {
                big += 1;
                n += usize::from(((y / x) - 2.0).abs() < 1e-2);
            }
        }
        assert!(
            big > 100 && n == big,
            "candle {candle}: {n} of {big} doubled"
        );
    }
}
