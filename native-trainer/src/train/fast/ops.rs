//! Elementwise helpers of the passes.

/// `v` resized to `len` (reusing its allocation), as a slice.
pub fn sized(v: &mut Vec<f32>, len: usize) -> &mut [f32] {
    v.resize(len, 0.0);
    &mut v[..len]
}

/// e^x to within a few ulp (Cephes' expf: 2^k times a degree-6 polynomial on
/// [-ln2/2, ln2/2]), branch-free so loops of it vectorise; libm's scalar expf was most of
/// the LSTM's time. Plain IEEE operations only, so every machine gets the same bits.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.3, 88.3);
    let k = (x * std::f32::consts::LOG2_E + 0.5).floor();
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
/// elementwise loops are otherwise 4 wide). Same operations either way: same bits.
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

#[cfg(test)]
mod tests {
    use super::*;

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
