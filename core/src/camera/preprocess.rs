//! The network's view: area-average resize to 80x80, then select-stack.
//!
//! Layout (u8, channel-major, ready to become a tensor): one input is 3x80x80 (R, G, B
//! planes); the stack is 12x80x80 with kept frame k (oldest first) at channels 3k..3k+3.
//! The 13-value observation vector is stacked the same way into a 4x13 sequence.

use super::{FRAME_PIXELS, Frame, HEIGHT, WIDTH};
use crate::ego::sensors::OBS_LEN;

/// Side of the network's square input, pixels.
pub const INPUT_SIZE: usize = 80;
/// Pixels in one input plane.
pub const INPUT_PLANE: usize = INPUT_SIZE * INPUT_SIZE;
/// Kept frames in the stack (the paper's N_stack).
pub const N_STACK: usize = 4;
/// One resized frame, planar RGB: 3x80x80.
pub type Input = [u8; 3 * INPUT_PLANE];
/// Bytes of the stacked input, (3 N_STACK)x80x80.
pub const TENSOR_LEN: usize = N_STACK * 3 * INPUT_PLANE;
/// The stacked observation vectors, oldest first.
pub type Sequence = [[f32; OBS_LEN]; N_STACK];

const FX: usize = WIDTH / INPUT_SIZE;
const FY: usize = HEIGHT / INPUT_SIZE;
// The sums below are written for blocks of 4x2 pixels.
const _: () = assert!(FX == 4 && FY == 2 && FX * INPUT_SIZE == WIDTH && FY * INPUT_SIZE == HEIGHT);
const _: () = assert!(FRAME_PIXELS == WIDTH * HEIGHT);

/// Area-average resize of a frame into a planar input: each input pixel is the rounded
/// mean of the 4x2 frame pixels it covers (integer arithmetic, so exact everywhere).
pub fn resize(frame: &Frame, out: &mut Input) {
    const N: u16 = (FX * FY) as u16;
    const ROW: usize = 3 * WIDTH;
    let (r, rest) = out.split_at_mut(INPUT_PLANE);
    let (g, b) = rest.split_at_mut(INPUT_PLANE);
    // Two passes that vectorise: the two rows summed per byte (with a quarter of the
    // rounding offset each), then the four pixels of a block (offsets 0, 3, 6, 9), leaving
    // block ox's channel c mean at index 12 ox + c; then one word per block picks them out.
    let mut column = [0u16; ROW];
    let mut means = [0u8; ROW];
    for oy in 0..INPUT_SIZE {
        let start = oy * FY * WIDTH;
        let top = frame[start..start + WIDTH].as_flattened();
        let bottom = frame[start + WIDTH..start + 2 * WIDTH].as_flattened();
        for (c, (&a, &b)) in column.iter_mut().zip(top.iter().zip(bottom)) {
            *c = u16::from(a) + u16::from(b) + N / 2 / FX as u16;
        }
        for k in 0..ROW - 9 {
            let sum = column[k] + column[k + 3] + column[k + 6] + column[k + 9];
            means[k] = (sum / N) as u8;
        }
        let line = oy * INPUT_SIZE..(oy + 1) * INPUT_SIZE;
        let planes = r[line.clone()]
            .iter_mut()
            .zip(g[line.clone()].iter_mut())
            .zip(b[line].iter_mut());
        for (((r, g), b), block) in planes.zip(means.chunks_exact(3 * FX)) {
            let w = u32::from_le_bytes([block[0], block[1], block[2], block[3]]);
            (*r, *g, *b) = (w as u8, (w >> 8) as u8, (w >> 16) as u8);
        }
    }
}

/// The last N_STACK kept inputs and observation vectors.
///
/// Storage is a ring of N_STACK slots written twice (slot i and slot i + N_STACK), so the
/// last N_STACK entries, oldest first, are always one contiguous run: a push copies one
/// frame twice instead of shifting the whole stack.
#[derive(Debug, Clone)]
pub struct FrameStack {
    frames: Box<[u8; 2 * N_STACK * 3 * INPUT_PLANE]>,
    vectors: [[f32; OBS_LEN]; 2 * N_STACK],
    /// Ring slot of the newest entry.
    newest: usize,
}

impl Default for FrameStack {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameStack {
    pub fn new() -> Self {
        Self {
            frames: Box::new([0; 2 * N_STACK * 3 * INPUT_PLANE]),
            vectors: [[0.0; OBS_LEN]; 2 * N_STACK],
            newest: N_STACK - 1,
        }
    }

    /// Episode start: every slot holds the first frame and vector.
    pub fn reset(&mut self, input: &Input, obs: [f32; OBS_LEN]) {
        for slot in self.frames.chunks_exact_mut(input.len()) {
            slot.copy_from_slice(input);
        }
        self.vectors = [obs; 2 * N_STACK];
        self.newest = N_STACK - 1;
    }

    /// Appends a kept frame and its vector, dropping the oldest.
    pub fn push(&mut self, input: &Input, obs: [f32; OBS_LEN]) {
        let one = input.len();
        self.newest = (self.newest + 1) % N_STACK;
        for slot in [self.newest, self.newest + N_STACK] {
            self.frames[slot * one..(slot + 1) * one].copy_from_slice(input);
            self.vectors[slot] = obs;
        }
    }

    /// First slot of the oldest entry's contiguous run.
    fn oldest(&self) -> usize {
        self.newest + 1
    }

    /// (3 N_STACK)x80x80 ([`TENSOR_LEN`] bytes), oldest frame's planes first.
    pub fn tensor(&self) -> &[u8] {
        let one = 3 * INPUT_PLANE;
        &self.frames[self.oldest() * one..(self.oldest() + N_STACK) * one]
    }

    /// N_STACK x 13, oldest first.
    pub fn sequence(&self) -> Sequence {
        std::array::from_fn(|k| self.vectors[self.oldest() + k])
    }
}
