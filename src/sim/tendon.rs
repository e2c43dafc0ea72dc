//! Tendons (MuJoCo's `<tendon>`; MuJoCo documentation, "Modeling → Tendons" and "XML Reference
//! → tendon"; `mj_tendon` in engine_core_smooth.c, the tendon spring-dampers of `mj_passive` in
//! engine_passive.c). A tendon has a length L(q) (m, or rad for a fixed tendon of hinges), its
//! rate L̇ = J(q) q̇ with J = ∂L/∂q the tendon Jacobian (MuJoCo's `ten_J`), and one of two paths:
//!
//! - **fixed** ([`TendonPath::Fixed`]): a linear combination of hinge and slide positions,
//!   L = Σᵢ cᵢ qᵢ, so J = c;
//! - **spatial** ([`TendonPath::Spatial`], no wrapping): a polyline through sites fixed on links
//!   or on the world, L = Σ‖p_{k+1} − p_k‖ over consecutive sites in the world frame, the
//!   geometry of a muscle's via-point path (`sim::path`, which also gives L̇ and Jᵀ F).
//!
//! Along it acts a spring-damper with MuJoCo's dead band [L₋, L₊] (`springlength`): the force
//!
//!   F = k (L₊ − L) if L > L₊,  k (L₋ − L) if L < L₋,  0 between;  minus d·L̇,
//!
//! applied as the generalised force τ = Jᵀ F (fixed: τᵢ = cᵢ F; spatial: F < 0 is a tension
//! −F pulling consecutive sites on different links together, `sim::path`). The spring is
//! piecewise linear with kinks at L₋ and L₊ (a single point, C⁰ there, when L₋ = L₊, MuJoCo's
//! default: the length at `qpos_spring`, MuJoCo's `setSpring` in engine_setconst.c).
//!
//! **Limits** (`range`, when `limited`) are penalties like a joint's (`sim::joint`): while L is
//! outside [lower, upper], F gains limit_ke·(bound − L) − limit_kd·L̇, and nothing inside. A
//! loaded model's `limit_ke` and `limit_kd` are 0, as for joints (MuJoCo enforces limits with
//! its constraint solver instead: docs/deviations.md); a task sets them. The branch is chosen
//! on the real part of L, so f64 and dual numbers take the same one; the force is continuous at
//! the bounds, with a kink there.

use nalgebra::Vector3;

use super::kinematics::{add_link_wrenches, add_link_wrenches_vjp, subtree_wrenches, Kinematics};
use super::model::Model;
use super::path::{
    add_point_wrenches, add_point_wrenches_vjp, path_length_and_speed, path_point_forces, path_point_forces_into, path_point_forces_vjp, path_points,
    path_points_vjp, path_positions, path_positions_vjp, path_segments, path_tension_bar, PathBar, PathCotangents, PathPoint,
};
use crate::scalar::{c, re, Real};
use crate::spatial::{Force, Motion, Transform};

/// One tendon.
#[derive(Clone, Debug, PartialEq)]
pub struct Tendon {
    /// Name, from the model file (may be empty).
    pub name: String,
    /// What its length is made of (module docs).
    pub path: TendonPath,
    /// Stiffness k (N/m, or N·m/rad for a tendon of hinges).
    pub stiffness: f64,
    /// Damping d (N·s/m).
    pub damping: f64,
    /// The spring's dead band [L₋, L₊] (MuJoCo's `tendon_lengthspring`).
    pub lengthspring: (f64, f64),
    /// Length limits [lower, upper] (`range`, when `limited`).
    pub range: Option<(f64, f64)>,
    /// Limit penalty stiffness (N/m, or N·m/rad for a tendon of hinges) while L is outside
    /// `range`, as [`crate::sim::model::Joint::limit_ke`]; 0 from the loader.
    pub limit_ke: f64,
    /// Limit penalty damping (N·s/m) while L is outside `range`; 0 from the loader.
    pub limit_kd: f64,
}

/// A tendon's path (module docs).
#[derive(Clone, Debug, PartialEq)]
pub enum TendonPath {
    /// A fixed tendon: (dof, coefficient cᵢ) per joint; hinge and slide joints only, so a dof
    /// is a q index offset: `q_index` is the joint's position coordinate.
    Fixed(Vec<TendonJoint>),
    /// A spatial tendon through these sites, in order (at least two).
    Spatial(Vec<Site>),
}

