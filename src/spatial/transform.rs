//! Rigid (Plücker) transforms (Featherstone 2008, §2.8, §2.12).

use nalgebra::{Matrix3, Vector3};

use super::{add33, identity33, mul33, mul33_t, mul33_vec, mul33t, mul33t_vec, outer3, scale33, sub33, transpose33, zero3, zero33, Force, Motion, SpatialInertia};
use crate::scalar::{c, Lane};

/// The pose of a frame C in a frame P: a point with coordinates x in C has coordinates
/// `rot·x + pos` in P. `rot` is the rotation whose columns are C's axes in P, `pos` is C's origin
/// in P (m). As a Plücker transform this is ᴾX_C (motion) and ᴾX_C* (force): it takes spatial
/// vectors expressed in C, about C's origin, to P, about P's origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform<T: Lane> {
    /// R: C's axes in P.
    pub rot: Matrix3<T>,
    /// p: C's origin in P (m).
    pub pos: Vector3<T>,
}

impl<T: Lane> Transform<T> {
    /// The identity.
    pub fn identity() -> Self {
        Transform { rot: identity33(), pos: zero3() }
    }

    /// From rotation and translation.
    pub fn new(rot: Matrix3<T>, pos: Vector3<T>) -> Self {
        Transform { rot, pos }
    }

    /// The point x (C coordinates) in P: R·x + p.
    #[inline(always)]
    pub fn transform_point(&self, x: &Vector3<T>) -> Vector3<T> {
        mul33_vec(&self.rot, x) + self.pos
    }

    /// ᴾX_C·m: (R·ω, R·v + p × R·ω) (Featherstone eq. 2.24 with E = Rᵀ and r = −Rᵀp, i.e.
    /// the same map written for the pose (R, p)).
    #[inline(always)]
    pub fn apply_motion(&self, m: &Motion<T>) -> Motion<T> {
        let w = mul33_vec(&self.rot, &m.ang);
        Motion { ang: w, lin: mul33_vec(&self.rot, &m.lin) + self.pos.cross(&w) }
    }

    /// ᴾX_C*·f: (R·n + p × R·f, R·f): the moment is transferred to P's origin.
    #[inline(always)]
    pub fn apply_force(&self, f: &Force<T>) -> Force<T> {
        let lin = mul33_vec(&self.rot, &f.lin);
        Force { ang: mul33_vec(&self.rot, &f.ang) + self.pos.cross(&lin), lin }
    }

    /// The inverse ᶜX_P: (Rᵀ, −Rᵀp).
    #[inline(always)]
    pub fn inverse(&self) -> Self {
        Transform { pos: -mul33t_vec(&self.rot, &self.pos), rot: transpose33(&self.rot) }
    }

    /// The composition self ∘ b = ᴾX_C·ᶜX_B = ᴾX_B: (R_a R_b, R_a p_b + p_a).
    #[inline(always)]
    pub fn compose(&self, b: &Transform<T>) -> Self {
        Transform { rot: mul33(&self.rot, &b.rot), pos: mul33_vec(&self.rot, &b.pos) + self.pos }
    }

    /// ᴾX_C*·I·ᶜX_P, an inertia expressed about C's origin in C, expressed about P's origin in P
    /// (Featherstone eq. 2.66). With g = R·h:
    ///
    /// m' = m,  h' = g + m·p,  I' = R·I·Rᵀ − (p gᵀ + g pᵀ − 2(g·p)·1) − m·(p pᵀ − |p|²·1),
    ///
    /// i.e. I' = R I Rᵀ − \[g\]×\[p\]× − \[p\]×\[g\]× − m\[p\]×², which stays exact for m = 0.
    #[inline(always)]
    pub fn apply_inertia(&self, i: &SpatialInertia<T>) -> SpatialInertia<T> {
        let p = self.pos;
        let g = mul33_vec(&self.rot, &i.h);
        let gp = g.dot(&p);
        let pp = p.dot(&p);
        let two = T::one() + T::one();
        let mut rot_i = mul33_t(&mul33(&self.rot, &i.rot_inertia), &self.rot);
        rot_i = sub33(&rot_i, &add33(&add33(&outer3(&p, &g), &outer3(&g, &p)), &scale33(&outer3(&p, &p), i.mass)));
        let diag = gp * two + pp * i.mass;
        rot_i[(0, 0)] += diag;
        rot_i[(1, 1)] += diag;
        rot_i[(2, 2)] += diag;
        SpatialInertia { mass: i.mass, h: g + p * i.mass, rot_inertia: rot_i }
    }
}

