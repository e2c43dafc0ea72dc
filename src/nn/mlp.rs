//! The multilayer perceptron of SHAC's actor and critic: per hidden layer
//! Linear → ELU → LayerNorm, then an output Linear with identity activation
//! (`models/model_utils.py`, `models/actor.py`, `models/critic.py` in NVlabs/DiffRL).
//!
//! # Parameter layout
//! One flat slice (`[f64]`, or an `f32` copy of it) holds all parameters, block by block in
//! forward order, in the order of PyTorch's `named_parameters()` for the same `nn.Sequential`:
//!
//! ```text
//! for each hidden block k = 0 … K−1 (n_in = widths[k], n = widths[k+1]):
//!     linear weight   n×n_in, row-major (row o = the weights into output o)
//!     linear bias     n
//!     LayerNorm gain  n
//!     LayerNorm bias  n
//! output block (n_in = widths[K], n_out = widths[K+1]):
//!     linear weight   n_out×n_in, row-major
//!     linear bias     n_out
//! ```
//! [`Mlp::blocks`] gives each block's offsets.
//!
//! # Batches, tapes and workspaces
//! A batch is row-major, B rows of `input_dim` entries. The fast path (on `f64`, or on `f32`
//! for the critic fit: [`NetFloat`]) [`Mlp::forward`] records
//! the activations the adjoint needs in an [`MlpTape`]; [`Mlp::vjp`] walks it backwards using an
//! [`MlpWorkspace`]. Both grow on first use with a given batch size and are then reused without
//! allocating. When each row's cotangent follows from that row's output alone (the critic's
//! MSE), [`Mlp::forward_vjp`] runs both in one sweep, chunk by chunk, with the same result.
//!
//! # Determinism
//! The batch is cut into chunks of [`CHUNK_ROWS`] rows whatever the thread count; chunks run in
//! parallel with rayon, and their partial parameter gradients are summed in chunk order, so the
//! result is bitwise identical on any number of threads.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::elu::{elu_in_place, elu_in_place_fast, elu_vjp_in_place};
use super::float::NetFloat;
use super::layer_norm::{layer_norm_forward, layer_norm_vjp};
use super::linear::{linear_forward, linear_forward_gemm, linear_vjp};
use super::NnError;
use crate::scalar::Real;

/// Rows per parallel chunk. Fixed, so that results do not depend on the thread count.
pub const CHUNK_ROWS: usize = 256;

/// Where one block's parameters sit in the flat parameter vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BlockLayout {
    /// Input width of the block's Linear.
    pub n_in: usize,
    /// Output width of the block's Linear (and of its LayerNorm).
    pub n_out: usize,
    /// Offset of the n_out×n_in row-major weight; the n_out bias entries follow it.
    pub weight: usize,
    /// Offset of the bias (= weight + n_out·n_in).
    pub bias: usize,
    /// For a hidden block, the offset of the LayerNorm gain; its bias follows (gain + n_out).
    /// `None` for the output block.
    pub norm: Option<usize>,
}

impl BlockLayout {
    /// The number of parameters of the block.
    pub fn num_params(&self) -> usize {
        self.n_out * (self.n_in + 1)
            + if self.norm.is_some() {
                2 * self.n_out
            } else {
                0
            }
    }
}

/// The architecture of an MLP: its widths [input, hidden…, output] and the parameter layout
/// derived from them. The parameters themselves live outside, in one flat vector.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "MlpWidths", into = "MlpWidths")]
pub struct Mlp {
    widths: Vec<usize>,
    blocks: Vec<BlockLayout>,
    num_params: usize,
}

/// The serialised form of an [`Mlp`]: its widths only.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct MlpWidths {
    widths: Vec<usize>,
}

impl TryFrom<MlpWidths> for Mlp {
    type Error = NnError;
    fn try_from(w: MlpWidths) -> Result<Self, NnError> {
        match w.widths.as_slice() {
            [input, hidden @ .., output] => Mlp::new(*input, hidden, *output),
            _ => Err(NnError::TooFewWidths {
                got: w.widths.len(),
            }),
        }
    }
}

impl From<Mlp> for MlpWidths {
    fn from(m: Mlp) -> Self {
        MlpWidths { widths: m.widths }
    }
}

