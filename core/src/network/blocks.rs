//! The camera stream's input side: the stacked image cut into the first convolution's
//! blocks, and the numbering by which each layer computes each distinct patch once.

use super::config::{CONV_GEOMETRY, IMAGE_CHANNELS, IMAGE_SIDE};

/// Pixels per side of the first convolution's blocks: its stride, which divides its kernel
/// and the image.
pub const BLOCK: usize = CONV_GEOMETRY[0].1;
const _: () = assert!(CONV_GEOMETRY[0].0.is_multiple_of(BLOCK) && IMAGE_SIDE.is_multiple_of(BLOCK));
/// Values of one block: BLOCK x BLOCK pixels of every channel, ordered (py, px, c).
pub const BLOCK_LEN: usize = BLOCK * BLOCK * IMAGE_CHANNELS;
/// Blocks per side of the image.
pub const BLOCKS: usize = IMAGE_SIDE / BLOCK;
/// Bytes of a stacked image and of its blocks.
pub const IMAGE_BYTES: usize = IMAGE_SIDE * IMAGE_SIDE * IMAGE_CHANNELS;

/// The image's `IMAGE_CHANNELS` planes cut into blocks, row-major, each pixel's channels
/// side by side: the first convolution's patches are then two contiguous runs of blocks.
/// Both slices hold [`IMAGE_BYTES`].
pub fn gather(image: &[u8], blocks: &mut [u8]) {
    #[cfg(target_arch = "x86_64")]
    gather_sse2(image, blocks);
    #[cfg(not(target_arch = "x86_64"))]
    gather_scalar(image, blocks);
}

/// [`gather`] a byte at a time (the browser's; on x86-64, the reference of the tests).
#[cfg(any(test, not(target_arch = "x86_64")))]
fn gather_scalar(image: &[u8], blocks: &mut [u8]) {
    let plane = IMAGE_SIDE * IMAGE_SIDE;
    let mut pixels = blocks.chunks_exact_mut(IMAGE_CHANNELS);
    for by in 0..BLOCKS {
        for bx in 0..BLOCKS {
            for py in 0..BLOCK {
                let row = (by * BLOCK + py) * IMAGE_SIDE + bx * BLOCK;
                for at in row..row + BLOCK {
                    let Some(dst) = pixels.next() else { return };
                    for (c, v) in dst.iter_mut().enumerate() {
                        *v = image[c * plane + at];
                    }
                }
            }
        }
    }
}

/// [`gather`] 16 pixels of an image row at a time: the 12 planes' bytes interleaved by
/// unpacking pairs of bytes, then of 16-bit and 32-bit words (SSE2, x86-64's baseline), so
/// each pixel's 12 channels come out as one 8-byte and one 4-byte store instead of 24
/// byte moves (it was most of the image's preparation).
#[cfg(target_arch = "x86_64")]
fn gather_sse2(image: &[u8], blocks: &mut [u8]) {
    use std::arch::x86_64::*;
    const _: () = assert!(IMAGE_CHANNELS == 12 && BLOCK == 4 && IMAGE_SIDE.is_multiple_of(16));
    const PIXEL: usize = IMAGE_CHANNELS;
    let plane = IMAGE_SIDE * IMAGE_SIDE;
    let planes: [&[u8]; IMAGE_CHANNELS] = std::array::from_fn(|c| &image[c * plane..][..plane]);
    for y in 0..IMAGE_SIDE {
        let (by, py) = (y / BLOCK, y % BLOCK);
        for g in 0..IMAGE_SIDE / 16 {
            let at = y * IMAGE_SIDE + g * 16;
            // SAFETY: SSE2 is part of x86-64; every load reads 16 bytes of a slice that
            // holds them (the slicing checks it).
            let p: [__m128i; IMAGE_CHANNELS] = std::array::from_fn(|c| unsafe {
                _mm_loadu_si128(planes[c][at..at + 16].as_ptr().cast())
            });
            for half in 0..2 {
                // Pixels 8 half.. of the group, two channels each, channel pairs k.
                let q: [__m128i; 6] = std::array::from_fn(|k| unsafe {
                    match half {
                        0 => _mm_unpacklo_epi8(p[2 * k], p[2 * k + 1]),
                        _ => _mm_unpackhi_epi8(p[2 * k], p[2 * k + 1]),
                    }
                });
                for quarter in 0..2 {
                    // Four pixels' channels 0-3, 4-7 and 8-11.
                    let [x, yy, z]: [__m128i; 3] = std::array::from_fn(|k| unsafe {
                        match quarter {
                            0 => _mm_unpacklo_epi16(q[2 * k], q[2 * k + 1]),
                            _ => _mm_unpackhi_epi16(q[2 * k], q[2 * k + 1]),
                        }
                    });
                    let bx = g * 4 + half * 2 + quarter;
                    let dst = ((by * BLOCKS + bx) * BLOCK + py) * BLOCK * PIXEL;
                    let row = &mut blocks[dst..dst + BLOCK * PIXEL];
                    // SAFETY: SSE2; each store writes 8 bytes inside `row` (12 px + 8 <= 48).
                    unsafe {
                        let xy = [_mm_unpacklo_epi32(x, yy), _mm_unpackhi_epi32(x, yy)];
                        for px in 0..BLOCK {
                            let out = row[px * PIXEL..].as_mut_ptr();
                            let v = _mm_castsi128_pd(xy[px / 2]);
                            match px % 2 {
                                0 => _mm_storel_pd(out.cast(), v),
                                _ => _mm_storeh_pd(out.cast(), v),
                            }
                        }
                        let mut zs = z;
                        for px in 0..BLOCK {
                            let word = _mm_cvtsi128_si32(zs) as u32;
                            row[px * PIXEL + 8..][..4].copy_from_slice(&word.to_le_bytes());
                            zs = _mm_srli_si128(zs, 4);
                        }
                    }
                }
            }
        }
    }
}

