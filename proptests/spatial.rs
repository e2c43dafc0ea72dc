//! The spatial layer: every operation of `shac::spatial` against its adjoint, by the dot-product
//! test against both oracles (dual numbers and finite differences), on random inputs; plus the
//! algebraic identities the operations must satisfy.

use nalgebra::{Matrix3, RealField, UnitQuaternion, Vector3};
use proptest::prelude::*;
use rand::Rng;
use shac::spatial::{Force, Motion, SpatialInertia, Transform};
use shac_oracles::check::{dot_product_test_random, standard_normal_vec, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::seed;
use shac_oracles::GenericFunction;

/// Six numbers → a motion vector (angular first).
fn motion<T: RealField + Copy>(x: &[T]) -> Motion<T> {
    Motion::from_slice(&x[..6])
}
fn force<T: RealField + Copy>(x: &[T]) -> Force<T> {
    Force::from_slice(&x[..6])
}
/// Twelve numbers → a transform (R row-major, p).
pub(crate) fn transform<T: RealField + Copy>(x: &[T]) -> Transform<T> {
    Transform::from_flat(x)
}
pub(crate) fn push_transform<T: RealField + Copy>(out: &mut Vec<T>, t: &Transform<T>) {
    t.push_flat(out)
}
/// Thirteen numbers → an inertia: m, h (3), I_O row-major (9).
pub(crate) fn inertia<T: RealField + Copy>(x: &[T]) -> SpatialInertia<T> {
    SpatialInertia::from_flat(x)
}
pub(crate) fn push_inertia<T: RealField + Copy>(out: &mut Vec<T>, i: &SpatialInertia<T>) {
    i.push_flat(out)
}

/// One spatial operation, flattened for the oracles.
#[derive(Clone, Copy, Debug)]
enum Op {
    CrossMotion,
    CrossForce,
    ApplyMotion,
    ApplyForce,
    Inverse,
    Compose,
    TransformPoint,
    FromMassComInertia,
    ApplyInertia,
    TransformInertia,
}

impl GenericFunction for Op {
    fn input_dim(&self) -> usize {
        match self {
            Op::CrossMotion | Op::CrossForce => 12,
            Op::ApplyMotion | Op::ApplyForce => 18,
            Op::Inverse => 12,
            Op::Compose => 24,
            Op::TransformPoint => 15,
            Op::FromMassComInertia => 13,
            Op::ApplyInertia => 19,
            Op::TransformInertia => 25,
        }
    }
    fn output_dim(&self) -> usize {
        match self {
            Op::CrossMotion | Op::CrossForce | Op::ApplyMotion | Op::ApplyForce | Op::ApplyInertia => 6,
            Op::Inverse | Op::Compose => 12,
            Op::TransformPoint => 3,
            Op::FromMassComInertia | Op::TransformInertia => 13,
        }
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let mut out = Vec::new();
        match self {
            Op::CrossMotion => out.extend(motion(x).cross_motion(&motion(&x[6..])).to_array()),
            Op::CrossForce => out.extend(motion(x).cross_force(&force(&x[6..])).to_array()),
            Op::ApplyMotion => out.extend(transform(x).apply_motion(&motion(&x[12..])).to_array()),
            Op::ApplyForce => out.extend(transform(x).apply_force(&force(&x[12..])).to_array()),
            Op::Inverse => push_transform(&mut out, &transform(x).inverse()),
            Op::Compose => push_transform(&mut out, &transform(x).compose(&transform(&x[12..]))),
            Op::TransformPoint => {
                out.extend_from_slice(transform(x).transform_point(&Vector3::new(x[12], x[13], x[14])).as_slice())
            }
            Op::FromMassComInertia => push_inertia(
                &mut out,
                &SpatialInertia::from_mass_com_inertia(x[0], &Vector3::new(x[1], x[2], x[3]), &Matrix3::from_row_slice(&x[4..13])),
            ),
            Op::ApplyInertia => out.extend(inertia(x).apply(&motion(&x[13..])).to_array()),
            Op::TransformInertia => push_inertia(&mut out, &transform(x).apply_inertia(&inertia(&x[12..]))),
        }
        out
    }
}

fn vjp(op: Op, x: &[f64], yb: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    match op {
        Op::CrossMotion => {
            let (a, b) = Motion::cross_motion_vjp(&motion(x), &motion(&x[6..]), &motion(yb));
            out.extend(a.to_array());
            out.extend(b.to_array());
        }
        Op::CrossForce => {
            let (a, b) = Motion::cross_force_vjp(&motion(x), &force(&x[6..]), &force(yb));
            out.extend(a.to_array());
            out.extend(b.to_array());
        }
        Op::ApplyMotion => {
            let (t, m) = transform(x).apply_motion_vjp(&motion(&x[12..]), &motion(yb));
            push_transform(&mut out, &t);
            out.extend(m.to_array());
        }
        Op::ApplyForce => {
            let (t, f) = transform(x).apply_force_vjp(&force(&x[12..]), &force(yb));
            push_transform(&mut out, &t);
            out.extend(f.to_array());
        }
        Op::Inverse => push_transform(&mut out, &transform(x).inverse_vjp(&transform(yb))),
        Op::Compose => {
            let (a, b) = transform(x).compose_vjp(&transform(&x[12..]), &transform(yb));
            push_transform(&mut out, &a);
            push_transform(&mut out, &b);
        }
        Op::TransformPoint => {
            let (t, p) = transform(x).transform_point_vjp(&Vector3::new(x[12], x[13], x[14]), &Vector3::new(yb[0], yb[1], yb[2]));
            push_transform(&mut out, &t);
            out.extend_from_slice(p.as_slice());
        }
        Op::FromMassComInertia => {
            let (m, c, i) = SpatialInertia::from_mass_com_inertia_vjp(x[0], &Vector3::new(x[1], x[2], x[3]), &inertia(yb));
            out.push(m);
            out.extend_from_slice(c.as_slice());
            for r in 0..3 {
                for k in 0..3 {
                    out.push(i[(r, k)]);
                }
            }
        }
        Op::ApplyInertia => {
            let (i, m) = inertia(x).apply_vjp(&motion(&x[13..]), &force(yb));
            push_inertia(&mut out, &i);
            out.extend(m.to_array());
        }
        Op::TransformInertia => {
            let (t, i) = transform(x).apply_inertia_vjp(&inertia(&x[12..]), &inertia(yb));
            push_transform(&mut out, &t);
            push_inertia(&mut out, &i);
        }
    }
    out
}

/// A random rotation, as 9 row-major numbers, and a translation: a proper rigid transform.
fn random_transform(rng: &mut impl Rng) -> Vec<f64> {
    let q = standard_normal_vec(rng, 4);
    let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])).to_rotation_matrix();
    let mut out = Vec::new();
    push_transform(&mut out, &Transform::new(*r.matrix(), Vector3::from_column_slice(&standard_normal_vec(rng, 3))));
    out
}