impl Mlp {
    /// An MLP `input → hidden[0] → … → output`; every width must be positive.
    pub fn new(input: usize, hidden: &[usize], output: usize) -> Result<Self, NnError> {
        let mut widths = vec![input];
        widths.extend_from_slice(hidden);
        widths.push(output);
        if let Some(index) = widths.iter().position(|&w| w == 0) {
            return Err(NnError::ZeroWidth { index });
        }
        // Every offset below is at most the total count, so one checked total covers them.
        let total = widths.windows(2).enumerate().try_fold(0usize, |acc, (k, w)| {
            let norm = if k + 2 < widths.len() { 2 } else { 0 };
            w[0].checked_add(1 + norm)?.checked_mul(w[1])?.checked_add(acc)
        });
        if total.is_none() {
            return Err(NnError::TooManyParams { widths });
        }
        let mut blocks = Vec::with_capacity(widths.len() - 1);
        let mut offset = 0;
        for k in 0..widths.len() - 1 {
            let (n_in, n_out) = (widths[k], widths[k + 1]);
            let hidden_block = k + 2 < widths.len();
            let block = BlockLayout {
                n_in,
                n_out,
                weight: offset,
                bias: offset + n_in * n_out,
                norm: hidden_block.then_some(offset + n_in * n_out + n_out),
            };
            offset += block.num_params();
            blocks.push(block);
        }
        Ok(Mlp {
            widths,
            blocks,
            num_params: offset,
        })
    }

    /// The widths [input, hidden…, output].
    pub fn widths(&self) -> &[usize] {
        &self.widths
    }
    /// The input width.
    pub fn input_dim(&self) -> usize {
        self.widths[0]
    }
    /// The output width.
    pub fn output_dim(&self) -> usize {
        *self.widths.last().expect("an Mlp has at least two widths")
    }
    /// The length of the flat parameter vector.
    pub fn num_params(&self) -> usize {
        self.num_params
    }
    /// The blocks in forward order (hidden blocks, then the output block).
    pub fn blocks(&self) -> &[BlockLayout] {
        &self.blocks
    }
    fn max_width(&self) -> usize {
        *self.widths.iter().max().expect("nonempty")
    }
    #[track_caller]
    fn check(&self, params: usize, x: usize) -> usize {
        assert_eq!(
            params, self.num_params,
            "Mlp: parameter vector has the wrong length"
        );
        assert_eq!(
            x % self.input_dim(),
            0,
            "Mlp: input is not a whole number of rows"
        );
        x / self.input_dim()
    }

    /// The forward pass, generic over the scalar: y = MLP_θ(x) for a batch x (B×input) with
    /// parameters θ in the layout above. Allocates; it is the oracles' path and the reference
    /// for the fast path [`Mlp::forward`].
    #[track_caller]
    pub fn forward_generic<T: Real>(&self, params: &[T], x: &[T]) -> Vec<T> {
        let batch = self.check(params.len(), x.len());
        let mut a = x.to_vec();
        for b in &self.blocks {
            let mut z = vec![T::zero(); batch * b.n_out];
            let (w, bias) = linear_params(params, b);
            linear_forward(w, bias, &a, &mut z, b.n_in, b.n_out);
            a = match b.norm {
                None => z,
                Some(g) => {
                    elu_in_place(&mut z);
                    let (mut y, mut x_hat) = (z.clone(), z.clone());
                    let mut rstd = vec![T::zero(); batch];
                    let (gain, beta) = (&params[g..g + b.n_out], &params[g + b.n_out..][..b.n_out]);
                    layer_norm_forward(&z, gain, beta, &mut y, &mut x_hat, &mut rstd);
                    y
                }
            };
        }
        a
    }

