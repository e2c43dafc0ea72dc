//! Via-point paths: a polyline through points fixed on links (or on the world), the geometry
//! that muscles (`sim::muscle`, dflex's `compute_muscle_force` in `dflex/adjoint.py`) and
//! spatial tendons without wrapping (`sim::tendon`, MuJoCo's `mj_tendon` in
//! engine_core_smooth.c) share.
//!
//! A path's points P₀ … P_{n−1} have world positions P_k = X_{link_k}·local_k (m) and
//! velocities Ṗ_k = v₀ + ω × P_k (m/s) from their links' poses and twists ([`path_points`]; a
//! point on the world stays at `local` and has Ṗ = 0). Its length and rate are
//!
//!   L = Σ|P_{k+1} − P_k|,   L̇ = Σ û_k·(Ṗ_{k+1} − Ṗ_k),   û_k = (P_{k+1} − P_k)/|P_{k+1} − P_k|
//!
//! ([`path_length_and_speed`]). A tension T (N, ≥ 0 pulls the points together) acts along each
//! segment whose two points lie on **different** links as an equal and opposite pair
//! ([`path_point_forces`]):
//!
//!   F_k += T·û_k at P_k,   F_{k+1} −= T·û_k at P_{k+1}.
//!
//! Same-link segments produce no force (their pair would cancel within the link) but count in
//! L, as in MuJoCo's `mj_tendon` (moments only "if consecutive points are in different
//! bodies"). Each point force is the spatial force (P×F, F) on its link ([`add_point_wrenches`]),
//! so the generalised force is τ = −T·Jᵀ with J = ∂L/∂q the path's Jacobian (MuJoCo's
//! `ten_J`): the virtual work of the pairs is −T·δL.
//!
//! Every per-point quantity has an `_into` form that writes into a caller's buffer, so that the
//! muscle stage, which walks every muscle's path twice per substep, allocates nothing
//! ([`PathWork`]); the plain forms return fresh vectors for one-off callers.
//!
//! A zero-length segment has û = 0 (the reference's `normalize(0) = 0`; MuJoCo's
//! `mju_normalize3` gives (1, 0, 0) instead); its length has no derivative there, so paths
//! must keep consecutive points apart.

use nalgebra::Vector3;

use crate::scalar::{c, select_zero, Lane};
use crate::sim::contact::{point_force_wrench, point_force_wrench_vjp, point_velocity, point_velocity_vjp};
use crate::sim::model::ViaPoint;
use crate::spatial::{zero3, Force, Motion, Transform};

/// A point of a path: the link it is fixed on and its position there.
pub trait PathPoint {
    /// The link (index into the model's links), or `None` for a point fixed in the world.
    fn link(&self) -> Option<usize>;
    /// The position in the link frame, or in the world frame for a world point (m).
    fn local(&self) -> &Vector3<f64>;
}

impl PathPoint for ViaPoint {
    fn link(&self) -> Option<usize> {
        Some(self.link)
    }
    fn local(&self) -> &Vector3<f64> {
        &self.local
    }
}

/// Segment k of a path, from P_k to P_{k+1}.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment<T> {
    /// û_k = (P_{k+1} − P_k)/|P_{k+1} − P_k|, zero for a zero-length segment (lane by lane).
    pub unit: Vector3<T>,
    /// |P_{k+1} − P_k| (m).
    pub length: T,
}

/// Segment k of the path through `points`.
#[inline(always)]
fn segment<T: Lane>(points: &[Vector3<T>], k: usize) -> Segment<T> {
    let delta = points[k + 1] - points[k];
    let length = delta.norm();
    let degenerate = length.simd_eq(T::zero());
    Segment { unit: (delta / length).map(|x| select_zero(degenerate, x)), length }
}

/// The segments of the path through `points` into `out` (refilled, its capacity reused): one
/// square root and three divisions per segment, which the length, the forces and their adjoints
/// then share.
pub fn path_segments_into<T: Lane>(points: &[Vector3<T>], out: &mut Vec<Segment<T>>) {
    out.clear();
    out.extend((0..points.len().saturating_sub(1)).map(|k| segment(points, k)));
}

/// [`path_segments_into`] into a fresh vector.
pub fn path_segments<T: Lane>(points: &[Vector3<T>]) -> Vec<Segment<T>> {
    let mut out = Vec::new();
    path_segments_into(points, &mut out);
    out
}

/// `v` emptied and refilled with `n` zero vectors, keeping its capacity.
fn zeroed<T: Lane>(v: &mut Vec<Vector3<T>>, n: usize) {
    v.clear();
    v.resize(n, zero3());
}

