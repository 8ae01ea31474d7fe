//! The camera stream's convolutions, forward and backward, on chunks of [`CHUNK`] samples:
//! each chunk runs every layer with its activations in the core's cache, and weight
//! gradients are summed over chunks in chunk order.
//!
//! Activations are HWC per sample, so a patch row is `kernel` contiguous runs. The first
//! convolution (kernel 8, stride 4) skips im2col: the image is cut once into 4x4 blocks of
//! 12 channels (192 values, u8 -> f32 on the way), and the layer is the sum of 2x2 block
//! products over shifted rows of that block grid. Its input needs no gradient.

use super::gemm::{Mat, matmul};
use super::layout::{ConvLayer, Layout};
use super::ops::{add_into, bias_relu, colsum, relu_mask, sized, wide};
use ecodrive_core::network::agent::pixel_to_unit;

/// Samples per chunk: a chunk's first-layer blocks (4 x 421 x 192 floats) fit in L2.
const CHUNK: usize = 4;

/// The first convolution as block products: blocks of `s x s` pixels (`d` values each) on
/// a `grid x grid` grid, `m x m` block taps per output.
#[derive(Debug, Clone, Copy)]
struct Blocks {
    s: usize,
    m: usize,
    grid: usize,
    d: usize,
    /// Block rows per sample (the whole grid).
    rows: usize,
}

impl Blocks {
    fn of(l: &ConvLayer) -> Self {
        let (s, m, grid) = (l.stride, l.kernel / l.stride, l.side / l.stride);
        Self {
            s,
            m,
            grid,
            d: l.in_c * s * s,
            rows: grid * grid,
        }
    }

    fn taps(&self) -> usize {
        self.m * self.m
    }

    /// Row offset of tap `j = dy * m + dx`.
    fn offset(&self, j: usize) -> usize {
        (j / self.m) * self.grid + j % self.m
    }

    /// Index in `[out, in, k, k]` of tap `j`'s weight for block value `v = (c, iy, ix)`.
    fn weight(&self, l: &ConvLayer, co: usize, j: usize, v: usize) -> usize {
        let (dy, dx) = (j / self.m, j % self.m);
        let (ci, iy, ix) = (v / (self.s * self.s), (v / self.s) % self.s, v % self.s);
        ((co * l.in_c + ci) * l.kernel + dy * self.s + iy) * l.kernel + dx * self.s + ix
    }
}

/// Side of a first-layer block: the first convolution's stride (checked by the layout).
pub const BLOCK: usize = 4;

/// Cuts each image (`[in, side, side]` bytes) into its block rows `[grid^2, (c, iy, ix)]`
/// in [0, 1].
#[inline(always)]
fn fill_blocks(b: &Blocks, l: &ConvLayer, images: &[u8], blocks: &mut [f32]) {
    let side = l.side;
    for (dst, img) in blocks
        .chunks_exact_mut(b.rows * b.d)
        .zip(images.chunks_exact(l.in_c * side * side))
    {
        for (cy, src) in img.chunks_exact(side).enumerate() {
            let (ci, y) = (cy / side, cy % side);
            let (by, iy) = (y / BLOCK, y % BLOCK);
            let first = by * b.grid * b.d + (ci * BLOCK + iy) * BLOCK;
            // Fixed-size runs: converted and stored in a few vector moves, no copy call.
            for (bx, run) in src.as_chunks::<BLOCK>().0.iter().enumerate() {
                let at = first + bx * b.d;
                if let Ok(d) = <&mut [f32; BLOCK]>::try_from(&mut dst[at..at + BLOCK]) {
                    *d = run.map(pixel_to_unit);
                }
            }
        }
    }
}

/// `[out, in, k, k]` -> `[out, (ky, kx, in)]`, the order of HWC patch rows.
fn to_patch_order(w: &[f32], l: &ConvLayer, out: &mut Vec<f32>) {
    let (c, k) = (l.in_c, l.kernel);
    let out = sized(out, w.len());
    for (co, dst) in out.chunks_exact_mut(l.patch()).enumerate() {
        for ci in 0..c {
            for ky in 0..k {
                for kx in 0..k {
                    dst[(ky * k + kx) * c + ci] = w[((co * c + ci) * k + ky) * k + kx];
                }
            }
        }
    }
}