/// A site of a spatial tendon: a point fixed on a link or on the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Site {
    /// Its name in the model file.
    pub name: String,
    /// The link it is fixed on, or `None` for the world (a static body).
    pub link: Option<usize>,
    /// Its position in the link frame, or in the world frame (m).
    pub local: Vector3<f64>,
}

impl PathPoint for Site {
    fn link(&self) -> Option<usize> {
        self.link
    }
    fn local(&self) -> &Vector3<f64> {
        &self.local
    }
}

/// One term cᵢ qᵢ of a fixed tendon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TendonJoint {
    /// The joint's position coordinate in q.
    pub q_index: usize,
    /// The joint's dof in q̇.
    pub dof: usize,
    /// cᵢ.
    pub coef: f64,
}

impl Tendon {
    /// The length L (module docs): Σ cᵢ qᵢ for a fixed tendon, Σ‖p_{k+1} − p_k‖ for a spatial
    /// one with the sites placed by the link poses `pose` (world frame; unused for a fixed
    /// tendon).
    pub fn length<T: Real>(&self, q: &[T], pose: &[Transform<T>]) -> T {
        match &self.path {
            TendonPath::Fixed(joints) => joints.iter().fold(T::zero(), |acc, j| acc + c::<T>(j.coef) * q[j.q_index]),
            TendonPath::Spatial(sites) => {
                let points = path_positions(sites, pose);
                path_length_and_speed(&points, &vec![Vector3::zeros(); points.len()]).0
            }
        }
    }

    /// The bound a length L violates, if any: `Some(lower)` while L < lower, `Some(upper)`
    /// while L > upper, `None` inside the range or for an unlimited tendon.
    pub fn violated_bound(&self, length: f64) -> Option<f64> {
        crate::sim::joint::range_violation(self.range, length)
    }

    /// Whether the tendon can exert a force (a spring, a damper, or a limit with a penalty).
    fn acts(&self) -> bool {
        self.stiffness != 0.0 || self.damping != 0.0 || (self.range.is_some() && (self.limit_ke != 0.0 || self.limit_kd != 0.0))
    }

    /// The force F(L, L̇) along the tendon: the spring-damper and the limit penalty (module docs).
    pub fn force<T: Real>(&self, length: T, velocity: T) -> T {
        let (lo, hi) = self.lengthspring;
        let k = c::<T>(self.stiffness);
        let spring = if length > c(hi) {
            k * (c::<T>(hi) - length)
        } else if length < c(lo) {
            k * (c::<T>(lo) - length)
        } else {
            T::zero()
        };
        let mut f = spring - c::<T>(self.damping) * velocity;
        if let Some(bound) = self.violated_bound(re(length)) {
            f += c::<T>(self.limit_ke) * (c::<T>(bound) - length) - c::<T>(self.limit_kd) * velocity;
        }
        f
    }

    /// ∂F/∂L (−k outside the dead band, 0 inside; −limit_ke more while a limit is violated) and
    /// ∂F/∂L̇ (−d; −limit_kd more while violated).
    fn force_derivatives(&self, length: f64) -> (f64, f64) {
        let (lo, hi) = self.lengthspring;
        let mut dl = if length > hi || length < lo { -self.stiffness } else { 0.0 };
        let mut dv = -self.damping;
        if self.violated_bound(length).is_some() {
            dl -= self.limit_ke;
            dv -= self.limit_kd;
        }
        (dl, dv)
    }
}

/// Adds every tendon's force (spring-damper and limit penalty) as τ = Jᵀ F (module docs) into
/// `qfrc` (N, N·m): fixed tendons at (q, q̇) directly, spatial ones from the link poses and
/// subspaces `kin` and twists `cvel` (world frame; the position and velocity stages).
pub fn add_tendon_forces<T: Real>(model: &Model, q: &[T], qd: &[T], kin: &Kinematics<T>, cvel: &[Motion<T>], qfrc: &mut [T]) {
    let mut pulls = Vec::new();
    for (i, t) in model.tendons.iter().enumerate().filter(|(_, t)| t.acts()) {
        match &t.path {
            TendonPath::Fixed(joints) => {
                let velocity = joints.iter().fold(T::zero(), |acc, j| acc + c::<T>(j.coef) * qd[j.dof]);
                let f = t.force(t.length(q, &kin.pose), velocity);
                for j in joints {
                    qfrc[j.dof] += c::<T>(j.coef) * f;
                }
            }
            TendonPath::Spatial(sites) => {
                let (points, velocities) = path_points(sites, &kin.pose, cvel);
                let (length, speed) = path_length_and_speed(&points, &velocities);
                pulls.push((i, t.force(length, speed)));
            }
        }
    }
    if !pulls.is_empty() {
        add_spatial_pulls(model, kin, &pulls, qfrc);
    }
}

