//! The camera stream's convolutions for inference, one image at a time, without candle:
//! each layer unrolls its patches (im2col, as [`super::conv::Im2col`] orders them) into a
//! buffer that lives as long as the network, and multiplies it with the one `gemm` call
//! candle's `matmul` makes for the batch-1 forward pass ([`super::QNetwork`]): the same
//! shape (one image's `Ho * Wo` rows), the same strides, alpha and beta, so the same kernel
//! and the same summation order for every output. Bias and ReLU are then the same single
//! f32 operations as candle's `broadcast_add` and `relu`.
//!
//! Why: the batched path through candle spent more time moving memory than multiplying
//! (docs/results.md: an 8.9 MB im2col matrix per 8 images, zeroed by the allocator and then
//! filled, plus candle's output allocations). One image's unrolled patches (1.1 MB for the
//! first layer) are overwritten in place and stay in the core's cache for the product.

use candle_core::Tensor;

use super::config::{IMAGE_CHANNELS, IMAGE_SIDE};
use super::conv::out_len;

/// One convolution layer: its weight as the `[out, (ky, kx, in)]` matrix the model's
/// `permute((0, 2, 3, 1)).reshape((out, ()))` gives, and its bias.
#[derive(Debug, Clone)]
struct Layer {
    weight: Vec<f32>,
    bias: Vec<f32>,
    kernel: usize,
    stride: usize,
    in_c: usize,
    out_c: usize,
}

impl Layer {
    /// The patch length, the product's depth.
    fn depth(&self) -> usize {
        self.kernel * self.kernel * self.in_c
    }
}

/// The camera stream: its layers and the buffers one image's forward pass reuses.
#[derive(Debug, Clone)]
pub struct ConvStack {
    layers: Vec<Layer>,
    /// The input image in NHWC order as [0, 1] floats.
    input: Vec<f32>,
    /// One layer's unrolled patches.
    cols: Vec<f32>,
    /// The activations between layers (NHWC), alternately written.
    acts: [Vec<f32>; 2],
    /// Camera bytes as the network reads them.
    unit: [f32; 256],
}

impl ConvStack {
    /// The stack from the layers' `(weight [out, in, k, k], bias [out], stride)`.
    pub fn new(layers: &[(&Tensor, &Tensor, usize)]) -> candle_core::Result<Self> {
        let layers = layers
            .iter()
            .map(|&(weight, bias, stride)| {
                let (out_c, in_c, kernel, _) = weight.dims4()?;
                let weight = weight
                    .permute((0, 2, 3, 1))?
                    .flatten_all()?
                    .to_vec1::<f32>()?;
                Ok(Layer {
                    weight,
                    bias: bias.to_vec1()?,
                    kernel,
                    stride,
                    in_c,
                    out_c,
                })
            })
            .collect::<candle_core::Result<Vec<_>>>()?;
        Ok(Self {
            layers,
            input: Vec::new(),
            cols: Vec::new(),
            acts: [Vec::new(), Vec::new()],
            unit: std::array::from_fn(|p| super::agent::pixel_to_unit(p as u8)),
        })
    }

    /// Length of the features of one image (the last layer's `Ho * Wo * out`).
    pub fn features_len(&self) -> usize {
        let mut side = IMAGE_SIDE;
        let mut c = IMAGE_CHANNELS;
        for l in &self.layers {
            side = out_len(side, l.kernel, l.stride);
            c = l.out_c;
        }
        side * side * c
    }

