//! Spatial (6-D) algebra after Featherstone, *Rigid Body Dynamics Algorithms* (2008), ch. 2.
//!
//! - [`Motion`] and [`Force`]: motion vectors (twists, accelerations, joint axes) and force
//!   vectors (wrenches, momenta), both stored **angular first**: m = (ω, v), f = (n, f).
//! - [`Transform`]: a rigid (Plücker) transform, the pose of a frame C in a frame P, which maps
//!   coordinates in C to coordinates in P (Featherstone's ᴾX_C for motion, ᴾX_C* for force).
//! - [`SpatialInertia`]: a rigid-body inertia about a frame's origin, from mass, centre of mass
//!   and rotational inertia.
//! - The spatial cross products ×ₘ ([`Motion::cross_motion`], `crm`) and ×_f
//!   ([`Motion::cross_force`], `crf`).
//!
//! Every operation is generic over [`Real`] and has a hand-written adjoint
//! (`*_vjp`) on `f64`. A cotangent of a spatial quantity is held in the same type as the
//! quantity: the pairing is the Euclidean inner product of its components (for a `Transform`,
//! Σ R̄ᵢⱼRᵢⱼ + p̄·p over the 9 + 3 numbers; for a `SpatialInertia`, m̄m + h̄·h + ⟨Ī, I⟩_F). Each
//! adjoint returns the cotangents of all its inputs.

mod inertia;
mod transform;
mod vector;

pub use inertia::SpatialInertia;
pub use transform::Transform;
pub use vector::{Force, Motion};

use nalgebra::{Matrix3, Vector3};

use crate::scalar::Real;

/// \[a\]×, the skew-symmetric matrix with \[a\]×b = a × b.
#[inline(always)]
pub fn skew<T: Real>(a: &Vector3<T>) -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, -a.z, a.y, a.z, z, -a.x, -a.y, a.x, z)
}

/// The spatial layer's checks for `shac check`: the motion cross product and the inertia
/// transform, each against its adjoint on random inputs.
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    use nalgebra::RealField;
    use shac_oracles::check::{dot_product_test_random, standard_normal_vec};
    use shac_oracles::GenericFunction;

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
        shac_oracles::NamedCheck {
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
        shac_oracles::NamedCheck {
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