/// The cotangents [`add_tendon_forces_vjp`] adds into.
pub struct TendonForcesBar<'a> {
    /// q̄ (fixed tendons).
    pub q: &'a mut [f64],
    /// q̇̄ (fixed tendons).
    pub qd: &'a mut [f64],
    /// The link poses' cotangents X̄ (spatial tendons).
    pub pose: &'a mut [Transform<f64>],
    /// The motion subspaces' cotangents S̄ (spatial tendons).
    pub subspace: &'a mut [Motion<f64>],
    /// The link twists' cotangents v̄ (spatial tendons).
    pub cvel: &'a mut [Motion<f64>],
}

/// Adjoint of [`add_tendon_forces`] with τ̄ = `qfrc_bar`; `kin` and `cvel` are the forward's.
/// Fixed: F̄ = Σ cᵢ τ̄ᵢ, q̄ᵢ += cᵢ ∂F/∂L F̄, q̇̄ᵢ += cᵢ ∂F/∂L̇ F̄. Spatial: the link wrenches'
/// cotangents from τ̄ (adding S̄), then F̄ (as for a motor, [`add_spatial_pulls_vjp`]), and L̄ = ∂F/∂L F̄ and
/// L̇̄ = ∂F/∂L̇ F̄ through the path's geometry into X̄ and v̄ (`sim::path`).
pub fn add_tendon_forces_vjp(model: &Model, q: &[f64], kin: &Kinematics<f64>, cvel: &[Motion<f64>], qfrc_bar: &[f64], bar: TendonForcesBar) {
    let mut pulls = Vec::new();
    let mut geometry = Vec::new();
    for (i, t) in model.tendons.iter().enumerate().filter(|(_, t)| t.acts()) {
        match &t.path {
            TendonPath::Fixed(joints) => {
                let f_bar: f64 = joints.iter().map(|j| j.coef * qfrc_bar[j.dof]).sum();
                let (dl, dv) = t.force_derivatives(t.length(q, &kin.pose));
                for j in joints {
                    bar.q[j.q_index] += j.coef * dl * f_bar;
                    bar.qd[j.dof] += j.coef * dv * f_bar;
                }
            }
            TendonPath::Spatial(sites) => {
                let (points, velocities) = path_points(sites, &kin.pose, cvel);
                let (length, speed) = path_length_and_speed(&points, &velocities);
                pulls.push((i, t.force(length, speed)));
                geometry.push((t, sites.as_slice(), points, velocities, length));
            }
        }
    }
    if pulls.is_empty() {
        return;
    }
    let wrench_bar = pulls_wrench_bar(model, kin, &pulls, qfrc_bar, bar.subspace);
    for ((t, sites, points, velocities, length), (_, f)) in geometry.iter().zip(&pulls) {
        let (dl, dv) = t.force_derivatives(*length);
        let law = |force_bar: f64| (dl * force_bar, dv * force_bar);
        let (_, geometry) = pulled_path_vjp(sites, points, velocities, *f, &wrench_bar, law);
        path_points_vjp(sites, &kin.pose, cvel, points, &geometry, bar.pose, bar.cvel);
    }
}

/// Adds the generalised force τ = Jᵀ F (N, N·m) of a force F (N; F < 0 pulls) along each
/// spatial tendon of `pulls` = (tendon index, F) into `qfrc`, the sites placed by the link
/// poses and subspaces `kin`: the point forces of tension −F ([`path_point_forces`]) as link
/// wrenches, mapped by Jᵀ (`sim::kinematics::add_link_wrenches`). Used for the spring-dampers
/// ([`add_tendon_forces`]) and for motors on spatial tendons (F = gear·u, MuJoCo's
/// `actuator_moment` = gear·J; `sim::joint::actuator_forces`). Fixed tendons' entries are
/// skipped.
pub fn add_spatial_pulls<T: Real>(model: &Model, kin: &Kinematics<T>, pulls: &[(usize, T)], qfrc: &mut [T]) {
    let mut wrenches = pull_wrenches(model, kin, pulls);
    add_link_wrenches(model, kin, &mut wrenches, qfrc);
}