/// Reusable buffers for one path at a time: its points' world positions P, velocities Ṗ,
/// segments and forces F (the muscle stage's forward, [`crate::sim::muscle::muscle_wrenches`]).
#[derive(Clone, Debug)]
pub struct PathWork<T: Lane> {
    /// P_k (m).
    pub points: Vec<Vector3<T>>,
    /// Ṗ_k (m/s); left empty by the muscle stage of a speed-independent model
    /// ([`crate::sim::muscle::MuscleModel::SPEED_DEPENDENT`]).
    pub velocities: Vec<Vector3<T>>,
    /// Segment k, P_k to P_{k+1} ([`path_segments_into`]).
    pub segments: Vec<Segment<T>>,
    /// F_k (N).
    pub forces: Vec<Vector3<T>>,
}

impl<T: Lane> Default for PathWork<T> {
    fn default() -> Self {
        PathWork { points: Vec::new(), velocities: Vec::new(), segments: Vec::new(), forces: Vec::new() }
    }
}

/// Reusable buffers for one path's adjoint: the point cotangents P̄ and F̄ of the wrenches'
/// adjoint, and the geometry's (P̄, Ṗ̄).
#[derive(Clone, Debug)]
pub struct PathWorkBar<T: Lane = f64> {
    /// P̄ from the point wrenches.
    pub points_bar: Vec<Vector3<T>>,
    /// F̄ from the point wrenches.
    pub forces_bar: Vec<Vector3<T>>,
    /// (P̄, Ṗ̄) from the forces' and length's geometry.
    pub geometry: PathBar<T>,
}

impl<T: Lane> Default for PathWorkBar<T> {
    fn default() -> Self {
        PathWorkBar { points_bar: Vec::new(), forces_bar: Vec::new(), geometry: PathBar::default() }
    }
}

/// Whether segment k joins two different links (module docs).
fn crosses_links<P: PathPoint>(path: &[P], k: usize) -> bool {
    path[k].link() != path[k + 1].link()
}

/// The path length L = Σ|P_{k+1} − P_k| (m) and its rate L̇ = Σ û_k·(Ṗ_{k+1} − Ṗ_k) (m/s).
pub fn path_length_and_speed<T: Lane>(points: &[Vector3<T>], velocities: &[Vector3<T>]) -> (T, T) {
    assert_eq!(points.len(), velocities.len(), "path_length_and_speed: one velocity per via point");
    segments_length_and_speed((0..points.len().saturating_sub(1)).map(|k| segment(points, k)), velocities)
}

/// The path length L = Σ|P_{k+1} − P_k| (m) from its segments, in order (the length half of
/// [`segments_length_and_speed`], the same sum).
pub fn segments_length<T: Lane>(segments: &[Segment<T>]) -> T {
    let mut length = T::zero();
    for s in segments {
        length += s.length;
    }
    length
}

/// [`path_length_and_speed`] from the path's segments, in order.
pub fn segments_length_and_speed<T: Lane>(segments: impl IntoIterator<Item = Segment<T>>, velocities: &[Vector3<T>]) -> (T, T) {
    let (mut length, mut speed) = (T::zero(), T::zero());
    for (k, s) in segments.into_iter().enumerate() {
        length += s.length;
        speed += s.unit.dot(&(velocities[k + 1] - velocities[k]));
    }
    (length, speed)
}

/// The world-frame force (N) at each point of a path under tension T (N; module docs), given the
/// points' world positions in path order.
pub fn path_point_forces<T: Lane, P: PathPoint>(path: &[P], points: &[Vector3<T>], tension: T) -> Vec<Vector3<T>> {
    let mut forces = Vec::new();
    path_point_forces_into(path, &path_segments(points), tension, &mut forces);
    forces
}

/// [`path_point_forces`] from the path's segments, into `forces` (refilled, its capacity
/// reused).
pub fn path_point_forces_into<T: Lane, P: PathPoint>(path: &[P], segments: &[Segment<T>], tension: T, forces: &mut Vec<Vector3<T>>) {
    zeroed(forces, path.len());
    for (k, s) in segments.iter().enumerate() {
        if crosses_links(path, k) {
            let pull = s.unit * tension;
            forces[k] += pull;
            forces[k + 1] -= pull;
        }
    }
}

/// The tension's cotangent from the point forces' F̄ (adjoint of [`path_point_forces`] in T),
/// from the path's segments: T̄ = Σ_{crossing k} û_k·(F̄_k − F̄_{k+1}).
pub fn path_tension_bar<T: Lane, P: PathPoint>(path: &[P], segments: &[Segment<T>], forces_bar: &[Vector3<T>]) -> T {
    let mut tension_bar = T::zero();
    for (k, s) in segments.iter().enumerate().filter(|&(k, _)| crosses_links(path, k)) {
        tension_bar += s.unit.dot(&(forces_bar[k] - forces_bar[k + 1]));
    }
    tension_bar
}