/// A physical inertia (m > 0, I_c symmetric positive definite), about a random point.
fn random_inertia(rng: &mut impl Rng) -> Vec<f64> {
    let m: f64 = rng.random_range(0.1..3.0);
    let c = Vector3::from_column_slice(&standard_normal_vec(rng, 3));
    let a = Matrix3::from_column_slice(&standard_normal_vec(rng, 9));
    let ic = a * a.transpose() + Matrix3::identity() * 0.1;
    let mut out = Vec::new();
    push_inertia(&mut out, &SpatialInertia::from_mass_com_inertia(m, &c, &ic));
    out
}

/// A random input point for `op`: proper rotations and physical inertias where they appear
/// (the adjoint must hold for any input, but these are the points that matter).
fn random_input(op: Op, rng: &mut impl Rng) -> Vec<f64> {
    let mut x = Vec::new();
    match op {
        Op::CrossMotion | Op::CrossForce => x.extend(standard_normal_vec(rng, 12)),
        Op::ApplyMotion | Op::ApplyForce => {
            x.extend(random_transform(rng));
            x.extend(standard_normal_vec(rng, 6));
        }
        Op::Inverse => x.extend(random_transform(rng)),
        Op::Compose => {
            x.extend(random_transform(rng));
            x.extend(random_transform(rng));
        }
        Op::TransformPoint => {
            x.extend(random_transform(rng));
            x.extend(standard_normal_vec(rng, 3));
        }
        Op::FromMassComInertia => {
            x.push(rng.random_range(0.1..3.0));
            x.extend(standard_normal_vec(rng, 12));
        }
        Op::ApplyInertia => {
            x.extend(random_inertia(rng));
            x.extend(standard_normal_vec(rng, 6));
        }
        Op::TransformInertia => {
            x.extend(random_transform(rng));
            x.extend(random_inertia(rng));
        }
    }
    x
}