/// The inverse of [`to_patch_order`], for gradients.
fn from_patch_order(m: &[f32], l: &ConvLayer, w: &mut [f32]) {
    let (c, k) = (l.in_c, l.kernel);
    for (co, src) in m.chunks_exact(l.patch()).enumerate() {
        for ci in 0..c {
            for ky in 0..k {
                for kx in 0..k {
                    w[((co * c + ci) * k + ky) * k + kx] = src[(ky * k + kx) * c + ci];
                }
            }
        }
    }
}

/// HWC activations `[n, side, side, in]` -> patch rows `[n * positions, (ky, kx, in)]`.
fn im2col(x: &[f32], l: &ConvLayer, cols: &mut [f32]) {
    let (c, k, st, side, o) = (l.in_c, l.kernel, l.stride, l.side, l.out_side);
    let run = k * c;
    for (dst, src) in cols
        .chunks_exact_mut(l.positions() * l.patch())
        .zip(x.chunks_exact(side * side * c))
    {
        for (r, row) in dst.chunks_exact_mut(l.patch()).enumerate() {
            let (oy, ox) = (r / o, r % o);
            for ky in 0..k {
                let at = ((oy * st + ky) * side + ox * st) * c;
                row[ky * run..(ky + 1) * run].copy_from_slice(&src[at..at + run]);
            }
        }
    }
}

/// The adjoint of [`im2col`]: sums patch-row gradients back into `[n, side, side, in]`.
fn col2im(dcols: &[f32], l: &ConvLayer, dx: &mut [f32]) {
    let (c, k, st, side, o) = (l.in_c, l.kernel, l.stride, l.side, l.out_side);
    let run = k * c;
    dx.fill(0.0);
    for (dst, src) in dx
        .chunks_exact_mut(side * side * c)
        .zip(dcols.chunks_exact(l.positions() * l.patch()))
    {
        for (r, row) in src.chunks_exact(l.patch()).enumerate() {
            let (oy, ox) = (r / o, r % o);
            for ky in 0..k {
                let at = ((oy * st + ky) * side + ox * st) * c;
                add_into(&mut dst[at..at + run], &row[ky * run..(ky + 1) * run]);
            }
        }
    }
}

/// A network's convolution weights in the orders the products read, derived from its flat
/// parameters whenever they change (not per pass: every shard and pass reads the same).
#[derive(Debug, Clone, Default)]
pub struct Prepared {
    /// First layer: `[tap][out][block value]`.
    blocks: Vec<f32>,
    /// Layers 1..: `[out, (ky, kx, in)]` (index 0 unused).
    patches: Vec<Vec<f32>>,
}

impl Prepared {
    /// Rederives the weights from the parameters `p` (nothing for the vector-only network).
    pub fn refresh(&mut self, lay: &Layout, p: &[f32]) {
        let Some(l0) = lay.convs.first() else { return };
        let b = Blocks::of(l0);
        let wb = sized(&mut self.blocks, b.taps() * l0.out_c * b.d);
        let w0 = &p[l0.w.clone()];
        for (i, v) in wb.iter_mut().enumerate() {
            let (j, co, k) = (i / (l0.out_c * b.d), (i / b.d) % l0.out_c, i % b.d);
            *v = w0[b.weight(l0, co, j, k)];
        }
        self.patches.resize_with(lay.convs.len(), Vec::new);
        for (li, l) in lay.convs.iter().enumerate().skip(1) {
            to_patch_order(&p[l.w.clone()], l, &mut self.patches[li]);
        }
    }
}

/// One chunk's activations and gradients.
#[derive(Debug, Default)]
struct Chunk {
    n: usize,
    blocks: Vec<f32>,
    /// Every block row's product with every tap's weights, `[rows, (tap, out)]`.
    z: Vec<f32>,
    /// Post-ReLU outputs of every layer, HWC per sample; patch rows of layers 1..
    acts: Vec<Vec<f32>>,
    cols: Vec<Vec<f32>>,
    dacts: Vec<Vec<f32>>,
    dcols: Vec<f32>,
    dz: Vec<f32>,
    /// This chunk's share of every layer's weight and bias gradients (product order).
    dw: Vec<Vec<f32>>,
    db: Vec<Vec<f32>>,
}

