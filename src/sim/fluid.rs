//! Fluid forces: MuJoCo's inertia-box model (`mj_inertiaBoxFluidModel` in MuJoCo's
//! engine_passive.c; MuJoCo documentation, "Computation → Fluid forces → Inertia model"), the
//! default when no geom sets `fluidshape="ellipsoid"` (which the loader refuses).
//!
//! Each link with mass m > `mjMINVAL` = 1e-15 kg is replaced by the box with its mass and
//! principal moments I₀, I₁, I₂ (frame E, columns in the link frame): box side
//! bᵢ = √(max(mjMINVAL, Iⱼ + I_k − Iᵢ)/m · 6). With ω and v the link's angular velocity and its
//! COM's velocity minus the wind, both in the principal frame, the local torque and force are
//!
//!   t = −π d³ μ ω − ρ/64 · (b₀(b₁⁴ + b₂⁴)|ω₀|ω₀, b₁(b₀⁴ + b₂⁴)|ω₁|ω₁, b₂(b₀⁴ + b₁⁴)|ω₂|ω₂),
//!   f = −3π d μ v − ρ/2 · (b₁b₂|v₀|v₀, b₀b₂|v₁|v₁, b₀b₁|v₂|v₂),
//!
//! d = (b₀ + b₁ + b₂)/3, μ = `viscosity` (Pa·s), ρ = `density` (kg/m³), applied at the COM and
//! mapped to generalised forces by Jᵀ (MuJoCo's `mj_applyFT`). It is C¹ in (q, q̇) (|x|x has
//! derivative 2|x|), so its adjoint [`add_fluid_forces_vjp`] is exact everywhere.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::kinematics::{add_link_wrenches, add_link_wrenches_vjp, subtree_wrenches, Kinematics};
use super::model::{Link, Model};
use crate::scalar::{c, Real};
use crate::spatial::{Force, Motion, Transform};

/// MuJoCo's `mjMINVAL`: masses below it get no fluid force; box sides use it as a floor.
pub const MJ_MINVAL: f64 = 1e-15;

/// The medium of MuJoCo's `<option density viscosity wind>`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Medium {
    /// ρ (kg/m³).
    pub density: f64,
    /// μ (Pa·s).
    pub viscosity: f64,
    /// Wind velocity (m/s, world frame).
    pub wind: Vector3<f64>,
}

impl Medium {
    /// Whether MuJoCo applies fluid forces (density or viscosity positive; wind alone acts on
    /// nothing).
    pub fn is_active(&self) -> bool {
        self.density > 0.0 || self.viscosity > 0.0
    }
}

/// A link's equivalent box: principal axes E (columns, link frame) and sides b (m).
#[derive(Clone, Copy, Debug)]
struct InertiaBox {
    axes: Matrix3<f64>,
    sides: [f64; 3],
}

/// The box of `link` (module docs), or `None` for a massless link.
fn inertia_box(link: &Link) -> Option<InertiaBox> {
    let m = link.inertia.mass;
    if m < MJ_MINVAL {
        return None;
    }
    let eig = SymmetricEigen::new(link.inertia.inertia);
    let i = eig.eigenvalues;
    let side = |a: usize, b: usize, k: usize| (MJ_MINVAL.max(i[a] + i[b] - i[k]) / m * 6.0).sqrt();
    Some(InertiaBox { axes: eig.eigenvectors, sides: [side(1, 2, 0), side(0, 2, 1), side(0, 1, 2)] })
}

/// The per-axis coefficients of the local torque and force, t_j = −(a_j + k_j|ω_j|)ω_j and
/// f_j = −(a'_j + k'_j|v_j|)v_j: (a, k) for the torque, (a', k') for the force.
fn coefficients(medium: &Medium, b: &[f64; 3]) -> ([f64; 3], [f64; 3], [f64; 3], [f64; 3]) {
    let (rho, mu) = (medium.density, medium.viscosity);
    let d = (b[0] + b[1] + b[2]) / 3.0;
    let pi = std::f64::consts::PI;
    let ang_visc = pi * d * d * d * mu;
    let lin_visc = 3.0 * pi * d * mu;
    let p4 = |x: f64| x * x * x * x;
    let ang_drag = [
        rho * b[0] * (p4(b[1]) + p4(b[2])) / 64.0,
        rho * b[1] * (p4(b[0]) + p4(b[2])) / 64.0,
        rho * b[2] * (p4(b[0]) + p4(b[1])) / 64.0,
    ];
    let lin_drag = [0.5 * rho * b[1] * b[2], 0.5 * rho * b[0] * b[2], 0.5 * rho * b[0] * b[1]];
    ([ang_visc; 3], ang_drag, [lin_visc; 3], lin_drag)
}

