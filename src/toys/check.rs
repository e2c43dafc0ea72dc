//! The toys' entries in `shac check` (their oracle adaptor, [`AsFunction`], is in the parent
//! module, since the estimators' property tests use it too).

use rand::RngExt;
use shac_oracles::check::dot_product_test_random;
use shac_oracles::{GenericFunction, NamedCheck};

use super::{AsFunction, LinearQuadratic, Pushing, CONTACT_MARGIN};

/// The toys' entries in `shac check`: the gradients of the differentiable toys at random points
/// where they are smooth, so that the finite-difference oracle is meaningful. (Pushing rollouts
/// can graze contact, with penetrations within 10⁻⁶ of 0 where the contact switches, closer than
/// finite differences can resolve; such control sequences are redrawn, and over its full horizon
/// the stiff case's adjoint is compared with the dual oracle alone, in `proptests/toys.rs`.)
pub fn selfchecks() -> Vec<NamedCheck> {
    vec![
        NamedCheck {
            name: "toys: pushing (k = 10, T = 400, contact margin ≥ 1e-5) gradient w.r.t. the controls",
            run: |rng, opts| {
                let p = Pushing::soft();
                // 64 draws all fail with probability ≈ 0.21⁶⁴ < 10⁻⁴³.
                let u = p.controls_with_margin(CONTACT_MARGIN, rng).expect("no smooth controls in 64 draws");
                dot_product_test_random(&AsFunction(&p), |x, y| AsFunction(&p).vjp(x, y), &u, rng, opts)
            },
        },
        NamedCheck {
            name: "toys: pushing (k = 1000, first 6 steps, contact held) gradient w.r.t. the controls",
            run: |rng, opts| {
                let p = Pushing { horizon: Pushing::STIFF_CONTACT_HELD, ..Pushing::stiff() };
                let u = Pushing::controls_near_initial(p.horizon, rng);
                dot_product_test_random(&AsFunction(&p), |x, y| AsFunction(&p).vjp(x, y), &u, rng, opts)
            },
        },
        NamedCheck {
            name: "toys: LQR rollout gradient w.r.t. the linear policy and the noise",
            run: |rng, opts| {
                let lqr = LinearQuadratic::example();
                let f = lqr.as_function(vec![1.0, -0.5]);
                let x: Vec<f64> = (0..f.input_dim()).map(|_| 0.3 * rng.random_range(-1.0..1.0)).collect();
                dot_product_test_random(&f, |x, y| f.vjp(x, y), &x, rng, opts)
            },
        },
    ]
}
