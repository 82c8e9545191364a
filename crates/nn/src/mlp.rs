//! One tanh MLP `in -> hidden -> hidden -> out` with explicit forward and
//! backward passes.

use crate::gemm::{gemm, Init};
use crate::init::orthogonal;
use crate::kernels;
use crate::NnError;
use horde_rng::Key;

/// Outputs at most this wide use the fused non-GEMM head.
const SMALL_OUT: usize = 8;
/// Rows per block in [`Mlp::forward`] (keeps the activations in L1/L2).
pub const INFER_BLOCK_ROWS: usize = 256;
/// Rows per block in [`Mlp::backward`] and [`Mlp::train_fused`]: one
/// block's activations and gradients (4 x 64 KB at hidden 64) stay in L2.
/// The weight gradients continue one multiply-add chain per element from
/// block to block, so their bits do not depend on this size.
pub const TRAIN_BLOCK_ROWS: usize = 256;

/// Where one tensor lives in [`Mlp::params`] (for checkpoints).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TensorInfo {
    /// Name, e.g. `"l1.weight"`.
    pub name: &'static str,
    /// Shape; weights are `[fan_in, fan_out]` (row-major, `y = x W + b`),
    /// biases `[fan_out]`.
    pub shape: Vec<usize>,
    /// Offset of the first element in the flat parameter vector.
    pub offset: usize,
}

impl TensorInfo {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// True if the tensor has no elements (never, for a valid network).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A tanh MLP `in -> hidden -> hidden -> out` (linear output).
///
/// All parameters live in one contiguous `Vec<f32>`, in this order:
/// `l1.weight [in, hidden]`, `l1.bias [hidden]`, `l2.weight [hidden, hidden]`,
/// `l2.bias [hidden]`, `l3.weight [hidden, out]`, `l3.bias [out]`
/// (see [`Mlp::layout`]). Gradients from [`Mlp::backward`] use the same layout.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    n_in: usize,
    hidden: usize,
    n_out: usize,
    params: Vec<f32>,
}

/// Offsets of the six tensors.
#[derive(Clone, Copy)]
struct Offsets {
    w1: usize,
    b1: usize,
    w2: usize,
    b2: usize,
    w3: usize,
    b3: usize,
    end: usize,
}

fn offsets(n_in: usize, h: usize, n_out: usize) -> Offsets {
    let w1 = 0;
    let b1 = w1 + n_in * h;
    let w2 = b1 + h;
    let b2 = w2 + h * h;
    let w3 = b2 + h;
    let b3 = w3 + h * n_out;
    Offsets {
        w1,
        b1,
        w2,
        b2,
        w3,
        b3,
        end: b3 + n_out,
    }
}

fn check_dims(n_in: usize, hidden: usize, n_out: usize) -> Result<(), NnError> {
    for (what, v) in [
        ("input size", n_in),
        ("hidden size", hidden),
        ("output size", n_out),
    ] {
        if v == 0 {
            return Err(NnError::ZeroSize(what));
        }
    }
    Ok(())
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), NnError> {
    if expected != got {
        return Err(NnError::Length {
            what,
            expected,
            got,
        });
    }
    Ok(())
}

impl Mlp {
    /// A freshly initialised network: orthogonal weights with gain `sqrt(2)`
    /// for the two hidden layers and `head_gain` for the output layer, zero
    /// biases. Layer `i` (1-based) draws from `key.fold_in(i)`.
    pub fn new(
        n_in: usize,
        hidden: usize,
        n_out: usize,
        head_gain: f64,
        key: Key,
    ) -> Result<Mlp, NnError> {
        let keys = [key.fold_in(1), key.fold_in(2), key.fold_in(3)];
        Self::with_layer_keys(n_in, hidden, n_out, head_gain, keys)
    }

    /// [`Mlp::new`] with the key of each layer's weights given.
    pub fn with_layer_keys(
        n_in: usize,
        hidden: usize,
        n_out: usize,
        head_gain: f64,
        keys: [Key; 3],
    ) -> Result<Mlp, NnError> {
        check_dims(n_in, hidden, n_out)?;
        let o = offsets(n_in, hidden, n_out);
        let mut params = vec![0.0f32; o.end];
        let g = std::f64::consts::SQRT_2;
        params[o.w1..o.b1].copy_from_slice(&orthogonal(n_in, hidden, g, keys[0]));
        params[o.w2..o.b2].copy_from_slice(&orthogonal(hidden, hidden, g, keys[1]));
        params[o.w3..o.b3].copy_from_slice(&orthogonal(hidden, n_out, head_gain, keys[2]));
        Ok(Mlp {
            n_in,
            hidden,
            n_out,
            params,
        })
    }

    /// A network with the given flat parameters (e.g. from a checkpoint).
    pub fn from_params(
        n_in: usize,
        hidden: usize,
        n_out: usize,
        params: Vec<f32>,
    ) -> Result<Mlp, NnError> {
        check_dims(n_in, hidden, n_out)?;
        check_len(
            "parameter vector",
            offsets(n_in, hidden, n_out).end,
            params.len(),
        )?;
        Ok(Mlp {
            n_in,
            hidden,
            n_out,
            params,
        })
    }

    /// Number of parameters of a network of this shape.
    pub fn num_params_for(n_in: usize, hidden: usize, n_out: usize) -> usize {
        offsets(n_in, hidden, n_out).end
    }

