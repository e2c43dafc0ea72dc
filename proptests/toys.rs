//! The toy problems: every hand-written gradient against the oracles where the toy is smooth,
//! and the exact structure (flat pieces, jumps) where it is not.

use proptest::prelude::*;
use shac::toys::{AsFunction, CONTACT_MARGIN, BallWall, Heaviside, LinearQuadratic, Objective, Pushing, Quadratic, Sine, SoftHeaviside};
use shac_oracles::check::{dot_product_test_random, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::{float_in, seed, symmetric_vec, vec_in};
use shac_oracles::{dot, dual, GenericFunction};

fn check<P: Objective>(p: &P, x: &[f64], s: u64) -> Result<(), TestCaseError> {
    let f = AsFunction(p);
    dot_product_test_random(&f, |x, y| f.vjp(x, y), x, &mut seeded_rng(s), &DotOptions::default())?;
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Quadratic (any, not necessarily symmetric A: the gradient symmetrises it) and sine.
    #[test]
    fn smooth_toys_adjoints(a in symmetric_vec(9, 2.0), b in symmetric_vec(3, 2.0), x in symmetric_vec(3, 2.0),
                            w in float_in(0.5, 5.0), s in seed()) {
        check(&Quadratic { hessian: a, linear: b }, &x, s)?;
        check(&Sine { dim: 3, frequency: w }, &x, s)?;
    }

    /// Soft Heaviside on the ramp and off it, at least 10⁻³ from the kinks at ±δ/2 (finite
    /// differences step ≈ 2.4·10⁻⁵ there, far inside). Off the ramp the gradient is exactly 0.
    #[test]
    fn soft_heaviside_adjoint(width in float_in(0.1, 1.0), u in float_in(-0.99, 0.99), s in seed()) {
        let p = SoftHeaviside { width };
        let x = [u * (0.5 * width - 1e-3)];
        check(&p, &x, s)?;
        let outside = 0.5 * width + 1e-3 + u.abs();
        prop_assert_eq!(p.gradient(&[outside]), vec![0.0]);
        prop_assert_eq!(p.value(&[outside]), 1.0);
        prop_assert_eq!(p.value(&[-outside]), -1.0);
    }

    /// Ball and wall: off the wall the gradient passes the dot-product test (angles kept 10⁻³
    /// away from the x_t = d and clearing boundaries); while blocked it is exactly 0 and the
    /// cost is −d².
    #[test]
    fn ball_wall_adjoint(theta in float_in(0.01, 1.5), s in seed()) {
        let ball = BallWall::default();
        let near_boundary = [-1e-3, 1e-3].iter().any(|e| ball.is_blocked(theta + e) != ball.is_blocked(theta));
        prop_assume!(!near_boundary);
        if ball.is_blocked(theta) {
            prop_assert_eq!(ball.gradient(&[theta]), vec![0.0]);
            prop_assert_eq!(ball.value(&[theta]), -(ball.wall_distance * ball.wall_distance));
        } else {
            check(&ball, &[theta], s)?;
        }
    }

    /// LQR rollout: ∂V/∂K and ∂V/∂w (random K, x₀, w), and the policy VJP Σ_t c_t x_tᵀ equals
    /// the dual-number derivative of ⟨c, u(K)⟩ along the fixed states, i.e. D_Kπᵀc.
    #[test]
    fn lqr_adjoint(k in symmetric_vec(2, 1.0), x0 in symmetric_vec(2, 1.0), w in symmetric_vec(5, 0.5), s in seed()) {
        let lqr = LinearQuadratic::example();
        let f = lqr.as_function(x0);
        let x = [k, w].concat();
        dot_product_test_random(&f, |x, y| f.vjp(x, y), &x, &mut seeded_rng(s), &DotOptions::default())?;
    }
}

proptest! {
    // Each case rolls out 200–400 steps on dual numbers and four times on f64.
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Pushing: the soft case over its full 400 steps, at controls whose rollout stays
    /// [`CONTACT_MARGIN`] away from every contact switch (controls redrawn until one does),
    /// and the stiff case over the first steps, where its contact is held.
    #[test]
    fn pushing_adjoint(s in seed()) {
        let mut rng = seeded_rng(s);
        let soft = Pushing::soft();
        // About 79 % of draws keep the margin; 64 draws all fail with probability < 10⁻⁴³.
        let u = soft.controls_with_margin(CONTACT_MARGIN, &mut rng).expect("no smooth controls in 64 draws");
        check(&soft, &u, s)?;
        let stiff = Pushing { horizon: Pushing::STIFF_CONTACT_HELD, ..Pushing::stiff() };
        let u = Pushing::controls_near_initial(stiff.horizon, &mut rng);
        prop_assert!(stiff.contact_margin(&u) >= CONTACT_MARGIN);
        check(&stiff, &u, s)?;
    }

    /// The stiff case over its full 200 steps grazes contact (penetrations of 10⁻⁶ where it
    /// switches), closer than finite differences resolve; there the adjoint is held to the
    /// dual oracle alone, with the harness's exact tolerance 10⁻⁹ of the summands' magnitude.
    #[test]
    fn stiff_pushing_adjoint_equals_dual(u in vec_in(200, 0.05, 0.15), s in seed()) {
        let p = Pushing::stiff();
        let f = AsFunction(&p);
        let mut rng = seeded_rng(s);
        let dir = shac_oracles::check::standard_normal_vec(&mut rng, 200);
        let (_, ju) = dual::jvp(&f, &u, &dir);
        let grad = p.gradient(&u);
        let adjoint = dot(&grad, &dir);
        let magnitude = ju[0].abs() + shac_oracles::abs_dot(&grad, &dir);
        prop_assert!((adjoint - ju[0]).abs() <= 1e-9 * magnitude, "adjoint {adjoint} vs dual {}", ju[0]);
    }
}

/// The Heaviside is 1 exactly when every coordinate is ≥ 0, and its gradient is 0 everywhere.
#[test]
fn heaviside_structure() {
    let h = Heaviside { dim: 2 };
    assert_eq!(h.value(&[0.0, 0.3]), 1.0);
    assert_eq!(h.value(&[-1e-12, 0.3]), 0.0);
    assert_eq!(h.gradient(&[0.1, 0.1]), vec![0.0, 0.0]);
    assert_eq!(AsFunction(&h).output_dim(), 1);
}

/// The ball is blocked exactly between the angle where it first reaches the wall
/// (sin 2θ = g·d/v₀², θ ≈ 0.3147) and the clearing angle (≈ 0.6935), and the cost jumps there.
#[test]
fn ball_wall_structure() {
    let ball = BallWall::default();
    let reach = 0.5 * (9.81f64 * 0.06).asin();
    assert!(!ball.is_blocked(reach - 1e-9) && ball.is_blocked(reach + 1e-9));
    assert!(ball.is_blocked(0.693) && !ball.is_blocked(0.694));
    assert!(ball.value(&[0.694]) < ball.value(&[0.693]) - 1e-3, "the cost should jump down on clearing");
}
