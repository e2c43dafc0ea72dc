//! Parameter initialisation, every draw from a caller's RNG (deterministic per seed).
//!
//! - [`LinearInit::PyTorchDefault`]: `nn.Linear`'s reset_parameters, weights and biases
//!   U(−1/√fan_in, 1/√fan_in) (kaiming_uniform with a = √5 gives exactly this bound).
//! - [`LinearInit::Orthogonal`]: `nn.init.orthogonal_(W, gain)` and zero bias: W = gain·Q with
//!   Q from the QR factorisation of a Gaussian matrix, the column signs fixed by sign(diag R).
//! - LayerNorm: gain 1, bias 0 (PyTorch's default), whatever the Linear init.

use nalgebra::DMatrix;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

use super::mlp::Mlp;

/// How the Linear layers of an [`Mlp`] are initialised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinearInit {
    /// Weights and biases U(−1/√fan_in, 1/√fan_in) (PyTorch's `nn.Linear` default).
    PyTorchDefault,
    /// Orthogonal weights scaled by `gain`, zero biases (DiffRL's critic uses gain √2).
    Orthogonal {
        /// The scale of the orthogonal matrix.
        gain: f64,
    },
}

/// Fills `params` (in the layout of `mlp`) with a fresh initialisation drawn from `rng`.
/// Blocks are drawn in forward order, each weight before its bias.
#[track_caller]
pub fn init_mlp<R: Rng + ?Sized>(mlp: &Mlp, init: LinearInit, params: &mut [f64], rng: &mut R) {
    assert_eq!(
        params.len(),
        mlp.num_params(),
        "init_mlp: params has the wrong length"
    );
    for b in mlp.blocks() {
        let (weight, rest) = params[b.weight..].split_at_mut(b.n_in * b.n_out);
        let bias = &mut rest[..b.n_out];
        match init {
            LinearInit::PyTorchDefault => {
                let bound = 1.0 / (b.n_in as f64).sqrt();
                for v in weight.iter_mut().chain(bias.iter_mut()) {
                    *v = rng.random_range(-bound..bound);
                }
            }
            LinearInit::Orthogonal { gain } => {
                weight.copy_from_slice(&orthogonal(b.n_out, b.n_in, gain, rng));
                bias.fill(0.0);
            }
        }
        if let Some(g) = b.norm {
            params[g..g + b.n_out].fill(1.0);
            params[g + b.n_out..g + 2 * b.n_out].fill(0.0);
        }
    }
}

/// A rows×cols matrix (row-major) with orthonormal rows or columns, times `gain`, as
/// `torch.nn.init.orthogonal_`: draw A ~ N(0,1) of shape max×min (the transpose when wide),
/// factor A = QR, multiply column j of Q by sign(Rⱼⱼ) (sign(0) taken as +1) so the result is
/// uniformly (Haar) distributed, and transpose back when wide.
/// Then WᵀW = gain²·I when rows ≥ cols and WWᵀ = gain²·I when rows < cols.
pub fn orthogonal<R: Rng + ?Sized>(rows: usize, cols: usize, gain: f64, rng: &mut R) -> Vec<f64> {
    let (tall, short) = (rows.max(cols), rows.min(cols));
    let a = DMatrix::<f64>::from_fn(tall, short, |_, _| StandardNormal.sample(rng));
    let qr = a.qr();
    let (mut q, r) = (qr.q(), qr.r());
    for j in 0..short {
        let sign = if r[(j, j)] < 0.0 { -1.0 } else { 1.0 };
        q.column_mut(j).scale_mut(sign * gain);
    }
    // q is tall×short. Row-major rows×cols: W = q when tall, W = qᵀ when wide.
    let mut w = Vec::with_capacity(rows * cols);
    for i in 0..rows {
        for j in 0..cols {
            w.push(if rows >= cols { q[(i, j)] } else { q[(j, i)] });
        }
    }
    w
}

/// Fills `out` with independent N(0, 1) draws (the actor's reparameterisation noise ε).
pub fn standard_normal_fill<R: Rng + ?Sized>(rng: &mut R, out: &mut [f64]) {
    for v in out.iter_mut() {
        *v = StandardNormal.sample(rng);
    }
}