    /// Input width.
    pub fn n_in(&self) -> usize {
        self.n_in
    }

    /// Hidden width.
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// Output width.
    pub fn n_out(&self) -> usize {
        self.n_out
    }

    /// Total number of parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// The flat parameter vector (layout in [`Mlp::layout`]).
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// The flat parameter vector, mutable (for the optimiser).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Name, shape and offset of every tensor, in storage order.
    pub fn layout(&self) -> Vec<TensorInfo> {
        let (i, h, n) = (self.n_in, self.hidden, self.n_out);
        let o = offsets(i, h, n);
        let t = |name, shape: Vec<usize>, offset| TensorInfo {
            name,
            shape,
            offset,
        };
        vec![
            t("l1.weight", vec![i, h], o.w1),
            t("l1.bias", vec![h], o.b1),
            t("l2.weight", vec![h, h], o.w2),
            t("l2.bias", vec![h], o.b2),
            t("l3.weight", vec![h, n], o.w3),
            t("l3.bias", vec![n], o.b3),
        ]
    }

    fn offs(&self) -> Offsets {
        offsets(self.n_in, self.hidden, self.n_out)
    }

    /// Fills `w2t = W2^T` (`[hidden, hidden]`) and `w3t = W3^T`
    /// (`[n_out, hidden]`) for the backward products.
    fn transpose_weights(&self, w2t: &mut [f32], w3t: &mut [f32]) {
        let (h, n) = (self.hidden, self.n_out);
        let o = self.offs();
        let (w2, w3) = (&self.params[o.w2..o.b2], &self.params[o.w3..o.b3]);
        for i in 0..h {
            for j in 0..h {
                w2t[j * h + i] = w2[i * h + j];
            }
            for c in 0..n {
                w3t[c * h + i] = w3[i * n + c];
            }
        }
    }

    fn check_io(&self, x: &[f32], batch: usize) -> Result<(), NnError> {
        check_len("input (batch * n_in)", batch * self.n_in, x.len())
    }

    /// Forward pass of `rows` rows: `h1 = tanh(x W1 + b1)`,
    /// `h2 = tanh(h1 W2 + b2)`, `out = h2 W3 + b3`. `w3t` is scratch of
    /// `n_out * hidden` (the transposed head weight, narrow heads only).
    fn forward_rows(
        &self,
        x: &[f32],
        rows: usize,
        h1: &mut [f32],
        h2: &mut [f32],
        out: &mut [f32],
        w3t: &mut [f32],
    ) {
        let (h, n) = (self.hidden, self.n_out);
        let o = self.offs();
        let w3t = &mut w3t[..n * h];
        if n <= SMALL_OUT {
            let w3 = &self.params[o.w3..o.b3];
            for j in 0..h {
                for c in 0..n {
                    w3t[c * h + j] = w3[j * n + c];
                }
            }
        }
        self.forward_block(x, rows, h1, h2, out, w3t);
    }

    /// [`Mlp::forward_rows`] with `w3t` already holding the transposed head
    /// weight (narrow heads; unused otherwise).
    fn forward_block(
        &self,
        x: &[f32],
        rows: usize,
        h1: &mut [f32],
        h2: &mut [f32],
        out: &mut [f32],
        w3t: &[f32],
    ) {
        let (k, h, n) = (self.n_in, self.hidden, self.n_out);
        let o = self.offs();
        let p = &self.params;
        let (h1, h2, out) = (
            &mut h1[..rows * h],
            &mut h2[..rows * h],
            &mut out[..rows * n],
        );
        gemm(
            rows,
            k,
            h,
            x,
            k,
            1,
            &p[o.w1..o.b1],
            h,
            h1,
            h,
            Init::Bias(&p[o.b1..o.w2]),
            true,
        );
        gemm(
            rows,
            h,
            h,
            h1,
            h,
            1,
            &p[o.w2..o.b2],
            h,
            h2,
            h,
            Init::Bias(&p[o.b2..o.w3]),
            true,
        );
        if n <= SMALL_OUT {
            kernels::head_small(h2, &w3t[..n * h], &p[o.b3..o.end], out);
        } else {
            let b3 = Init::Bias(&p[o.b3..o.end]);
            gemm(rows, h, n, h2, h, 1, &p[o.w3..o.b3], n, out, n, b3, false);
        }
    }

    /// Inference: writes `out` (`[batch, n_out]`, row-major) for the inputs
    /// `x` (`[batch, n_in]`, row-major). Works in blocks of
    /// [`INFER_BLOCK_ROWS`] rows, so the workspace stays small and, once it
    /// has seen a network of this hidden and output width, this allocates
    /// nothing. Row results are bitwise identical to [`Mlp::forward_train`].
    pub fn forward(
        &self,
        x: &[f32],
        batch: usize,
        out: &mut [f32],
        ws: &mut Workspace,
    ) -> Result<(), NnError> {
        self.check_io(x, batch)?;
        check_len("output (batch * n_out)", batch * self.n_out, out.len())?;
        ws.ensure(self.hidden, self.n_out);
        let (k, n) = (self.n_in, self.n_out);
        let mut r0 = 0;
        while r0 < batch {
            let rows = INFER_BLOCK_ROWS.min(batch - r0);
            self.forward_rows(
                &x[r0 * k..(r0 + rows) * k],
                rows,
                &mut ws.h1,
                &mut ws.h2,
                &mut out[r0 * n..(r0 + rows) * n],
                &mut ws.w3t,
            );
            r0 += rows;
        }
        Ok(())
    }