/// The spatial entries of `pulls`, with their sites.
fn spatial_pulls<'m, T: Copy>(model: &'m Model, pulls: &[(usize, T)]) -> Vec<(&'m [Site], T)> {
    pulls
        .iter()
        .filter_map(|&(t, f)| match &model.tendons[t].path {
            TendonPath::Spatial(sites) => Some((sites.as_slice(), f)),
            TendonPath::Fixed(_) => None,
        })
        .collect()
}

/// The link wrenches of the spatial entries of `pulls` (per link, world frame about the world
/// origin).
fn pull_wrenches<T: Real>(model: &Model, kin: &Kinematics<T>, pulls: &[(usize, T)]) -> Vec<Force<T>> {
    let mut wrenches = vec![Force::zero(); model.links.len()];
    for (sites, f) in spatial_pulls(model, pulls) {
        let points = path_positions(sites, &kin.pose);
        add_point_wrenches(sites, &points, &path_point_forces(sites, &points, -f), &mut wrenches);
    }
    wrenches
}

/// The link wrenches' cotangents in [`add_spatial_pulls`] from τ̄ = `qfrc_bar`, adding S̄ into
/// `subspace_bar`.
fn pulls_wrench_bar(model: &Model, kin: &Kinematics<f64>, pulls: &[(usize, f64)], qfrc_bar: &[f64], subspace_bar: &mut [Motion<f64>]) -> Vec<Force<f64>> {
    let mut subtree = pull_wrenches(model, kin, pulls);
    subtree_wrenches(model, &mut subtree);
    add_link_wrenches_vjp(model, kin, &subtree, qfrc_bar, subspace_bar)
}

/// Adjoint of [`add_spatial_pulls`] with τ̄ = `qfrc_bar`: returns F̄ per entry of `pulls` (0 for
/// fixed tendons) and adds X̄ into `pose_bar` and S̄ into `subspace_bar`.
pub fn add_spatial_pulls_vjp(
    model: &Model,
    kin: &Kinematics<f64>,
    pulls: &[(usize, f64)],
    qfrc_bar: &[f64],
    pose_bar: &mut [Transform<f64>],
    subspace_bar: &mut [Motion<f64>],
) -> Vec<f64> {
    let wrench_bar = pulls_wrench_bar(model, kin, pulls, qfrc_bar, subspace_bar);
    pulls
        .iter()
        .map(|&(t, f)| match &model.tendons[t].path {
            TendonPath::Fixed(_) => 0.0,
            TendonPath::Spatial(sites) => {
                let points = path_positions(sites, &kin.pose);
                let still = vec![Vector3::zeros(); points.len()];
                let (force_bar, geometry) = pulled_path_vjp(sites, &points, &still, f, &wrench_bar, |_| (0.0, 0.0));
                path_positions_vjp(sites, &kin.pose, &geometry.points, pose_bar);
                force_bar
            }
        })
        .collect()
}

/// One spatial tendon's part of the adjoint of [`add_spatial_pulls`] for its force F, given the
/// link wrenches' cotangents `wrench_bar`: returns F̄ and the cotangents (P̄, Ṗ̄) of its sites'
/// positions and velocities, with `law` giving the cotangents (L̄, L̇̄) of the length and rate
/// that F̄ implies (F's dependence on them: none for a motor).
fn pulled_path_vjp(
    sites: &[Site],
    points: &[Vector3<f64>],
    velocities: &[Vector3<f64>],
    force: f64,
    wrench_bar: &[Force<f64>],
    law: impl FnOnce(f64) -> (f64, f64),
) -> (f64, PathBar) {
    let segments = path_segments(points);
    let mut forces = Vec::new();
    path_point_forces_into(sites, &segments, -force, &mut forces);
    let (p_bar, f_bar) = add_point_wrenches_vjp(sites, points, &forces, wrench_bar);
    let force_bar = -path_tension_bar(sites, &segments, &f_bar);
    let (length_bar, speed_bar) = law(force_bar);
    let mut geometry = PathBar::default();
    path_point_forces_vjp(sites, &segments, velocities, -force, PathCotangents { forces: &f_bar, length: length_bar, speed: Some(speed_bar) }, &mut geometry);
    // P̄ = the wrenches' share + the geometry's.
    for (total, from_wrench) in geometry.points.iter_mut().zip(&p_bar) {
        *total += from_wrench;
    }
    (force_bar, geometry)
}
