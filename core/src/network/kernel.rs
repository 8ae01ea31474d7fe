//! The inference kernel: every product of the network's forward pass ([`super::BatchNet`])
//! as dot products whose summation order is fixed by the data's length alone.
//!
//! Element `k` of a dot product is multiplied and added into lane `k % LANES` of its
//! accumulator (a segment's last `len % LANES` elements into lanes `0..`), the lanes are
//! summed in one fixed tree, then the bias is added. No fused multiply-add, no sum split by
//! batch size, tile position or thread. So an output's bits depend only on its input row
//! and its weight row: the same on any batch size, with SSE, AVX or wasm's simd128 (the
//! compiler vectorises across lanes, never within one), natively and in the browser.
//!
//! Tiles of [`TILE_ROWS`] input rows by [`TILE_OUTS`] weight rows share their loads, with
//! the weight rows outermost so a tile's weights stay in cache across the whole batch.
//! Inputs that are mostly zeros (a trained network's ReLU outputs) go through
//! [`linear_sparse`] instead, which skips the zeros and gives the same bits.

use std::array;

/// Accumulator lanes of a dot product.
pub const LANES: usize = 8;
/// Input rows of one tile.
const TILE_ROWS: usize = 2;
/// Weight rows (outputs) of one tile.
const TILE_OUTS: usize = 4;

/// The left matrix of a product: rows that are each the concatenation of the same number
/// of segments, segment `s` of the same length in every row (a convolution's patch is its
/// kernel rows, a layer's input may be two buffers side by side).
pub trait Rows {
    /// Number of rows.
    fn count(&self) -> usize;
    /// Segments per row.
    fn segments(&self) -> usize;
    /// Segment `s` of row `r`.
    fn segment(&self, r: usize, s: usize) -> &[f32];
}

/// A row-major matrix `[count, len]`, or the columns `offset..offset + len` of one with
/// `stride` columns.
#[derive(Debug, Clone, Copy)]
pub struct Matrix<'a> {
    pub data: &'a [f32],
    pub stride: usize,
    pub offset: usize,
    pub len: usize,
}

impl<'a> Matrix<'a> {
    /// The whole of a row-major matrix of `len` columns.
    pub fn new(data: &'a [f32], len: usize) -> Self {
        Self {
            data,
            stride: len,
            offset: 0,
            len,
        }
    }
}

impl Rows for Matrix<'_> {
    fn count(&self) -> usize {
        self.data.len().checked_div(self.stride).unwrap_or(0)
    }

    fn segments(&self) -> usize {
        1
    }

    #[inline(always)]
    fn segment(&self, r: usize, _: usize) -> &[f32] {
        &self.data[r * self.stride + self.offset..][..self.len]
    }
}

/// Two matrices with the same rows side by side: row r is `a[r]` then `b[r]`.
#[derive(Debug, Clone, Copy)]
pub struct Pair<'a> {
    pub a: Matrix<'a>,
    pub b: Matrix<'a>,
}

impl Rows for Pair<'_> {
    fn count(&self) -> usize {
        self.a.count().min(self.b.count())
    }

    fn segments(&self) -> usize {
        2
    }

    #[inline(always)]
    fn segment(&self, r: usize, s: usize) -> &[f32] {
        match s {
            0 => self.a.segment(r, 0),
            _ => self.b.segment(r, 0),
        }
    }
}

/// The patches of a valid convolution over an HWC image (`side` x `side` x `channels`):
/// row `oy * out + ox` is the patch at that output, one segment per kernel row, each
/// `kernel * channels` values ordered (kx, c).
#[derive(Debug, Clone, Copy)]
pub struct Patches<'a> {
    pub image: &'a [f32],
    pub side: usize,
    pub channels: usize,
    pub kernel: usize,
    pub stride: usize,
}

impl Patches<'_> {
    /// Output side.
    pub fn out(&self) -> usize {
        super::conv::out_len(self.side, self.kernel, self.stride)
    }
}

impl Rows for Patches<'_> {
    fn count(&self) -> usize {
        self.out() * self.out()
    }

    fn segments(&self) -> usize {
        self.kernel
    }

    #[inline(always)]
    fn segment(&self, r: usize, ky: usize) -> &[f32] {
        let o = self.out();
        let (oy, ox) = (r / o, r % o);
        let at = ((oy * self.stride + ky) * self.side + ox * self.stride) * self.channels;
        &self.image[at..][..self.kernel * self.channels]
    }
}