impl<T: Lane> Transform<T> {
    /// Adjoint of [`Transform::apply_motion`]: given ȳ, returns (X̄, m̄). With w = Rω:
    /// p̄ = w × ȳ_v, w̄ = ȳ_ω + ȳ_v × p, R̄ = w̄ ωᵀ + ȳ_v vᵀ, m̄ = (Rᵀw̄, Rᵀȳ_v).
    #[inline(always)]
    pub fn apply_motion_vjp(&self, m: &Motion<T>, yb: &Motion<T>) -> (Transform<T>, Motion<T>) {
        let w = mul33_vec(&self.rot, &m.ang);
        let wb = yb.ang + yb.lin.cross(&self.pos);
        let xb = Transform { rot: add33(&outer3(&wb, &m.ang), &outer3(&yb.lin, &m.lin)), pos: w.cross(&yb.lin) };
        (xb, Motion { ang: mul33t_vec(&self.rot, &wb), lin: mul33t_vec(&self.rot, &yb.lin) })
    }

    /// Adjoint of [`Transform::apply_force`]: given ȳ, returns (X̄, f̄). With u = R f:
    /// p̄ = u × ȳ_n, ū = ȳ_f + ȳ_n × p, R̄ = ȳ_n nᵀ + ū fᵀ, f̄ = (Rᵀȳ_n, Rᵀū).
    #[inline(always)]
    pub fn apply_force_vjp(&self, f: &Force<T>, yb: &Force<T>) -> (Transform<T>, Force<T>) {
        let u = mul33_vec(&self.rot, &f.lin);
        let ub = yb.lin + yb.ang.cross(&self.pos);
        let xb = Transform { rot: add33(&outer3(&yb.ang, &f.ang), &outer3(&ub, &f.lin)), pos: u.cross(&yb.ang) };
        (xb, Force { ang: mul33t_vec(&self.rot, &yb.ang), lin: mul33t_vec(&self.rot, &ub) })
    }

    /// Adjoint of [`Transform::inverse`]: given the cotangent (R̄', p̄') of (Rᵀ, −Rᵀp), returns
    /// X̄ = (R̄'ᵀ − p p̄'ᵀ, −R p̄').
    #[inline(always)]
    pub fn inverse_vjp(&self, yb: &Transform<T>) -> Transform<T> {
        Transform { rot: sub33(&transpose33(&yb.rot), &outer3(&self.pos, &yb.pos)), pos: -mul33_vec(&self.rot, &yb.pos) }
    }

    /// Adjoint of [`Transform::compose`] y = a ∘ b: given ȳ, returns (ā, b̄) with
    /// R̄_a = R̄ R_bᵀ + p̄ p_bᵀ, p̄_a = p̄, R̄_b = R_aᵀ R̄, p̄_b = R_aᵀ p̄.
    #[inline(always)]
    pub fn compose_vjp(&self, b: &Transform<T>, yb: &Transform<T>) -> (Transform<T>, Transform<T>) {
        (
            Transform { rot: add33(&mul33_t(&yb.rot, &b.rot), &outer3(&yb.pos, &b.pos)), pos: yb.pos },
            Transform { rot: mul33t(&self.rot, &yb.rot), pos: mul33t_vec(&self.rot, &yb.pos) },
        )
    }

