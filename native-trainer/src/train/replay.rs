//! Prioritized replay (proportional, Schaul et al. 2016) with memory-efficient frames.
//!
//! Each kept 3x80x80 camera frame is stored once as u8 and referenced by id from every
//! stack it belongs to (a transition's state and next state share three of their four
//! frames, consecutive transitions share more), so the paper's 50,000 transitions take
//! about 50,000 frames (~0.96 GB) instead of 8 per transition (~7.7 GB as u8).

use std::collections::VecDeque;

use anyhow::{Context, bail};
use ecodrive_core::agent::{ACTION_COUNT, STACK};
use ecodrive_core::camera::Input;
use ecodrive_core::ego::sensors::OBS_LEN;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::bytes::{Reader, Writer};
use super::sumtree::SumTree;

/// Bytes of one stored frame (3x80x80).
pub const FRAME_LEN: usize = std::mem::size_of::<Input>();
/// The stacked observation vectors of a state, oldest first.
pub type Sequence = [[f32; OBS_LEN]; STACK];
/// Added to |TD| so no transition's priority reaches zero.
const PRIORITY_EPS: f64 = 1e-6;

/// One stored decision, or `steps` consecutive ones of an n-step return. Camera stacks are
/// frame ids, oldest first.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Transition {
    pub frames: [u64; STACK],
    pub next_frames: [u64; STACK],
    pub vectors: Sequence,
    pub next_vectors: Sequence,
    pub action: u8,
    /// The (discounted) reward over its `steps` decisions.
    pub reward: f32,
    /// A true end (exit or collision): no bootstrap. Time-limit ends are not terminal.
    pub terminal: bool,
    /// Decisions from the state to the next state (the target bootstraps with
    /// gamma^steps).
    pub steps: u8,
    /// A baseline's decision (a demonstration), not the learner's.
    pub demo: bool,
    /// A watching teacher's action at this state, where the learner drove (DAgger,
    /// `TrainConfig::dagger`): what the margin loss teaches here.
    #[serde(default)]
    pub expert: Option<u8>,
}

impl Transition {
    /// The n-step transition over `run` (consecutive one-step transitions of an episode):
    /// the first's state and action, the last's next state, rewards discounted by `gamma`.
    pub fn n_step(run: &[Transition], gamma: f64) -> Transition {
        let (first, last) = (&run[0], &run[run.len() - 1]);
        let mut reward = 0.0;
        for t in run.iter().rev() {
            reward = f64::from(t.reward) + gamma * reward;
        }
        Transition {
            next_frames: last.next_frames,
            next_vectors: last.next_vectors,
            reward: reward as f32,
            terminal: last.terminal,
            steps: run.len() as u8,
            ..first.clone()
        }
    }
}

/// Frames by id, oldest first; ids grow by one per stored frame.
#[derive(Debug, Clone, Default, PartialEq)]
struct FrameStore {
    base: u64,
    frames: VecDeque<Box<[u8]>>,
}

impl FrameStore {
    fn push(&mut self, frame: &[u8]) -> u64 {
        self.frames.push_back(frame.into());
        self.base + self.frames.len() as u64 - 1
    }

    fn get(&self, id: u64) -> Option<&[u8]> {
        let i = id.checked_sub(self.base)?;
        self.frames.get(usize::try_from(i).ok()?).map(|f| &f[..])
    }

    /// Drops every frame older than `id`.
    fn drop_before(&mut self, id: u64) {
        while self.base < id && !self.frames.is_empty() {
            self.frames.pop_front();
            self.base += 1;
        }
    }
}

/// A sampled batch: slots and their normalised importance weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub slots: Vec<usize>,
    pub weights: Vec<f32>,
}

/// The replay memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    capacity: usize,
    alpha: f64,
    items: Vec<Transition>,
    /// Slot the next push writes.
    next: usize,
    tree: SumTree,
    max_priority: f64,
    frames: FrameStore,
}

