//! Matrix products on slices through the `gemm` crate, candle's own CPU matmul kernel.

use gemm::Parallelism;

/// A matrix stored in a slice: element (r, c) at `r * rs + c * cs`.
#[derive(Debug, Clone, Copy)]
pub struct Mat<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    rs: usize,
    cs: usize,
}

impl<'a> Mat<'a> {
    /// A contiguous row-major `rows x cols` matrix.
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols)
    }

    /// Row-major rows `stride` apart (`stride >= cols`).
    pub fn strided(data: &'a [f32], rows: usize, cols: usize, stride: usize) -> Self {
        let m = Self {
            data,
            rows,
            cols,
            rs: stride,
            cs: 1,
        };
        m.check();
        m
    }

    /// The transpose, as a view.
    pub fn t(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
            ..self
        }
    }

    fn check(&self) {
        if self.rows > 0 && self.cols > 0 {
            let last = (self.rows - 1) * self.rs + (self.cols - 1) * self.cs;
            assert!(last < self.data.len(), "matrix view out of its slice");
        }
    }
}

/// Work big enough to share between threads (multiply-adds).
const PARALLEL_WORK: usize = 1 << 24;

/// `dst = a * b` (or `dst += a * b` with `acc`), `dst` row-major with rows `stride` apart,
/// on up to `threads` threads. gemm's own split of one product only pays for big ones (on
/// this machine kind two threads are slower than one below ~16M multiply-adds), so the
/// update shares the cores between shards of the batch instead and calls this with 1.
pub fn matmul(dst: &mut [f32], stride: usize, a: Mat, b: Mat, acc: bool, threads: usize) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert_eq!(k, b.rows, "inner dimensions differ");
    if m == 0 || n == 0 {
        return;
    }
    assert!(
        stride >= n && (m - 1) * stride + n <= dst.len(),
        "product out of its slice"
    );
    if k == 0 {
        if !acc {
            for r in 0..m {
                dst[r * stride..r * stride + n].fill(0.0);
            }
        }
        return;
    }
    // A matrix-vector product is bound by reading the matrix: two cores read it faster.
    let work = if m.min(n) <= 4 {
        m * n * k * 16
    } else {
        m * n * k
    };
    let par = if threads > 1 && work >= PARALLEL_WORK {
        Parallelism::Rayon(threads)
    } else {
        Parallelism::None
    };
    // SAFETY: every view was checked to lie inside its slice (Mat::check and the assert
    // above), `dst` is borrowed mutably so it aliases neither input, and f32 is a type
    // gemm supports.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            stride as isize,
            acc,
            a.data.as_ptr(),
            a.cs as isize,
            a.rs as isize,
            b.data.as_ptr(),
            b.cs as isize,
            b.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            par,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: Mat, b: Mat) -> Vec<f32> {
        let mut out = vec![0.0; a.rows * b.cols];
        for r in 0..a.rows {
            for c in 0..b.cols {
                out[r * b.cols + c] = (0..a.cols)
                    .map(|i| a.data[r * a.rs + i * a.cs] * b.data[i * b.rs + c * b.cs])
                    .sum();
            }
        }
        out
    }

    #[test]
    fn products_of_views_and_transposes_match_the_definition() {
        let a: Vec<f32> = (0..35).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..42).map(|i| (i as f32 * 0.91).cos()).collect();
        // a as 5x7, b as 7x6; and the same products through transposed storage.
        let (ma, mb) = (Mat::new(&a, 5, 7), Mat::new(&b, 7, 6));
        let want = naive(ma, mb);
        let mut got = vec![0.0; 30];
        matmul(&mut got, 6, ma, mb, false, 1);
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-5);
        }
        let at: Vec<f32> = (0..35).map(|i| a[(i % 5) * 7 + i / 5]).collect();
        let mut again = vec![1.0; 30];
        matmul(&mut again, 6, Mat::new(&at, 7, 5).t(), mb, true, 2);
        for (g, w) in again.iter().zip(&want) {
            assert!((g - 1.0 - w).abs() < 1e-5, "accumulates onto dst");
        }
        // Rows of a strided view (every other row of a 10x7 buffer).
        let tall: Vec<f32> = (0..70).map(|i| (i as f32 * 0.37).sin()).collect();
        let view = Mat::strided(&tall, 5, 7, 14);
        let picked: Vec<f32> = (0..5)
            .flat_map(|r| tall[r * 14..r * 14 + 7].to_vec())
            .collect();
        let mut s = vec![0.0; 30];
        matmul(&mut s, 6, view, mb, false, 1);
        assert_eq!(s, {
            let mut p = vec![0.0; 30];
            matmul(&mut p, 6, Mat::new(&picked, 5, 7), mb, false, 1);
            p
        });
    }
}
