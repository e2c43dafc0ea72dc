//! The check harness: the dot-product test and the Jacobian comparison, with a failure report
//! that names the wrong coordinate.
//!
//! For a forward function f with Jacobian J at x, a correct adjoint returns x̄ = Jᵀȳ, so for any
//! u and ȳ
//!
//! ⟨ȳ, J·u⟩ = ⟨Jᵀȳ, u⟩.
//!
//! Three numbers are compared: ⟨ȳ, J·u⟩ from the dual oracle (exact), ⟨VJP(ȳ), u⟩ from the
//! adjoint (exact if correct), and the finite-difference derivative of h ↦ ⟨ȳ, f(x + h·u)⟩
//! (approximate, with an error estimate). The two exact numbers must agree to rounding; the
//! finite difference must agree with them within its own error estimate.

use std::fmt;

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::fd::{self, FdOptions};
use crate::{abs_dot, dot, dual, GenericFunction};

/// One named check, as a self-check registry lists it: it draws its inputs and probes from the
/// seeded RNG and returns the dot-product report (or the failure).
///
/// Each layer of a crate that uses this harness exposes its checks as a `Vec<NamedCheck>`; a
/// registry at the top of that crate concatenates them, so nothing below the registry has to
/// know it exists.
#[derive(Clone, Copy)]
pub struct NamedCheck {
    /// What is verified, e.g. "spatial: motion cross product".
    pub name: &'static str,
    /// Runs the check.
    pub run: fn(&mut rand_chacha::ChaCha8Rng, &DotOptions) -> Result<DotProductReport, CheckFailure>,
}

/// Settings of the harness. Every tolerance is relative to a magnitude the harness measures.
#[derive(Clone, Debug)]
pub struct DotOptions {
    /// Finite-difference settings.
    pub fd: FdOptions,
    /// Relative tolerance between the two exact numbers (dual and adjoint), applied to the
    /// magnitude Σ|ȳᵢ|·|(J·u)ᵢ| + Σ|x̄ⱼ|·|uⱼ|. Both are exact derivatives evaluated in a
    /// different order of operations, so they differ only by rounding, which for a few thousand
    /// operations of a well-conditioned computation stays below ~10⁶·ε ≈ 2·10⁻¹⁰. The default
    /// 10⁻⁹ leaves a margin of 5 over that, and is six orders below the O(1) relative error of a
    /// wrong term.
    pub exact_rel: f64,
    /// The finite difference passes if it is within `fd_safety` × its error estimate (plus the
    /// exact tolerance). The estimate is an upper estimate (see [`crate::fd`]) but not a
    /// rigorous bound, so a margin of 4 absorbs the fluctuation of the rounding term, whose
    /// estimate η·|f|/h assumes η = 64ε.
    pub fd_safety: f64,
    /// Whether a test in which J·u and Jᵀȳ are both exactly zero may pass. Off by default: such
    /// a test asserts nothing.
    pub allow_zero: bool,
    /// On failure, the report drills down to single coordinates only if the input dimension is
    /// at most this (each coordinate costs one dual and two finite-difference evaluations).
    pub drill_down_limit: usize,
}

impl Default for DotOptions {
    fn default() -> Self {
        DotOptions {
            fd: FdOptions::default(),
            exact_rel: 1e-9,
            fd_safety: 4.0,
            allow_zero: false,
            drill_down_limit: 4096,
        }
    }
}

/// The three numbers of one dot-product test and the tolerances they were held to.
#[derive(Clone, Debug)]
pub struct DotProductReport {
    /// ⟨ȳ, J·u⟩ from the dual oracle.
    pub dual: f64,
    /// ⟨VJP(ȳ), u⟩ from the adjoint under test.
    pub adjoint: f64,
    /// d/dh ⟨ȳ, f(x + h·u)⟩ from central differences.
    pub fd: f64,
    /// The finite-difference error estimate.
    pub fd_error: f64,
    /// Σ|ȳᵢ|·|(J·u)ᵢ| + Σ|x̄ⱼ|·|uⱼ|, the scale of the rounding error.
    pub magnitude: f64,
    /// The tolerance between `dual` and `adjoint`.
    pub exact_tol: f64,
    /// The tolerance between `dual` and `fd`.
    pub fd_tol: f64,
}

/// Which comparison failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailureKind {
    /// The adjoint disagrees with the dual oracle: the VJP is wrong.
    AdjointVsDual,
    /// The dual oracle disagrees with finite differences: the forward code is not differentiable
    /// at x, or it computes something different on dual numbers than on `f64`.
    DualVsFiniteDifference,
    /// Both J·u and Jᵀȳ were exactly zero: the test would assert nothing.
    Vacuous,
    /// The adjoint returned a vector of the wrong length.
    WrongLength,
}