    /// The fast forward pass (faer GEMM, chunked and parallel): y = MLP_θ(x), recorded in `tape`
    /// for [`Mlp::vjp`]. Returns y (B×output), which lives in the tape.
    #[track_caller]
    pub fn forward<'t, E: NetFloat>(&self, params: &[E], x: &[E], tape: &'t mut MlpTape<E>) -> &'t [E] {
        let batch = self.check(params.len(), x.len());
        tape.prepare(self, batch);
        let (n_in, n_out) = (self.input_dim(), self.output_dim());
        tape.chunks
            .par_iter_mut()
            .zip(x.par_chunks(CHUNK_ROWS * n_in))
            .zip(tape.output.par_chunks_mut(CHUNK_ROWS * n_out))
            .for_each(|((chunk, x), y)| self.forward_chunk(params, chunk, x, y));
        &tape.output
    }

    fn forward_chunk<E: NetFloat>(&self, params: &[E], chunk: &mut ChunkTape<E>, x: &[E], y: &mut [E]) {
        chunk.input.copy_from_slice(x);
        let (out_block, hidden_blocks) = self.blocks.split_last().expect("nonempty");
        for (k, b) in hidden_blocks.iter().enumerate() {
            let (before, rest) = chunk.hidden.split_at_mut(k);
            let input = before
                .last()
                .map_or(chunk.input.as_slice(), |r| r.out.as_slice());
            let rec = &mut rest[0];
            let (w, bias) = linear_params(params, b);
            linear_forward_gemm(w, bias, input, &mut rec.h, b.n_in, b.n_out);
            elu_in_place_fast(&mut rec.h);
            let g = b.norm.expect("hidden block");
            let (gain, beta) = (&params[g..g + b.n_out], &params[g + b.n_out..][..b.n_out]);
            layer_norm_forward(
                &rec.h,
                gain,
                beta,
                &mut rec.out,
                &mut rec.x_hat,
                &mut rec.rstd,
            );
        }
        let input = chunk
            .hidden
            .last()
            .map_or(chunk.input.as_slice(), |r| r.out.as_slice());
        let (w, bias) = linear_params(params, out_block);
        linear_forward_gemm(w, bias, input, y, out_block.n_in, out_block.n_out);
    }

    /// The adjoint of [`Mlp::forward`] at the recorded tape, for the cotangent ȳ = `y_bar`
    /// (B×output): writes x̄ = (∂y/∂x)ᵀȳ into `x_bar` when given (B×input), and ADDS
    /// θ̄ = (∂y/∂θ)ᵀȳ to `params_bar` (layout above). The Jacobian is never formed.
    /// `params` must be the parameters the tape was recorded with.
    #[track_caller]
    pub fn vjp<E: NetFloat>(
        &self,
        params: &[E],
        tape: &MlpTape<E>,
        y_bar: &[E],
        x_bar: Option<&mut [E]>,
        params_bar: &mut [E],
        ws: &mut MlpWorkspace<E>,
    ) {
        assert_eq!(
            params.len(),
            self.num_params,
            "Mlp::vjp: params has the wrong length"
        );
        assert_eq!(
            params_bar.len(),
            self.num_params,
            "Mlp::vjp: params_bar has the wrong length"
        );
        assert!(
            tape.matches(self),
            "Mlp::vjp: the tape was recorded by another architecture"
        );
        assert_eq!(
            y_bar.len(),
            tape.output.len(),
            "Mlp::vjp: y_bar must be B×output"
        );
        ws.prepare(self, tape.chunks.len());
        let (n_in, n_out) = (self.input_dim(), self.output_dim());
        let chunks = tape.chunks.par_iter().zip(ws.chunks.par_iter_mut());
        let y_bars = y_bar.par_chunks(CHUNK_ROWS * n_out);
        match x_bar {
            Some(x_bar) => {
                assert_eq!(
                    x_bar.len(),
                    tape.batch * n_in,
                    "Mlp::vjp: x_bar must be B×input"
                );
                chunks
                    .zip(y_bars)
                    .zip(x_bar.par_chunks_mut(CHUNK_ROWS * n_in))
                    .for_each(|(((c, s), yb), xb)| self.vjp_chunk(params, c, yb, Some(xb), s));
            }
            None => chunks
                .zip(y_bars)
                .for_each(|((c, s), yb)| self.vjp_chunk(params, c, yb, None, s)),
        }
        ws.add_chunk_gradients(tape.chunks.len(), params_bar);
    }

    /// The forward pass and the adjoint in one sweep, for a cotangent that each row's output
    /// determines alone (a per-sample loss): per chunk of rows, y = MLP_θ(x) as in
    /// [`Mlp::forward`], then ȳ = `cotangent(first_row, y, ȳ)` on the chunk's rows (`first_row`
    /// is the index of its first row in the batch), then θ̄ += (∂y/∂θ)ᵀȳ as in [`Mlp::vjp`]
    /// (without x̄). The chunks, their operations and the chunk-order sum of θ̄ are those of
    /// `forward`, the cotangent of every row, then `vjp`, so the result is bitwise the same; but
    /// the batch forks once instead of twice, and a chunk's activations are still in cache when
    /// its adjoint reads them. Returns y (B×output), which lives in the tape.
    #[track_caller]
    pub fn forward_vjp<'t, E: NetFloat>(
        &self,
        params: &[E],
        x: &[E],
        tape: &'t mut MlpTape<E>,
        cotangent: impl Fn(usize, &[E], &mut [E]) + Sync,
        params_bar: &mut [E],
        ws: &mut MlpWorkspace<E>,
    ) -> &'t [E] {
        let batch = self.check(params.len(), x.len());
        assert_eq!(
            params_bar.len(),
            self.num_params,
            "Mlp::forward_vjp: params_bar has the wrong length"
        );
        tape.prepare(self, batch);
        ws.prepare(self, tape.chunks.len());
        ws.y_bar.resize(tape.output.len(), E::zero());
        let (n_in, n_out) = (self.input_dim(), self.output_dim());
        tape.chunks
            .par_iter_mut()
            .zip(x.par_chunks(CHUNK_ROWS * n_in))
            .zip(tape.output.par_chunks_mut(CHUNK_ROWS * n_out))
            .zip(ws.chunks.par_iter_mut().zip(ws.y_bar.par_chunks_mut(CHUNK_ROWS * n_out)))
            .enumerate()
            .for_each(|(c, (((chunk, x), y), (s, y_bar)))| {
                self.forward_chunk(params, chunk, x, y);
                cotangent(c * CHUNK_ROWS, y, y_bar);
                self.vjp_chunk(params, chunk, y_bar, None, s);
            });
        ws.add_chunk_gradients(tape.chunks.len(), params_bar);
        &tape.output
    }

    fn vjp_chunk<E: NetFloat>(
        &self,
        params: &[E],
        chunk: &ChunkTape<E>,
        y_bar: &[E],
        x_bar: Option<&mut [E]>,
        s: &mut ChunkScratch<E>,
    ) {
        let rows = chunk.input.len() / self.input_dim();
        s.params_bar.fill(E::zero());
        let (out_block, hidden_blocks) = self.blocks.split_last().expect("nonempty");
        let input_of = |k: usize| {
            if k == 0 {
                chunk.input.as_slice()
            } else {
                chunk.hidden[k - 1].out.as_slice()
            }
        };
        let k_out = hidden_blocks.len();
        let (wb, bb) = linear_params_mut(&mut s.params_bar, out_block);
        let w = linear_params(params, out_block).0;
        if k_out == 0 {
            linear_vjp(
                w,
                input_of(0),
                y_bar,
                x_bar,
                wb,
                bb,
                out_block.n_in,
                out_block.n_out,
            );
            return;
        }
        let grad_a = &mut s.grad_a[..rows * out_block.n_in];
        linear_vjp(
            w,
            input_of(k_out),
            y_bar,
            Some(grad_a),
            wb,
            bb,
            out_block.n_in,
            out_block.n_out,
        );
        let mut x_bar = x_bar;
        for k in (0..k_out).rev() {
            let b = &hidden_blocks[k];
            let rec = &chunk.hidden[k];
            let g = b.norm.expect("hidden block");
            let grad_h = &mut s.grad_b[..rows * b.n_out];
            let (gain_bar, beta_bar) = s.params_bar[g..g + 2 * b.n_out].split_at_mut(b.n_out);
            let gain = &params[g..g + b.n_out];
            let a_bar = &s.grad_a[..rows * b.n_out];
            layer_norm_vjp(
                &rec.x_hat, &rec.rstd, gain, a_bar, grad_h, gain_bar, beta_bar,
            );
            elu_vjp_in_place(&rec.h, grad_h);
            let (wb, bb) = linear_params_mut(&mut s.params_bar, b);
            let w = linear_params(params, b).0;
            let target = if k == 0 {
                x_bar.take()
            } else {
                Some(&mut s.grad_a[..rows * b.n_in])
            };
            linear_vjp(
                w,
                input_of(k),
                &s.grad_b[..rows * b.n_out],
                target,
                wb,
                bb,
                b.n_in,
                b.n_out,
            );
        }
    }
}