/// Some rows of another matrix, in the order `rows` lists them.
#[derive(Debug, Clone, Copy)]
pub struct Subset<'a, R> {
    pub inner: &'a R,
    pub rows: &'a [u32],
}

impl<R: Rows> Rows for Subset<'_, R> {
    fn count(&self) -> usize {
        self.rows.len()
    }

    fn segments(&self) -> usize {
        self.inner.segments()
    }

    #[inline(always)]
    fn segment(&self, r: usize, s: usize) -> &[f32] {
        self.inner.segment(self.rows[r] as usize, s)
    }
}

/// What follows the bias.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    None,
    Relu,
}

/// `out [rows, n] = act(x [rows, depth] w^T + bias)` for a row-major `w [n, depth]`
/// (`n = bias.len()`), each output summed in the kernel's fixed order.
pub fn linear(
    x: &impl Rows,
    w: &[f32],
    bias: &[f32],
    act: Activation,
    out: &mut [f32],
) -> Result<(), String> {
    let (rows, n) = (x.count(), bias.len());
    let lens: Vec<usize> = match rows {
        0 => Vec::new(),
        _ => (0..x.segments()).map(|s| x.segment(0, s).len()).collect(),
    };
    let depth: usize = lens.iter().sum();
    if rows == 0 || n == 0 || w.len() != n * depth || out.len() < rows * n {
        return Err(format!(
            "a product of {rows} rows of {depth} by {} weights into {} for {n} outputs",
            w.len(),
            out.len()
        ));
    }
    let p = Product {
        w,
        depth,
        lens: &lens,
        bias,
        act,
    };
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU was just checked to have AVX2.
        unsafe { run_avx2(&p, x, out) };
        return Ok(());
    }
    p.run(x, out);
    Ok(())
}

/// [`Product::run`] compiled for AVX2 (8-wide, without FMA: the same operations, so the
/// same bits as the baseline build's 4-wide code). A function of its own rather than a
/// closure through [`wide`], so the whole tile loop is inlined into it.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2(p: &Product, x: &impl Rows, out: &mut [f32]) {
    p.run(x, out)
}

/// One call's weights and layout.
struct Product<'a> {
    w: &'a [f32],
    depth: usize,
    lens: &'a [usize],
    bias: &'a [f32],
    act: Activation,
}

impl Product<'_> {
    #[inline(always)]
    fn run(&self, x: &impl Rows, out: &mut [f32]) {
        let (rows, n) = (x.count(), self.bias.len());
        for c0 in (0..n).step_by(TILE_OUTS) {
            let cc = (n - c0).min(TILE_OUTS);
            for r0 in (0..rows).step_by(TILE_ROWS) {
                let rr = (rows - r0).min(TILE_ROWS);
                match cc {
                    4 => self.tiles::<4>(x, rr, r0, c0, out),
                    3 => self.tiles::<3>(x, rr, r0, c0, out),
                    2 => self.tiles::<2>(x, rr, r0, c0, out),
                    _ => self.tiles::<1>(x, rr, r0, c0, out),
                }
            }
        }
    }

    /// A tile of `rr` rows (at most [`TILE_ROWS`]) by `C` outputs.
    #[inline(always)]
    fn tiles<const C: usize>(
        &self,
        x: &impl Rows,
        rr: usize,
        r0: usize,
        c0: usize,
        out: &mut [f32],
    ) {
        match rr {
            4 => self.tile::<4, C>(x, r0, c0, out),
            3 => self.tile::<3, C>(x, r0, c0, out),
            2 => self.tile::<2, C>(x, r0, c0, out),
            _ => self.tile::<1, C>(x, r0, c0, out),
        }
    }

    /// Outputs `c0..c0 + C` of rows `r0..r0 + R`.
    #[inline(always)]
    fn tile<const R: usize, const C: usize>(
        &self,
        x: &impl Rows,
        r0: usize,
        c0: usize,
        out: &mut [f32],
    ) {
        let mut acc = [[[0f32; LANES]; C]; R];
        let mut at = 0;
        for (s, &len) in self.lens.iter().enumerate() {
            // Filled in loops: `array::from_fn` goes through a closure call per element
            // that is not inlined (6 % of an HRL sweep in the profile; about 5 % faster).
            let mut xs: [&[f32]; R] = [&[]; R];
            for (i, xi) in xs.iter_mut().enumerate() {
                *xi = x.segment(r0 + i, s);
            }
            let mut ws: [&[f32]; C] = [&[]; C];
            for (j, wj) in ws.iter_mut().enumerate() {
                *wj = &self.w[(c0 + j) * self.depth + at..][..len];
            }
            accumulate(&xs, &ws, &mut acc);
            at += len;
        }
        let n = self.bias.len();
        for (i, row) in acc.iter().enumerate() {
            for (j, lanes) in row.iter().enumerate() {
                let v = sum_lanes(lanes) + self.bias[c0 + j];
                out[(r0 + i) * n + c0 + j] = match self.act {
                    Activation::None => v,
                    Activation::Relu => v.max(0.0),
                };
            }
        }
    }
}

