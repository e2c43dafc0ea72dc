//! The spatial layer's oracle adaptors and its entries in `shac check`.

use nalgebra::RealField;
use shac_oracles::check::{dot_product_test_random, standard_normal_vec};
use shac_oracles::{GenericFunction, NamedCheck};

use super::{Motion, SpatialInertia, Transform};

/// The spatial layer's checks for `shac check`: the motion cross product and the inertia
/// transform, each against its adjoint on random inputs.
pub fn selfchecks() -> Vec<NamedCheck> {
    /// (a, m) ↦ a ×ₘ m.
    struct CrossMotion;
    impl GenericFunction for CrossMotion {
        fn input_dim(&self) -> usize {
            12
        }
        fn output_dim(&self) -> usize {
            6
        }
        fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
            Motion::from_slice(&x[..6]).cross_motion(&Motion::from_slice(&x[6..])).to_array().to_vec()
        }
    }
    /// (X, I) ↦ X*·I·X⁻¹.
    struct InertiaTransform;
    impl GenericFunction for InertiaTransform {
        fn input_dim(&self) -> usize {
            25
        }
        fn output_dim(&self) -> usize {
            13
        }
        fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
            let mut out = Vec::new();
            Transform::from_flat(x).apply_inertia(&SpatialInertia::from_flat(&x[12..])).push_flat(&mut out);
            out
        }
    }
    vec![
        NamedCheck {
            name: "spatial: motion cross product v ×ₘ m",
            run: |rng, opts| {
                let x = standard_normal_vec(rng, 12);
                let vjp = |x: &[f64], yb: &[f64]| {
                    let (a, m) = Motion::cross_motion_vjp(&Motion::from_slice(&x[..6]), &Motion::from_slice(&x[6..]), &Motion::from_slice(yb));
                    [a.to_array(), m.to_array()].concat()
                };
                dot_product_test_random(&CrossMotion, vjp, &x, rng, opts)
            },
        },
        NamedCheck {
            name: "spatial: inertia transform X*·I·X⁻¹",
            run: |rng, opts| {
                let x = standard_normal_vec(rng, 25);
                let vjp = |x: &[f64], yb: &[f64]| {
                    let (t, i) = Transform::from_flat(x).apply_inertia_vjp(&SpatialInertia::from_flat(&x[12..]), &SpatialInertia::from_flat(yb));
                    let mut out = Vec::new();
                    t.push_flat(&mut out);
                    i.push_flat(&mut out);
                    out
                };
                dot_product_test_random(&InertiaTransform, vjp, &x, rng, opts)
            },
        },
    ]
}