/// The first layer's taps per side over the blocks (its kernel, 8 pixels, in blocks).
const TAPS: usize = CONV_GEOMETRY[0].0 / BLOCK;
const _: () = assert!(TAPS == 2);
/// A first-layer patch's blocks' numbers: (0, 0), (0, 1), (1, 0), (1, 1).
pub type Key = [u32; TAPS * TAPS];

/// Patch keys numbered in order of first appearance: an open-addressed table reused from
/// image to image.
#[derive(Debug, Clone, Default)]
pub struct Distinct {
    /// Per slot, 1 + the number of the key it holds (0: empty).
    slots: Vec<u32>,
    /// The keys met so far, by number.
    keys: Vec<Key>,
}

impl Distinct {
    /// Empties the table for at most `count` keys (twice as many slots, so a probe always
    /// ends at an empty one).
    pub fn clear(&mut self, count: usize) {
        self.slots.clear();
        self.slots.resize((2 * count).next_power_of_two(), 0);
        self.keys.clear();
    }

    /// The number of `key` and whether it is new (then numbered next).
    pub fn id(&mut self, key: Key) -> (u32, bool) {
        let hash = key.iter().fold(0u64, |h, &v| {
            (h ^ u64::from(v)).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        });
        let mask = self.slots.len() - 1;
        let mut at = (hash >> 32) as usize & mask;
        loop {
            match self.slots[at] {
                0 => {
                    self.keys.push(key);
                    let id = self.keys.len() as u32;
                    self.slots[at] = id;
                    return (id - 1, true);
                }
                s if self.keys[s as usize - 1] == key => return (s - 1, false),
                _ => at = (at + 1) & mask,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn the_gather_puts_every_pixels_channels_in_its_block() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let image: Vec<u8> = (0..IMAGE_BYTES).map(|_| rng.random()).collect();
        let mut fast = vec![0; IMAGE_BYTES];
        gather(&image, &mut fast);
        let mut slow = vec![1; IMAGE_BYTES];
        gather_scalar(&image, &mut slow);
        assert_eq!(fast, slow);
        // Pixel (x, y) = (6, 9), channel 5: block (1, 2), pixel (2, 1) in it.
        let plane = IMAGE_SIDE * IMAGE_SIDE;
        let at = ((2 * BLOCKS + 1) * BLOCK + 1) * BLOCK * IMAGE_CHANNELS + 2 * IMAGE_CHANNELS;
        assert_eq!(fast[at + 5], image[5 * plane + 9 * IMAGE_SIDE + 6]);
    }

    #[test]
    fn distinct_keys_are_numbered_in_order_and_repeats_find_their_number() {
        let mut d = Distinct::default();
        d.clear(6);
        let keys = [
            [1, 2, 3, 4],
            [4, 3, 2, 1],
            [1, 2, 3, 4],
            [7; 4],
            [4, 3, 2, 1],
            [0; 4],
        ];
        let ids: Vec<(u32, bool)> = keys.iter().map(|&k| d.id(k)).collect();
        assert_eq!(
            ids,
            [
                (0, true),
                (1, true),
                (0, false),
                (2, true),
                (1, false),
                (3, true)
            ]
        );
        // Cleared, a key met before is new again.
        d.clear(2);
        assert_eq!(d.id([1, 2, 3, 4]), (0, true));
        assert_eq!(d.id([0; 4]), (1, true));
        assert_eq!(d.id([1, 2, 3, 4]), (0, false));
    }
}
