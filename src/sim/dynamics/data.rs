//! The substep's workspace, MuJoCo's `mjData` for our stages ([`ForwardDynamics`]), and its
//! cotangent ([`ForwardDynamicsBar`]). Field names follow MuJoCo's (mjdata.h) where the
//! quantity is the same; all spatial quantities are world-frame about the world origin
//! (`sim::kinematics`), where MuJoCo's `c*` fields are about each subtree's centre of mass.

use crate::scalar::Lane;
use crate::sim::kinematics::{Kinematics, KinematicsBar};
use crate::sim::model::Model;
use crate::sim::muscle::TensionAt;
use crate::sim::path::{PathWork, PathWorkBar};
use crate::spatial::{Force, Motion, SpatialInertia};

/// The data of one substep's stages. Allocated once per model with [`ForwardDynamics::new`];
/// every call reuses it. H q̈ = `qfrc_passive` + `qfrc_actuator` + `qfrc_applied` − `qfrc_bias`.
#[derive(Clone, Debug)]
pub struct ForwardDynamics<T: Lane> {
    /// Position stage: anchors, link poses (MuJoCo's xpos/xmat), motion subspace S (cdof) and
    /// world inertias (cinert).
    pub kinematics: Kinematics<T>,
    /// Velocity stage: link twists v_i (MuJoCo's `cvel`), one per link.
    pub cvel: Vec<Motion<T>>,
    /// External wrenches f_ext,i per link (contact, muscles; MuJoCo's `cfrc_ext` with the
    /// opposite sign convention: here a wrench acting **on** the link).
    pub cfrc_ext: Vec<Force<T>>,
    /// Generalised passive force (N, N·m) per dof: joint springs, damping and limits
    /// (`sim::passive`).
    pub qfrc_passive: Vec<T>,
    /// Generalised actuator force gear·u (N, N·m) per dof.
    pub qfrc_actuator: Vec<T>,
    /// Generalised force applied directly by the caller (N, N·m; MuJoCo's `qfrc_applied`):
    /// [`forward_dynamics`](super::forward_dynamics)'s τ; zero in the simulator's substep.
    pub qfrc_applied: Vec<T>,
    /// RNEA: link accelerations with q̈ = 0, gravity as a base acceleration −g (`cacc`).
    pub cacc: Vec<Motion<T>>,
    /// RNEA: the force transmitted across each link's joint (`cfrc_int`): its subtree's net
    /// inertial force minus external forces.
    pub cfrc_int: Vec<Force<T>>,
    /// c(q, q̇) − Σ Jᵢᵀ f_ext,i per dof: MuJoCo's `qfrc_bias` (Coriolis, centrifugal, gravity)
    /// with the external wrenches folded into the same Newton–Euler pass.
    pub qfrc_bias: Vec<T>,
    /// Composite inertias I^c at the q where H was last formed (`crb`).
    pub crb: Vec<SpatialInertia<T>>,
    /// H + diag(armature), row-major nv×nv with both triangles, as last formed (`qM`).
    pub qm: Vec<T>,
    /// The factor: H = LᵀL, tree-sparse, lower triangle (`linalg::cholesky::ltl_*`; MuJoCo's
    /// `qLD` holds the L·D·Lᵀ variant of the same sparse factorisation).
    pub qld: Vec<T>,
    /// q̈ (rad/s², m/s²; `qacc`).
    pub qacc: Vec<T>,
    /// The muscle stage's work per muscle: its via points' positions and velocities, segments
    /// and point forces (MuJoCo keeps such scratch in `mjData`'s arena). Kept for the stage's
    /// adjoint, and reused from call to call.
    pub muscle_paths: Vec<PathWork<T>>,
    /// The muscle stage's length, speed, activation and tension per muscle, for its adjoint.
    pub muscle_tensions: Vec<TensionAt<T>>,
}

impl<T: Lane> ForwardDynamics<T> {
    /// Storage for `model`.
    pub fn new(model: &Model) -> Self {
        let (n, nv) = (model.links.len(), model.nv);
        ForwardDynamics {
            kinematics: Kinematics::new(model),
            cvel: vec![Motion::zero(); n],
            cfrc_ext: vec![Force::zero(); n],
            qfrc_passive: vec![T::zero(); nv],
            qfrc_actuator: vec![T::zero(); nv],
            qfrc_applied: vec![T::zero(); nv],
            cacc: vec![Motion::zero(); n],
            cfrc_int: vec![Force::zero(); n],
            qfrc_bias: vec![T::zero(); nv],
            crb: vec![SpatialInertia::zero(); n],
            qm: vec![T::zero(); nv * nv],
            qld: vec![T::zero(); nv * nv],
            qacc: vec![T::zero(); nv],
            muscle_paths: Vec::new(),
            muscle_tensions: Vec::new(),
        }
    }
}