    /// The features of one stacked image (`IMAGE_CHANNELS` planes of `IMAGE_SIDE`^2 bytes)
    /// into `out` (`features_len` values, NHWC order as the model's `flatten_from(1)`).
    pub fn features(&mut self, image: &[u8], out: &mut [f32]) -> candle_core::Result<()> {
        let plane = IMAGE_SIDE * IMAGE_SIDE;
        if image.len() != plane * IMAGE_CHANNELS || out.len() != self.features_len() {
            return Err(candle_core::Error::Msg(format!(
                "convolutions: an image of {} bytes for {} features",
                image.len(),
                out.len()
            )));
        }
        // Pixel by pixel, its channels from the planes: contiguous writes.
        let input = grown(&mut self.input, plane * IMAGE_CHANNELS);
        for (px, dst) in input.chunks_exact_mut(IMAGE_CHANNELS).enumerate() {
            for (c, v) in dst.iter_mut().enumerate() {
                *v = self.unit[usize::from(image[c * plane + px])];
            }
        }
        let (mut side, mut from_input) = (IMAGE_SIDE, true);
        let last = self.layers.len().saturating_sub(1);
        for (i, layer) in self.layers.iter().enumerate() {
            let [a, b] = &mut self.acts;
            let (src, dst) = match (from_input, i % 2) {
                (true, _) => (&self.input[..plane * IMAGE_CHANNELS], a),
                (false, 1) => (&a[..], b),
                (false, _) => (&b[..], a),
            };
            from_input = false;
            let o = out_len(side, layer.kernel, layer.stride);
            let rows = o * o;
            let cols = grown(&mut self.cols, rows * layer.depth());
            unroll(src, side, layer, cols);
            // Every value of `dst` is written by the product (`read_dst = false`).
            let dst = grown(dst, rows * layer.out_c);
            product(layer, cols, rows, dst)?;
            for row in dst.chunks_exact_mut(layer.out_c) {
                for (v, b) in row.iter_mut().zip(&layer.bias) {
                    // candle's broadcast_add, then relu: two roundings as there.
                    *v = (*v + b).max(0f32);
                }
            }
            side = o;
            if i == last {
                out.copy_from_slice(dst);
            }
        }
        Ok(())
    }
}

/// The first `len` values of a buffer that only grows (the layers take turns with it, and
/// shrinking it would have the next image's first layer zero the difference again).
fn grown(buf: &mut Vec<f32>, len: usize) -> &mut [f32] {
    if buf.len() < len {
        buf.resize(len, 0.0);
    }
    &mut buf[..len]
}

/// Writes the patch rows of `src` (NHWC, `side` x `side` x `layer.in_c`) into `cols`
/// (`Ho * Wo` rows of `k * k * in` values ordered (ky, kx, c)); every value is overwritten.
fn unroll(src: &[f32], side: usize, layer: &Layer, cols: &mut [f32]) {
    let (k, s, c) = (layer.kernel, layer.stride, layer.in_c);
    let run = k * c;
    let o = out_len(side, k, s);
    let mut rows = cols.chunks_exact_mut(layer.depth());
    for oy in 0..o {
        for ox in 0..o {
            let Some(row) = rows.next() else { return };
            for (ky, dst) in row.chunks_exact_mut(run).enumerate() {
                let at = ((oy * s + ky) * side + ox * s) * c;
                dst.copy_from_slice(&src[at..at + run]);
            }
        }
    }
}

/// `dst [rows, out] = cols [rows, depth] x weight^T`: the call candle's CPU `matmul` makes
/// for the contiguous patch matrix times the transposed contiguous `[out, depth]` weight.
fn product(layer: &Layer, cols: &[f32], rows: usize, dst: &mut [f32]) -> candle_core::Result<()> {
    times_transposed(cols, rows, &layer.weight, layer.out_c, dst)
}

/// `dst [m, n] = x [m, k] x w^T` for a row-major `w [n, k]`: the `gemm` call candle's CPU
/// `matmul` makes for a contiguous `[m, k]` tensor times `w.t()` (the same shape, strides,
/// alpha and beta, so the same kernel and summation order), without candle's allocations.
/// `k` is `w.len() / n`.
pub(super) fn times_transposed(
    x: &[f32],
    m: usize,
    w: &[f32],
    n: usize,
    dst: &mut [f32],
) -> candle_core::Result<()> {
    let k = w.len().checked_div(n).unwrap_or(0);
    if m == 0 || k == 0 || w.len() != n * k || x.len() < m * k || dst.len() < m * n {
        return Err(candle_core::Error::Msg(format!(
            "a product of {} by {} values into {} for m = {m}, n = {n}",
            x.len(),
            w.len(),
            dst.len()
        )));
    }
    // SAFETY: the lengths checked above keep every access of the strides below inside `x`,
    // `w` and `dst`, and nothing else aliases `dst`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            false,
            x.as_ptr(),
            1,
            k as isize,
            w.as_ptr(),
            k as isize,
            1,
            0.0,
            1.0,
            false,
            false,
            false,
            // gemm splits the output's tiles among threads (a single row takes its
            // dot-product kernels, which never thread), never a sum, so the results are
            // those of candle's threaded call; the evaluation keeps every core busy already.
            gemm::Parallelism::None,
        );
    }
    Ok(())
}
