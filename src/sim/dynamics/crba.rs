//! The joint-space mass matrix by the composite-rigid-body algorithm (CRBA) in world
//! coordinates (Featherstone 2008, §6.2 and Table 6.2; MuJoCo's `mj_crb`, engine_core_smooth.c),
//! and its adjoint.

use super::data::{ForwardDynamics, ForwardDynamicsBar};
use crate::scalar::{c, Lane};
use crate::sim::model::Model;
use crate::spatial::{Force, SpatialInertia};

/// H(q) + diag(armature) into `data.qm` (row-major nv×nv, both triangles filled), with the
/// composite inertias into `data.crb` (world-frame inertias need no transforms):
///
/// I^c_i = I_i + Σ_{children} I^c_j,  F = I^c_i S_k,  H_kl = H_lk = S_lᵀ F for k and every
/// ancestor dof l of k (`Model::dof_parents`),  H_kk += armature_k (kg·m², kg).
///
/// The other entries are zero (branch-induced sparsity), which the tree factorisation uses.
/// This equals dflex's Jᵀ M J at O(nv·depth) instead of O(n²·nv) cost.
pub fn crb<T: Lane>(model: &Model, data: &mut ForwardDynamics<T>) {
    let nv = model.nv;
    let kin = &data.kinematics;
    let (composite, h) = (&mut data.crb, &mut data.qm);
    composite.copy_from_slice(&kin.inertia);
    for (i, link) in model.links.iter().enumerate().rev() {
        if let Some(p) = link.parent {
            let ic = composite[i];
            composite[p] += ic;
        }
    }
    h.iter_mut().for_each(|x| *x = T::zero());
    for (i, link) in model.links.iter().enumerate() {
        let j = &link.joint;
        for k in j.v_start..j.v_start + j.kind.nv() {
            let f = composite[i].apply(&kin.subspace[k]);
            for &ll in std::iter::once(&k).chain(kin.dof_tree.ancestors(k)) {
                let v = kin.subspace[ll].dot(&f);
                h[k * nv + ll] = v;
                h[ll * nv + k] = v;
            }
            h[k * nv + k] += c(j.armature);
        }
    }
}

/// Adjoint of [`crb`] as a function of H's lower triangle (the convention of
/// `linalg::cholesky`): given H̄ in the lower triangle of `bar.qm` (upper ignored), **adds** S̄
/// and Ī into `bar.kinematics`. For each computed H_kl: S̄_l += H̄_kl F, F̄ += H̄_kl S_l, then
/// (Ī^c_i, S̄_k) += I^cᵀ-adjoint of F = I^c_i S_k; finally Ī_i = Σ over the ancestors-or-self
/// of Ī^c. `data` is the forward's (its `crb` as [`crb`] left it).
pub fn crb_vjp<T: Lane>(model: &Model, data: &ForwardDynamics<T>, bar: &mut ForwardDynamicsBar<T>) {
    let nv = model.nv;
    let (kin, composite) = (&data.kinematics, &data.crb);
    let ForwardDynamicsBar { kinematics: kin_bar, qm: h_bar, crb: cb, .. } = bar;
    for (i, link) in model.links.iter().enumerate() {
        let j = &link.joint;
        let mut ic_bar = SpatialInertia::zero();
        for k in j.v_start..j.v_start + j.kind.nv() {
            let f = composite[i].apply(&kin.subspace[k]);
            let mut f_bar = Force::zero();
            for &ll in std::iter::once(&k).chain(kin.dof_tree.ancestors(k)) {
                let w = h_bar[k * nv + ll];
                kin_bar.subspace[ll] += f.as_cotangent().scale(w);
                f_bar += kin.subspace[ll].as_cotangent().scale(w);
            }
            let (i_bar, s_bar) = composite[i].apply_vjp(&kin.subspace[k], &f_bar);
            ic_bar += i_bar;
            kin_bar.subspace[k] += s_bar;
        }
        cb[i] = ic_bar;
    }
    for (i, link) in model.links.iter().enumerate() {
        if let Some(p) = link.parent {
            let parent_bar = cb[p];
            cb[i] += parent_bar;
        }
        kin_bar.inertia[i] += cb[i];
    }
}
