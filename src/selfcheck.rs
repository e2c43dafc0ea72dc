//! The gradient checks that `shac check` runs: every verified forward/adjoint pair of the
//! library registers one here, so a user can re-verify an installed build in seconds.
//!
//! Each check draws its inputs and probes from a seeded RNG, runs the dot-product test of
//! `shac_oracles::check` against both oracles, and returns one line saying what it verified.
//!
//! The list is built here, at the top, from each layer's `check::selfchecks()` (the layer's
//! oracle adaptors live in that `check` module, beside the code they test). Nothing below this
//! module imports it: a layer only returns its `Vec<shac_oracles::NamedCheck>`.

use shac_oracles::check::{CheckFailure, DotOptions, DotProductReport};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::NamedCheck;

/// The outcome of one registered check.
pub struct CheckOutcome {
    /// The check's name.
    pub name: &'static str,
    /// Its report, or the failure.
    pub result: Result<DotProductReport, CheckFailure>,
}

/// Every registered check, in layer order (lowest first): each layer's `check::selfchecks()`.
pub fn registry() -> Vec<NamedCheck> {
    // The estimators' gradients are judged statistically (`proptests/estimators.rs`), not here.
    let layers: [fn() -> Vec<NamedCheck>; 9] = [
        shac_oracles::check::selfchecks,
        crate::spatial::check::selfchecks,
        crate::linalg::check::selfchecks,
        crate::sim::check::selfchecks,
        crate::nn::check::selfchecks,
        crate::envs::check::selfchecks,
        crate::loss::check::selfchecks,
        crate::toys::check::selfchecks,
        crate::train::check::selfchecks,
    ];
    layers.iter().flat_map(|layer| layer()).collect()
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

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    /// Every check is registered once: no two share a name.
    #[test]
    fn every_name_is_unique() {
        let checks = super::registry();
        let mut seen = HashSet::new();
        for check in &checks {
            assert!(seen.insert(check.name), "check {:?} is registered twice", check.name);
        }
        assert!(checks.len() > 20, "only {} checks registered", checks.len());
    }
}
