//! Dense linear algebra the simulator needs, generic over [`Real`](crate::scalar::Real), with
//! hand-written adjoints: the Cholesky factorisation and solve of the joint-space mass matrix.
//!
//! The layout follows faer's `linalg/cholesky/llt`: one file per operation, in-place kernels
//! on caller-owned storage (nothing allocates on the hot path; the one adjoint that needs
//! scratch says how much with a `*_scratch_len` query), and typed errors.

pub mod check;
pub mod cholesky;