impl Chunk {
    fn forward(&mut self, lay: &Layout, p: &[f32], w: &Prepared, images: &[u8]) {
        let convs = &lay.convs;
        let l0 = &convs[0];
        let side = l0.side;
        let n = images.len() / (l0.in_c * side * side);
        self.n = n;
        self.acts.resize_with(convs.len(), Vec::new);
        self.cols.resize_with(convs.len(), Vec::new);
        let b = Blocks::of(l0);
        let blocks = sized(&mut self.blocks, n * b.rows * b.d);
        wide(
            #[inline(always)]
            || fill_blocks(&b, l0, images, blocks),
        );
        // One product for all taps: z[row][tap, out] = blocks[row] . w[tap, out].
        let (rows, oc, taps) = (n * b.rows, l0.out_c, b.taps());
        let z = sized(&mut self.z, rows * taps * oc);
        let wcat = Mat::new(&w.blocks, taps * oc, b.d);
        matmul(
            z,
            taps * oc,
            Mat::new(&self.blocks, rows, b.d),
            wcat.t(),
            false,
            1,
        );
        let o = l0.out_side;
        let bias = &p[l0.b.clone()];
        let a0 = sized(&mut self.acts[0], n * o * o * oc);
        let z = &self.z;
        wide(
            #[inline(always)]
            || {
                for (s, dst) in a0.chunks_exact_mut(o * o * oc).enumerate() {
                    for (r, d) in dst.chunks_exact_mut(oc).enumerate() {
                        let at = s * b.rows + (r / o) * b.grid + r % o;
                        d.copy_from_slice(bias);
                        for j in 0..taps {
                            let src = &z[((at + b.offset(j)) * taps + j) * oc..][..oc];
                            add_into(d, src);
                        }
                        for v in d.iter_mut() {
                            *v = v.max(0.0);
                        }
                    }
                }
            },
        );
        for (li, l) in convs.iter().enumerate().skip(1) {
            let (pk, pos) = (l.patch(), l.positions());
            let (prev, rest) = self.acts.split_at_mut(li);
            let cols = sized(&mut self.cols[li], n * pos * pk);
            im2col(&prev[li - 1], l, cols);
            let y = sized(&mut rest[0], n * pos * l.out_c);
            let wm = Mat::new(&w.patches[li], l.out_c, pk);
            matmul(y, l.out_c, Mat::new(cols, n * pos, pk), wm.t(), false, 1);
            bias_relu(y, &p[l.b.clone()]);
        }
    }

    /// From `dimage` (the gradient of the last layer's output, HWC per sample), this
    /// chunk's weight and bias gradients into `dw` and `db`.
    fn backward(&mut self, lay: &Layout, w: &Prepared, dimage: &[f32]) {
        let convs = &lay.convs;
        let n = self.n;
        let last = convs.len() - 1;
        self.dacts.resize_with(convs.len(), Vec::new);
        self.dw.resize_with(convs.len(), Vec::new);
        self.db.resize_with(convs.len(), Vec::new);
        sized(&mut self.dacts[last], dimage.len()).copy_from_slice(dimage);
        for li in (1..convs.len()).rev() {
            let l = &convs[li];
            let (pk, pos) = (l.patch(), l.positions());
            let (below, here) = self.dacts.split_at_mut(li);
            let dy = &mut here[0];
            relu_mask(dy, &self.acts[li]);
            let dyv = Mat::new(dy, n * pos, l.out_c);
            let cols = Mat::new(&self.cols[li], n * pos, pk);
            matmul(
                sized(&mut self.dw[li], l.out_c * pk),
                pk,
                dyv.t(),
                cols,
                false,
                1,
            );
            colsum(dy, l.out_c, sized(&mut self.db[li], l.out_c));
            let dcols = sized(&mut self.dcols, n * pos * pk);
            matmul(
                dcols,
                pk,
                dyv,
                Mat::new(&w.patches[li], l.out_c, pk),
                false,
                1,
            );
            let prev = &convs[li - 1];
            col2im(
                dcols,
                l,
                sized(&mut below[li - 1], n * prev.positions() * prev.out_c),
            );
        }
        let l0 = &convs[0];
        let b = Blocks::of(l0);
        let (o, oc) = (l0.out_side, l0.out_c);
        let dy0 = &mut self.dacts[0];
        relu_mask(dy0, &self.acts[0]);
        colsum(dy0, oc, sized(&mut self.db[0], oc));
        // The adjoint of the tap sum: dz[row + offset(tap)][tap, out] = dy[row][out].
        let (rows, taps) = (n * b.rows, b.taps());
        let dz = sized(&mut self.dz, rows * taps * oc);
        dz.fill(0.0);
        for (s, src) in dy0.chunks_exact(o * o * oc).enumerate() {
            for (r, d) in src.chunks_exact(oc).enumerate() {
                let at = s * b.rows + (r / o) * b.grid + r % o;
                for j in 0..taps {
                    dz[((at + b.offset(j)) * taps + j) * oc..][..oc].copy_from_slice(d);
                }
            }
        }
        let dw = sized(&mut self.dw[0], taps * oc * b.d);
        let dzm = Mat::new(&self.dz, rows, taps * oc);
        matmul(
            dw,
            b.d,
            dzm.t(),
            Mat::new(&self.blocks, rows, b.d),
            false,
            1,
        );
    }
}