impl Replay {
    pub fn new(capacity: usize, alpha: f64) -> Self {
        Self {
            capacity,
            alpha,
            items: Vec::with_capacity(capacity.min(1 << 16)),
            next: 0,
            tree: SumTree::new(capacity),
            max_priority: 1.0,
            frames: FrameStore::default(),
        }
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn get(&self, slot: usize) -> &Transition {
        &self.items[slot]
    }

    /// Frames held now.
    #[cfg(test)]
    pub fn frame_count(&self) -> usize {
        self.frames.frames.len()
    }

    /// Stores a camera frame; its id goes into the stacks of later transitions.
    pub fn push_frame(&mut self, frame: &Input) -> u64 {
        self.frames.push(frame)
    }

    /// Stores a transition at the maximum priority seen so far, evicting the oldest when
    /// full, and frees the frames no stored transition needs any more (`keep_from`: the
    /// oldest frame id the running episode still needs).
    pub fn push(&mut self, t: Transition, keep_from: u64) {
        let slot = self.next;
        if self.items.len() < self.capacity {
            self.items.push(t);
        } else {
            self.items[slot] = t;
        }
        self.tree.set(slot, self.max_priority);
        self.next = (slot + 1) % self.capacity;
        let oldest = if self.items.len() < self.capacity {
            0
        } else {
            self.next
        };
        let needed = self.items[oldest].frames[0].min(keep_from);
        self.frames.drop_before(needed);
    }

    /// Draws `n` slots proportionally to priority^alpha, one from each of `n` equal
    /// segments of the total, with importance weights (N P(i))^-beta divided by the batch's
    /// largest.
    pub fn sample(&self, n: usize, beta: f64, rng: &mut ChaCha8Rng) -> Sample {
        let total = self.tree.total();
        let seg = total / n as f64;
        let len = self.len() as f64;
        let slots: Vec<usize> = (0..n)
            .map(|i| {
                let lo = seg * i as f64;
                let m = rng.random_range(lo..lo + seg);
                self.tree.find(m).min(self.len() - 1)
            })
            .collect();
        let raw: Vec<f64> = slots
            .iter()
            .map(|&s| (len * self.tree.get(s) / total).powf(-beta))
            .collect();
        let max = raw.iter().copied().fold(f64::MIN_POSITIVE, f64::max);
        Sample {
            slots,
            weights: raw.iter().map(|w| (w / max) as f32).collect(),
        }
    }

    /// Sets the priorities of `slots` to (|td| + eps)^alpha.
    pub fn update(&mut self, slots: &[usize], td: &[f32]) {
        for (&s, &d) in slots.iter().zip(td) {
            let p = (f64::from(d.abs()) + PRIORITY_EPS).powf(self.alpha);
            self.max_priority = self.max_priority.max(p);
            self.tree.set(s, p);
        }
    }

    /// Priority of a slot.
    #[cfg(test)]
    pub fn priority(&self, slot: usize) -> f64 {
        self.tree.get(slot)
    }

    /// Writes the 4 frames of a stack into `out` (12x80x80), the camera's bytes.
    pub fn stack_into(&self, ids: &[u64; STACK], out: &mut [u8]) -> anyhow::Result<()> {
        for (k, &id) in ids.iter().enumerate() {
            let f = self
                .frames
                .get(id)
                .with_context(|| format!("replay frame {id} is gone"))?;
            out[k * FRAME_LEN..(k + 1) * FRAME_LEN].copy_from_slice(f);
        }
        Ok(())
    }

    /// The stack as u8 bytes, exactly as the camera produced it.
    pub fn stack_bytes(&self, ids: &[u64; STACK]) -> Option<Vec<u8>> {
        let mut v = Vec::with_capacity(STACK * FRAME_LEN);
        for &id in ids {
            v.extend_from_slice(self.frames.get(id)?);
        }
        Some(v)
    }

    pub fn write(&self, w: &mut Writer) {
        w.u64(self.capacity as u64);
        w.f64(self.alpha);
        w.u64(self.next as u64);
        w.f64(self.max_priority);
        w.u64(self.items.len() as u64);
        for t in &self.items {
            for id in t.frames.iter().chain(&t.next_frames) {
                w.u64(*id);
            }
            for v in t.vectors.iter().chain(&t.next_vectors).flatten() {
                w.f32(*v);
            }
            w.u8(t.action);
            w.f32(t.reward);
            // Flags: bit 0 terminal, bit 1 demonstration, bit 2 a watching teacher's label,
            // its action in bits 4-7 (older checkpoints: bits 0 and 1 only).
            let label = t.expert.map_or(0, |a| 4 | (a << 4));
            w.u8(u8::from(t.terminal) | (u8::from(t.demo) << 1) | label);
            w.u8(t.steps);
        }
        for p in self.tree.leaves() {
            w.f64(*p);
        }
        w.u64(self.frames.base);
        w.u64(self.frames.frames.len() as u64);
        for f in &self.frames.frames {
            w.bytes(f);
        }
    }

    pub fn read(r: &mut Reader) -> anyhow::Result<Self> {
        let capacity = r.usize()?;
        let alpha = r.f64()?;
        let next = r.usize()?;
        let max_priority = r.f64()?;
        let n = r.usize()?;
        if n > capacity || next >= capacity.max(1) {
            bail!("replay: {n} items / slot {next} in a memory of {capacity}");
        }
        let mut items = Vec::with_capacity(n.min(r.remaining()));
        for _ in 0..n {
            let mut ids = [0u64; 2 * STACK];
            for id in &mut ids {
                *id = r.u64()?;
            }
            let mut seq = [[[0f32; OBS_LEN]; STACK]; 2];
            for v in seq.iter_mut().flatten().flatten() {
                *v = r.f32()?;
            }
            let (action, reward, flags) = (r.u8()?, r.f32()?, r.u8()?);
            let expert = (flags & 4 != 0).then_some(flags >> 4);
            let valid = match expert {
                None => flags <= 3,
                Some(a) => flags & 8 == 0 && usize::from(a) < ACTION_COUNT,
            };
            if !valid {
                bail!("replay: transition flags {flags:#x}");
            }
            items.push(Transition {
                frames: std::array::from_fn(|k| ids[k]),
                next_frames: std::array::from_fn(|k| ids[STACK + k]),
                vectors: seq[0],
                next_vectors: seq[1],
                action,
                reward,
                terminal: flags & 1 != 0,
                steps: r.u8()?,
                demo: flags & 2 != 0,
                expert,
            });
            if !(1..=64).contains(&items[items.len() - 1].steps) {
                bail!(
                    "replay: a transition of {} steps",
                    items[items.len() - 1].steps
                );
            }
        }
        let leaves: Vec<f64> = (0..capacity).map(|_| r.f64()).collect::<Result<_, _>>()?;
        let base = r.u64()?;
        let count = r.usize()?;
        let mut frames = VecDeque::with_capacity(count.min(r.remaining() / FRAME_LEN));
        for _ in 0..count {
            frames.push_back(r.bytes(FRAME_LEN)?.into());
        }
        Ok(Self {
            capacity,
            alpha,
            items,
            next,
            tree: SumTree::from_leaves(&leaves),
            max_priority,
            frames: FrameStore { base, frames },
        })
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn tr(frames: [u64; STACK], next: [u64; STACK], r: f32) -> Transition {
        Transition {
            frames,
            next_frames: next,
            vectors: [[r; 13]; STACK],
            next_vectors: [[r + 1.0; 13]; STACK],
            action: 3,
            reward: r,
            terminal: false,
            steps: 1,
            demo: r > 2.0,
            expert: (r > 1.0).then_some(7),
        }
    }

    #[test]
    fn new_transitions_get_the_max_priority_and_updates_follow_td() {
        let mut m = Replay::new(4, 0.6);
        m.push(tr([0; 4], [0; 4], 0.0), 0);
        assert_eq!(m.priority(0), 1.0);
        m.update(&[0], &[3.0]);
        let p = (3.0f64 + 1e-6).powf(0.6);
        assert!((m.priority(0) - p).abs() < 1e-12);
        m.push(tr([0; 4], [0; 4], 1.0), 0);
        assert_eq!(m.priority(1), p, "new ones enter at the max seen");
    }

    #[test]
    fn importance_weights_undo_the_sampling_bias_and_peak_at_one() {
        let mut m = Replay::new(2, 1.0);
        m.push(tr([0; 4], [0; 4], 0.0), 0);
        m.push(tr([0; 4], [0; 4], 1.0), 0);
        m.update(&[0, 1], &[1.0, 3.0]);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let s = m.sample(64, 1.0, &mut rng);
        for (&slot, &w) in s.slots.iter().zip(&s.weights) {
            // P = 0.25 / 0.75 (up to eps): w ~ 1/(2P), normalised by the largest (slot 0's).
            let want = if slot == 0 { 1.0 } else { 1.0 / 3.0 };
            assert!((w - want).abs() < 1e-4, "slot {slot}: {w}");
        }
        assert!(s.slots.contains(&0) && s.slots.contains(&1));
        let flat = m.sample(8, 0.0, &mut rng);
        assert!(
            flat.weights.iter().all(|&w| w == 1.0),
            "beta 0 gives no correction"
        );
    }

    #[test]
    fn frames_are_stored_once_shared_and_freed_with_their_last_transition() {
        let mut m = Replay::new(2, 0.6);
        let frame = |v: u8| -> Box<Input> { Box::new([v; FRAME_LEN]) };
        let f: Vec<u64> = (0..4).map(|v| m.push_frame(&frame(v))).collect();
        m.push(tr([f[0]; 4], [f[0], f[0], f[0], f[1]], 0.0), f[0]);
        m.push(
            tr([f[0], f[0], f[0], f[1]], [f[0], f[0], f[1], f[2]], 1.0),
            f[0],
        );
        assert_eq!(m.frame_count(), 4, "eight stacks, four frames");
        let bytes = m.stack_bytes(&m.get(1).next_frames).unwrap();
        assert_eq!(&bytes[2 * FRAME_LEN..3 * FRAME_LEN], &[1; FRAME_LEN][..]);
        // The third evicts the first, but the second still needs frame 0; the fourth
        // evicts the second and frees it.
        m.push(
            tr([f[1], f[1], f[2], f[3]], [f[1], f[2], f[3], f[3]], 2.0),
            f[1],
        );
        assert_eq!(m.frame_count(), 4);
        m.push(
            tr([f[1], f[2], f[3], f[3]], [f[2], f[3], f[3], f[3]], 3.0),
            f[1],
        );
        assert_eq!(m.frame_count(), 3);
        assert!(m.stack_bytes(&[f[0]; 4]).is_none());
        let mut w = Writer::default();
        m.write(&mut w);
        let back = Replay::read(&mut Reader::new(&w.into_inner())).unwrap();
        assert_eq!(back, m);
    }

    /// A transition's flags byte holds its ends, demonstration and label; a byte no writer
    /// makes (a label out of range, a stray bit) is refused by name.
    #[test]
    fn a_labelled_transition_round_trips_and_bad_flags_are_refused() {
        let bytes = |expert: Option<u8>| {
            let mut m = Replay::new(2, 0.6);
            m.push(
                Transition {
                    expert,
                    ..tr([0; 4], [0; 4], 0.0)
                },
                0,
            );
            let mut w = Writer::default();
            m.write(&mut w);
            (m, w.into_inner())
        };
        let (plain, unlabelled) = bytes(None);
        let (labelled, with_label) = bytes(Some(12));
        assert_eq!(
            Replay::read(&mut Reader::new(&with_label)).unwrap(),
            labelled
        );
        assert_eq!(Replay::read(&mut Reader::new(&unlabelled)).unwrap(), plain);
        let at = (0..with_label.len())
            .find(|&i| with_label[i] != unlabelled[i])
            .expect("the label is written");
        assert_eq!(with_label[at], 4 | (12 << 4));
        for bad in [0x30, 4 | (13 << 4), 8] {
            let mut spoiled = with_label.clone();
            spoiled[at] = bad;
            let err = Replay::read(&mut Reader::new(&spoiled)).unwrap_err();
            assert!(
                err.to_string().contains("transition flags"),
                "{bad:#x}: {err}"
            );
        }
    }
}
