//! Bias forces by the recursive Newton–Euler algorithm (RNEA) with q̈ = 0, in world
//! coordinates (Featherstone 2008, §5.3 and Table 5.1; MuJoCo's `mj_rne`, engine_core_smooth.c),
//! and its adjoint.

use super::data::{ForwardDynamics, ForwardDynamicsBar};
use crate::scalar::{c, Lane};
use crate::sim::kinematics::{joint_velocity, joint_velocity_vjp};
use crate::sim::model::Model;
use crate::spatial::{zero3, Force, Motion};

/// The base acceleration (0, −g) that puts gravity into the Newton–Euler pass (Featherstone
/// 2008 §5.3): a world frame accelerating upward at −g.
fn base_acceleration<T: Lane>(model: &Model) -> Motion<T> {
    let g = &model.gravity;
    Motion::new(zero3(), nalgebra::Vector3::new(c(-g.x), c(-g.y), c(-g.z)))
}

/// RNEA with q̈ = 0 over the position and velocity stages' data (`kinematics`, `cvel`) and the
/// external wrenches `cfrc_ext`:
///
/// a_i = a_p + v_i ×ₘ (S_i q̇_i),  a_root's parent = (0, −g),
/// f_i = I_i a_i + v_i ×_f (I_i v_i) − f_ext,i,  then from the leaves: f_p += f_i,  c_k = S_kᵀ f_i,
///
/// writing `cacc` (a_i), `cfrc_int` (f_i after the backward pass: the force transmitted across
/// link i's joint) and `qfrc_bias` = C(q, q̇)q̇ + g(q) − Σ Jᵢᵀ f_ext,i (N, N·m).
pub fn rne<T: Lane>(model: &Model, qd: &[T], data: &mut ForwardDynamics<T>) {
    let kin = &data.kinematics;
    let a0 = base_acceleration::<T>(model);
    for (i, link) in model.links.iter().enumerate() {
        let (s, e) = (link.joint.v_start, link.joint.v_start + link.joint.kind.nv());
        let vj = joint_velocity(&kin.subspace[s..e], &qd[s..e]);
        let ap = match link.parent {
            Some(p) => data.cacc[p],
            None => a0,
        };
        let v = data.cvel[i];
        let a = ap + v.cross_motion(&vj);
        data.cacc[i] = a;
        data.cfrc_int[i] = if kin.massless[i] {
            Force::zero() - data.cfrc_ext[i]
        } else {
            let inertia = &kin.inertia[i];
            inertia.apply(&a) + v.cross_force(&inertia.apply(&v)) - data.cfrc_ext[i]
        };
    }
    for (i, link) in model.links.iter().enumerate().rev() {
        let f = data.cfrc_int[i];
        for k in link.joint.v_start..link.joint.v_start + link.joint.kind.nv() {
            data.qfrc_bias[k] = kin.subspace[k].dot(&f);
        }
        if let Some(p) = link.parent {
            data.cfrc_int[p] += f;
        }
    }
}

/// Adjoint of [`rne`]: given c̄ in `bar.qfrc_bias`, **adds** S̄ and Ī into `bar.kinematics`, q̇̄
/// into `bar.qd`, f̄_ext,i = −f̄_i into `bar.cfrc_ext` and the twists' cotangents into
/// `bar.cvel` (pushed through the velocity stage's adjoint with every other consumer's). Sweeps
/// the backward pass's adjoint root-to-leaves, then the acceleration pass's leaves-to-root.
pub fn rne_vjp<T: Lane>(model: &Model, qd: &[T], data: &ForwardDynamics<T>, bar: &mut ForwardDynamicsBar<T>) {
    let kin = &data.kinematics;
    let ForwardDynamicsBar { kinematics: kin_bar, qd: qd_bar, cfrc_ext, cvel: vb, cacc: ab, cfrc_int: fb, qfrc_bias: bias_bar, .. } = bar;
    // Backward pass, adjoint (parents first): f̄_i = f̄_p + Σ c̄_k S_k, S̄_k += c̄_k f_i.
    for (i, link) in model.links.iter().enumerate() {
        let mut f = match link.parent {
            Some(p) => fb[p],
            None => Force::zero(),
        };
        let dofs = link.joint.v_start..link.joint.v_start + link.joint.kind.nv();
        for ((s, sb), &w) in kin.subspace[dofs.clone()].iter().zip(&mut kin_bar.subspace[dofs.clone()]).zip(&bias_bar[dofs]) {
            f += s.as_cotangent().scale(w);
            *sb += data.cfrc_int[i].as_cotangent().scale(w);
        }
        fb[i] = f;
    }
    // Link forces, adjoint: f_i = I a + v ×_f (I v) − f_ext (−f_ext alone on a massless link).
    for i in 0..model.links.len() {
        let (v, a, f) = (&data.cvel[i], &data.cacc[i], &fb[i]);
        if kin.massless[i] {
            ab[i] = Motion::zero();
            cfrc_ext[i] += -*f;
            continue;
        }
        let inertia = &kin.inertia[i];
        let (i_bar_a, a_bar) = inertia.apply_vjp(a, f);
        let (v_bar_cross, h_bar) = Motion::cross_force_vjp(v, &inertia.apply(v), f);
        let (i_bar_v, v_bar_h) = inertia.apply_vjp(v, &h_bar);
        kin_bar.inertia[i] += i_bar_a + i_bar_v;
        ab[i] = a_bar;
        vb[i] += v_bar_cross + v_bar_h;
        cfrc_ext[i] += -*f;
    }
    // Acceleration pass, adjoint (leaves first): a_i = a_p + v_i ×ₘ v_J,i.
    for (i, link) in model.links.iter().enumerate().rev() {
        let (s, nv) = (link.joint.v_start, link.joint.kind.nv());
        let vj = joint_velocity(&kin.subspace[s..s + nv], &qd[s..s + nv]);
        let (v_bar, vj_bar) = Motion::cross_motion_vjp(&data.cvel[i], &vj, &ab[i]);
        vb[i] += v_bar;
        joint_velocity_vjp(&kin.subspace, qd, s, nv, &vj_bar, &mut kin_bar.subspace, qd_bar);
        if let Some(p) = link.parent {
            let a_bar = ab[i];
            ab[p] += a_bar;
        }
    }
}