/// Adds the lane products of equal-length segments into `acc[i][j]`.
#[inline(always)]
fn accumulate<const R: usize, const C: usize>(
    xs: &[&[f32]; R],
    ws: &[&[f32]; C],
    acc: &mut [[[f32; LANES]; C]; R],
) {
    let len = xs[0].len();
    if xs.iter().any(|x| x.len() != len) || ws.iter().any(|w| w.len() != len) {
        // The callers build every segment to its row's length; unequal ones are a bug.
        unreachable!("segments of unequal length");
    }
    let full = len - len % LANES;
    let mut k = 0;
    while k < full {
        // SAFETY: every slice holds `len >= k + LANES` values (checked above), and
        // `[f32; LANES]` reads need no alignment beyond f32's with `read_unaligned`.
        let load = |s: &[f32]| unsafe { s.as_ptr().add(k).cast::<[f32; LANES]>().read_unaligned() };
        let xv: [[f32; LANES]; R] = array::from_fn(|i| load(xs[i]));
        for j in 0..C {
            let wv = load(ws[j]);
            for i in 0..R {
                for l in 0..LANES {
                    acc[i][j][l] += xv[i][l] * wv[l];
                }
            }
        }
        k += LANES;
    }
    for t in 0..len - full {
        for j in 0..C {
            for i in 0..R {
                acc[i][j][t] += xs[i][full + t] * ws[j][full + t];
            }
        }
    }
}

/// A layer's weights for both products: rows `[n, depth]` for [`linear`] and, when every
/// weight is finite, their transpose `[depth, n]` for [`linear_sparse`].
#[derive(Debug, Clone)]
pub struct Layer {
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
    transposed: Option<Vec<f32>>,
}

/// Whether the sparse product is the faster for `nonzero` of `values` inputs into `n`
/// outputs. In cycles per row, about: dense, half a cycle per 8-wide multiply-add (tiles
/// share their loads); sparse, a cycle per input to find the nonzero ones, then a cycle
/// and a half per 8-wide multiply-add (the accumulators are loaded and stored). So it pays
/// for wide layers below about a third nonzero (the shipped network's camera features are
/// 4 % nonzero, the LSTM's first step's hidden state is zero) and for 32 outputs below a
/// sixth (its second and third convolutions' inputs: 15 % and 10 %).
fn sparse_pays(nonzero: usize, values: usize, n: usize) -> bool {
    let (nonzero, values, vectors) = (nonzero as f32, values as f32, (n / LANES) as f32);
    values + 1.5 * nonzero * vectors < 0.5 * values * vectors
}

impl Layer {
    /// The layer of `weight` rows `[n, depth]` (`n = bias.len()`).
    pub fn new(weight: Vec<f32>, bias: Vec<f32>) -> Self {
        let n = bias.len();
        let fits = n > 0 && !weight.is_empty() && weight.len().is_multiple_of(n);
        let transposed = (fits && weight.iter().all(|w| w.is_finite())).then(|| {
            let depth = weight.len() / n;
            let mut t = vec![0f32; weight.len()];
            for (o, row) in weight.chunks_exact(depth).enumerate() {
                for (k, &w) in row.iter().enumerate() {
                    t[k * n + o] = w;
                }
            }
            t
        });
        Self {
            weight,
            bias,
            transposed,
        }
    }

