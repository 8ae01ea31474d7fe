//! Where each of the network's named tensors lives in one flat parameter buffer, so the
//! update reads weights as slices and Adam is one loop over the whole buffer.

use std::ops::Range;

use anyhow::{Result, ensure};
use ecodrive_core::agent::{ACTION_COUNT, STACK};
use ecodrive_core::ego::sensors::OBS_LEN;
use ecodrive_core::network::NetConfig;
use ecodrive_core::network::config::{CONV_GEOMETRY, IMAGE_CHANNELS, IMAGE_SIDE};

/// One named tensor of the buffer, with candle's dims; stored row-major as one row, or for
/// `transposed` matrices as their transpose with rows `stride` apart (see [`padded`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub name: String,
    pub dims: Vec<usize>,
    pub range: Range<usize>,
    pub transposed: bool,
    pub stride: usize,
}

impl Entry {
    /// Values in a stored row (the whole tensor unless it is a transposed matrix).
    pub fn cols(&self) -> usize {
        if self.transposed {
            self.dims[0]
        } else {
            self.stride
        }
    }
}

/// The row stride of a stored matrix of `cols` columns. A stride of a multiple of 64
/// floats maps a column's elements onto a few cache sets, and gemm reads the weight down
/// its columns unpacked when the batch is small: products of 32 rows with 1,024-4,096
/// columns ran at 25-40 GFLOP/s instead of 60-80 here. Sixteen floats of padding, which
/// stay 0 (no product writes them, so their gradient and Adam step are 0), break that.
pub fn padded(cols: usize) -> usize {
    if cols.is_multiple_of(64) {
        cols + 16
    } else {
        cols
    }
}

/// A convolution: weight `[out, in, k, k]`, bias `[out]`, on a `side x side` input.
#[derive(Debug, Clone)]
pub struct ConvLayer {
    pub w: Range<usize>,
    pub b: Range<usize>,
    pub in_c: usize,
    pub out_c: usize,
    pub kernel: usize,
    pub stride: usize,
    pub side: usize,
    pub out_side: usize,
}

impl ConvLayer {
    /// Patch length: in x k x k.
    pub fn patch(&self) -> usize {
        self.in_c * self.kernel * self.kernel
    }

    /// Output positions per sample.
    pub fn positions(&self) -> usize {
        self.out_side * self.out_side
    }
}

/// A linear layer: weight `[out, in]` (stored transposed, `[in, out]` with rows
/// `stride` apart), bias `[out]` (y = x W^T + b).
#[derive(Debug, Clone)]
pub struct DenseLayer {
    pub w: Range<usize>,
    pub b: Range<usize>,
    pub inp: usize,
    pub out: usize,
    pub stride: usize,
}

/// The LSTM: `weight_ih [4H, 13]`, `weight_hh [4H, H]` (both stored transposed, rows
/// `stride` apart), two biases `[4H]`; gates i, f, g, o.
#[derive(Debug, Clone)]
pub struct LstmLayer {
    pub w_ih: Range<usize>,
    pub w_hh: Range<usize>,
    pub b_ih: Range<usize>,
    pub b_hh: Range<usize>,
    pub hidden: usize,
    pub stride: usize,
}

#[derive(Debug, Clone)]
pub struct Layout {
    pub entries: Vec<Entry>,
    /// Floats in the buffer, the matrices' padding included.
    pub len: usize,
    pub convs: Vec<ConvLayer>,
    pub lstm: LstmLayer,
    /// Hidden layers then the head, for V (1 output) and A (13 outputs).
    pub value: Vec<DenseLayer>,
    pub advantage: Vec<DenseLayer>,
    /// Camera features (`side x side x channels` of the last convolution, HWC order).
    pub image_features: usize,
}

struct Builder {
    entries: Vec<Entry>,
    len: usize,
    /// Parameters, padding left out.
    parameters: usize,
}

impl Builder {
    fn take(&mut self, name: String, dims: &[usize]) -> Range<usize> {
        self.place(name, dims, false)
    }

    /// A matrix stored transposed (`[in, out]` for a `[out, in]` weight): every product
    /// then reads it in the order gemm's kernel wants, with no repacking per call.
    fn take_t(&mut self, name: String, dims: &[usize]) -> Range<usize> {
        self.place(name, dims, true)
    }