/// One coordinate (or Jacobian entry) where the oracles and the adjoint disagree.
#[derive(Clone, Debug)]
pub struct EntryMismatch {
    /// The input coordinate j.
    pub input: usize,
    /// The output i, when a full Jacobian entry Jᵢⱼ was compared; `None` for (Jᵀȳ)ⱼ.
    pub output: Option<usize>,
    /// The dual oracle's value.
    pub dual: f64,
    /// The adjoint's value.
    pub adjoint: f64,
    /// The finite-difference value.
    pub fd: f64,
    /// Its error estimate.
    pub fd_error: f64,
    /// |adjoint − dual| / max(|dual|, tolerance scale).
    pub rel_error: f64,
}

/// A failed check: what failed, the three numbers, and the coordinates to blame.
#[derive(Clone, Debug)]
pub struct CheckFailure {
    /// A name for the function under test, for the report.
    pub name: String,
    /// Which comparison failed.
    pub kind: FailureKind,
    /// The summary numbers (for Jacobian comparisons, the worst entry).
    pub report: Option<DotProductReport>,
    /// The disagreeing coordinates, worst first.
    pub entries: Vec<EntryMismatch>,
}

impl CheckFailure {
    /// The input coordinates named in the report, worst first.
    pub fn inputs(&self) -> Vec<usize> {
        self.entries.iter().map(|e| e.input).collect()
    }
}

