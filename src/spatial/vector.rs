//! Motion and force vectors and the spatial cross products (Featherstone 2008, §2.2–2.9).

use std::ops::{Add, AddAssign, Neg, Sub};

use nalgebra::Vector3;

use super::zero3;
use crate::scalar::Lane;

/// A spatial motion vector m = (ω, v), angular first: a twist (rad/s, m/s), a spatial
/// acceleration, or a joint's motion-subspace column. `lin` is the velocity of the body-fixed
/// point that coincides with the frame origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion<T: Lane> {
    /// ω, the angular part.
    pub ang: Vector3<T>,
    /// v, the linear part (at the frame origin).
    pub lin: Vector3<T>,
}

/// A spatial force vector f = (n, f), angular first: a wrench (N·m, N) or a momentum; `ang` is
/// the moment about the frame origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Force<T: Lane> {
    /// n, the moment about the frame origin.
    pub ang: Vector3<T>,
    /// f, the linear force.
    pub lin: Vector3<T>,
}

macro_rules! six_vector_impls {
    ($t:ident) => {
        impl<T: Lane> $t<T> {
            /// The vector with the given angular and linear parts.
            #[inline(always)]
            pub fn new(ang: Vector3<T>, lin: Vector3<T>) -> Self {
                $t { ang, lin }
            }
            /// The zero vector.
            #[inline(always)]
            pub fn zero() -> Self {
                $t { ang: zero3(), lin: zero3() }
            }
            /// From six components (angular first).
            pub fn from_slice(s: &[T]) -> Self {
                $t {
                    ang: Vector3::new(s[0], s[1], s[2]),
                    lin: Vector3::new(s[3], s[4], s[5]),
                }
            }
            /// The six components (angular first).
            pub fn to_array(&self) -> [T; 6] {
                [self.ang.x, self.ang.y, self.ang.z, self.lin.x, self.lin.y, self.lin.z]
            }
            /// s·self.
            #[inline(always)]
            pub fn scale(&self, s: T) -> Self {
                $t { ang: self.ang * s, lin: self.lin * s }
            }
            /// `a` in the lanes where `cond` holds, `b` in the others.
            #[inline(always)]
            pub fn select(cond: T::SimdBool, a: &Self, b: &Self) -> Self {
                $t { ang: a.ang.zip_map(&b.ang, |x, y| x.select(cond, y)), lin: a.lin.zip_map(&b.lin, |x, y| x.select(cond, y)) }
            }

            /// The Euclidean inner product of the six components (for cotangent pairings).
            #[inline(always)]
            pub fn euclid_dot(&self, o: &Self) -> T {
                self.ang.dot(&o.ang) + self.lin.dot(&o.lin)
            }
        }
        impl<T: Lane> Add for $t<T> {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                $t { ang: self.ang + o.ang, lin: self.lin + o.lin }
            }
        }
        impl<T: Lane> Sub for $t<T> {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                $t { ang: self.ang - o.ang, lin: self.lin - o.lin }
            }
        }
        impl<T: Lane> Neg for $t<T> {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                $t { ang: -self.ang, lin: -self.lin }
            }
        }
        impl<T: Lane> AddAssign for $t<T> {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) {
                self.ang += o.ang;
                self.lin += o.lin;
            }
        }
    };
}
six_vector_impls!(Motion);
six_vector_impls!(Force);

impl<T: Lane> Motion<T> {
    /// The scalar product m·f = ω·n + v·f (power, W, for a twist and a wrench; Featherstone eq. 2.7).
    #[inline(always)]
    pub fn dot(&self, f: &Force<T>) -> T {
        self.ang.dot(&f.ang) + self.lin.dot(&f.lin)
    }

    /// The motion cross product self ×ₘ m = (ω × m_ω, ω × m_v + v × m_ω) (Featherstone eq. 2.31,
    /// `crm(self)·m`). Its use here: the velocity-product acceleration v ×ₘ (S·q̇).
    #[inline(always)]
    pub fn cross_motion(&self, m: &Motion<T>) -> Motion<T> {
        Motion {
            ang: self.ang.cross(&m.ang),
            lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
        }
    }

    /// The force cross product self ×_f f = (ω × n + v × f, ω × f) (Featherstone eq. 2.32,
    /// `crf(self)·f` = −crm(self)ᵀ·f). Its use here: the gyroscopic term v ×_f (I·v).
    #[inline(always)]
    pub fn cross_force(&self, f: &Force<T>) -> Force<T> {
        Force {
            ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
            lin: self.ang.cross(&f.lin),
        }
    }
}

impl<T: Lane> Motion<T> {
    /// Adjoint of [`Motion::cross_motion`] y = a ×ₘ m: given ȳ, returns (ā, m̄) with
    /// ω̄_a = m_ω×ȳ_ω + m_v×ȳ_v, v̄_a = m_ω×ȳ_v, m̄_ω = ȳ_ω×ω_a + ȳ_v×v_a, m̄_v = ȳ_v×ω_a
    /// (from ⟨x, a×b⟩ = ⟨a, b×x⟩).
    #[inline(always)]
    pub fn cross_motion_vjp(a: &Motion<T>, m: &Motion<T>, yb: &Motion<T>) -> (Motion<T>, Motion<T>) {
        let abar = Motion {
            ang: m.ang.cross(&yb.ang) + m.lin.cross(&yb.lin),
            lin: m.ang.cross(&yb.lin),
        };
        let mbar = Motion {
            ang: yb.ang.cross(&a.ang) + yb.lin.cross(&a.lin),
            lin: yb.lin.cross(&a.ang),
        };
        (abar, mbar)
    }

    /// Adjoint of [`Motion::cross_force`] y = a ×_f f: given ȳ, returns (ā, f̄) with
    /// ω̄_a = n×ȳ_n + f×ȳ_f, v̄_a = f×ȳ_n, n̄ = ȳ_n×ω_a, f̄ = ȳ_n×v_a + ȳ_f×ω_a.
    #[inline(always)]
    pub fn cross_force_vjp(a: &Motion<T>, f: &Force<T>, yb: &Force<T>) -> (Motion<T>, Force<T>) {
        let abar = Motion {
            ang: f.ang.cross(&yb.ang) + f.lin.cross(&yb.lin),
            lin: f.lin.cross(&yb.ang),
        };
        let fbar = Force {
            ang: yb.ang.cross(&a.ang),
            lin: yb.ang.cross(&a.lin) + yb.lin.cross(&a.ang),
        };
        (abar, fbar)
    }
}

impl<T: Lane> Motion<T> {
    /// The same six numbers as a force vector: the cotangent ȳ·m of a force vector f in the
    /// scalar y = m·f.
    #[inline(always)]
    pub fn as_cotangent(&self) -> Force<T> {
        Force { ang: self.ang, lin: self.lin }
    }
}

impl<T: Lane> Force<T> {
    /// The same six numbers as a motion vector: the cotangent ȳ·f of a motion vector m in the
    /// scalar y = m·f.
    #[inline(always)]
    pub fn as_cotangent(&self) -> Motion<T> {
        Motion { ang: self.ang, lin: self.lin }
    }
}