    fn place(&mut self, name: String, dims: &[usize], transposed: bool) -> Range<usize> {
        let n: usize = dims.iter().product();
        let (stored, stride) = match dims {
            [cols, rows] if transposed => (rows * padded(*cols), padded(*cols)),
            _ => (n, n),
        };
        let range = self.len..self.len + stored;
        self.len += stored;
        self.parameters += n;
        self.entries.push(Entry {
            name,
            dims: dims.to_vec(),
            range: range.clone(),
            transposed,
            stride,
        });
        range
    }

    fn dense(&mut self, prefix: &str, inp: usize, out: usize) -> DenseLayer {
        DenseLayer {
            w: self.take_t(format!("{prefix}.weight"), &[out, inp]),
            b: self.take(format!("{prefix}.bias"), &[out]),
            inp,
            out,
            stride: padded(out),
        }
    }

    fn stream(&mut self, name: &str, inp: usize, widths: &[usize], out: usize) -> Vec<DenseLayer> {
        let mut layers = Vec::with_capacity(widths.len() + 1);
        let mut i = inp;
        for (k, &w) in widths.iter().enumerate() {
            layers.push(self.dense(&format!("{name}.fc{k}"), i, w));
            i = w;
        }
        layers.push(self.dense(&format!("{name}.head"), i, out));
        layers
    }
}

impl Layout {
    /// The layout of `cfg`'s network, with the names and dims of `QNetwork`'s parameters.
    pub fn new(cfg: &NetConfig) -> Result<Self> {
        let mut b = Builder {
            entries: Vec::new(),
            len: 0,
            parameters: 0,
        };
        let mut convs = Vec::new();
        let mut image_features = 0;
        if let Some(channels) = cfg.conv {
            let (mut in_c, mut side) = (IMAGE_CHANNELS, IMAGE_SIDE);
            for (k, (&out_c, &(kernel, stride))) in channels.iter().zip(&CONV_GEOMETRY).enumerate()
            {
                let out_side = ecodrive_core::network::conv::out_len(side, kernel, stride);
                ensure!(out_side > 0, "convolution {k} has no output");
                convs.push(ConvLayer {
                    w: b.take(format!("conv{k}.weight"), &[out_c, in_c, kernel, kernel]),
                    b: b.take(format!("conv{k}.bias"), &[out_c]),
                    in_c,
                    out_c,
                    kernel,
                    stride,
                    side,
                    out_side,
                });
                (in_c, side) = (out_c, out_side);
            }
            image_features = side * side * in_c;
            let first = &convs[0];
            // The first layer runs as block products (see net.rs), which needs these.
            ensure!(
                first.kernel.is_multiple_of(first.stride)
                    && first.side.is_multiple_of(first.stride),
                "the first convolution's kernel and input side must be multiples of its stride"
            );
        }
        let h = cfg.lstm;
        let lstm = LstmLayer {
            w_ih: b.take_t("lstm.weight_ih_l0".into(), &[4 * h, OBS_LEN]),
            w_hh: b.take_t("lstm.weight_hh_l0".into(), &[4 * h, h]),
            b_ih: b.take("lstm.bias_ih_l0".into(), &[4 * h]),
            b_hh: b.take("lstm.bias_hh_l0".into(), &[4 * h]),
            hidden: h,
            stride: padded(4 * h),
        };
        let features = image_features + h;
        let value = b.stream("value", features, &cfg.dense, 1);
        let advantage = b.stream("advantage", features, &cfg.dense, ACTION_COUNT);
        ensure!(
            b.parameters == cfg.parameter_count(),
            "the flat layout holds {} parameters, the network {}",
            b.parameters,
            cfg.parameter_count()
        );
        Ok(Self {
            entries: b.entries,
            len: b.len,
            convs,
            lstm,
            value,
            advantage,
            image_features,
        })
    }

    /// Features fed to the dense streams: camera then LSTM.
    pub fn features(&self) -> usize {
        self.image_features + self.lstm.hidden
    }
}

/// Values in one stacked vector observation.
pub const VECTOR_LEN: usize = STACK * OBS_LEN;