fn m3<T: Real>(m: &Matrix3<f64>) -> Matrix3<T> {
    m.map(c)
}

fn v3<T: Real>(v: &Vector3<f64>) -> Vector3<T> {
    v.map(c)
}

/// A link's motion as the drag laws see it (module docs), at pose X and twist V (world frame).
struct LocalMotion<T: Real> {
    /// The COM c (m, world frame).
    com: Vector3<T>,
    /// The principal axes R = R_X E (columns, world frame).
    r: Matrix3<T>,
    /// The angular velocity ω (rad/s, world frame).
    w: Vector3<T>,
    /// The COM's velocity minus the wind, v₀ + ω × c − wind (m/s, world frame).
    vc: Vector3<T>,
    /// Rᵀω: the angular velocity in the principal frame, which the torque law acts on.
    lw: Vector3<T>,
    /// Rᵀ(v₀ + ω × c − wind): the COM's velocity in the medium, principal frame (force law).
    lv: Vector3<T>,
}

fn local_motion<T: Real>(link: &Link, bx: &InertiaBox, medium: &Medium, pose: &Transform<T>, twist: &Motion<T>) -> LocalMotion<T> {
    let com = pose.pos + pose.rot * v3::<T>(&link.inertia.com);
    let r = pose.rot * m3::<T>(&bx.axes);
    let w = twist.ang;
    let vc = twist.lin + w.cross(&com) - v3::<T>(&medium.wind);
    let (lw, lv) = (r.transpose() * w, r.transpose() * vc);
    LocalMotion { com, r, w, vc, lw, lv }
}

/// The pieces on which the fluid force is a polynomial in (q, q̇): for every link with an
/// inertia box, the signs (−1, 0 or 1) of the six principal-frame components of ω and of
/// v₀ + ω × c − wind, where the |x|x drag terms change law. Across a sign change the force is
/// only C¹, so a finite-difference oracle keeps its stencil inside one piece. Empty when the
/// medium is inactive.
pub fn drag_regimes(model: &Model, kin: &Kinematics<f64>, cvel: &[Motion<f64>]) -> Vec<i8> {
    let medium = &model.medium;
    if !medium.is_active() {
        return Vec::new();
    }
    let sign = |x: f64| if x > 0.0 { 1 } else if x < 0.0 { -1 } else { 0 };
    let mut out = Vec::new();
    for (i, link) in model.links.iter().enumerate() {
        if let Some(bx) = inertia_box(link) {
            let m = local_motion(link, &bx, medium, &kin.pose[i], &cvel[i]);
            out.extend(m.lw.iter().chain(m.lv.iter()).map(|&x| sign(x)));
        }
    }
    out
}

/// The fluid wrench on one link (world frame, about the world origin) at pose X and twist V.
fn link_wrench<T: Real>(link: &Link, bx: &InertiaBox, medium: &Medium, pose: &Transform<T>, twist: &Motion<T>) -> Force<T> {
    let LocalMotion { com, r, lw, lv, .. } = local_motion(link, bx, medium, pose, twist);
    let (a, k, a2, k2) = coefficients(medium, &bx.sides);
    let lt = Vector3::from_fn(|j, _| -(c::<T>(a[j]) + c::<T>(k[j]) * lw[j].abs()) * lw[j]);
    let lf = Vector3::from_fn(|j, _| -(c::<T>(a2[j]) + c::<T>(k2[j]) * lv[j].abs()) * lv[j]);
    let (t, f) = (r * lt, r * lf);
    Force { ang: t + com.cross(&f), lin: f }
}

/// Adds the fluid forces' generalised force Σᵢ Jᵢᵀ Fᵢ (module docs) into `qfrc` (N, N·m), from
/// the link poses `kin.pose`, motion subspaces `kin.subspace` and twists `cvel` (world frame).
/// Nothing when the medium is inactive.
pub fn add_fluid_forces<T: Real>(model: &Model, kin: &Kinematics<T>, cvel: &[Motion<T>], qfrc: &mut [T]) {
    let medium = &model.medium;
    if !medium.is_active() {
        return;
    }
    let mut subtree = vec![Force::zero(); model.links.len()];
    for (i, link) in model.links.iter().enumerate() {
        if let Some(bx) = inertia_box(link) {
            subtree[i] = link_wrench(link, &bx, medium, &kin.pose[i], &cvel[i]);
        }
    }
    add_link_wrenches(model, kin, &mut subtree, qfrc);
}