fn linear_params<'p, T>(params: &'p [T], b: &BlockLayout) -> (&'p [T], &'p [T]) {
    (&params[b.weight..b.bias], &params[b.bias..b.bias + b.n_out])
}

fn linear_params_mut<'p, E>(params: &'p mut [E], b: &BlockLayout) -> (&'p mut [E], &'p mut [E]) {
    let (w, rest) = params[b.weight..].split_at_mut(b.n_in * b.n_out);
    (w, &mut rest[..b.n_out])
}

/// What the adjoint of one hidden block needs, for the rows of one chunk.
#[derive(Clone, Debug, Default)]
struct HiddenRecord<E> {
    /// h = ELU(Linear(input)), the LayerNorm input.
    h: Vec<E>,
    /// x̂, the normalised h.
    x_hat: Vec<E>,
    /// 1/√(σ² + ε) per row.
    rstd: Vec<E>,
    /// The block output g ⊙ x̂ + β (the next block's input).
    out: Vec<E>,
}

#[derive(Clone, Debug, Default)]
struct ChunkTape<E> {
    input: Vec<E>,
    hidden: Vec<HiddenRecord<E>>,
}

/// The record of one [`Mlp::forward`]: the input and every hidden block's activations, per
/// chunk, and the output, in the pass's precision `E`. Reused across calls; it reallocates
/// only when the batch grows.
#[derive(Clone, Debug, Default)]
pub struct MlpTape<E = f64> {
    batch: usize,
    widths: Vec<usize>,
    chunks: Vec<ChunkTape<E>>,
    output: Vec<E>,
}

