//! The camera stream's convolutions as im2col + one matrix product, in NHWC layout.
//!
//! candle's CPU `conv2d` runs at about a sixth of its matmul rate on this machine kind and
//! its backward pass (a transposed convolution) is slower still; unrolling the patches once
//! and doing one large GEMM per layer brings the convolution up to the matmul's rate.
//! [`Im2col`] and [`Col2im`] are each other's adjoint, so each is the other's backward pass.
//! On other devices (CUDA) the layer falls back to candle's own `conv2d`.

use candle_core::{CpuStorage, CustomOp1, Layout, Module, Result, Shape, Tensor};
use candle_nn::VarBuilder;

/// Output length of a valid (unpadded) convolution.
pub fn out_len(len: usize, kernel: usize, stride: usize) -> usize {
    if len < kernel {
        0
    } else {
        (len - kernel) / stride + 1
    }
}

/// Unrolls an NHWC tensor `[B, H, W, C]` (any strides) into patch rows
/// `[B * Ho * Wo, k * k * C]`, each row ordered (ky, kx, c).
#[derive(Debug, Clone, Copy)]
pub struct Im2col {
    pub kernel: usize,
    pub stride: usize,
}

/// The adjoint of [`Im2col`]: sums patch rows back into `[B, H, W, C]`.
#[derive(Debug, Clone, Copy)]
pub struct Col2im {
    pub kernel: usize,
    pub stride: usize,
    pub h: usize,
    pub w: usize,
    pub c: usize,
}

fn f32_data<'a>(storage: &'a CpuStorage, op: &str) -> Result<&'a [f32]> {
    match storage {
        CpuStorage::F32(d) => Ok(d),
        _ => Err(candle_core::Error::Msg(format!(
            "{op}: only f32 is supported"
        ))),
    }
}

impl CustomOp1 for Im2col {
    fn name(&self) -> &'static str {
        "im2col"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let data = f32_data(storage, self.name())?;
        let (b, h, w, c) = layout.shape().dims4()?;
        let st = layout.stride();
        let off = layout.start_offset();
        let (k, s) = (self.kernel, self.stride);
        let (ho, wo) = (out_len(h, k, s), out_len(w, k, s));
        let row_len = k * k * c;
        let mut out = vec![0f32; b * ho * wo * row_len];
        // Rows of a patch are contiguous runs of k*c values when W and C are (NHWC).
        let runs = st[3] == 1 && st[2] == c;
        for (r, row) in out.chunks_exact_mut(row_len).enumerate() {
            let (bi, oy, ox) = (r / (ho * wo), (r / wo) % ho, r % wo);
            let base = off + bi * st[0];
            for ky in 0..k {
                let src = base + (oy * s + ky) * st[1] + ox * s * st[2];
                if runs {
                    row[ky * k * c..(ky + 1) * k * c].copy_from_slice(&data[src..src + k * c]);
                    continue;
                }
                for kx in 0..k {
                    let src = src + kx * st[2];
                    let dst = &mut row[(ky * k + kx) * c..][..c];
                    for (ci, d) in dst.iter_mut().enumerate() {
                        *d = data[src + ci * st[3]];
                    }
                }
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((b * ho * wo, row_len))))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        let (_, h, w, c) = arg.dims4()?;
        let back = Col2im {
            kernel: self.kernel,
            stride: self.stride,
            h,
            w,
            c,
        };
        Ok(Some(grad_res.apply_op1(back)?))
    }
}

impl CustomOp1 for Col2im {
    fn name(&self) -> &'static str {
        "col2im"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let data = f32_data(storage, self.name())?;
        let (rows, row_len) = layout.shape().dims2()?;
        let (k, s, h, w, c) = (self.kernel, self.stride, self.h, self.w, self.c);
        let (ho, wo) = (out_len(h, k, s), out_len(w, k, s));
        if row_len != k * k * c || ho * wo == 0 || rows % (ho * wo) != 0 {
            return Err(candle_core::Error::Msg("col2im: shape mismatch".into()));
        }
        let b = rows / (ho * wo);
        let contiguous;
        let data = match layout.contiguous_offsets() {
            Some((start, end)) => &data[start..end],
            None => {
                contiguous = copy_strided(data, layout)?;
                &contiguous[..]
            }
        };
        let mut out = vec![0f32; b * h * w * c];
        for (r, row) in data.chunks_exact(row_len).enumerate() {
            let (bi, oy, ox) = (r / (ho * wo), (r / wo) % ho, r % wo);
            for ky in 0..k {
                for kx in 0..k {
                    let dst = ((bi * h + oy * s + ky) * w + ox * s + kx) * c;
                    let src = &row[(ky * k + kx) * c..][..c];
                    for (d, v) in out[dst..dst + c].iter_mut().zip(src) {
                        *d += v;
                    }
                }
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((b, h, w, c))))
    }

    fn bwd(&self, _arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        let op = Im2col {
            kernel: self.kernel,
            stride: self.stride,
        };
        Ok(Some(grad_res.apply_op1(op)?))
    }
}