    /// The layer of `weight` rows for the dense product only: its inputs are seldom zero
    /// (pixels), so [`Layer::apply`] neither counts them nor keeps a transpose.
    pub fn dense(weight: Vec<f32>, bias: Vec<f32>) -> Self {
        Self {
            weight,
            bias,
            transposed: None,
        }
    }

    pub fn outputs(&self) -> usize {
        self.bias.len()
    }

    /// `out = act(x w^T + bias)` as [`linear`] computes it, by the sparse product when few
    /// of `x`'s values are nonzero: the same bits either way, so the choice only moves
    /// the time.
    pub fn apply(&self, x: &impl Rows, act: Activation, out: &mut [f32]) -> Result<(), String> {
        if let Some(t) = &self.transposed {
            // The share of zeros from at most 8 rows spread over the batch (a convolution's
            // patches overlap: counting them all would cost a good part of the product).
            let (mut values, mut nonzero) = (0usize, 0usize);
            let rows = x.count();
            for r in (0..rows).step_by(rows.div_ceil(8).max(1)) {
                for s in 0..x.segments() {
                    let seg = x.segment(r, s);
                    values += seg.len();
                    nonzero += seg.iter().filter(|&&v| v != 0.0).count();
                }
            }
            if sparse_pays(nonzero, values, self.bias.len()) {
                return linear_sparse(x, t, &self.bias, act, out);
            }
        }
        linear(x, &self.weight, &self.bias, act, out)
    }
}

/// [`linear`] over inputs that are mostly zero, from the transposed weight `wt [depth, n]`,
/// the same bits for finite weights: each nonzero input adds its products with all the
/// outputs' weights at once into the accumulators of its lane (its index in its segment
/// modulo [`LANES`], in order, as [`linear`] adds it), and a zero input is skipped. That
/// changes nothing: its products are +-0, a lane starts at +0 and a sum is -0 only when
/// both terms are, so no lane is ever -0, and adding +-0 to anything else leaves it as it
/// is.
pub fn linear_sparse(
    x: &impl Rows,
    wt: &[f32],
    bias: &[f32],
    act: Activation,
    out: &mut [f32],
) -> Result<(), String> {
    let (rows, n) = (x.count(), bias.len());
    let depth: usize = match rows {
        0 => 0,
        _ => (0..x.segments()).map(|s| x.segment(0, s).len()).sum(),
    };
    if rows == 0 || n == 0 || wt.len() != n * depth || out.len() < rows * n {
        return Err(format!(
            "a sparse product of {rows} rows of {depth} by {} weights into {} for {n} outputs",
            wt.len(),
            out.len()
        ));
    }
    let p = Sparse { wt, bias, act };
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU was just checked to have AVX2.
        unsafe { sparse_avx2(&p, x, out) };
        return Ok(());
    }
    p.run(x, out);
    Ok(())
}

/// [`Sparse::run`] compiled for AVX2 (as [`run_avx2`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sparse_avx2(p: &Sparse, x: &impl Rows, out: &mut [f32]) {
    p.run(x, out)
}

/// One sparse product's weights.
struct Sparse<'a> {
    wt: &'a [f32],
    bias: &'a [f32],
    act: Activation,
}

impl Sparse<'_> {
    #[inline(always)]
    fn run(&self, x: &impl Rows, out: &mut [f32]) {
        let n = self.bias.len();
        let mut acc = vec![0f32; LANES * n];
        let mut nonzero: Vec<u32> = Vec::new();
        for (r, out) in out.chunks_exact_mut(n).take(x.count()).enumerate() {
            acc.fill(0.0);
            let mut at = 0;
            for s in 0..x.segments() {
                let seg = x.segment(r, s);
                // The nonzero inputs' indices, listed without a branch per input (which
                // would be mispredicted at every nonzero one).
                nonzero.resize(seg.len(), 0);
                let mut count = 0;
                for (i, &v) in seg.iter().enumerate() {
                    nonzero[count] = i as u32;
                    count += usize::from(v != 0.0);
                }
                for &i in &nonzero[..count] {
                    let (i, v) = (i as usize, seg[i as usize]);
                    let lane = &mut acc[i % LANES * n..][..n];
                    for (a, &w) in lane.iter_mut().zip(&self.wt[(at + i) * n..][..n]) {
                        *a += v * w;
                    }
                }
                at += seg.len();
            }
            // The lanes' fixed tree ([`sum_lanes`]) for all the outputs at once.
            let l: [&[f32]; LANES] = std::array::from_fn(|k| &acc[k * n..][..n]);
            for (o, y) in out.iter_mut().enumerate() {
                let v = ((l[0][o] + l[1][o]) + (l[2][o] + l[3][o]))
                    + ((l[4][o] + l[5][o]) + (l[6][o] + l[7][o]))
                    + self.bias[o];
                *y = match self.act {
                    Activation::None => v,
                    Activation::Relu => v.max(0.0),
                };
            }
        }
    }
}