/// The camera stream of one forward pass, kept for its backward pass.
#[derive(Debug, Default)]
pub struct Camera {
    chunks: Vec<Chunk>,
    dimage: Vec<f32>,
    sum: Vec<f32>,
}

impl Camera {
    /// Runs the convolutions on `images` (`[n, 12, 80, 80]` bytes) with the parameters `p`
    /// (and `w`, derived from them) and writes the last layer's activations into the
    /// first `lay.image_features` values of each `features` row (rows `f` apart).
    pub fn forward(
        &mut self,
        lay: &Layout,
        p: &[f32],
        w: &Prepared,
        images: &[u8],
        features: &mut [f32],
        f: usize,
    ) {
        let convs = &lay.convs;
        let l0 = &convs[0];
        let image = l0.in_c * l0.side * l0.side;
        let n = images.len() / image;
        self.chunks.resize_with(n.div_ceil(CHUNK), Chunk::default);
        let img = lay.image_features;
        for ((c, images), rows) in self
            .chunks
            .iter_mut()
            .zip(images.chunks(CHUNK * image))
            .zip(features.chunks_mut(CHUNK * f))
        {
            c.forward(lay, p, w, images);
            for (row, a) in rows
                .chunks_exact_mut(f)
                .zip(c.acts[convs.len() - 1].chunks_exact(img))
            {
                row[..img].copy_from_slice(a);
            }
        }
    }

    /// The convolutions' gradients into `grads`, from the image part of each `dfeatures`
    /// row, after [`Camera::forward`] with the same `w`.
    pub fn backward(
        &mut self,
        lay: &Layout,
        w: &Prepared,
        dfeatures: &[f32],
        f: usize,
        grads: &mut [f32],
    ) {
        let img = lay.image_features;
        for (c, rows) in self.chunks.iter_mut().zip(dfeatures.chunks(CHUNK * f)) {
            self.dimage.clear();
            for row in rows.chunks_exact(f) {
                self.dimage.extend_from_slice(&row[..img]);
            }
            c.backward(lay, w, &self.dimage);
        }
        for (li, l) in lay.convs.iter().enumerate() {
            for (k, out) in [(0, l.w.clone()), (1, l.b.clone())] {
                fn part(c: &Chunk, k: usize, li: usize) -> &[f32] {
                    if k == 0 { &c.dw[li] } else { &c.db[li] }
                }
                let first = part(&self.chunks[0], k, li);
                let sum = sized(&mut self.sum, first.len());
                sum.copy_from_slice(first);
                for c in &self.chunks[1..] {
                    add_into(sum, part(c, k, li));
                }
                let g = &mut grads[out];
                match (k, li) {
                    (1, _) => g.copy_from_slice(sum),
                    (_, 0) => {
                        let b = Blocks::of(l);
                        for (i, v) in sum.iter().enumerate() {
                            let (j, co, e) = (i / (l.out_c * b.d), (i / b.d) % l.out_c, i % b.d);
                            g[b.weight(l, co, j, e)] = *v;
                        }
                    }
                    _ => from_patch_order(sum, l, g),
                }
            }
        }
    }
}