/// Cotangents of a substep's inputs and intermediates, one field per [`ForwardDynamics`] field
/// it pairs with. The tree-level adjoints **accumulate** into it; each stage's adjoint consumes
/// the cotangents of its own outputs (leaving them zero where documented).
#[derive(Clone, Debug)]
pub struct ForwardDynamicsBar<T: Lane = f64> {
    /// q̄ (accumulated).
    pub q: Vec<T>,
    /// q̇̄ (accumulated).
    pub qd: Vec<T>,
    /// q̈̄, the input of the acceleration stage's adjoint.
    pub qacc: Vec<T>,
    /// The cotangent of the generalised force τ = `qfrc_passive` + `qfrc_actuator` +
    /// `qfrc_applied` (all three share it: b̄ = H⁻¹q̈̄), set by the acceleration stage's adjoint.
    pub qfrc: Vec<T>,
    /// f̄_ext per link (accumulated by the acceleration stage's adjoint).
    pub cfrc_ext: Vec<Force<T>>,
    /// H̄ (lower triangle) accumulated over the substeps that used the current cached factor;
    /// flushed into q̄ by the adjoint of the substep that formed it.
    pub qm: Vec<T>,
    /// Cotangents of the position stage. Other consumers of the poses (contact, muscles,
    /// observations) add theirs into `kinematics.pose` before the position stage's adjoint,
    /// which consumes everything and leaves it zero.
    pub kinematics: KinematicsBar<T>,
    /// Cotangents of the link twists `cvel`: the acceleration stage's adjoint adds the
    /// dynamics' share, other consumers add theirs, the velocity stage's adjoint consumes them.
    pub cvel: Vec<Motion<T>>,
    /// c̄, the input of the RNEA adjoint (−b̄ in the substep).
    pub qfrc_bias: Vec<T>,
    /// RNEA adjoint scratch: ā per link.
    pub cacc: Vec<Motion<T>>,
    /// RNEA adjoint scratch: f̄ per link.
    pub cfrc_int: Vec<Force<T>>,
    /// CRBA adjoint scratch: Ī^c per link.
    pub crb: Vec<SpatialInertia<T>>,
    /// Muscle adjoint scratch: one via-point path's cotangents at a time.
    pub path_work: PathWorkBar<T>,
}

impl<T: Lane> ForwardDynamicsBar<T> {
    /// Zero cotangents for `model`.
    pub fn new(model: &Model) -> Self {
        let (n, nv) = (model.links.len(), model.nv);
        ForwardDynamicsBar {
            q: vec![T::zero(); model.nq],
            qd: vec![T::zero(); nv],
            qacc: vec![T::zero(); nv],
            qfrc: vec![T::zero(); nv],
            cfrc_ext: vec![Force::zero(); n],
            qm: vec![T::zero(); nv * nv],
            kinematics: KinematicsBar::new(model),
            cvel: vec![Motion::zero(); n],
            qfrc_bias: vec![T::zero(); nv],
            cacc: vec![Motion::zero(); n],
            cfrc_int: vec![Force::zero(); n],
            crb: vec![SpatialInertia::zero(); n],
            path_work: PathWorkBar::default(),
        }
    }

    /// Resets every cotangent to zero (H̄ included: call it at the start of a reverse sweep).
    pub fn clear(&mut self) {
        self.clear_substep();
        self.qm.iter_mut().for_each(|x| *x = T::zero());
        self.kinematics.clear();
        self.cvel.iter_mut().for_each(|x| *x = Motion::zero());
    }

    /// Resets the per-substep accumulators q̄, q̇̄, q̈̄, τ̄ and f̄_ext (not H̄, which carries
    /// across the substeps of one factor group, nor the stage cotangents, which their adjoints
    /// leave zero).
    pub fn clear_substep(&mut self) {
        self.q.iter_mut().for_each(|x| *x = T::zero());
        self.qd.iter_mut().for_each(|x| *x = T::zero());
        self.qacc.iter_mut().for_each(|x| *x = T::zero());
        self.qfrc.iter_mut().for_each(|x| *x = T::zero());
        self.cfrc_ext.iter_mut().for_each(|x| *x = Force::zero());
    }
}