/// A strided 2-D f32 view copied into row-major order.
fn copy_strided(data: &[f32], layout: &Layout) -> Result<Vec<f32>> {
    let (rows, cols) = layout.shape().dims2()?;
    let st = layout.stride();
    let off = layout.start_offset();
    Ok((0..rows * cols)
        .map(|i| data[off + (i / cols) * st[0] + (i % cols) * st[1]])
        .collect())
}

/// One convolution layer (valid padding) on NHWC activations, with its weight in the
/// usual `[out, in, k, k]` layout so the checkpoint means the same on every device.
#[derive(Debug, Clone)]
pub struct Conv {
    weight: Tensor,
    bias: Tensor,
    kernel: usize,
    stride: usize,
}

impl Conv {
    pub fn new(
        vb: VarBuilder,
        in_c: usize,
        out_c: usize,
        kernel: usize,
        stride: usize,
    ) -> Result<Self> {
        Ok(Self {
            weight: vb.get((out_c, in_c, kernel, kernel), "weight")?,
            bias: vb.get(out_c, "bias")?,
            kernel,
            stride,
        })
    }

    /// `[B, H, W, C]` -> `[B, Ho, Wo, out]` (before the activation).
    pub fn forward_nhwc(&self, x: &Tensor) -> Result<Tensor> {
        let (b, h, w, _) = x.dims4()?;
        let (ho, wo) = (
            out_len(h, self.kernel, self.stride),
            out_len(w, self.kernel, self.stride),
        );
        let out_c = self.weight.dim(0)?;
        let y = if x.device().is_cpu() {
            let cols = x.apply_op1(Im2col {
                kernel: self.kernel,
                stride: self.stride,
            })?;
            // [out, in, k, k] -> [out, (ky, kx, in)], the order of the patch rows.
            let wm = self
                .weight
                .permute((0, 2, 3, 1))?
                .reshape((out_c, ()))?
                .t()?;
            cols.matmul(&wm)?.reshape((b, ho, wo, out_c))?
        } else {
            x.permute((0, 3, 1, 2))?
                .contiguous()?
                .conv2d(&self.weight, 0, self.stride, 1, 1)?
                .permute((0, 2, 3, 1))?
        };
        y.broadcast_add(&self.bias)
    }
}

impl Module for Conv {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_nhwc(x)
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{D, Device, Var};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn random(shape: &[usize], rng: &mut ChaCha8Rng) -> Tensor {
        let n = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
    }

    fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(D::Minus1)
            .unwrap()
            .to_scalar()
            .unwrap()
    }

    /// The im2col layer equals candle's conv2d, forward and in both gradients, for each of
    /// the paper's three layer shapes.
    #[test]
    fn im2col_equals_conv2d_forward_and_backward() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for (in_c, out_c, k, s, hw) in [(12, 8, 8, 4, 80), (8, 6, 4, 2, 19), (6, 5, 3, 1, 8)] {
            let x = Var::from_tensor(&random(&[2, in_c, hw, hw], &mut rng)).unwrap();
            let wt = Var::from_tensor(&random(&[out_c, in_c, k, k], &mut rng)).unwrap();
            let bias = Var::from_tensor(&random(&[out_c], &mut rng)).unwrap();
            let conv = Conv {
                weight: wt.as_tensor().clone(),
                bias: bias.as_tensor().clone(),
                kernel: k,
                stride: s,
            };
            let nhwc = x.as_tensor().permute((0, 2, 3, 1)).unwrap();
            let ours = conv
                .forward_nhwc(&nhwc)
                .unwrap()
                .permute((0, 3, 1, 2))
                .unwrap();
            let theirs = x
                .as_tensor()
                .conv2d(wt.as_tensor(), 0, s, 1, 1)
                .unwrap()
                .broadcast_add(&bias.as_tensor().reshape((1, out_c, 1, 1)).unwrap())
                .unwrap();
            assert_eq!(ours.dims(), theirs.dims());
            assert!(max_diff(&ours, &theirs) < 1e-4, "forward k={k}");
            // A loss that weighs every output differently, so both gradients are exercised.
            let probe = random(theirs.dims(), &mut rng);
            let g_ours = (&ours * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            let g_theirs = (&theirs * &probe)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            for v in [&x, &wt, &bias] {
                let (a, b) = (g_ours.get(v).unwrap(), g_theirs.get(v).unwrap());
                assert!(max_diff(a, b) < 1e-3, "gradient k={k}: {}", max_diff(a, b));
            }
        }
    }
}