/// The cotangents of a path's point positions and velocities.
#[derive(Clone, Debug, PartialEq)]
pub struct PathBar<T: Lane = f64> {
    /// P̄, per point.
    pub points: Vec<Vector3<T>>,
    /// Ṗ̄, per point.
    pub velocities: Vec<Vector3<T>>,
}

impl<T: Lane> Default for PathBar<T> {
    fn default() -> Self {
        PathBar { points: Vec::new(), velocities: Vec::new() }
    }
}

/// The cotangents the path geometry's adjoint ([`path_point_forces_vjp`]) takes: F̄ per point
/// and the cotangents L̄, L̇̄ of the length and rate.
#[derive(Clone, Copy, Debug)]
pub struct PathCotangents<'a, T: Lane = f64> {
    /// F̄_k, per point.
    pub forces: &'a [Vector3<T>],
    /// L̄.
    pub length: T,
    /// L̇̄, or `None` when nothing downstream used the rate L̇ (a tension independent of it): its
    /// cotangent is then zero by construction, and the adjoint neither reads the velocities nor
    /// writes Ṗ̄.
    pub speed: Option<T>,
}

/// Adjoint of [`path_point_forces`] at tension T and of [`path_length_and_speed`] together,
/// through the geometry: given F̄ per point and the cotangents L̄ and L̇̄ of the length and rate
/// (`cot`; the tension's dependence on them, which the caller's force law gives from
/// [`path_tension_bar`]), writes (P̄, Ṗ̄) into `bar` (refilled, its capacity reused; Ṗ̄ left
/// empty when `cot.speed` is `None`, and `velocities` then unread). Per segment
/// ū_k = 𝟙(crossing)·T·(F̄_k − F̄_{k+1}) + L̇̄·ΔṖ_k and ΔP̄_k = L̄·û_k + (I − û_kû_kᵀ)ū_k/|ΔP_k|,
/// ΔṖ̄_k = L̇̄·û_k, scattered to P_{k+1} (+) and P_k (−). A zero-length segment passes nothing
/// to its points' positions (lane by lane). Takes the path's segments ([`path_segments_into`]).
pub fn path_point_forces_vjp<T: Lane, P: PathPoint>(path: &[P], segments: &[Segment<T>], velocities: &[Vector3<T>], tension: T, cot: PathCotangents<T>, bar: &mut PathBar<T>) {
    let PathCotangents { forces: forces_bar, length: length_bar, speed: speed_bar } = cot;
    let n = path.len();
    zeroed(&mut bar.points, n);
    zeroed(&mut bar.velocities, if speed_bar.is_some() { n } else { 0 });
    for (k, &Segment { unit: u, length: l }) in segments.iter().enumerate() {
        let degenerate = l.simd_eq(T::zero());
        let mut u_bar = match speed_bar {
            Some(speed_bar) => (velocities[k + 1] - velocities[k]) * speed_bar,
            None => zero3(),
        };
        if crosses_links(path, k) {
            u_bar += (forces_bar[k] - forces_bar[k + 1]) * tension;
        }
        let delta_bar = (u * length_bar + (u_bar - u * u.dot(&u_bar)) / l).map(|x| select_zero(degenerate, x));
        bar.points[k + 1] += delta_bar;
        bar.points[k] -= delta_bar;
        if let Some(speed_bar) = speed_bar {
            bar.velocities[k + 1] += u * speed_bar;
            bar.velocities[k] -= u * speed_bar;
        }
    }
}

/// World positions P_k = X_{link_k}·local_k (m) of a path's points, from the link poses (world
/// frame); a world point is at `local`.
pub fn path_positions<T: Lane, P: PathPoint>(path: &[P], pose: &[Transform<T>]) -> Vec<Vector3<T>> {
    let mut points = Vec::new();
    path_positions_into(path, pose, &mut points);
    points
}

/// [`path_positions`] into `points` (refilled, its capacity reused).
pub fn path_positions_into<T: Lane, P: PathPoint>(path: &[P], pose: &[Transform<T>], points: &mut Vec<Vector3<T>>) {
    points.clear();
    points.extend(path.iter().map(|v| match v.link() {
        Some(link) => pose[link].transform_point(&v.local().map(c)),
        None => v.local().map(c),
    }));
}