/// One LSTM step's update of `h` and `c` (`[B, n]` each) from the gates `[B, 4n]` in
/// PyTorch's order (input, forget, cell, output): `c = f c + i g`, `h = o tanh(c)`.
pub fn lstm_cells(gates: &[f32], h: &mut [f32], c: &mut [f32], n: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU was just checked to have AVX2.
        unsafe { lstm_cells_avx2(gates, h, c, n) };
        return;
    }
    cells(gates, h, c, n);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lstm_cells_avx2(gates: &[f32], h: &mut [f32], c: &mut [f32], n: usize) {
    cells(gates, h, c, n)
}

#[inline(always)]
fn cells(gates: &[f32], h: &mut [f32], c: &mut [f32], n: usize) {
    for ((g, h), c) in gates
        .chunks_exact(4 * n)
        .zip(h.chunks_exact_mut(n))
        .zip(c.chunks_exact_mut(n))
    {
        let (i, rest) = g.split_at(n);
        let (f, rest) = rest.split_at(n);
        let (cell, o) = rest.split_at(n);
        for k in 0..n {
            let ck = sigmoid(f[k]) * c[k] + sigmoid(i[k]) * tanh(cell[k]);
            c[k] = ck;
            h[k] = sigmoid(o[k]) * tanh(ck);
        }
    }
}

/// The lanes summed in one fixed tree.
#[inline(always)]
fn sum_lanes(a: &[f32; LANES]) -> f32 {
    ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
}

/// e^x to within a few ulp (Cephes' expf: 2^k times a degree-6 polynomial on
/// [-ln2/2, ln2/2]), branch-free so loops of it vectorise. Plain IEEE operations only
/// (no libm, whose last bits differ between platforms), so every machine and the browser
/// get the same bits.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.3, 88.3);
    // floor of a value within +-128, exactly, without libm's call (baseline x86-64 has no
    // rounding instruction): truncate, then step down below zero.
    let t = x * std::f32::consts::LOG2_E + 0.5;
    let k = t as i32 as f32;
    let k = if k > t { k - 1.0 } else { k };
    let r = x - k * 0.693_359_4 - k * -2.121_944_4e-4;
    let mut p = 1.987_569_1e-4_f32;
    for c in [1.398_2e-3, 8.333_452e-3, 4.166_579_6e-2, 0.166_666_65, 0.5] {
        p = p * r + c;
    }
    let y = p * r * r + r + 1.0;
    y * f32::from_bits(((k as i32 + 127) as u32) << 23)
}

#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    1.0 - 2.0 / (exp(2.0 * x) + 1.0)
}