impl fmt::Display for CheckFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.kind {
            FailureKind::AdjointVsDual => "the adjoint disagrees with the dual-number oracle",
            FailureKind::DualVsFiniteDifference => {
                "the dual-number oracle disagrees with finite differences"
            }
            FailureKind::Vacuous => "J·u and Jᵀȳ are exactly zero, so the test asserts nothing",
            FailureKind::WrongLength => "the adjoint returned a vector of the wrong length",
        };
        writeln!(f, "gradient check failed for `{}`: {}", self.name, what)?;
        if let Some(r) = &self.report {
            writeln!(
                f,
                "  ⟨ȳ,J·u⟩ dual = {:+.12e}   ⟨Jᵀȳ,u⟩ adjoint = {:+.12e}   finite difference = {:+.12e} ± {:.2e}",
                r.dual, r.adjoint, r.fd, r.fd_error
            )?;
            writeln!(
                f,
                "  |adjoint − dual| = {:.3e} (tolerance {:.3e});  |fd − dual| = {:.3e} (tolerance {:.3e})",
                (r.adjoint - r.dual).abs(),
                r.exact_tol,
                (r.fd - r.dual).abs(),
                r.fd_tol
            )?;
        }
        if !self.entries.is_empty() {
            writeln!(
                f,
                "  {:>8} {:>8} {:>22} {:>22} {:>22} {:>10} {:>10}",
                "output", "input", "dual", "adjoint", "finite diff.", "fd ±", "rel. err"
            )?;
            for e in self.entries.iter().take(12) {
                let out = e.output.map_or("Jᵀȳ".to_string(), |i| i.to_string());
                writeln!(
                    f,
                    "  {:>8} {:>8} {:>+22.14e} {:>+22.14e} {:>+22.14e} {:>10.2e} {:>10.2e}",
                    out, e.input, e.dual, e.adjoint, e.fd, e.fd_error, e.rel_error
                )?;
            }
            if self.entries.len() > 12 {
                writeln!(f, "  … and {} more", self.entries.len() - 12)?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for CheckFailure {}

// proptest turns any `std::error::Error` into a failed case, so `check(...)?;` works inside
// `proptest!` bodies and prints the report above.

fn type_name_of<F: ?Sized>() -> String {
    std::any::type_name::<F>().to_string()
}

/// The dot-product test ⟨ȳ, J·u⟩ = ⟨VJP(ȳ), u⟩ at x, against both oracles.
///
/// `vjp(x, ȳ)` is the adjoint under test and must return Jᵀȳ. On success the three numbers are
/// returned; on failure the report lists the input coordinates whose adjoint is wrong.
pub fn dot_product_test<F, V>(
    f: &F,
    vjp: V,
    x: &[f64],
    u: &[f64],
    ybar: &[f64],
    opts: &DotOptions,
) -> Result<DotProductReport, CheckFailure>
where
    F: GenericFunction + ?Sized,
    V: Fn(&[f64], &[f64]) -> Vec<f64>,
{
    let name = type_name_of::<F>();
    let fail = |kind, report, entries| CheckFailure { name: name.clone(), kind, report, entries };
    let (_, ju) = dual::jvp(f, x, u);
    let xbar = vjp(x, ybar);
    if xbar.len() != x.len() {
        return Err(fail(FailureKind::WrongLength, None, vec![]));
    }
    let dual_value = dot(ybar, &ju);
    let adjoint = dot(&xbar, u);
    let magnitude = abs_dot(ybar, &ju) + abs_dot(&xbar, u);
    let phi = |z: &[f64]| vec![dot(ybar, &f.eval_f64(z))];
    let est = fd::directional_derivative(&phi, x, u, &opts.fd);
    let exact_tol = opts.exact_rel * magnitude;
    let report = DotProductReport {
        dual: dual_value,
        adjoint,
        fd: est.value[0],
        fd_error: est.error[0],
        magnitude,
        exact_tol,
        fd_tol: opts.fd_safety * est.error[0] + exact_tol,
    };
    if magnitude == 0.0 && !opts.allow_zero {
        return Err(fail(FailureKind::Vacuous, Some(report), vec![]));
    }
    let adjoint_ok = (report.adjoint - report.dual).abs() <= report.exact_tol;
    let fd_ok = (report.fd - report.dual).abs() <= report.fd_tol;
    if adjoint_ok && fd_ok {
        return Ok(report);
    }
    let kind =
        if adjoint_ok { FailureKind::DualVsFiniteDifference } else { FailureKind::AdjointVsDual };
    let entries = if x.len() <= opts.drill_down_limit {
        coordinate_mismatches(f, &xbar, x, ybar, opts, kind)
    } else {
        vec![]
    };
    Err(fail(kind, Some(report), entries))
}

/// The dot-product test with u and ȳ drawn from N(0, I) with `rng`.
pub fn dot_product_test_random<F, V, R>(
    f: &F,
    vjp: V,
    x: &[f64],
    rng: &mut R,
    opts: &DotOptions,
) -> Result<DotProductReport, CheckFailure>
where
    F: GenericFunction + ?Sized,
    V: Fn(&[f64], &[f64]) -> Vec<f64>,
    R: Rng + ?Sized,
{
    let u = standard_normal_vec(rng, f.input_dim());
    let ybar = standard_normal_vec(rng, f.output_dim());
    dot_product_test(f, vjp, x, &u, &ybar, opts)
}

/// A direction u ~ N(0, I) along which `f` is smooth over the whole finite-difference stencil
/// at x, for a piecewise-smooth f whose pieces `signature` names (contact regimes, clipped
/// inputs, violated limits): `signature(x + t·δ·u) == signature(x)` for
/// t ∈ {±½, ±1, ±2, ±4}, with δ = 2·η^{1/3}·max(1, ‖x‖∞)/‖u‖∞ twice the oracle's base step
/// (`opts.fd.relative_noise` = η). Tries up to `tries` directions and returns the first that
/// qualifies, or None when each one crosses a boundary (the caller rejects the case). Checking
/// only at the stencil's points is enough when the pieces are wider than the stencil's spacing,
/// which holds for kinks a grid step or more away.
pub fn smooth_direction<R, S>(x: &[f64], signature: impl Fn(&[f64]) -> S, opts: &DotOptions, rng: &mut R, tries: usize) -> Option<Vec<f64>>
where
    R: Rng + ?Sized,
    S: PartialEq,
{
    let base = signature(x);
    let scale = x.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let smooth_along = |dir: &[f64]| {
        let delta = 2.0 * opts.fd.relative_noise.cbrt() * scale / dir.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        [0.5, 1.0, 2.0, 4.0, -0.5, -1.0, -2.0, -4.0].iter().all(|t| {
            let xt: Vec<f64> = x.iter().zip(dir).map(|(a, d)| a + t * delta * d).collect();
            signature(&xt) == base
        })
    };
    (0..tries).map(|_| standard_normal_vec(rng, x.len())).find(|d| smooth_along(d))
}

/// A vector of n independent N(0, 1) draws.
pub fn standard_normal_vec<R: Rng + ?Sized>(rng: &mut R, n: usize) -> Vec<f64> {
    (0..n).map(|_| StandardNormal.sample(rng)).collect()
}

/// Per input coordinate j: (Jᵀȳ)ⱼ from the dual oracle, from the adjoint and from finite
/// differences; returns those that disagree, worst first.
fn coordinate_mismatches<F: GenericFunction + ?Sized>(
    f: &F,
    xbar: &[f64],
    x: &[f64],
    ybar: &[f64],
    opts: &DotOptions,
    kind: FailureKind,
) -> Vec<EntryMismatch> {
    let (dual_t, mag) = dual::transposed_product(f, x, ybar);
    let phi = |z: &[f64]| vec![dot(ybar, &f.eval_f64(z))];
    let mut e = vec![0.0; x.len()];
    let mut out = Vec::new();
    for j in 0..x.len() {
        e[j] = 1.0;
        let est = fd::directional_derivative(&phi, x, &e, &opts.fd);
        e[j] = 0.0;
        let tol = opts.exact_rel * (mag[j] + xbar[j].abs());
        let (fd_v, fd_e) = (est.value[0], est.error[0]);
        let bad = match kind {
            FailureKind::DualVsFiniteDifference => {
                (fd_v - dual_t[j]).abs() > opts.fd_safety * fd_e + tol
            }
            _ => (xbar[j] - dual_t[j]).abs() > tol,
        };
        if bad {
            let diff = match kind {
                FailureKind::DualVsFiniteDifference => (fd_v - dual_t[j]).abs(),
                _ => (xbar[j] - dual_t[j]).abs(),
            };
            out.push(EntryMismatch {
                input: j,
                output: None,
                dual: dual_t[j],
                adjoint: xbar[j],
                fd: fd_v,
                fd_error: fd_e,
                rel_error: diff / dual_t[j].abs().max(mag[j]).max(f64::MIN_POSITIVE),
            });
        }
    }
    out.sort_by(|a, b| b.rel_error.total_cmp(&a.rel_error));
    out
}

/// The full Jacobian from all three sources, entry by entry: the dual Jacobian (n JVPs), the
/// adjoint's (m VJPs of unit vectors, row i = VJP(eᵢ)) and the finite-difference one. For small
/// functions. Returns the number of entries compared, or the entries that disagree.
pub fn compare_jacobians<F, V>(
    f: &F,
    vjp: V,
    x: &[f64],
    opts: &DotOptions,
) -> Result<usize, CheckFailure>
where
    F: GenericFunction + ?Sized,
    V: Fn(&[f64], &[f64]) -> Vec<f64>,
{
    let name = type_name_of::<F>();
    let (n, m) = (f.input_dim(), f.output_dim());
    let jd = dual::jacobian(f, x);
    let (jf, jf_err) = fd::jacobian(&|z: &[f64]| f.eval_f64(z), x, &opts.fd);
    let mut ei = vec![0.0; m];
    let mut entries = Vec::new();
    let mut adjoint_wrong = false;
    let mut nonzero = false;
    for i in 0..m {
        ei[i] = 1.0;
        let row = vjp(x, &ei);
        ei[i] = 0.0;
        if row.len() != n {
            return Err(CheckFailure {
                name,
                kind: FailureKind::WrongLength,
                report: None,
                entries: vec![],
            });
        }
        for j in 0..n {
            let (d, a, fv, fe) = (jd[(i, j)], row[j], jf[(i, j)], jf_err[(i, j)]);
            nonzero |= d != 0.0 || a != 0.0;
            let tol = opts.exact_rel * (d.abs() + a.abs());
            let adj_bad = (a - d).abs() > tol;
            let fd_bad = (fv - d).abs() > opts.fd_safety * fe + tol;
            if adj_bad || fd_bad {
                adjoint_wrong |= adj_bad;
                let diff = if adj_bad { (a - d).abs() } else { (fv - d).abs() };
                entries.push(EntryMismatch {
                    input: j,
                    output: Some(i),
                    dual: d,
                    adjoint: a,
                    fd: fv,
                    fd_error: fe,
                    rel_error: diff / d.abs().max(a.abs()).max(f64::MIN_POSITIVE),
                });
            }
        }
    }
    if !nonzero && !opts.allow_zero {
        return Err(CheckFailure { name, kind: FailureKind::Vacuous, report: None, entries });
    }
    if entries.is_empty() {
        return Ok(n * m);
    }
    entries.sort_by(|a, b| b.rel_error.total_cmp(&a.rel_error));
    let kind =
        if adjoint_wrong { FailureKind::AdjointVsDual } else { FailureKind::DualVsFiniteDifference };
    Err(CheckFailure { name, kind, report: None, entries })
}

/// Checks of the harness itself, for a self-check registry: functions whose adjoints are written
/// here by hand.
pub fn selfchecks() -> Vec<NamedCheck> {

    /// y = x / ‖x‖ in ℝ³; J = (I − n nᵀ)/‖x‖.
    struct Normalize;
    impl GenericFunction for Normalize {
        fn input_dim(&self) -> usize {
            3
        }
        fn output_dim(&self) -> usize {
            3
        }
        fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
            let n = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
            x.iter().map(|v| *v / n).collect()
        }
    }
    fn normalize_vjp(x: &[f64], yb: &[f64]) -> Vec<f64> {
        let n = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        let nd: f64 = x.iter().zip(yb).map(|(a, b)| a * b).sum::<f64>() / (n * n);
        (0..3).map(|i| (yb[i] - x[i] * nd) / n).collect()
    }
    vec![NamedCheck {
        name: "oracles: vector normalisation x/‖x‖ (harness self-test)",
        run: |rng, opts| {
            let x = standard_normal_vec(rng, 3);
            dot_product_test_random(&Normalize, normalize_vjp, &x, rng, opts)
        },
    }]
}