/// World positions ([`path_positions`]) and velocities Ṗ_k = [`point_velocity`] (m/s) of a
/// path's points, from the link poses and twists (world frame about the world origin); a world
/// point is at rest.
pub fn path_points<T: Lane, P: PathPoint>(path: &[P], pose: &[Transform<T>], twist: &[Motion<T>]) -> (Vec<Vector3<T>>, Vec<Vector3<T>>) {
    let mut work = PathWork::default();
    path_points_into(path, pose, twist, &mut work);
    (work.points, work.velocities)
}

/// [`path_points`] into `work.points` and `work.velocities` (refilled, their capacity reused).
pub fn path_points_into<T: Lane, P: PathPoint>(path: &[P], pose: &[Transform<T>], twist: &[Motion<T>], work: &mut PathWork<T>) {
    path_positions_into(path, pose, &mut work.points);
    work.velocities.clear();
    work.velocities.extend(path.iter().zip(&work.points).map(|(v, p)| v.link().map_or_else(Vector3::zeros, |link| point_velocity(&twist[link], p))));
}

/// Adjoint of [`path_positions`]: given P̄ per point, adds X̄ into `pose_bar` (world points
/// have none).
pub fn path_positions_vjp<T: Lane, P: PathPoint>(path: &[P], pose: &[Transform<T>], points_bar: &[Vector3<T>], pose_bar: &mut [Transform<T>]) {
    for (via, pb) in path.iter().zip(points_bar) {
        if let Some(link) = via.link() {
            pose_bar[link].accumulate(&pose[link].transform_point_vjp(&via.local().map(c), pb).0);
        }
    }
}

/// Adjoint of [`path_points`]: given P̄ and Ṗ̄ per point (`bar`), adds X̄ into `pose_bar` and
/// v̄ into `twist_bar` (world points have none).
pub fn path_points_vjp<T: Lane, P: PathPoint>(
    path: &[P],
    pose: &[Transform<T>],
    twist: &[Motion<T>],
    points: &[Vector3<T>],
    bar: &PathBar<T>,
    pose_bar: &mut [Transform<T>],
    twist_bar: &mut [Motion<T>],
) {
    for (k, via) in path.iter().enumerate() {
        if let Some(link) = via.link() {
            let total = bar.points[k] + point_velocity_vjp(&twist[link], &points[k], &bar.velocities[k], &mut twist_bar[link]);
            pose_bar[link].accumulate(&pose[link].transform_point_vjp(&via.local().map(c), &total).0);
        }
    }
}

/// Adds each point force F_k at P_k as the spatial force (P_k × F_k, F_k) (N·m, N; world frame
/// about the world origin) on its link into `wrenches` (per link); world points' forces act on
/// nothing.
pub fn add_point_wrenches<T: Lane, P: PathPoint>(path: &[P], points: &[Vector3<T>], forces: &[Vector3<T>], wrenches: &mut [Force<T>]) {
    for ((via, p), f) in path.iter().zip(points).zip(forces) {
        if let Some(link) = via.link() {
            let (ang, lin) = point_force_wrench(p, f);
            wrenches[link] += Force::new(ang, lin);
        }
    }
}

/// Adjoint of [`add_point_wrenches`]: given the wrenches' cotangents per link, returns
/// (P̄, F̄) per point (zero for world points).
pub fn add_point_wrenches_vjp<P: PathPoint>(
    path: &[P],
    points: &[Vector3<f64>],
    forces: &[Vector3<f64>],
    wrenches_bar: &[Force<f64>],
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let (mut p_bar, mut f_bar) = (Vec::new(), Vec::new());
    add_point_wrenches_vjp_into(path, points, forces, wrenches_bar, &mut p_bar, &mut f_bar);
    (p_bar, f_bar)
}

/// [`add_point_wrenches_vjp`] into `p_bar` and `f_bar` (refilled, their capacity reused).
pub fn add_point_wrenches_vjp_into<T: Lane, P: PathPoint>(
    path: &[P],
    points: &[Vector3<T>],
    forces: &[Vector3<T>],
    wrenches_bar: &[Force<T>],
    p_bar: &mut Vec<Vector3<T>>,
    f_bar: &mut Vec<Vector3<T>>,
) {
    p_bar.clear();
    f_bar.clear();
    for ((via, p), f) in path.iter().zip(points).zip(forces) {
        let (pb, fbi) = match via.link() {
            Some(link) => {
                let fb = &wrenches_bar[link];
                point_force_wrench_vjp(p, f, &fb.ang, &fb.lin)
            }
            None => (zero3(), zero3()),
        };
        p_bar.push(pb);
        f_bar.push(fbi);
    }
}
