//! Spatial rigid-body inertia (Featherstone 2008, §2.13).

use std::ops::{Add, AddAssign};

use nalgebra::{Matrix3, Vector3};

use super::{add33, mul33_vec, mul33t_vec, outer3, zero3, zero33, Force, Motion};
use crate::scalar::{c, Lane};

/// A rigid-body inertia about a frame's origin O, in that frame's axes:
///
/// I = [[I_O, \[h\]×], [\[h\]×ᵀ, m·1]],  with h = m·c and I_O = I_c − m\[c\]×²
///
/// (Featherstone eq. 2.63), stored as (m, h, I_O) so that massless links (m = 0, h = 0) are
/// exact. `rot_inertia` is I_O, the rotational inertia about O (kg·m²), symmetric.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialInertia<T: Lane> {
    /// m (kg).
    pub mass: T,
    /// h = m·c, the first moment of mass about O (kg·m).
    pub h: Vector3<T>,
    /// I_O, the rotational inertia about O (kg·m²).
    pub rot_inertia: Matrix3<T>,
}

impl<T: Lane> SpatialInertia<T> {
    /// The zero inertia.
    pub fn zero() -> Self {
        SpatialInertia { mass: T::zero(), h: zero3(), rot_inertia: zero33() }
    }

    /// From mass m (kg), centre of mass c (m) and rotational inertia I_c about c (kg·m²):
    /// h = m c, I_O = I_c + m(|c|²·1 − c cᵀ) (the parallel-axis theorem; Featherstone eq. 2.63).
    #[inline(always)]
    pub fn from_mass_com_inertia(mass: T, com: &Vector3<T>, inertia_com: &Matrix3<T>) -> Self {
        let cc = com.dot(com);
        let mut i = inertia_com - (com * com.transpose()) * mass;
        let d = cc * mass;
        i[(0, 0)] += d;
        i[(1, 1)] += d;
        i[(2, 2)] += d;
        SpatialInertia { mass, h: com * mass, rot_inertia: i }
    }

    /// I·m: the momentum (n, f) = (I_O ω + h × v, m v − h × ω) of a body moving with twist
    /// m = (ω, v) (kg·m²/s, kg·m/s).
    #[inline(always)]
    pub fn apply(&self, m: &Motion<T>) -> Force<T> {
        Force {
            ang: mul33_vec(&self.rot_inertia, &m.ang) + self.h.cross(&m.lin),
            lin: m.lin * self.mass - self.h.cross(&m.ang),
        }
    }
}

impl<T: Lane> Add for SpatialInertia<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        SpatialInertia { mass: self.mass + o.mass, h: self.h + o.h, rot_inertia: add33(&self.rot_inertia, &o.rot_inertia) }
    }
}

impl<T: Lane> AddAssign for SpatialInertia<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        self.mass += o.mass;
        self.h += o.h;
        self.rot_inertia = add33(&self.rot_inertia, &o.rot_inertia);
    }
}

impl<T: Lane> SpatialInertia<T> {
    /// Adjoint of [`SpatialInertia::from_mass_com_inertia`]: given Ī (any 3×3 Ī_O), returns
    /// (m̄, c̄, Ī_c) with S = Ī_O + Ī_Oᵀ, t = tr Ī_O:
    /// m̄ = c·h̄ + |c|² t − cᵀĪ_O c,  c̄ = m h̄ + m(2t c − S c),  Ī_c = Ī_O.
    pub fn from_mass_com_inertia_vjp(
        mass: T,
        com: &Vector3<T>,
        yb: &SpatialInertia<T>,
    ) -> (T, Vector3<T>, Matrix3<T>) {
        let ib = &yb.rot_inertia;
        let t = ib.trace();
        let s = ib + ib.transpose();
        let mbar = yb.mass + com.dot(&yb.h) + com.dot(com) * t - com.dot(&(ib * com));
        let cbar = yb.h * mass + (com * (c::<T>(2.0) * t) - s * com) * mass;
        (mbar, cbar, *ib)
    }

    /// Adjoint of [`SpatialInertia::apply`] y = I·m: given ȳ = (n̄, f̄), returns (Ī, m̄) with
    /// Ī_O = n̄ ωᵀ, h̄ = v × n̄ + f̄ × ω, m̄ass = f̄·v,
    /// ω̄ = I_Oᵀ n̄ + h × f̄, v̄ = n̄ × h + m f̄.
    #[inline(always)]
    pub fn apply_vjp(&self, m: &Motion<T>, yb: &Force<T>) -> (SpatialInertia<T>, Motion<T>) {
        let ibar = SpatialInertia {
            mass: yb.lin.dot(&m.lin),
            h: m.lin.cross(&yb.ang) + yb.lin.cross(&m.ang),
            rot_inertia: outer3(&yb.ang, &m.ang),
        };
        let mbar = Motion {
            ang: mul33t_vec(&self.rot_inertia, &yb.ang) + self.h.cross(&yb.lin),
            lin: yb.ang.cross(&self.h) + yb.lin * self.mass,
        };
        (ibar, mbar)
    }

    /// The Euclidean pairing m̄·m + h̄·h + ⟨Ī, I⟩_F of a cotangent with an inertia.
    pub fn euclid_dot(&self, o: &SpatialInertia<T>) -> T {
        self.mass * o.mass + self.h.dot(&o.h) + self.rot_inertia.component_mul(&o.rot_inertia).sum()
    }
}

impl<T: Lane> SpatialInertia<T> {
    /// From 13 numbers: m, h (3), I_O row-major (9) (the flat layout of the gradient checks).
    pub fn from_flat(x: &[T]) -> Self {
        SpatialInertia { mass: x[0], h: Vector3::new(x[1], x[2], x[3]), rot_inertia: Matrix3::from_row_slice(&x[4..13]) }
    }

    /// Appends the 13 numbers of [`SpatialInertia::from_flat`]'s layout to `out`.
    pub fn push_flat(&self, out: &mut Vec<T>) {
        out.push(self.mass);
        out.extend_from_slice(self.h.as_slice());
        for r in 0..3 {
            for c in 0..3 {
                out.push(self.rot_inertia[(r, c)]);
            }
        }
    }
}
