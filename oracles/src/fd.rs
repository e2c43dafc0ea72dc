//! The finite-difference oracle: central differences with an error estimate.
//!
//! For a step h the central difference D(h) = (f(x+hu) − f(x−hu)) / 2h has truncation error
//! c₂h² + O(h⁴) and a rounding error of about η·|f|/h, where η is the relative noise of one
//! evaluation of f. The step that balances them is h ∝ η^{1/3}; with Richardson extrapolation,
//! R(h) = (4D(h) − D(2h))/3 has truncation O(h⁴) and the balancing step is h ∝ η^{1/5}
//! (Nocedal & Wright, *Numerical Optimization*, 2nd ed., §8.1; Press et al., *Numerical Recipes*,
//! 3rd ed., §5.7).
//!
//! The error estimate beside each derivative is the sum of
//! - the truncation error, read off the difference between the estimate at h and at 2h.
//!   D(2h) − D(h) = 3c₂h² + 15c₄h⁴ + …, so |D(h) − D(2h)|/3 would estimate c₂h² alone; but
//!   when c₄h⁴ partly cancels c₂h² that under-estimates the true error c₂h² + c₄h⁴. We take
//!   the undivided |D(h) − D(2h)|, an upper estimate whenever |c₄h⁴| ≤ |c₂h²|/2, the regime
//!   in which a central difference is meaningful at all. Likewise |R(h) − R(2h)| for
//!   Richardson;
//! - the rounding error, η·(|f(x+hu)| + |f(x−hu)|)/(2h) per output.

/// Settings of the finite-difference oracle.
#[derive(Clone, Debug)]
pub struct FdOptions {
    /// Use Richardson extrapolation (three step sizes, O(h⁴) truncation).
    pub richardson: bool,
    /// η, the relative rounding noise of one evaluation of f. The default, 64·ε_mach, allows for
    /// the rounding that accumulates over a few dozen floating-point operations.
    pub relative_noise: f64,
}

impl Default for FdOptions {
    fn default() -> Self {
        FdOptions { richardson: false, relative_noise: 64.0 * f64::EPSILON }
    }
}

/// A derivative estimate with its estimated absolute error, per output.
#[derive(Clone, Debug)]
pub struct FdEstimate {
    /// The estimated derivative, one entry per output.
    pub value: Vec<f64>,
    /// The estimated absolute error of each entry (truncation + rounding), ≥ 0.
    pub error: Vec<f64>,
    /// The step h that was used (in units of u).
    pub step: f64,
}

/// The base step for direction u at x: h = η^{p}·s/‖u‖∞, where s = max(1, max over the
/// coordinates that u moves of |xⱼ|), p = 1/3 (plain) or 1/5 (Richardson). Rounded so that
/// x + h·u is computed from an exactly representable h.
fn base_step(x: &[f64], u: &[f64], opts: &FdOptions) -> f64 {
    let unorm = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if unorm == 0.0 {
        return 0.0;
    }
    let scale = x
        .iter()
        .zip(u)
        .filter(|(_, uj)| **uj != 0.0)
        .fold(1.0f64, |m, (xj, _)| m.max(xj.abs()));
    let power = if opts.richardson { 1.0 / 5.0 } else { 1.0 / 3.0 };
    let h = opts.relative_noise.powf(power) * scale / unorm;
    // Round h to a power of two so that h·u introduces no extra rounding.
    2f64.powi(h.log2().round() as i32)
}

fn shifted(x: &[f64], u: &[f64], h: f64) -> Vec<f64> {
    x.iter().zip(u).map(|(xi, ui)| xi + h * ui).collect()
}

/// D(h) and its rounding error bound η·(|f₊|+|f₋|)/(2h).
fn central<F: Fn(&[f64]) -> Vec<f64> + ?Sized>(
    f: &F,
    x: &[f64],
    u: &[f64],
    h: f64,
    eta: f64,
) -> (Vec<f64>, Vec<f64>) {
    let fp = f(&shifted(x, u, h));
    let fm = f(&shifted(x, u, -h));
    assert_eq!(fp.len(), fm.len(), "fd: f changed its output length");
    let d = fp.iter().zip(&fm).map(|(a, b)| (a - b) / (2.0 * h)).collect();
    let r = fp.iter().zip(&fm).map(|(a, b)| eta * (a.abs() + b.abs()) / (2.0 * h)).collect();
    (d, r)
}

/// The directional derivative J(x)·u = d/dh f(x + h·u) at h = 0, with its error estimate.
/// `f` is any function ℝⁿ → ℝᵐ on `f64`.
pub fn directional_derivative<F: Fn(&[f64]) -> Vec<f64> + ?Sized>(
    f: &F,
    x: &[f64],
    u: &[f64],
    opts: &FdOptions,
) -> FdEstimate {
    assert_eq!(x.len(), u.len(), "fd: x and u differ in length");
    let h = base_step(x, u, opts);
    if h == 0.0 {
        let m = f(x).len();
        return FdEstimate { value: vec![0.0; m], error: vec![0.0; m], step: 0.0 };
    }
    let eta = opts.relative_noise;
    let (d1, r1) = central(f, x, u, h, eta);
    let (d2, r2) = central(f, x, u, 2.0 * h, eta);
    if !opts.richardson {
        let error = d1
            .iter()
            .zip(&d2)
            .zip(&r1)
            .map(|((a, b), r)| (a - b).abs() + r)
            .collect();
        return FdEstimate { value: d1, error, step: h };
    }
    let (d4, _) = central(f, x, u, 4.0 * h, eta);
    let r_h: Vec<f64> = d1.iter().zip(&d2).map(|(a, b)| (4.0 * a - b) / 3.0).collect();
    let r_2h: Vec<f64> = d2.iter().zip(&d4).map(|(a, b)| (4.0 * a - b) / 3.0).collect();
    // Rounding in R(h) = (4D(h) − D(2h))/3 is bounded by (4·r(h) + r(2h))/3.
    let error = r_h
        .iter()
        .zip(&r_2h)
        .zip(r1.iter().zip(&r2))
        .map(|((a, b), (e1, e2))| (a - b).abs() + (4.0 * e1 + e2) / 3.0)
        .collect();
    FdEstimate { value: r_h, error, step: h }
}

/// The Jacobian J(x) ∈ ℝ^{m×n}, column by column, with a per-entry error estimate. Each column
/// uses its own step, chosen from |xⱼ|.
pub fn jacobian<F: Fn(&[f64]) -> Vec<f64> + ?Sized>(
    f: &F,
    x: &[f64],
    opts: &FdOptions,
) -> (nalgebra::DMatrix<f64>, nalgebra::DMatrix<f64>) {
    let n = x.len();
    let m = f(x).len();
    let mut jac = nalgebra::DMatrix::zeros(m, n);
    let mut err = nalgebra::DMatrix::zeros(m, n);
    let mut e = vec![0.0; n];
    for j in 0..n {
        e[j] = 1.0;
        let est = directional_derivative(f, x, &e, opts);
        jac.column_mut(j).copy_from_slice(&est.value);
        err.column_mut(j).copy_from_slice(&est.error);
        e[j] = 0.0;
    }
    (jac, err)
}
