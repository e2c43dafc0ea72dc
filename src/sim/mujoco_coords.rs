//! MuJoCo's generalised coordinates and ours: the maps between them, and the dynamics
//! (mass matrix, bias forces, accelerations) carried across (used by `shac probe dynamics` and
//! the MuJoCo fixture tests).
//!
//! Positions coincide: MuJoCo's `qpos` has the same layout as our q (free: position, then the
//! quaternion (w, x, y, z); ball: the quaternion; hinge, slide: the scalar). Velocities differ
//! for ball and free joints (our convention: `sim::kinematics`):
//!
//! | joint | MuJoCo `qvel` | ours q̇ | qvel = T(q)·q̇ |
//! |---|---|---|---|
//! | ball | ω in the child frame | ω in the parent-joint frame | ω_c = Rᵀω |
//! | free | (ṗ world, ω body) | (ω, v₀) world twist, v₀ at the origin | ṗ = v₀ − \[p\]×ω, ω_b = Rᵀω |
//!
//! R = R(quat/‖quat‖), p the free joint's position (for a free joint below the root, both in its
//! anchor frame, which MuJoCo never has). T is block-diagonal over joints. With qvel = T q̇ the
//! equations of motion H q̈ + c = τ carry over as (Lagrangian coordinate change)
//!
//! H_mj = T⁻ᵀ H T⁻¹,  c_mj = T⁻ᵀ c − H_mj·(Ṫq̇),  qacc = T q̈ + Ṫq̇,
//!
//! where Ṫq̇ = (ω × ṗ, 0) for a free joint and 0 otherwise (d(Rᵀ)/dt·ω = −\[ω_b\]×ω_b = 0).

use nalgebra::{DMatrix, DVector, Matrix3, Quaternion, UnitQuaternion, Vector3};

use super::model::{JointType, Model};
use super::state::{check_len, StateError};

fn rotation(q: &[f64], s: usize) -> Matrix3<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[s], q[s + 1], q[s + 2], q[s + 3])).to_rotation_matrix().into_inner()
}

fn vec3(x: &[f64], s: usize) -> Vector3<f64> {
    Vector3::new(x[s], x[s + 1], x[s + 2])
}

/// T(q) (nv × nv): MuJoCo's `qvel` = T·q̇ ours (module table). Errors on a wrong length of q.
pub fn velocity_map(model: &Model, q: &[f64]) -> Result<DMatrix<f64>, StateError> {
    check_len("qpos", model.nq, q.len())?;
    let mut t = DMatrix::identity(model.nv, model.nv);
    for link in &model.links {
        let (s, v) = (link.joint.q_start, link.joint.v_start);
        match link.joint.kind {
            JointType::Ball => t.view_mut((v, v), (3, 3)).copy_from(&rotation(q, s).transpose()),
            JointType::Free => {
                t.view_mut((v, v), (3, 3)).copy_from(&(-vec3(q, s).cross_matrix()));
                t.view_mut((v, v + 3), (3, 3)).copy_from(&Matrix3::identity());
                t.view_mut((v + 3, v), (3, 3)).copy_from(&rotation(q, s + 3).transpose());
                t.view_mut((v + 3, v + 3), (3, 3)).fill(0.0);
            }
            _ => {}
        }
    }
    Ok(t)
}

/// T(q)⁻¹ (nv × nv), in closed form: ball ω = R ω_c; free ω = R ω_b, v₀ = ṗ + \[p\]×ω.
pub fn velocity_map_inverse(model: &Model, q: &[f64]) -> Result<DMatrix<f64>, StateError> {
    check_len("qpos", model.nq, q.len())?;
    let mut t = DMatrix::identity(model.nv, model.nv);
    for link in &model.links {
        let (s, v) = (link.joint.q_start, link.joint.v_start);
        match link.joint.kind {
            JointType::Ball => t.view_mut((v, v), (3, 3)).copy_from(&rotation(q, s)),
            JointType::Free => {
                let r = rotation(q, s + 3);
                t.view_mut((v, v), (3, 3)).fill(0.0);
                t.view_mut((v, v + 3), (3, 3)).copy_from(&r);
                t.view_mut((v + 3, v), (3, 3)).copy_from(&Matrix3::identity());
                t.view_mut((v + 3, v + 3), (3, 3)).copy_from(&(vec3(q, s).cross_matrix() * r));
            }
            _ => {}
        }
    }
    Ok(t)
}