impl<E: NetFloat> MlpTape<E> {
    /// An empty tape; it takes its shape from the first forward pass.
    pub fn new() -> Self {
        Self::default()
    }
    /// The batch size B of the recorded pass.
    pub fn batch(&self) -> usize {
        self.batch
    }
    /// The recorded output y (B×output).
    pub fn output(&self) -> &[E] {
        &self.output
    }
    /// The ELU outputs h = elu(z) of every hidden block, every row (for diagnostics: |h| ≈ |z|
    /// near 0, so the smallest |h| is the distance of the pass from ELU's kink at z = 0).
    pub fn elu_outputs(&self) -> impl Iterator<Item = f64> + '_ {
        self.chunks
            .iter()
            .flat_map(|c| c.hidden.iter().flat_map(|r| r.h.iter().map(|h| h.widen())))
    }
    fn matches(&self, mlp: &Mlp) -> bool {
        self.widths == mlp.widths
    }
    fn prepare(&mut self, mlp: &Mlp, batch: usize) {
        self.batch = batch;
        if self.widths != mlp.widths {
            self.widths = mlp.widths.clone();
        }
        let n_chunks = batch.div_ceil(CHUNK_ROWS);
        self.chunks.resize_with(n_chunks, ChunkTape::default);
        let n_hidden = mlp.blocks.len() - 1;
        for (c, chunk) in self.chunks.iter_mut().enumerate() {
            let rows = (batch - c * CHUNK_ROWS).min(CHUNK_ROWS);
            chunk.input.resize(rows * mlp.input_dim(), E::zero());
            chunk.hidden.resize_with(n_hidden, HiddenRecord::default);
            for (rec, b) in chunk.hidden.iter_mut().zip(&mlp.blocks) {
                rec.h.resize(rows * b.n_out, E::zero());
                rec.x_hat.resize(rows * b.n_out, E::zero());
                rec.out.resize(rows * b.n_out, E::zero());
                rec.rstd.resize(rows, E::zero());
            }
        }
        self.output.resize(batch * mlp.output_dim(), E::zero());
    }
}

#[derive(Clone, Debug, Default)]
struct ChunkScratch<E> {
    grad_a: Vec<E>,
    grad_b: Vec<E>,
    params_bar: Vec<E>,
}

/// Scratch space of [`Mlp::vjp`]: per chunk, two cotangent buffers and the chunk's partial
/// parameter gradient; and the output cotangent ȳ of [`Mlp::forward_vjp`]. Reused across calls.
#[derive(Clone, Debug, Default)]
pub struct MlpWorkspace<E = f64> {
    chunks: Vec<ChunkScratch<E>>,
    y_bar: Vec<E>,
}

impl<E: NetFloat> MlpWorkspace<E> {
    /// An empty workspace; it takes its shape from the first adjoint pass.
    pub fn new() -> Self {
        Self::default()
    }
    fn prepare(&mut self, mlp: &Mlp, n_chunks: usize) {
        if self.chunks.len() < n_chunks {
            self.chunks.resize_with(n_chunks, ChunkScratch::default);
        }
        let buf = CHUNK_ROWS * mlp.max_width();
        for s in &mut self.chunks[..n_chunks] {
            s.grad_a.resize(buf, E::zero());
            s.grad_b.resize(buf, E::zero());
            s.params_bar.resize(mlp.num_params, E::zero());
        }
    }
    /// θ̄ += Σ_c θ̄_c over the first `n_chunks` chunks' partial gradients, in chunk order.
    fn add_chunk_gradients(&self, n_chunks: usize, params_bar: &mut [E]) {
        for scratch in &self.chunks[..n_chunks] {
            for (acc, p) in params_bar.iter_mut().zip(&scratch.params_bar) {
                *acc += *p;
            }
        }
    }
}