const OPS: [Op; 10] = [
    Op::CrossMotion,
    Op::CrossForce,
    Op::ApplyMotion,
    Op::ApplyForce,
    Op::Inverse,
    Op::Compose,
    Op::TransformPoint,
    Op::FromMassComInertia,
    Op::ApplyInertia,
    Op::TransformInertia,
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Every spatial operation's adjoint passes the dot-product test against both oracles.
    #[test]
    fn adjoints_pass_dot_product_test(s in seed()) {
        let mut rng = seeded_rng(s);
        for op in OPS {
            let x = random_input(op, &mut rng);
            dot_product_test_random(&op, |x: &[f64], yb: &[f64]| vjp(op, x, yb), &x, &mut rng, &DotOptions::default())?;
        }
    }

    /// Identities: X⁻¹X = 1 on motion; power is frame-invariant, (Xm)·(X*f) = m·f;
    /// crf(v) = −crm(v)ᵀ, i.e. (v ×ₘ m)·f = −m·(v ×_f f); X*·I·X⁻¹ applied to Xm equals X*(I m);
    /// kinetic energy ½vᵀIv equals ½m|v_c|² + ½ωᵀI_cω (tolerances: rounding of O(10) flops on
    /// O(1) numbers, bounded by 1e-12 relative to the magnitudes).
    #[test]
    fn algebraic_identities(s in seed()) {
        let mut rng = seeded_rng(s);
        let x = transform(&random_transform(&mut rng));
        let m = motion(&standard_normal_vec(&mut rng, 6));
        let v = motion(&standard_normal_vec(&mut rng, 6));
        let f = force(&standard_normal_vec(&mut rng, 6));
        let back = x.inverse().apply_motion(&x.apply_motion(&m));
        let scale = 1.0 + x.pos.norm();
        for k in 0..6 {
            prop_assert!((back.to_array()[k] - m.to_array()[k]).abs() < 1e-12 * scale * scale);
        }
        let p0 = m.dot(&f);
        let p1 = x.apply_motion(&m).dot(&x.apply_force(&f));
        prop_assert!((p0 - p1).abs() < 1e-12 * scale * scale * 6.0);
        let lhs = v.cross_motion(&m).dot(&f);
        let rhs = -m.dot(&v.cross_force(&f));
        prop_assert!((lhs - rhs).abs() < 1e-12 * 36.0);
        let i = inertia(&random_inertia(&mut rng));
        let a = x.apply_inertia(&i).apply(&x.apply_motion(&m)).to_array();
        let b = x.apply_force(&i.apply(&m)).to_array();
        let mag = 1e-11 * (1.0 + i.rot_inertia.norm() + i.h.norm()) * scale.powi(3);
        for k in 0..6 {
            prop_assert!((a[k] - b[k]).abs() < mag, "X*IX⁻¹ mismatch {} vs {}", a[k], b[k]);
        }
        // Kinetic energy about the origin vs about the centre of mass.
        let mass: f64 = rng.random_range(0.1..3.0);
        let c = Vector3::from_column_slice(&standard_normal_vec(&mut rng, 3));
        let am = Matrix3::from_column_slice(&standard_normal_vec(&mut rng, 9));
        let ic = am * am.transpose();
        let io = SpatialInertia::from_mass_com_inertia(mass, &c, &ic);
        let e0 = 0.5 * v.dot(&io.apply(&v));
        let vc = v.lin + v.ang.cross(&c);
        let e1 = 0.5 * mass * vc.dot(&vc) + 0.5 * v.ang.dot(&(ic * v.ang));
        prop_assert!((e0 - e1).abs() < 1e-12 * (1.0 + e0.abs() + ic.norm() * v.ang.norm_squared()) * (1.0 + c.norm_squared()) * 10.0);
    }
}