    /// Training forward pass: like [`Mlp::forward`] but keeps the inputs and
    /// activations in `ws` for [`Mlp::backward`]; returns the outputs
    /// (`[batch, n_out]`). Allocates only when `ws` has never held a batch
    /// this large for a network this wide.
    pub fn forward_train<'w>(
        &self,
        x: &[f32],
        batch: usize,
        ws: &'w mut TrainWorkspace,
    ) -> Result<&'w [f32], NnError> {
        self.check_io(x, batch)?;
        ws.prepare(self.n_in, self.hidden, self.n_out, batch);
        ws.x[..x.len()].copy_from_slice(x);
        self.forward_rows(x, batch, &mut ws.h1, &mut ws.h2, &mut ws.out, &mut ws.w3t);
        Ok(&ws.out[..batch * self.n_out])
    }

    /// Backward pass for the batch last run through [`Mlp::forward_train`]
    /// with `ws`: given `d_out = dL/dout` (`[batch, n_out]`), overwrites
    /// `grad` (length [`Mlp::num_params`], same layout as the parameters)
    /// with `dL/dparams`. The parameters must not have changed since the
    /// forward pass.
    pub fn backward(
        &self,
        ws: &mut TrainWorkspace,
        d_out: &[f32],
        grad: &mut [f32],
    ) -> Result<(), NnError> {
        let (k, h, n) = (self.n_in, self.hidden, self.n_out);
        if ws.dims != Some((k, h, n)) {
            return Err(NnError::NotForwarded);
        }
        let b = ws.batch;
        check_len("d_out (batch * n_out)", b * n, d_out.len())?;
        check_len("gradient vector", self.num_params(), grad.len())?;
        if b == 0 {
            grad.fill(0.0);
            return Ok(());
        }
        self.transpose_weights(&mut ws.w2t[..h * h], &mut ws.w3t[..n * h]);
        let dwt = &mut ws.dw3t[..n * h];
        let mut acc = GradAcc::new(grad, dwt, k, h, n);
        // Row blocks of TRAIN_BLOCK_ROWS: the per-block gradients stay in
        // cache and the weight gradients accumulate block after block.
        let mut r0 = 0;
        while r0 < b {
            let rows = TRAIN_BLOCK_ROWS.min(b - r0);
            self.backward_block(
                &ws.x[r0 * k..(r0 + rows) * k],
                &ws.h1[r0 * h..(r0 + rows) * h],
                &ws.h2[r0 * h..(r0 + rows) * h],
                &d_out[r0 * n..(r0 + rows) * n],
                rows,
                r0 == 0,
                &mut ws.dz,
                &mut ws.dh,
                &ws.w2t[..h * h],
                &ws.w3t[..n * h],
                &mut acc,
            );
            r0 += rows;
        }
        acc.finish();
        Ok(())
    }

    /// Backward pass of one row block (`rows <= TRAIN_BLOCK_ROWS`) given its
    /// inputs `x`, activations `h1`, `h2` and `d_out`, accumulating into
    /// `acc` (overwriting the weight gradients when `first`). `w2t` and
    /// `w3t` are the transposed weights (see [`Mlp::transpose_weights`]).
    #[allow(clippy::too_many_arguments)]
    fn backward_block(
        &self,
        x: &[f32],
        h1: &[f32],
        h2: &[f32],
        d_out: &[f32],
        rows: usize,
        first: bool,
        dz: &mut [f32],
        dh: &mut [f32],
        w2t: &[f32],
        w3t: &[f32],
        acc: &mut GradAcc<'_>,
    ) {
        let (k, h, n) = (self.n_in, self.hidden, self.n_out);
        let init = if first { Init::Zero } else { Init::Acc };
        let dz = &mut dz[..rows * h];
        let dh = &mut dh[..rows * h];
        // Head and second tanh: dz = dL/d(pre-activation 2).
        if n <= SMALL_OUT {
            kernels::head_back_small(h2, d_out, w3t, dz, acc.dwt, acc.gb3, acc.gb2);
        } else {
            gemm(h, rows, n, h2, 1, h, d_out, n, acc.g3, n, init, false);
            kernels::colsum(d_out, acc.gb3);
            // dz = d_out W3^T
            gemm(rows, n, h, d_out, n, 1, w3t, h, dz, h, Init::Zero, false);
            kernels::tanh_back_colsum(dz, h2, acc.gb2);
        }
        // Layer 2: dW2 += h1^T dz, dh = dz W2^T.
        gemm(h, rows, h, h1, 1, h, dz, h, acc.g2, h, init, false);
        gemm(rows, h, h, dz, h, 1, w2t, h, dh, h, Init::Zero, false);
        // Layer 1.
        kernels::tanh_back_colsum(dh, h1, acc.gb1);
        gemm(k, rows, h, x, 1, k, dh, h, acc.g1, h, init, false);
    }

    /// Fused training pass: forward, loss gradient and backward over `x`
    /// (`[batch, n_in]`, row-major) in blocks of [`TRAIN_BLOCK_ROWS`] rows.
    ///
    /// For each block of rows `row0..row0 + rows` (in increasing order), this
    /// runs the forward pass of the block, then calls
    /// `loss_grad(row0, out_block, d_out_block)` with the block's outputs
    /// (`[rows, n_out]`, bitwise equal to [`Mlp::forward`]'s for those rows);
    /// the closure must write `dL/dout` of those rows into `d_out_block`
    /// (`[rows, n_out]`, zeroed before the call). Then it runs the backward
    /// pass of the block, accumulating `dL/dparams` into `grad` (length
    /// [`Mlp::num_params`], same layout as the parameters; overwritten, not
    /// added to). The loss gradient of a row may depend only on that row's
    /// output (and data the closure captures).
    ///
    /// The activations never exceed one block, so the pass stays in cache for
    /// any batch, and with a workspace from [`FusedWorkspace::for_mlp`] it
    /// allocates nothing. The block order and sizes are fixed, so results are
    /// bitwise reproducible; they are also bitwise equal to
    /// [`Mlp::forward_train`] followed by [`Mlp::backward`] with the same
    /// `dL/dout` (which use the same row blocks for the gradients).
    pub fn train_fused<F: FnMut(usize, &[f32], &mut [f32])>(
        &self,
        x: &[f32],
        batch: usize,
        ws: &mut FusedWorkspace,
        grad: &mut [f32],
        mut loss_grad: F,
    ) -> Result<(), NnError> {
        let (k, h, n) = (self.n_in, self.hidden, self.n_out);
        self.check_io(x, batch)?;
        check_len("gradient vector", self.num_params(), grad.len())?;
        if batch == 0 {
            grad.fill(0.0);
            return Ok(());
        }
        ws.ensure(h, n);
        let FusedWorkspace {
            h1,
            h2,
            out,
            d_out,
            dz,
            dh,
            w2t,
            w3t,
            dw3t,
        } = ws;
        self.transpose_weights(&mut w2t[..h * h], &mut w3t[..n * h]);
        let w2t = &w2t[..h * h];
        let w3t = &w3t[..n * h];
        let mut acc = GradAcc::new(grad, &mut dw3t[..n * h], k, h, n);
        let mut r0 = 0;
        while r0 < batch {
            let rows = TRAIN_BLOCK_ROWS.min(batch - r0);
            let xb = &x[r0 * k..(r0 + rows) * k];
            let (h1, h2) = (&mut h1[..rows * h], &mut h2[..rows * h]);
            let (out, d_out) = (&mut out[..rows * n], &mut d_out[..rows * n]);
            self.forward_block(xb, rows, h1, h2, out, w3t);
            d_out.fill(0.0);
            loss_grad(r0, out, d_out);
            self.backward_block(xb, h1, h2, d_out, rows, r0 == 0, dz, dh, w2t, w3t, &mut acc);
            r0 += rows;
        }
        acc.finish();
        Ok(())
    }

    /// Floating-point operations of one [`Mlp::forward_train`] plus
    /// [`Mlp::backward`] on `batch` rows, counting a multiply-add as two
    /// (GEMM-equivalent work only; elementwise work is not counted).
    pub fn train_flops(&self, batch: usize) -> f64 {
        let (k, h, n) = (self.n_in as f64, self.hidden as f64, self.n_out as f64);
        let fwd = k * h + h * h + h * n;
        // dW3, dh2, dW2, dh1, dW1 (no input gradient).
        let bwd = h * n + n * h + h * h + h * h + k * h;
        2.0 * batch as f64 * (fwd + bwd)
    }
}