/// Ṫ(q, q̇)·q̇ (nv): (ω × ṗ, 0) on a free joint's dofs, 0 elsewhere (module docs).
pub fn velocity_map_rate(model: &Model, q: &[f64], qd: &[f64]) -> Result<DVector<f64>, StateError> {
    check_len("qpos", model.nq, q.len())?;
    check_len("qvel", model.nv, qd.len())?;
    let mut out = DVector::zeros(model.nv);
    for link in &model.links {
        let (s, v) = (link.joint.q_start, link.joint.v_start);
        if link.joint.kind == JointType::Free {
            let (p, w, v0) = (vec3(q, s), vec3(qd, v), vec3(qd, v + 3));
            out.rows_mut(v, 3).copy_from(&w.cross(&(v0 + w.cross(&p))));
        }
    }
    Ok(out)
}

/// Our q̇ from MuJoCo's `qvel` at q: T⁻¹·qvel.
pub fn velocity_from_mujoco(model: &Model, q: &[f64], qvel: &[f64]) -> Result<Vec<f64>, StateError> {
    check_len("qvel", model.nv, qvel.len())?;
    Ok((velocity_map_inverse(model, q)? * DVector::from_column_slice(qvel)).as_slice().to_vec())
}

/// MuJoCo's `qvel` from our q̇ at q: T·q̇.
pub fn velocity_to_mujoco(model: &Model, q: &[f64], qd: &[f64]) -> Result<Vec<f64>, StateError> {
    check_len("qd", model.nv, qd.len())?;
    Ok((velocity_map(model, q)? * DVector::from_column_slice(qd)).as_slice().to_vec())
}

/// The dynamics in MuJoCo's coordinates (`mj_fullM`, `qfrc_bias`, `qacc`).
#[derive(Clone, Debug, PartialEq)]
pub struct MujocoDynamics {
    /// H_mj (nv × nv), armature included.
    pub mass_matrix: DMatrix<f64>,
    /// c_mj (nv): Coriolis, centrifugal and gravity forces.
    pub bias_forces: DVector<f64>,
    /// qacc (nv).
    pub qacc: DVector<f64>,
    /// `qfrc_passive` (nv): springs, damping, tendon and fluid forces.
    pub passive_forces: DVector<f64>,
}

/// Our (H, c, q̈, τ_passive) at (q, q̇) carried into MuJoCo's coordinates (module docs): forces
/// map as T⁻ᵀ (the power τᵀq̇ is the same in both). `h` is row-major nv × nv.
pub fn dynamics_to_mujoco(model: &Model, q: &[f64], qd: &[f64], h: &[f64], c: &[f64], qdd: &[f64], passive: &[f64]) -> Result<MujocoDynamics, StateError> {
    let nv = model.nv;
    check_len("mass matrix", nv * nv, h.len())?;
    check_len("bias forces", nv, c.len())?;
    check_len("qacc", nv, qdd.len())?;
    check_len("passive forces", nv, passive.len())?;
    let t = velocity_map(model, q)?;
    let ti = velocity_map_inverse(model, q)?;
    let rate = velocity_map_rate(model, q, qd)?;
    let h = DMatrix::from_row_slice(nv, nv, h);
    let mass_matrix = ti.transpose() * h * &ti;
    let bias_forces = ti.transpose() * DVector::from_column_slice(c) - &mass_matrix * &rate;
    let qacc = t * DVector::from_column_slice(qdd) + rate;
    let passive_forces = ti.transpose() * DVector::from_column_slice(passive);
    Ok(MujocoDynamics { mass_matrix, bias_forces, qacc, passive_forces })
}