/// Adjoint of [`add_fluid_forces`]: with τ̄ = `qfrc_bar`, adds the cotangents of the link
/// poses (`pose_bar`: R̄ any 3×3, p̄), of the subspaces (`subspace_bar`) and of the twists
/// (`cvel_bar`). `kin` and `cvel` are the forward's.
pub fn add_fluid_forces_vjp(
    model: &Model,
    kin: &Kinematics<f64>,
    cvel: &[Motion<f64>],
    qfrc_bar: &[f64],
    pose_bar: &mut [Transform<f64>],
    subspace_bar: &mut [Motion<f64>],
    cvel_bar: &mut [Motion<f64>],
) {
    let medium = &model.medium;
    if !medium.is_active() {
        return;
    }
    let n = model.links.len();
    let boxes: Vec<Option<InertiaBox>> = model.links.iter().map(inertia_box).collect();
    // Forward again: the subtree sums F_sub,i.
    let mut subtree = vec![Force::zero(); n];
    for (i, link) in model.links.iter().enumerate() {
        if let Some(bx) = &boxes[i] {
            subtree[i] = link_wrench(link, bx, medium, &kin.pose[i], &cvel[i]);
        }
    }
    subtree_wrenches(model, &mut subtree);
    let wrench_bar = add_link_wrenches_vjp(model, kin, &subtree, qfrc_bar, subspace_bar);
    for (i, link) in model.links.iter().enumerate() {
        if let Some(bx) = &boxes[i] {
            let (x_bar, v_bar) = link_wrench_vjp(link, bx, medium, &kin.pose[i], &cvel[i], &wrench_bar[i]);
            pose_bar[i].accumulate(&x_bar);
            cvel_bar[i] += v_bar;
        }
    }
}

/// Adjoint of [`link_wrench`]: returns (X̄, V̄) for the wrench cotangent F̄.
fn link_wrench_vjp(link: &Link, bx: &InertiaBox, medium: &Medium, pose: &Transform<f64>, twist: &Motion<f64>, fb: &Force<f64>) -> (Transform<f64>, Motion<f64>) {
    let com_local = link.inertia.com;
    let LocalMotion { com, r, w, vc, lw, lv } = local_motion(link, bx, medium, pose, twist);
    let (a, k, a2, k2) = coefficients(medium, &bx.sides);
    let lt = Vector3::from_fn(|j, _| -(a[j] + k[j] * lw[j].abs()) * lw[j]);
    let lf = Vector3::from_fn(|j, _| -(a2[j] + k2[j] * lv[j].abs()) * lv[j]);
    let f = r * lf;
    // F = (t + c × f, f).
    let t_bar = fb.ang;
    let f_bar = fb.lin + fb.ang.cross(&com);
    let mut com_bar = f.cross(&fb.ang);
    // t = R lt, f = R lf.
    let mut r_bar = t_bar * lt.transpose() + f_bar * lf.transpose();
    let (lt_bar, lf_bar) = (r.transpose() * t_bar, r.transpose() * f_bar);
    // Elementwise: ∂t_j/∂ω_j = −(a_j + 2k_j|ω_j|).
    let lw_bar = Vector3::from_fn(|j, _| -(a[j] + 2.0 * k[j] * lw[j].abs()) * lt_bar[j]);
    let lv_bar = Vector3::from_fn(|j, _| -(a2[j] + 2.0 * k2[j] * lv[j].abs()) * lf_bar[j]);
    // lw = Rᵀω, lv = Rᵀ u with u = v₀ + ω × c − wind.
    let mut w_bar = r * lw_bar;
    let u_bar = r * lv_bar;
    r_bar += w * lw_bar.transpose() + vc * lv_bar.transpose();
    w_bar += com.cross(&u_bar);
    com_bar += u_bar.cross(&w);
    // c = p + R_l com_local, R = R_l E.
    let pose_bar = Transform { rot: com_bar * com_local.transpose() + r_bar * bx.axes.transpose(), pos: com_bar };
    (pose_bar, Motion { ang: w_bar, lin: u_bar })
}