/// Scratch for [`Mlp::forward`]; reusable across networks and batch sizes.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    h1: Vec<f32>,
    h2: Vec<f32>,
    w3t: Vec<f32>,
}

impl Workspace {
    /// An empty workspace (sized on first use).
    pub fn new() -> Workspace {
        Workspace::default()
    }

    /// A workspace already sized for `mlp` (no allocation on first use).
    pub fn for_mlp(mlp: &Mlp) -> Workspace {
        let mut ws = Workspace::default();
        ws.ensure(mlp.hidden, mlp.n_out);
        ws
    }

    fn ensure(&mut self, hidden: usize, n_out: usize) {
        grow(&mut self.h1, INFER_BLOCK_ROWS * hidden);
        grow(&mut self.h2, INFER_BLOCK_ROWS * hidden);
        grow(&mut self.w3t, hidden * n_out);
    }
}

fn grow(v: &mut Vec<f32>, len: usize) {
    if v.len() < len {
        v.resize(len, 0.0);
    }
}

/// Scratch for [`Mlp::forward_train`] / [`Mlp::backward`]: the inputs and
/// activations of the last training batch. Use one per network.
#[derive(Clone, Debug, Default)]
pub struct TrainWorkspace {
    dims: Option<(usize, usize, usize)>,
    batch: usize,
    x: Vec<f32>,
    h1: Vec<f32>,
    h2: Vec<f32>,
    out: Vec<f32>,
    dz: Vec<f32>,
    dh: Vec<f32>,
    w2t: Vec<f32>,
    w3t: Vec<f32>,
    dw3t: Vec<f32>,
}

impl TrainWorkspace {
    /// An empty workspace (sized on first use).
    pub fn new() -> TrainWorkspace {
        TrainWorkspace::default()
    }