    /// Adjoint of [`Transform::apply_inertia`]: given Ī' (any 3×3, not necessarily symmetric),
    /// returns (X̄, Ī). With g = R h, S = Ī'_I + Ī'_Iᵀ and t = tr Ī'_I:
    /// ḡ = h̄' − S p + 2t p,  p̄ = −S g + 2t g + m(2t p − S p) + m h̄',
    /// m̄ = m̄' + p·h̄' − (pᵀĪ'_I p − |p|² t),  R̄ = Ī'_I R Iᵀ + Ī'_Iᵀ R I + ḡ hᵀ,
    /// Ī_I = Rᵀ Ī'_I R,  h̄ = Rᵀ ḡ. Inlined, so that a caller that drops Ī (forward
    /// kinematics, whose local inertias are constants) does not compute it.
    #[inline(always)]
    pub fn apply_inertia_vjp(&self, i: &SpatialInertia<T>, yb: &SpatialInertia<T>) -> (Transform<T>, SpatialInertia<T>) {
        let (r, p, m) = (&self.rot, &self.pos, i.mass);
        let g = mul33_vec(r, &i.h);
        let ib = &yb.rot_inertia;
        let s = add33(ib, &transpose33(ib));
        let t = ib.trace();
        let sp = mul33_vec(&s, p);
        let gbar = yb.h - sp + p * (c::<T>(2.0) * t);
        let pbar = -mul33_vec(&s, &g) + g * (c::<T>(2.0) * t) + (p * (c::<T>(2.0) * t) - sp) * m + yb.h * m;
        let mbar = yb.mass + p.dot(&yb.h) - (p.dot(&mul33_vec(ib, p)) - p.dot(p) * t);
        let rbar = add33(&add33(&mul33_t(&mul33(ib, r), &i.rot_inertia), &mul33(&mul33t(ib, r), &i.rot_inertia)), &outer3(&gbar, &i.h));
        (
            Transform { rot: rbar, pos: pbar },
            SpatialInertia { mass: mbar, h: mul33t_vec(r, &gbar), rot_inertia: mul33(&mul33t(r, ib), r) },
        )
    }
}

impl<T: Lane> Transform<T> {
    /// The zero cotangent.
    pub fn zero_cotangent() -> Self {
        Transform { rot: zero33(), pos: zero3() }
    }

    /// `a` in the lanes where `cond` holds, `b` in the others.
    #[inline(always)]
    pub fn select(cond: T::SimdBool, a: &Self, b: &Self) -> Self {
        Transform { rot: Matrix3::from_fn(|i, j| a.rot[(i, j)].select(cond, b.rot[(i, j)])), pos: a.pos.zip_map(&b.pos, |x, y| x.select(cond, y)) }
    }

    /// Accumulates another cotangent into this one.
    #[inline(always)]
    pub fn accumulate(&mut self, o: &Transform<T>) {
        self.rot = add33(&self.rot, &o.rot);
        self.pos += o.pos;
    }

    /// Adjoint of [`Transform::transform_point`]: given ȳ, returns (X̄, x̄) = ((ȳxᵀ, ȳ), Rᵀȳ).
    #[inline(always)]
    pub fn transform_point_vjp(&self, x: &Vector3<T>, yb: &Vector3<T>) -> (Transform<T>, Vector3<T>) {
        (Transform { rot: outer3(yb, x), pos: *yb }, mul33t_vec(&self.rot, yb))
    }
}

impl<T: Lane> Transform<T> {
    /// From 12 numbers: R row-major (9), then p (3) (the flat layout of the gradient checks).
    pub fn from_flat(x: &[T]) -> Self {
        Transform::new(Matrix3::from_row_slice(&x[..9]), Vector3::new(x[9], x[10], x[11]))
    }

    /// Appends the 12 numbers of [`Transform::from_flat`]'s layout to `out`.
    pub fn push_flat(&self, out: &mut Vec<T>) {
        for i in 0..3 {
            for j in 0..3 {
                out.push(self.rot[(i, j)]);
            }
        }
        out.extend_from_slice(self.pos.as_slice());
    }
}
