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
//! Every operation and its hand-written adjoint (`*_vjp`) is generic over
//! [`Lane`](crate::scalar::Lane): f64, dual numbers, or four f64 lanes. A cotangent of a spatial quantity is held in the same type as the
//! quantity: the pairing is the Euclidean inner product of its components (for a `Transform`,
//! Σ R̄ᵢⱼRᵢⱼ + p̄·p over the 9 + 3 numbers; for a `SpatialInertia`, m̄m + h̄·h + ⟨Ī, I⟩_F). Each
//! adjoint returns the cotangents of all its inputs.

pub mod check;
mod inertia;
pub mod lanes;
mod transform;
mod vector;

pub use inertia::SpatialInertia;
pub use transform::Transform;
pub use vector::{Force, Motion};

use nalgebra::{Matrix3, Vector3};

use crate::scalar::Lane;

/// The zero 3-vector, built element by element (nalgebra's `zeros` goes through an iterator
/// that the compiler does not flatten for SIMD lane types).
#[inline(always)]
pub fn zero3<T: Lane>() -> Vector3<T> {
    Vector3::new(T::zero(), T::zero(), T::zero())
}

/// The zero 3×3 matrix, element by element (see [`zero3`]).
#[inline(always)]
pub fn zero33<T: Lane>() -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, z, z, z, z, z, z, z, z)
}

/// The 3×3 identity, element by element (see [`zero3`]).
#[inline(always)]
pub fn identity33<T: Lane>() -> Matrix3<T> {
    let (z, o) = (T::zero(), T::one());
    Matrix3::new(o, z, z, z, o, z, z, z, o)
}

/// \[a\]×, the skew-symmetric matrix with \[a\]×b = a × b.
#[inline(always)]
pub fn skew<T: Lane>(a: &Vector3<T>) -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, -a.z, a.y, a.z, z, -a.x, -a.y, a.x, z)
}