    /// A workspace already sized for `batch` rows of `mlp`.
    pub fn for_mlp(mlp: &Mlp, batch: usize) -> TrainWorkspace {
        let mut ws = TrainWorkspace::default();
        ws.prepare(mlp.n_in, mlp.hidden, mlp.n_out, batch);
        ws.dims = None;
        ws
    }

    fn prepare(&mut self, k: usize, h: usize, n: usize, batch: usize) {
        grow(&mut self.x, batch * k);
        grow(&mut self.h1, batch * h);
        grow(&mut self.h2, batch * h);
        grow(&mut self.out, batch * n);
        grow(&mut self.dz, TRAIN_BLOCK_ROWS.min(batch) * h);
        grow(&mut self.dh, TRAIN_BLOCK_ROWS.min(batch) * h);
        grow(&mut self.w2t, h * h);
        grow(&mut self.w3t, n * h);
        grow(&mut self.dw3t, n * h);
        self.dims = Some((k, h, n));
        self.batch = batch;
    }

    /// The outputs of the last [`Mlp::forward_train`] (`[batch, n_out]`).
    pub fn output(&self) -> &[f32] {
        match self.dims {
            Some((_, _, n)) => &self.out[..self.batch * n],
            None => &[],
        }
    }
}

/// The gradient vector split into its tensors, plus the transposed
/// narrow-head weight gradient accumulated by [`Mlp::backward_block`].
struct GradAcc<'a> {
    g1: &'a mut [f32],
    gb1: &'a mut [f32],
    g2: &'a mut [f32],
    gb2: &'a mut [f32],
    g3: &'a mut [f32],
    gb3: &'a mut [f32],
    dwt: &'a mut [f32],
    h: usize,
    n: usize,
}

impl<'a> GradAcc<'a> {
    /// Splits `grad` (checked length) and zeroes the accumulators that are
    /// summed into (biases and `dwt`); the weight GEMMs overwrite at the
    /// first block.
    fn new(grad: &'a mut [f32], dwt: &'a mut [f32], k: usize, h: usize, n: usize) -> Self {
        let (g1, rest) = grad.split_at_mut(k * h);
        let (gb1, rest) = rest.split_at_mut(h);
        let (g2, rest) = rest.split_at_mut(h * h);
        let (gb2, rest) = rest.split_at_mut(h);
        let (g3, gb3) = rest.split_at_mut(h * n);
        for a in [&mut *gb1, &mut *gb2, &mut *gb3, &mut *dwt] {
            a.fill(0.0);
        }
        GradAcc {
            g1,
            gb1,
            g2,
            gb2,
            g3,
            gb3,
            dwt,
            h,
            n,
        }
    }

    /// Writes the narrow head's weight gradient back in `[hidden, n_out]`.
    fn finish(self) {
        let (h, n) = (self.h, self.n);
        if n <= SMALL_OUT {
            for j in 0..h {
                for c in 0..n {
                    self.g3[j * n + c] = self.dwt[c * h + j];
                }
            }
        }
    }
}

/// Scratch for [`Mlp::train_fused`]: one row block of activations and
/// gradients ([`TRAIN_BLOCK_ROWS`] rows), independent of the batch size.
/// Reusable across networks; sized for a network by
/// [`FusedWorkspace::for_mlp`], after which training that network (or any
/// with the same hidden and output widths) allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct FusedWorkspace {
    h1: Vec<f32>,
    h2: Vec<f32>,
    out: Vec<f32>,
    d_out: Vec<f32>,
    dz: Vec<f32>,
    dh: Vec<f32>,
    w2t: Vec<f32>,
    w3t: Vec<f32>,
    dw3t: Vec<f32>,
}

impl FusedWorkspace {
    /// An empty workspace (sized on first use).
    pub fn new() -> FusedWorkspace {
        FusedWorkspace::default()
    }

    /// A workspace already sized for `mlp` (no allocation in use).
    pub fn for_mlp(mlp: &Mlp) -> FusedWorkspace {
        let mut ws = FusedWorkspace::default();
        ws.ensure(mlp.hidden, mlp.n_out);
        ws
    }

