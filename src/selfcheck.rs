//! The gradient checks that `shac check` runs: every verified forward/adjoint pair of the
//! library registers one here, so a user can re-verify an installed build in seconds.
//!
//! Each check draws its inputs and probes from a seeded RNG, runs the dot-product test of
//! `shac_oracles::check` against both oracles, and returns one line saying what it verified.

use shac_oracles::check::{CheckFailure, DotOptions, DotProductReport};
use shac_oracles::montecarlo::seeded_rng;
/// Kept so code written against the old path still builds; import `shac_oracles::NamedCheck`.
pub use shac_oracles::NamedCheck;

/// The outcome of one registered check.
pub struct CheckOutcome {
    /// The check's name.
    pub name: &'static str,
    /// Its report, or the failure.
    pub result: Result<DotProductReport, CheckFailure>,
}

/// Every registered check, in layer order (lowest first).
pub fn registry() -> Vec<NamedCheck> {
    let mut checks = Vec::new();
    checks.extend(oracle_checks());
    checks.extend(crate::spatial::selfchecks());
    checks.extend(crate::linalg::cholesky::selfchecks());
    checks.extend(crate::sim::check::selfchecks());
    checks.extend(crate::nn::selfchecks());
    checks.extend(crate::envs::selfchecks());
    checks.extend(crate::envs::locomotion::check::selfchecks());
    checks.extend(crate::train::window_check::selfchecks());
    checks.extend(crate::loss::selfchecks().into_iter().chain(crate::toys::selfchecks()));
    checks.extend(crate::envs::snu_humanoid::selfchecks());
    checks
}

/// Runs every registered check, `trials` times each on fresh random inputs from `seed`.
pub fn run_all(seed: u64, trials: usize) -> Vec<CheckOutcome> {
    let opts = DotOptions::default();
    let mut rng = seeded_rng(seed);
    let mut out = Vec::new();
    for check in registry() {
        let mut result = Err(CheckFailure {
            name: check.name.to_string(),
            kind: shac_oracles::check::FailureKind::Vacuous,
            report: None,
            entries: vec![],
        });
        for _ in 0..trials.max(1) {
            result = (check.run)(&mut rng, &opts);
            if result.is_err() {
                break;
            }
        }
        out.push(CheckOutcome { name: check.name, result });
    }
    out
}

/// Checks of the harness itself on functions whose adjoints are written here by hand.
fn oracle_checks() -> Vec<NamedCheck> {
    use shac_oracles::check::{dot_product_test_random, standard_normal_vec};
    use shac_oracles::GenericFunction;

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
