//! The agent's observation: the 13-value vector select-stacked into a sequence of 4 for the
//! LSTM (oldest first), and, when the camera is on, its select-stacked 12x80x80 tensor.
//!
//! The kept frames are the ones at the agent's decisions: `decision_every` is the paper's
//! N_select, so one frame in every N_select physics steps is kept and the last
//! [`STACK`] kept frames form the observation. An episode's first frame fills the stack.

use crate::ego::sensors::OBS_LEN;

/// N_stack: kept frames per observation.
pub const STACK: usize = 4;

/// What the action source sees at a decision.
#[derive(Debug, Clone, PartialEq)]
pub struct Obs {
    /// The last [`STACK`] scaled observation vectors, oldest first.
    pub vectors: [[f32; OBS_LEN]; STACK],
    /// The camera's select-stacked (3 STACK)x80x80 u8 tensor, oldest frame first, when the
    /// camera is on (see [`crate::camera::Camera::tensor`]).
    pub image: Option<Box<[u8]>>,
}

impl Obs {
    /// The newest observation vector.
    pub fn latest(&self) -> &[f32; OBS_LEN] {
        &self.vectors[STACK - 1]
    }

    /// The sequence flattened row by row (STACK x OBS_LEN), as a network input.
    pub fn vector_flat(&self) -> Vec<f32> {
        self.vectors.iter().flatten().copied().collect()
    }
}

/// The select-stack of observation vectors.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VectorStack {
    frames: Option<[[f32; OBS_LEN]; STACK]>,
}

impl VectorStack {
    /// Forgets the episode: the next push fills the stack.
    pub fn clear(&mut self) {
        self.frames = None;
    }

    /// Keeps one frame (the newest).
    pub fn push(&mut self, v: [f32; OBS_LEN]) {
        match self.frames.as_mut() {
            None => self.frames = Some([v; STACK]),
            Some(f) => {
                f.rotate_left(1);
                f[STACK - 1] = v;
            }
        }
    }

    /// The stacked frames, or None before the first push.
    pub fn frames(&self) -> Option<[[f32; OBS_LEN]; STACK]> {
        self.frames
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(x: f32) -> [f32; OBS_LEN] {
        [x; OBS_LEN]
    }

    #[test]
    fn the_first_frame_fills_the_stack_then_frames_shift_oldest_first() {
        let mut s = VectorStack::default();
        assert_eq!(s.frames(), None);
        s.push(frame(1.0));
        assert_eq!(s.frames().unwrap(), [frame(1.0); STACK]);
        s.push(frame(2.0));
        s.push(frame(3.0));
        assert_eq!(
            s.frames().unwrap(),
            [frame(1.0), frame(1.0), frame(2.0), frame(3.0)]
        );
        s.push(frame(4.0));
        s.push(frame(5.0));
        let obs = Obs {
            vectors: s.frames().unwrap(),
            image: None,
        };
        assert_eq!(
            obs.vectors,
            [frame(2.0), frame(3.0), frame(4.0), frame(5.0)]
        );
        assert_eq!(obs.latest(), &frame(5.0));
        assert_eq!(obs.vector_flat().len(), STACK * OBS_LEN);
        assert_eq!(obs.vector_flat()[OBS_LEN], 3.0);
        s.clear();
        s.push(frame(9.0));
        assert_eq!(s.frames().unwrap(), [frame(9.0); STACK]);
    }
}