    fn ensure(&mut self, h: usize, n: usize) {
        let r = TRAIN_BLOCK_ROWS;
        for v in [&mut self.h1, &mut self.h2, &mut self.dz, &mut self.dh] {
            grow(v, r * h);
        }
        grow(&mut self.out, r * n);
        grow(&mut self.d_out, r * n);
        grow(&mut self.w2t, h * h);
        grow(&mut self.w3t, n * h);
        grow(&mut self.dw3t, n * h);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Naive f64 reference forward (libm tanh), triple loops.
    fn reference_forward(m: &Mlp, p: &[f64], x: &[f32], batch: usize) -> Vec<f64> {
        let (k, h, n) = (m.n_in, m.hidden, m.n_out);
        let o = m.offs();
        let dense = |inp: &[f64], fi: usize, fo: usize, w: usize, b: usize, act: bool| {
            let mut out = vec![0.0; batch * fo];
            for r in 0..batch {
                for j in 0..fo {
                    let mut s = p[b + j];
                    for i in 0..fi {
                        s += inp[r * fi + i] * p[w + i * fo + j];
                    }
                    out[r * fo + j] = if act { s.tanh() } else { s };
                }
            }
            out
        };
        let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        let h1 = dense(&x64, k, h, o.w1, o.b1, true);
        let h2 = dense(&h1, h, h, o.w2, o.b2, true);
        dense(&h2, h, n, o.w3, o.b3, false)
    }

    fn randn(key: Key, n: usize, scale: f64) -> Vec<f32> {
        (0..n as u64)
            .map(|i| (scale * key.normal(i)) as f32)
            .collect()
    }

    /// A network with random (non-zero) biases and larger head weights, so
    /// every parameter matters in the checks.
    fn test_net(k: usize, h: usize, n: usize, seed: u64) -> Mlp {
        let key = Key::from_seed(seed);
        let mut m = Mlp::new(k, h, n, 1.0, key).unwrap();
        let o = m.offs();
        let noise = randn(key.fold_in(99), m.num_params(), 0.1);
        for (i, p) in m.params_mut().iter_mut().enumerate() {
            if (o.b1..o.w2).contains(&i) || (o.b2..o.w3).contains(&i) || i >= o.b3 {
                *p = noise[i];
            }
        }
        m
    }

    const SHAPES: [(usize, usize, usize); 4] = [(5, 64, 1), (3, 8, 2), (20, 16, 10), (17, 24, 9)];

    #[test]
    fn forward_matches_naive_reference() {
        for (s, &(k, h, n)) in SHAPES.iter().enumerate() {
            let m = test_net(k, h, n, s as u64);
            let p64: Vec<f64> = m.params().iter().map(|&v| v as f64).collect();
            for batch in [1usize, 7, 300] {
                let x = randn(Key::from_seed(50 + batch as u64), batch * k, 1.5);
                let mut out = vec![0.0; batch * n];
                m.forward(&x, batch, &mut out, &mut Workspace::new())
                    .unwrap();
                let want = reference_forward(&m, &p64, &x, batch);
                for (g, w) in out.iter().zip(&want) {
                    assert!(
                        (*g as f64 - w).abs() < 2e-5 * (1.0 + w.abs()),
                        "{k}x{h}x{n}: {g} vs {w}"
                    );
                }
            }
        }
    }

    #[test]
    fn forward_and_forward_train_agree_bitwise() {
        for (s, &(k, h, n)) in SHAPES.iter().enumerate() {
            let m = test_net(k, h, n, 10 + s as u64);
            let mut ws = Workspace::new();
            let mut tws = TrainWorkspace::new();
            for batch in [1usize, 255, 256, 257, 1000] {
                let x = randn(Key::from_seed(batch as u64), batch * k, 1.0);
                let mut out = vec![0.0; batch * n];
                m.forward(&x, batch, &mut out, &mut ws).unwrap();
                let t = m.forward_train(&x, batch, &mut tws).unwrap();
                let a: Vec<u32> = out.iter().map(|v| v.to_bits()).collect();
                let b: Vec<u32> = t.iter().map(|v| v.to_bits()).collect();
                assert_eq!(a, b, "{k}x{h}x{n} batch {batch}");
            }
        }
    }

    /// Central finite differences of the f64 reference loss
    /// `L = sum c[r][o] out[r][o]` against the f32 backward pass.
    fn check_gradients(m: &Mlp, batch: usize, which: &[usize]) {
        check_gradients_with(m, batch, which, false);
        check_gradients_with(m, batch, which, true);
    }

    /// [`check_gradients`] through the two-pass path or [`Mlp::train_fused`].
    fn check_gradients_with(m: &Mlp, batch: usize, which: &[usize], fused: bool) {
        let (k, n) = (m.n_in, m.n_out);
        let x = randn(Key::from_seed(7), batch * k, 1.0);
        let c = randn(Key::from_seed(8), batch * n, 1.0);
        let mut grad = vec![f32::NAN; m.num_params()];
        if fused {
            let mut ws = FusedWorkspace::new();
            m.train_fused(&x, batch, &mut ws, &mut grad, |r0, out, d| {
                d.copy_from_slice(&c[r0 * n..r0 * n + out.len()]);
            })
            .unwrap();
        } else {
            let mut ws = TrainWorkspace::new();
            m.forward_train(&x, batch, &mut ws).unwrap();
            m.backward(&mut ws, &c, &mut grad).unwrap();
        }
        assert!(grad.iter().all(|g| g.is_finite()));
        let mut p64: Vec<f64> = m.params().iter().map(|&v| v as f64).collect();
        let loss = |p: &[f64]| -> f64 {
            reference_forward(m, p, &x, batch)
                .iter()
                .zip(&c)
                .map(|(o, &cv)| o * cv as f64)
                .sum()
        };
        let eps = 1e-5;
        let mut numeric = Vec::with_capacity(which.len());
        for &i in which {
            let orig = p64[i];
            p64[i] = orig + eps;
            let lp = loss(&p64);
            p64[i] = orig - eps;
            let lm = loss(&p64);
            p64[i] = orig;
            numeric.push((lp - lm) / (2.0 * eps));
        }
        let scale = numeric.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(scale > 0.0);
        for (&i, &num) in which.iter().zip(&numeric) {
            let got = grad[i] as f64;
            let tol = 1e-4 * scale + 1e-3 * num.abs();
            assert!(
                (got - num).abs() <= tol,
                "param {i}: backward {got} vs finite difference {num} (scale {scale})"
            );
        }
    }

    #[test]
    fn gradients_match_finite_differences_narrow_head() {
        let m = test_net(3, 8, 2, 1);
        let all: Vec<usize> = (0..m.num_params()).collect();
        check_gradients(&m, 9, &all);
    }

    #[test]
    fn gradients_match_finite_differences_wide_head() {
        // n_out > SMALL_OUT: the GEMM head.
        let m = test_net(20, 16, 10, 2);
        let all: Vec<usize> = (0..m.num_params()).collect();
        check_gradients(&m, 11, &all);
    }

    #[test]
    fn gradients_match_finite_differences_ppo_shape() {
        let m = test_net(5, 64, 1, 3);
        // Every tensor: a spread of indices in each.
        let which: Vec<usize> = m
            .layout()
            .iter()
            .flat_map(|t| {
                (0..t.len())
                    .step_by(t.len() / 12 + 1)
                    .map(move |j| t.offset + j)
            })
            .collect();
        check_gradients(&m, 40, &which);
    }

    #[test]
    fn gradients_match_finite_differences_over_several_row_blocks() {
        // Batches beyond TRAIN_BLOCK_ROWS (with a partial last block).
        let m = test_net(3, 8, 2, 5);
        let all: Vec<usize> = (0..m.num_params()).collect();
        check_gradients(&m, 2 * TRAIN_BLOCK_ROWS + 77, &all);
        let m = test_net(20, 16, 10, 6);
        let some: Vec<usize> = (0..m.num_params()).step_by(7).collect();
        check_gradients(&m, TRAIN_BLOCK_ROWS + 19, &some);
    }

    #[test]
    fn gradients_are_deterministic_and_workspace_reuse_is_clean() {
        let m = test_net(5, 64, 1, 4);
        let run = |ws: &mut TrainWorkspace, batch: usize| {
            let x = randn(Key::from_seed(batch as u64), batch * 5, 1.0);
            let c = randn(Key::from_seed(batch as u64 + 1), batch, 1.0);
            m.forward_train(&x, batch, ws).unwrap();
            let mut g = vec![0.0f32; m.num_params()];
            m.backward(ws, &c, &mut g).unwrap();
            g.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        };
        let mut ws = TrainWorkspace::new();
        let a = run(&mut ws, 100);
        let _ = run(&mut ws, 333);
        let b = run(&mut ws, 100);
        let c = run(&mut TrainWorkspace::new(), 100);
        assert_eq!(a, b);
        assert_eq!(a, c);
    }

    #[test]
    fn fused_equals_two_pass_and_forward() {
        // Loss L = sum_r sum_o c[r][o] out[r][o]^2 / 2 + w[o] out[r][o]: the
        // gradient depends on the row's output.
        for (s, &(k, h, n)) in SHAPES.iter().enumerate() {
            let m = test_net(k, h, n, 20 + s as u64);
            let w = randn(Key::from_seed(21), n, 1.0);
            let mut fws = FusedWorkspace::for_mlp(&m);
            let mut tws = TrainWorkspace::new();
            let mut ws = Workspace::new();
            let batches: &[usize] = if s == 0 {
                &[1, 255, 256, 257, 2048, 5000]
            } else {
                &[1, 255, 256, 257, 1000]
            };
            for &batch in batches {
                let x = randn(Key::from_seed(batch as u64 + 3), batch * k, 1.0);
                let c = randn(Key::from_seed(batch as u64 + 4), batch * n, 1.0);
                let dl = |r: usize, o: usize, v: f32| c[r * n + o] * v + w[o];
                // Two-pass reference.
                let out = m.forward_train(&x, batch, &mut tws).unwrap().to_vec();
                let d_out: Vec<f32> = (0..batch * n).map(|i| dl(i / n, i % n, out[i])).collect();
                let mut g_ref = vec![0.0f32; m.num_params()];
                m.backward(&mut tws, &d_out, &mut g_ref).unwrap();
                let mut inf = vec![0.0f32; batch * n];
                m.forward(&x, batch, &mut inf, &mut ws).unwrap();
                // Fused, twice (with a stale gradient vector: overwritten).
                let mut seen = vec![f32::NAN; batch * n];
                let mut starts = Vec::new();
                let mut g = vec![f32::NAN; m.num_params()];
                for _ in 0..2 {
                    starts.clear();
                    m.train_fused(&x, batch, &mut fws, &mut g, |r0, o, d| {
                        assert_eq!(o.len(), d.len());
                        assert!(d.iter().all(|&v| v == 0.0));
                        starts.push((r0, o.len() / n));
                        seen[r0 * n..r0 * n + o.len()].copy_from_slice(o);
                        for (i, (dv, &ov)) in d.iter_mut().zip(o).enumerate() {
                            *dv = dl(r0 + i / n, i % n, ov);
                        }
                    })
                    .unwrap();
                    let want: Vec<(usize, usize)> = (0..batch)
                        .step_by(TRAIN_BLOCK_ROWS)
                        .map(|r| (r, TRAIN_BLOCK_ROWS.min(batch - r)))
                        .collect();
                    assert_eq!(starts, want);
                    let b = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(b(&seen), b(&inf), "{k}x{h}x{n} batch {batch}: outputs");
                    // Same row blocks for the gradients: equal bitwise (so
                    // certainly within rounding tolerance).
                    assert_eq!(b(&g), b(&g_ref), "{k}x{h}x{n} batch {batch}: grads");
                }
                let scale = g_ref.iter().fold(0.0f32, |a, v| a.max(v.abs()));
                assert!(scale > 0.0);
            }
        }
    }

    #[test]
    fn fused_is_deterministic_and_checks_shapes() {
        let m = test_net(5, 64, 1, 30);
        let other = test_net(3, 8, 2, 31);
        let batch = 777;
        let x = randn(Key::from_seed(32), batch * 5, 1.0);
        let run = |ws: &mut FusedWorkspace| {
            let mut g = vec![0.0f32; m.num_params()];
            m.train_fused(&x, batch, ws, &mut g, |_, o, d| {
                for (dv, &ov) in d.iter_mut().zip(o) {
                    *dv = ov.sin();
                }
            })
            .unwrap();
            g.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        };
        let mut ws = FusedWorkspace::for_mlp(&m);
        let a = run(&mut ws);
        // The workspace is reusable across networks of other shapes.
        let mut g2 = vec![0.0; other.num_params()];
        let x2 = randn(Key::from_seed(33), 300 * 3, 1.0);
        other
            .train_fused(&x2, 300, &mut ws, &mut g2, |_, _, d| d.fill(1.0))
            .unwrap();
        assert_eq!(a, run(&mut ws));
        assert_eq!(a, run(&mut FusedWorkspace::new()));
        let mut g = vec![1.0; m.num_params()];
        let mut called = false;
        assert!(matches!(
            m.train_fused(&x[1..], batch, &mut ws, &mut g, |_, _, _| called = true),
            Err(NnError::Length { .. })
        ));
        assert!(matches!(
            m.train_fused(&x, batch, &mut ws, &mut g[1..], |_, _, _| called = true),
            Err(NnError::Length { .. })
        ));
        assert!(!called);
        m.train_fused(&[], 0, &mut ws, &mut g, |_, _, _| called = true)
            .unwrap();
        assert!(!called);
        assert!(g.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn init_and_layout() {
        let m = Mlp::new(5, 64, 1, 0.01, Key::from_seed(0)).unwrap();
        assert_eq!(m.num_params(), 5 * 64 + 64 + 64 * 64 + 64 + 64 + 1);
        assert_eq!(Mlp::num_params_for(5, 64, 1), m.num_params());
        let layout = m.layout();
        let mut next = 0;
        for t in &layout {
            assert_eq!(t.offset, next);
            next += t.len();
            let vals = &m.params()[t.offset..t.offset + t.len()];
            if t.name.ends_with("bias") {
                assert!(vals.iter().all(|&v| v == 0.0), "{}", t.name);
            } else {
                assert!(vals.iter().any(|&v| v != 0.0), "{}", t.name);
            }
        }
        assert_eq!(next, m.num_params());
        // Head gain 0.01 with fan_out 1: the single column has norm 0.01.
        let w3 = &layout[4];
        let norm: f64 = m.params()[w3.offset..w3.offset + w3.len()]
            .iter()
            .map(|&v| (v as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((norm - 0.01).abs() < 1e-6, "{norm}");
        let back = Mlp::from_params(5, 64, 1, m.params().to_vec()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn bad_shapes_are_errors() {
        assert_eq!(
            Mlp::new(0, 4, 1, 1.0, Key::from_seed(0)),
            Err(NnError::ZeroSize("input size"))
        );
        assert!(Mlp::from_params(2, 3, 1, vec![0.0; 5]).is_err());
        let m = Mlp::new(2, 3, 1, 1.0, Key::from_seed(0)).unwrap();
        let mut ws = Workspace::new();
        let mut out = vec![0.0; 2];
        assert!(matches!(
            m.forward(&[0.0; 3], 2, &mut out, &mut ws),
            Err(NnError::Length { .. })
        ));
        assert!(matches!(
            m.forward(&[0.0; 4], 2, &mut out[..1], &mut ws),
            Err(NnError::Length { .. })
        ));
        let mut tws = TrainWorkspace::new();
        let mut g = vec![0.0; m.num_params()];
        assert_eq!(
            m.backward(&mut tws, &[0.0; 2], &mut g),
            Err(NnError::NotForwarded)
        );
        m.forward_train(&[0.0; 4], 2, &mut tws).unwrap();
        assert!(matches!(
            m.backward(&mut tws, &[0.0; 3], &mut g),
            Err(NnError::Length { .. })
        ));
        assert!(matches!(
            m.backward(&mut tws, &[0.0; 2], &mut g[1..]),
            Err(NnError::Length { .. })
        ));
        let other = Mlp::new(2, 4, 1, 1.0, Key::from_seed(0)).unwrap();
        let mut g2 = vec![0.0; other.num_params()];
        assert_eq!(
            other.backward(&mut tws, &[0.0; 2], &mut g2),
            Err(NnError::NotForwarded)
        );
        // Batch 0 is valid: no outputs, zero gradient.
        m.forward(&[], 0, &mut [], &mut ws).unwrap();
        assert!(m.forward_train(&[], 0, &mut tws).unwrap().is_empty());
        g.fill(1.0);
        m.backward(&mut tws, &[], &mut g).unwrap();
        assert!(g.iter().all(|&v| v == 0.0));
    }
}
