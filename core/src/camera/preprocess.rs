//! The network's view of a frame: area-average resize to 80x80.
//!
//! Layout (u8, channel-major, ready to become a tensor): one input is 3x80x80 (R, G, B
//! planes). The agent's [`ImageStack`](crate::agent::obs::ImageStack) stacks the kept
//! inputs into 12x80x80, kept frame k (oldest first) at channels 3k..3k+3.

use super::{FRAME_PIXELS, Frame, HEIGHT, WIDTH};

/// Side of the network's square input, pixels.
pub const INPUT_SIZE: usize = 80;
/// Pixels in one input plane.
pub const INPUT_PLANE: usize = INPUT_SIZE * INPUT_SIZE;
/// One resized frame, planar RGB: 3x80x80.
pub type Input = [u8; 3 * INPUT_PLANE];

const FX: usize = WIDTH / INPUT_SIZE;
const FY: usize = HEIGHT / INPUT_SIZE;
// The sums below are written for blocks of 4x2 pixels.
const _: () = assert!(FX == 4 && FY == 2 && FX * INPUT_SIZE == WIDTH && FY * INPUT_SIZE == HEIGHT);
const _: () = assert!(FRAME_PIXELS == WIDTH * HEIGHT);

/// Area-average resize of a frame into a planar input: each input pixel is the rounded
/// mean of the 4x2 frame pixels it covers, floor((sum + 4) / 8) (integer arithmetic, so
/// exact everywhere and the same bytes on every path).
pub fn resize(frame: &Frame, out: &mut Input) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("ssse3") {
        // SAFETY: the CPU has SSSE3, checked just above.
        return unsafe { ssse3::resize(frame, out) };
    }
    resize_portable(frame, out);
}

fn resize_portable(frame: &Frame, out: &mut Input) {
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

/// The resize in SSSE3, 16 blocks at a time: per block, one shuffle of each row groups the
/// channels (R0..R3 G0..G3 B0..B3) and a multiply-add by ones sums neighbours into u16;
/// the two rows are added, a horizontal add finishes each channel's 4x2 sum, and the
/// means are packed to bytes and shuffled apart into the three planes.
#[cfg(target_arch = "x86_64")]
mod ssse3 {
    use super::{FX, FY, Frame, INPUT_PLANE, INPUT_SIZE, Input, WIDTH};
    use std::arch::x86_64::*;

    const ROW: usize = 3 * WIDTH;
    const BLOCK: usize = 3 * FX;
    const GROUP: usize = 16;
    const _: () = assert!(INPUT_SIZE.is_multiple_of(GROUP) && BLOCK == 12);

    #[target_feature(enable = "ssse3")]
    pub(super) fn resize(frame: &Frame, out: &mut Input) {
        let bytes = frame.as_flattened();
        // Bytes 12 k + (0, 3, 6, 9), (1, 4, 7, 10), (2, 5, 8, 11) of a 16-byte load; the
        // last block of a row is loaded 4 bytes early so the load stays inside the row.
        let group = |o: i8| {
            _mm_setr_epi8(
                o,
                o + 3,
                o + 6,
                o + 9,
                o + 1,
                o + 4,
                o + 7,
                o + 10,
                o + 2,
                o + 5,
                o + 8,
                o + 11,
                -1,
                -1,
                -1,
                -1,
            )
        };
        let (inner, last) = (group(0), group(4));
        let ones = _mm_set1_epi8(1);
        let round = _mm_set1_epi16(4);
        // Packed means [R0 G0 B0 _ R1 G1 B1 _ ...] -> [R0..R3 G0..G3 B0..B3 _].
        let planar = _mm_setr_epi8(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, -1, -1, -1, -1);
        for oy in 0..INPUT_SIZE {
            let top = &bytes[oy * FY * ROW..][..ROW];
            let bottom = &bytes[(oy * FY + 1) * ROW..][..ROW];
            let sum = |ox: usize| {
                let (at, mask) = if ox + 1 < INPUT_SIZE {
                    (ox * BLOCK, inner)
                } else {
                    (ox * BLOCK - 4, last)
                };
                // SAFETY: at + 16 <= ROW for every block (the last one loads early).
                let (t, b) = unsafe {
                    (
                        _mm_loadu_si128(top[at..at + 16].as_ptr().cast()),
                        _mm_loadu_si128(bottom[at..at + 16].as_ptr().cast()),
                    )
                };
                let t = _mm_maddubs_epi16(_mm_shuffle_epi8(t, mask), ones);
                let b = _mm_maddubs_epi16(_mm_shuffle_epi8(b, mask), ones);
                _mm_add_epi16(t, b)
            };
            let mean = |ox: usize| {
                let pair = _mm_hadd_epi16(sum(ox), sum(ox + 1));
                _mm_srli_epi16(_mm_add_epi16(pair, round), 3)
            };
            for g in (0..INPUT_SIZE).step_by(GROUP) {
                let quads: [__m128i; 4] = std::array::from_fn(|q| {
                    let ox = g + 4 * q;
                    let packed = _mm_packus_epi16(mean(ox), mean(ox + 2));
                    _mm_shuffle_epi8(packed, planar)
                });
                let lo = _mm_unpacklo_epi32(quads[0], quads[1]);
                let hi = _mm_unpacklo_epi32(quads[2], quads[3]);
                let blue = _mm_unpacklo_epi64(
                    _mm_unpackhi_epi32(quads[0], quads[1]),
                    _mm_unpackhi_epi32(quads[2], quads[3]),
                );
                let planes = [_mm_unpacklo_epi64(lo, hi), _mm_unpackhi_epi64(lo, hi), blue];
                for (c, v) in planes.into_iter().enumerate() {
                    let dst = &mut out[c * INPUT_PLANE + oy * INPUT_SIZE + g..][..GROUP];
                    // SAFETY: dst is 16 bytes long.
                    unsafe { _mm_storeu_si128(dst.as_mut_ptr().cast(), v) };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Whatever path `resize` takes on this CPU gives the portable code's bytes, on random
    /// frames (every sum from 0 to 8 x 255 occurs) and on the extremes.
    #[test]
    fn every_resize_path_gives_the_portable_bytes() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut frame = Box::new([[0u8; 3]; FRAME_PIXELS]);
        let (mut fast, mut portable) = ([0u8; 3 * INPUT_PLANE], [0u8; 3 * INPUT_PLANE]);
        for k in 0..20 {
            for p in frame.iter_mut() {
                *p = match k {
                    0 => [255; 3],
                    1 => [0; 3],
                    _ => rng.random(),
                };
            }
            resize(&frame, &mut fast);
            resize_portable(&frame, &mut portable);
            assert_eq!(fast, portable, "frame {k}");
        }
    }
}
