//! Elementwise helpers of the passes.

/// `v` resized to `len` (reusing its allocation), as a slice.
pub fn sized(v: &mut Vec<f32>, len: usize) -> &mut [f32] {
    v.resize(len, 0.0);
    &mut v[..len]
}

// The network's inference kernel's elementwise maths: the learner's gates and the
// evaluation's are the same functions.
pub use ecodrive_core::network::kernel::{sigmoid, tanh, wide};

/// Column sums of a row-major matrix with `cols` columns.
pub fn colsum(d: &[f32], cols: usize, out: &mut [f32]) {
    out.fill(0.0);
    for row in d.chunks_exact(cols) {
        for (o, v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
}

/// Adds `bias` to every row, then ReLU, in place.
pub fn bias_relu(y: &mut [f32], bias: &[f32]) {
    for row in y.chunks_exact_mut(bias.len()) {
        for (v, b) in row.iter_mut().zip(bias) {
            *v = (*v + b).max(0.0);
        }
    }
}

/// ReLU's backward pass: zeroes the gradient where the output was not positive.
pub fn relu_mask(d: &mut [f32], out: &[f32]) {
    for (g, &a) in d.iter_mut().zip(out) {
        if a <= 0.0 {
            *g = 0.0;
        }
    }
}

/// `acc += x`, elementwise.
pub fn add_into(acc: &mut [f32], x: &[f32]) {
    for (a, v) in acc.iter_mut().zip(x) {
        *a += v;
    }
}