/// Runs `f` compiled for AVX2 where the CPU has it (the build targets baseline x86-64, so
/// loops are otherwise 4 wide). Same operations either way (AVX2 without FMA): same bits.
#[inline(always)]
pub fn wide<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: the CPU was just checked to have AVX2.
        return unsafe { avx2(f) };
    }
    f()
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn random(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    /// The kernel's order written out one output at a time, no tiles, no vectors.
    fn reference(x: &[f32], w: &[f32], bias: f32) -> f32 {
        let mut lanes = [0f32; LANES];
        let full = x.len() - x.len() % LANES;
        for (k, (a, b)) in x.iter().zip(w).enumerate() {
            let lane = if k < full { k % LANES } else { k - full };
            lanes[lane] += a * b;
        }
        sum_lanes(&lanes) + bias
    }

    #[test]
    fn every_output_is_the_kernel_order_whatever_its_tile() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Depths with and without a tail; row and output counts off the tile sizes.
        for (rows, n, depth) in [
            (1, 1, 8),
            (7, 13, 141),
            (5, 6, 3),
            (3, 4, 1280),
            (10, 9, 13),
        ] {
            let x = random(rows * depth, &mut rng);
            let w = random(n * depth, &mut rng);
            let bias = random(n, &mut rng);
            let mut out = vec![0f32; rows * n];
            linear(
                &Matrix::new(&x, depth),
                &w,
                &bias,
                Activation::None,
                &mut out,
            )
            .unwrap();
            for r in 0..rows {
                for c in 0..n {
                    let want =
                        reference(&x[r * depth..][..depth], &w[c * depth..][..depth], bias[c]);
                    assert_eq!(
                        out[r * n + c].to_bits(),
                        want.to_bits(),
                        "row {r} out {c} of {rows}x{n}x{depth}"
                    );
                }
            }
        }
    }

    /// The sparse product gives the dense one's bits, on inputs with zeros (both signs) in
    /// runs and alone, segments with and without a tail, and every activation; and a layer
    /// takes it only for mostly-zero inputs, and never with a non-finite weight.
    #[test]
    fn the_sparse_product_is_the_dense_ones_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for (rows, n, lens, zeros) in [
            (1, 1, [8, 0], 0.5),
            (7, 13, [141, 0], 0.9),
            (5, 32, [64, 64], 0.85),
            (3, 37, [1152, 128], 0.96),
            (4, 9, [13, 21], 1.0),
        ] {
            let depth: usize = lens.iter().sum();
            let mut x = random(rows * depth, &mut rng);
            for v in x.iter_mut() {
                if rng.random_range(0.0..1.0) < zeros {
                    *v = if rng.random() { 0.0 } else { -0.0 };
                }
            }
            // A run of zeros long enough to leave whole lanes untouched.
            x[..depth.min(40)].fill(0.0);
            let layer = Layer::new(random(n * depth, &mut rng), random(n, &mut rng));
            let a = Matrix {
                data: &x,
                stride: depth,
                offset: 0,
                len: lens[0],
            };
            let b = Matrix {
                data: &x,
                stride: depth,
                offset: lens[0],
                len: lens[1],
            };
            for act in [Activation::None, Activation::Relu] {
                let mut dense = vec![0f32; rows * n];
                let mut sparse = vec![1f32; rows * n];
                let t = layer.transposed.as_deref().unwrap();
                if lens[1] == 0 {
                    let x = Matrix::new(&x, depth);
                    linear(&x, &layer.weight, &layer.bias, act, &mut dense).unwrap();
                    linear_sparse(&x, t, &layer.bias, act, &mut sparse).unwrap();
                } else {
                    let x = Pair { a, b };
                    linear(&x, &layer.weight, &layer.bias, act, &mut dense).unwrap();
                    linear_sparse(&x, t, &layer.bias, act, &mut sparse).unwrap();
                }
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&dense), bits(&sparse), "{rows}x{n}x{lens:?} {act:?}");
            }
        }
        // Wide layers take it below about a third nonzero, 32 outputs below a sixth.
        assert!(sparse_pays(400, 1280, 512) && !sparse_pays(500, 1280, 512));
        assert!(sparse_pays(30, 256, 32) && !sparse_pays(50, 256, 32));
        assert!(!sparse_pays(0, 13, 1));
        let mut w = random(6, &mut rng);
        assert!(Layer::new(w.clone(), vec![0.0; 2]).transposed.is_some());
        w[3] = f32::INFINITY;
        let layer = Layer::new(w, vec![0.0; 2]);
        assert!(layer.transposed.is_none());
        // All-zero input: the dense product's NaN (0 x inf), not the sparse one's 0.
        let mut out = [0f32; 2];
        layer
            .apply(&Matrix::new(&[0.0; 3], 3), Activation::None, &mut out)
            .unwrap();
        assert!(out[1].is_nan(), "{out:?}");
    }

    #[test]
    fn a_row_has_the_same_bits_alone_and_anywhere_in_a_batch() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (n, depth) = (11, 300);
        let w = random(n * depth, &mut rng);
        let bias = random(n, &mut rng);
        let batch = random(9 * depth, &mut rng);
        let mut all = vec![0f32; 9 * n];
        linear(
            &Matrix::new(&batch, depth),
            &w,
            &bias,
            Activation::Relu,
            &mut all,
        )
        .unwrap();
        for r in 0..9 {
            let mut one = vec![0f32; n];
            let row = &batch[r * depth..][..depth];
            linear(
                &Matrix::new(row, depth),
                &w,
                &bias,
                Activation::Relu,
                &mut one,
            )
            .unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&one), bits(&all[r * n..][..n]), "row {r}");
        }
    }

    #[test]
    fn segments_are_the_row_they_concatenate() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (rows, n) = (4, 5);
        let (a, b) = (random(rows * 13, &mut rng), random(rows * 24, &mut rng));
        let w = random(n * 37, &mut rng);
        let bias = vec![0.0; n];
        let pair = Pair {
            a: Matrix::new(&a, 13),
            b: Matrix::new(&b, 24),
        };
        let mut out = vec![0f32; rows * n];
        linear(&pair, &w, &bias, Activation::None, &mut out).unwrap();
        for r in 0..rows {
            for c in 0..n {
                let (wa, wb) = w[c * 37..][..37].split_at(13);
                // Each segment's tail starts again at lane 0.
                let mut lanes = [0f32; LANES];
                for (k, (x, y)) in a[r * 13..][..13].iter().zip(wa).enumerate() {
                    lanes[if k < 8 { k } else { k - 8 }] += x * y;
                }
                for (k, (x, y)) in b[r * 24..][..24].iter().zip(wb).enumerate() {
                    lanes[k % 8] += x * y;
                }
                assert_eq!(out[r * n + c].to_bits(), sum_lanes(&lanes).to_bits());
            }
        }
    }

    #[test]
    fn patches_are_the_kernel_rows_of_each_output() {
        let image: Vec<f32> = (0..5 * 5 * 2).map(|v| v as f32).collect();
        let p = Patches {
            image: &image,
            side: 5,
            channels: 2,
            kernel: 3,
            stride: 2,
        };
        assert_eq!((p.out(), p.count(), p.segments()), (2, 4, 3));
        // Output (1, 0): rows 2..5 of the image, columns 0..3.
        assert_eq!(p.segment(2, 0), &image[20..26]);
        assert_eq!(p.segment(2, 2), &image[40..46]);
        // Output (1, 1), last kernel row: row 4, columns 2..5.
        assert_eq!(p.segment(3, 2), &image[44..50]);
    }

    #[test]
    fn bad_shapes_are_errors() {
        let x = [1.0f32; 16];
        let mut out = [0f32; 4];
        let err = linear(
            &Matrix::new(&x, 8),
            &[1.0; 15],
            &[0.0; 2],
            Activation::None,
            &mut out,
        );
        assert!(err.unwrap_err().contains("2 outputs"));
        let err = linear(
            &Matrix::new(&x, 8),
            &[1.0; 16],
            &[0.0; 2],
            Activation::None,
            &mut out[..3],
        );
        assert!(err.is_err());
        // A layer whose weights do not fit its outputs errs on both products.
        let layer = Layer::new(vec![1.0; 15], vec![0.0; 2]);
        assert!(layer.transposed.is_none());
        let zeros = Matrix::new(&[0.0; 16], 8);
        let err = layer.apply(&zeros, Activation::None, &mut out);
        assert!(err.unwrap_err().contains("2 outputs"));
        let err = linear_sparse(&zeros, &[1.0; 15], &[0.0; 2], Activation::None, &mut out);
        assert!(err.unwrap_err().contains("sparse product"));
        assert!(Layer::new(Vec::new(), vec![0.0; 2]).transposed.is_none());
    }

    #[test]
    fn exp_sigmoid_and_tanh_match_libm() {
        for i in -3900..=3980 {
            let x = i as f32 * 0.0221;
            let (want, got) = (x.exp(), exp(x));
            assert!(
                (got - want).abs() <= 4e-7 * want,
                "exp({x}): {got} vs {want}"
            );
            assert!(
                (sigmoid(x) - 1.0 / (1.0 + (-x).exp())).abs() < 2e-7,
                "sigmoid({x})"
            );
            assert!((tanh(x) - x.tanh()).abs() < 3e-7, "tanh({x})");
        }
        assert_eq!(exp(-1e9), exp(-87.3));
        assert!(exp(1e9).is_finite() && sigmoid(-1e9) < 1e-37 && tanh(1e9) == 1.0);
        assert!(exp(f32::NAN).is_nan(), "NaN reaches the loss check");
    }
}
