//! One substep composed of the simulator's stages, one control step of several substeps, and
//! their reverse sweep (the loop of dflex's `SemiImplicitIntegrator.forward` with
//! `MM_caching_frequency`, in `dflex/sim.py`).
//!
//! # One substep (h = dt / substeps), stage by stage into [`ForwardDynamics`]
//! 1. position stage: link poses X_i(q), motion subspaces S, world inertias I_i
//!    (`dynamics::position_stage`);
//! 2. velocity stage: link twists v_i(q, q̇) → `cvel` (`dynamics::velocity_stage`);
//! 3. passive stage: joint springs, damping, limits, tendons, fluid → `qfrc_passive`
//!    (`passive::passive_forces`);
//! 4. external wrenches → `cfrc_ext`: ground contact at every
//!    [`ContactPoint`](super::model::ContactPoint) (`contact::contact_wrenches`) and muscle
//!    forces at every via point (`muscle::muscle_wrenches`), world frame about the world origin;
//! 5. actuation: gear·u → `qfrc_actuator` (`joint::actuator_forces`);
//! 6. acceleration stage: q̈ = (H + diag(armature))⁻¹(τ − c(q, q̇) + Σ Jᵢᵀ f_ext,i) → `qacc`,
//!    with H and its factor formed only on substeps i with i mod K = 0 (K =
//!    `mass_matrix_every`, i counted within the control step, as dflex's
//!    `MM_caching_frequency`);
//! 7. semi-implicit Euler: q̇' = q̇ + h q̈, q' = q ⊕ h q̇' (`integrate::integrate_joints`).
//!
//! # Tape and reverse sweep
//! [`Simulator::control_step_taped`] keeps the state at the start of every substep and the
//! stages' intermediates the adjoints read ([`Tape`]; its `StageTape` gives the size).
//! [`Simulator::control_step_vjp`] walks the substeps backwards, last substep first: it restores
//! each substep's intermediates from the tape (no forward is recomputed) and applies the stages'
//! adjoints in reverse into one [`ForwardDynamicsBar`]:
//! integrator, acceleration stage (H̄ accumulates over the group and is flushed into q̄ at the
//! substep that formed H), actuation, passive forces, contact and muscle wrenches, velocity
//! stage, position stage.
//!
//! # Environments in lockstep
//! [`Simulator::control_steps_taped_into`] and [`Simulator::control_steps_vjp`] take up to
//! [`LANES`] environments through the same substeps together: every stage runs environment by
//! environment except the muscle stage and its adjoint, which run once for all of them with one
//! environment per SIMD lane (`muscle::MuscleLanes`, on `scalar::F64x4`). The lane code is the
//! scalar code instantiated on the lane type, so each environment's results are bitwise its
//! results alone (proptests/snu.rs holds them equal).
//!
//! Inputs are held constant over the control step: joint actuation `ctrl` (one per actuator,
//! generalised force gear·u) and muscle activations (one per muscle, the muscle model's input).

use std::sync::Mutex;

use super::contact::{contact_points, contact_wrenches, contact_wrenches_vjp};
use super::dynamics::{
    acceleration_stage, acceleration_stage_vjp, position_stage, position_stage_vjp, velocity_stage, velocity_stage_vjp,
    DynamicsError, ForwardDynamics, ForwardDynamicsBar, MassMatrixMode,
};
use super::integrate::{integrate_joints, integrate_joints_vjp};
use super::joint::{actuator_forces, actuator_forces_vjp};
use super::model::Model;
use super::muscle::{muscle_wrenches, muscle_wrenches_vjp, LinearMuscle, MuscleLanes, MuscleModel};
use super::passive::{passive_forces, passive_forces_vjp};
use super::state::{check_len, State, StateError};
use crate::scalar::{re, Real};
use crate::spatial::{Force, Motion, SpatialInertia, Transform};

/// The time-stepping parameters (dflex's `integrator.forward(…, sim_dt, substeps,
/// MM_caching_frequency)` and the environment's ground switch; DiffRL's `envs/*.py`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepConfig {
    /// Control step dt (s); every task uses 1/60.
    pub dt: f64,
    /// Substeps per control step; each lasts h = dt / substeps.
    pub substeps: usize,
    /// K: H and its factor are formed on substeps i with i mod K = 0 (i within the control
    /// step) and reused otherwise. 1 forms H every substep.
    pub mass_matrix_every: usize,
    /// Whether the ground plane z = 0 is on (contact points are then generated from the shapes).
    pub ground: bool,
}

impl StepConfig {
    /// Ant, Hopper and Cheetah: dt = 1/60 s, 16 substeps, H every 16, ground on (DiffRL's
/// `envs/ant.py`, `hopper.py`, `cheetah.py`).
    pub const LOCOMOTION: StepConfig = StepConfig { dt: 1.0 / 60.0, substeps: 16, mass_matrix_every: 16, ground: true };

    /// The substep length h = dt / substeps (s).
    pub fn substep_dt(&self) -> f64 {
        self.dt / self.substeps as f64
    }

    /// `Ok` if dt is finite and positive and substeps, K ≥ 1.
    pub fn validate(&self) -> Result<(), StepError> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(StepError::Config(format!("dt must be finite and positive, got {}", self.dt)));
        }
        if self.substeps == 0 {
            return Err(StepError::Config("substeps must be at least 1".into()));
        }
        if self.mass_matrix_every == 0 {
            return Err(StepError::Config("mass_matrix_every must be at least 1".into()));
        }
        Ok(())
    }

    /// The mass-matrix mode of substep `i` of a control step.
    pub fn mass_matrix_mode(&self, i: usize) -> MassMatrixMode {
        if i.is_multiple_of(self.mass_matrix_every) {
            MassMatrixMode::Refresh
        } else {
            MassMatrixMode::Cached
        }
    }
}

/// Why a step failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The configuration is invalid.
    #[error("step configuration: {0}")]
    Config(String),
    /// A state, input or cotangent has the wrong length.
    #[error(transparent)]
    State(#[from] StateError),
    /// The dynamics failed at a substep (non-SPD mass matrix, non-finite q̈ or cotangent).
    #[error("substep {substep}: {source}")]
    Dynamics {
        /// The substep within the control step.
        substep: usize,
        /// What failed.
        source: DynamicsError,
    },
    /// The state after a substep (or a cotangent before it) is NaN or infinite.
    #[error("substep {substep}: {quantity}[{index}] is {value}, not finite")]
    NonFinite {
        /// The substep within the control step.
        substep: usize,
        /// Which vector (q, qd, q_bar, qd_bar).
        quantity: &'static str,
        /// Its first non-finite entry.
        index: usize,
        /// That entry's value (real part).
        value: f64,
    },
}

fn check_finite<T: Real>(substep: usize, quantity: &'static str, v: &[T]) -> Result<(), StepError> {
    match v.iter().position(|x| !re(*x).is_finite()) {
        None => Ok(()),
        Some(index) => Err(StepError::NonFinite { substep, quantity, index, value: re(v[index]) }),
    }
}

/// The inputs of one control step, held over its substeps.
#[derive(Debug, Default, PartialEq)]
pub struct Inputs<T: Real> {
    /// u, one per actuator (generalised force gear·u on its dof).
    pub ctrl: Vec<T>,
    /// Muscle activations, one per muscle of the model (empty for a model without muscles).
    pub activations: Vec<T>,
}

/// `clone_from` reuses the vectors (a tape refills its inputs in place).
impl<T: Real> Clone for Inputs<T> {
    fn clone(&self) -> Self {
        Inputs { ctrl: self.ctrl.clone(), activations: self.activations.clone() }
    }
    fn clone_from(&mut self, source: &Self) {
        self.ctrl.clone_from(&source.ctrl);
        self.activations.clone_from(&source.activations);
    }
}

impl Inputs<f64> {
    /// Zero actuation and zero activations for `model`.
    pub fn zeros(model: &Model) -> Self {
        Inputs { ctrl: vec![0.0; model.actuators.len()], activations: vec![0.0; model.muscles.len()] }
    }
}

impl<T: Real> Inputs<T> {
    /// Checks the lengths against the model.
    pub fn check(&self, model: &Model) -> Result<(), StateError> {
        check_len("ctrl", model.actuators.len(), self.ctrl.len())?;
        check_len("activations", model.muscles.len(), self.activations.len())
    }
}

/// The states at the start of every substep of one control step, and its inputs: all that the
/// reverse sweep needs. [`Simulator::control_step_taped_into`] refills a tape in place, reusing
/// its buffers: a tape that has held one control step of the model allocates nothing more, so
/// the rollout's tapes (hundreds of MB per epoch) are not fresh memory, page-faulted in again,
/// every window.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tape {
    /// State at the start of substep i, i = 0 … substeps − 1 (index 0 is the control step's
    /// start state).
    pub states: Vec<State<f64>>,
    /// The inputs of the control step.
    pub inputs: Inputs<f64>,
    /// The stages' intermediates of every substep, for the reverse sweep.
    stages: StageTape,
}

/// What the reverse sweep reads of each substep's [`ForwardDynamics`], kept by the forward so
/// that the sweep need not recompute it: per substep the position stage (anchors, poses, S,
/// world inertias), the twists, RNEA's accelerations and joint forces, and q̈; per group of
/// substeps sharing a factor, the composite inertias and the factor. Flat arrays, substep-major.
/// Size per substep: (12 + 12 + 13 + 3·6)·links + 7·nv numbers; per group 13·links + nv².
#[derive(Clone, Debug, Default, PartialEq)]
struct StageTape {
    anchor: Vec<Transform<f64>>,
    pose: Vec<Transform<f64>>,
    subspace: Vec<Motion<f64>>,
    inertia: Vec<SpatialInertia<f64>>,
    cvel: Vec<Motion<f64>>,
    cacc: Vec<Motion<f64>>,
    cfrc_int: Vec<Force<f64>>,
    qacc: Vec<f64>,
    crb: Vec<SpatialInertia<f64>>,
    qld: Vec<f64>,
}

impl Tape {
    /// Keeps substep i's start state and intermediates.
    fn record(&mut self, i: usize, s: &State<f64>, data: &ForwardDynamics<f64>, mode: MassMatrixMode) {
        match self.states.get_mut(i) {
            Some(slot) => slot.clone_from(s),
            None => self.states.push(s.clone()),
        }
        self.stages.push(data, mode);
    }
}

impl StageTape {
    /// Empties the tape for a control step of `substeps` substeps and `groups` factor groups
    /// of `model`, keeping (and if need be growing, once) its buffers.
    fn clear(&mut self, model: &Model, substeps: usize, groups: usize) {
        let (n, nv) = (model.links.len(), model.nv);
        fn empty<T>(v: &mut Vec<T>, len: usize) {
            v.clear();
            v.reserve_exact(len);
        }
        empty(&mut self.anchor, n * substeps);
        empty(&mut self.pose, n * substeps);
        empty(&mut self.subspace, nv * substeps);
        empty(&mut self.inertia, n * substeps);
        empty(&mut self.cvel, n * substeps);
        empty(&mut self.cacc, n * substeps);
        empty(&mut self.cfrc_int, n * substeps);
        empty(&mut self.qacc, nv * substeps);
        empty(&mut self.crb, n * groups);
        empty(&mut self.qld, nv * nv * groups);
    }

    /// Appends one substep's intermediates (and, if it formed H, its group's).
    fn push(&mut self, d: &ForwardDynamics<f64>, mode: MassMatrixMode) {
        let k = &d.kinematics;
        self.anchor.extend_from_slice(&k.anchor);
        self.pose.extend_from_slice(&k.pose);
        self.subspace.extend_from_slice(&k.subspace);
        self.inertia.extend_from_slice(&k.inertia);
        self.cvel.extend_from_slice(&d.cvel);
        self.cacc.extend_from_slice(&d.cacc);
        self.cfrc_int.extend_from_slice(&d.cfrc_int);
        self.qacc.extend_from_slice(&d.qacc);
        if mode == MassMatrixMode::Refresh {
            self.crb.extend_from_slice(&d.crb);
            self.qld.extend_from_slice(&d.qld);
        }
    }

    /// Copies substep `i`'s intermediates into `d`.
    fn restore(&self, i: usize, d: &mut ForwardDynamics<f64>) {
        let (n, nv) = (d.cvel.len(), d.qacc.len());
        let (links, dofs) = (i * n..(i + 1) * n, i * nv..(i + 1) * nv);
        let k = &mut d.kinematics;
        k.anchor.copy_from_slice(&self.anchor[links.clone()]);
        k.pose.copy_from_slice(&self.pose[links.clone()]);
        k.subspace.copy_from_slice(&self.subspace[dofs.clone()]);
        k.inertia.copy_from_slice(&self.inertia[links.clone()]);
        d.cvel.copy_from_slice(&self.cvel[links.clone()]);
        d.cacc.copy_from_slice(&self.cacc[links.clone()]);
        d.cfrc_int.copy_from_slice(&self.cfrc_int[links]);
        d.qacc.copy_from_slice(&self.qacc[dofs]);
    }

    /// Copies factor group `g`'s composite inertias and factor into `d` (once per group: the
    /// reverse sweep only reads them).
    fn restore_group(&self, g: usize, d: &mut ForwardDynamics<f64>) {
        let (n, nv) = (d.cvel.len(), d.qacc.len());
        d.crb.copy_from_slice(&self.crb[g * n..(g + 1) * n]);
        d.qld.copy_from_slice(&self.qld[g * nv * nv..(g + 1) * nv * nv]);
    }
}

/// A copy of the model ready to step: with the ground on, its contact points are the shapes'
/// (`contact_points`) unless the model already lists some (then they are kept); with
/// the ground off it has none.
pub fn prepare_model(model: &Model, ground: bool) -> Model {
    let mut out = model.clone();
    if !ground {
        out.contacts.clear();
    } else if out.contacts.is_empty() {
        out.contacts = contact_points(&model.links);
    }
    out
}

/// The forward workspace of one environment: the stages' data and the next state (no
/// allocation in the substep loop). Make one per thread with [`StepWorkspace::new`] for the
/// simulator's model.
#[derive(Clone, Debug)]
pub struct StepWorkspace<T: Real> {
    /// The stages' data of the current substep.
    pub data: ForwardDynamics<T>,
    /// The state after the current substep.
    next: State<T>,
}

impl<T: Real> StepWorkspace<T> {
    /// Storage for `model`.
    pub fn new(model: &Model) -> Self {
        StepWorkspace { data: ForwardDynamics::new(model), next: State { q: vec![T::zero(); model.nq], qd: vec![T::zero(); model.nv] } }
    }
}

/// The reverse sweep's workspace: the current substep's data (restored from the tape) and the
/// cotangents.
#[derive(Clone, Debug)]
pub struct AdjointWorkspace {
    data: ForwardDynamics<f64>,
    bar: ForwardDynamicsBar,
}

impl AdjointWorkspace {
    /// Storage for `model`.
    pub fn new(model: &Model) -> Self {
        AdjointWorkspace { data: ForwardDynamics::new(model), bar: ForwardDynamicsBar::new(model) }
    }
}

/// A model prepared for stepping (contact points generated per `config.ground`), its step
/// configuration and one tension model per muscle. Immutable; share it across threads.
#[derive(Clone, Debug)]
pub struct Simulator<M: MuscleModel = LinearMuscle> {
    model: Model,
    config: StepConfig,
    muscles: Vec<M>,
    pool: WorkspacePool,
}

/// Workspaces lent to the `*_pooled` calls, so that the environments' step paths allocate none
/// per call; at most one per thread in use at a time. A workspace carries no state from one
/// call to the next (every field is written before it is read), so results do not depend on
/// which one a call gets.
#[derive(Debug, Default)]
struct WorkspacePool {
    forward: Mutex<Vec<StepWorkspace<f64>>>,
    adjoint: Mutex<Vec<AdjointWorkspace>>,
    lanes: Mutex<Vec<LaneWorkspace>>,
}

impl Clone for WorkspacePool {
    fn clone(&self) -> Self {
        WorkspacePool::default()
    }
}

/// Takes a workspace from `pool` (or makes one), runs `f` with it, and returns it to the pool.
fn with_pooled<W, R>(pool: &Mutex<Vec<W>>, make: impl FnOnce() -> W, f: impl FnOnce(&mut W) -> R) -> R {
    let taken = pool.lock().unwrap_or_else(|e| e.into_inner()).pop();
    let mut work = taken.unwrap_or_else(make);
    let out = f(&mut work);
    pool.lock().unwrap_or_else(|e| e.into_inner()).push(work);
    out
}

impl Simulator<LinearMuscle> {
    /// A simulator for a model without muscles (errors if it has any, or if `config` is invalid).
    pub fn new(model: &Model, config: StepConfig) -> Result<Self, StepError> {
        Simulator::with_muscles(model, config, Vec::new())
    }
}

impl<M: MuscleModel> Simulator<M> {
    /// A simulator whose muscle m follows `muscles[m]` (one per `model.muscles`).
    pub fn with_muscles(model: &Model, config: StepConfig, muscles: Vec<M>) -> Result<Self, StepError> {
        config.validate()?;
        check_len("muscle models", model.muscles.len(), muscles.len())?;
        Ok(Simulator { model: prepare_model(model, config.ground), config, muscles, pool: WorkspacePool::default() })
    }

    /// The prepared model (with its contact points).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The step configuration.
    pub fn config(&self) -> &StepConfig {
        &self.config
    }

    /// The muscles' tension models.
    pub fn muscles(&self) -> &[M] {
        &self.muscles
    }

    /// Stages 1–6 of a substep (module docs) at `state`: afterwards `work.data.qacc` holds q̈
    /// and the other fields the stages' intermediates.
    pub fn substep_dynamics<T: Real>(&self, substep: usize, state: &State<T>, inputs: &Inputs<T>, mode: MassMatrixMode, work: &mut StepWorkspace<T>) -> Result<(), StepError> {
        self.stages_before_muscles(substep, state, &mut work.data)?;
        muscle_wrenches(&self.model, &self.muscles, &inputs.activations, &mut work.data);
        self.stages_after_muscles(substep, state, inputs, mode, &mut work.data)
    }

    /// Stages 1–4 up to the muscles: positions, velocities, passive forces, contact wrenches.
    fn stages_before_muscles<T: Real>(&self, substep: usize, state: &State<T>, d: &mut ForwardDynamics<T>) -> Result<(), StepError> {
        let m = &self.model;
        let at = |source| StepError::Dynamics { substep, source };
        position_stage(m, &state.q, d).map_err(at)?;
        velocity_stage(m, &state.qd, d).map_err(at)?;
        passive_forces(m, &state.q, &state.qd, d);
        d.cfrc_ext.iter_mut().for_each(|f| *f = Force::zero());
        contact_wrenches(m, d);
        Ok(())
    }

    /// Stages 5–6 after the muscles: actuation and q̈.
    fn stages_after_muscles<T: Real>(&self, substep: usize, state: &State<T>, inputs: &Inputs<T>, mode: MassMatrixMode, d: &mut ForwardDynamics<T>) -> Result<(), StepError> {
        let at = |source| StepError::Dynamics { substep, source };
        actuator_forces(&self.model, &inputs.ctrl, &d.kinematics, &mut d.qfrc_actuator);
        acceleration_stage(&self.model, &state.qd, mode, d).map_err(at)
    }

    /// One substep (module docs) from `state` into `work`'s next state. Errors name the
    /// substep index.
    fn substep<T: Real>(&self, substep: usize, state: &State<T>, inputs: &Inputs<T>, mode: MassMatrixMode, work: &mut StepWorkspace<T>) -> Result<(), StepError> {
        self.substep_dynamics(substep, state, inputs, mode, work)?;
        self.integrate(substep, state, &work.data.qacc, &mut work.next)
    }

    /// Stage 7 of a substep, from `state` with q̈ = `qacc` into `next`.
    fn integrate<T: Real>(&self, substep: usize, state: &State<T>, qacc: &[T], next: &mut State<T>) -> Result<(), StepError> {
        let h = self.config.substep_dt();
        integrate_joints(&self.model, &state.q, &state.qd, qacc, h, &mut next.q, &mut next.qd);
        check_finite(substep, "q", &next.q)?;
        check_finite(substep, "qd", &next.qd)
    }

    fn check_call<T: Real>(&self, state: &State<T>, inputs: &Inputs<T>) -> Result<(), StepError> {
        state.check(&self.model)?;
        inputs.check(&self.model)?;
        check_finite(0, "q", &state.q)?;
        check_finite(0, "qd", &state.qd)?;
        check_finite(0, "ctrl", &inputs.ctrl)?;
        check_finite(0, "activations", &inputs.activations)
    }

    /// One control step of `config.substeps` substeps from `state` under `inputs`, generic over
    /// the scalar (so the dual-number oracle runs this very code). Returns the next state.
    pub fn control_step<T: Real>(&self, state: &State<T>, inputs: &Inputs<T>, work: &mut StepWorkspace<T>) -> Result<State<T>, StepError> {
        self.control_step_recording(state, inputs, work, |_, _, _, _| ())
    }

    /// [`Simulator::control_step`] on f64, keeping the [`Tape`] for
    /// [`Simulator::control_step_vjp`].
    pub fn control_step_taped(&self, state: &State<f64>, inputs: &Inputs<f64>, work: &mut StepWorkspace<f64>) -> Result<(State<f64>, Tape), StepError> {
        let mut tape = Tape::default();
        let next = self.control_step_taped_into(state, inputs, work, &mut tape)?;
        Ok((next, tape))
    }

    /// [`Simulator::control_step_taped`] into `tape`, refilled in place (its buffers reused).
    /// On an error the tape holds a partial step and must not be used for a VJP.
    pub fn control_step_taped_into(&self, state: &State<f64>, inputs: &Inputs<f64>, work: &mut StepWorkspace<f64>, tape: &mut Tape) -> Result<State<f64>, StepError> {
        self.start_tape(inputs, tape);
        self.control_step_recording(state, inputs, work, |i, s, data, mode| tape.record(i, s, data, mode))
    }

    /// Empties `tape` for a control step under `inputs` (its buffers kept).
    fn start_tape(&self, inputs: &Inputs<f64>, tape: &mut Tape) {
        let n = self.config.substeps;
        tape.states.truncate(n);
        tape.stages.clear(&self.model, n, n.div_ceil(self.config.mass_matrix_every));
        tape.inputs.clone_from(inputs);
    }

    /// The control step, calling `record(substep, start state, stages' data, mode)` after each
    /// substep.
    fn control_step_recording<T: Real>(
        &self,
        state: &State<T>,
        inputs: &Inputs<T>,
        work: &mut StepWorkspace<T>,
        mut record: impl FnMut(usize, &State<T>, &ForwardDynamics<T>, MassMatrixMode),
    ) -> Result<State<T>, StepError> {
        self.check_call(state, inputs)?;
        let mut s = state.clone();
        for i in 0..self.config.substeps {
            let mode = self.config.mass_matrix_mode(i);
            self.substep(i, &s, inputs, mode, work)?;
            record(i, &s, &work.data, mode);
            std::mem::swap(&mut s, &mut work.next);
        }
        Ok(s)
    }

    /// Adjoint of substep `substep` of `tape`, whose stages were just run into `data`
    /// ([`Simulator::substep_dynamics`]): given (q̄', q̇̄') in `cot.0`, replaces it with
    /// (q̄, q̇̄) and adds ū, ā into `cot.1`. `bar.qm` carries H̄ between the substeps of one
    /// factor group (flushed at the substep that formed H).
    fn substep_vjp(&self, tape: &Tape, substep: usize, data: &ForwardDynamics<f64>, bar: &mut ForwardDynamicsBar, cot: &mut StartBar) -> Result<(), StepError> {
        self.adjoints_before_muscles(tape, substep, data, bar, cot)?;
        muscle_wrenches_vjp(&self.model, &self.muscles, &tape.inputs.activations, data, bar, &mut cot.1.activations);
        self.adjoints_after_muscles(tape, substep, data, bar, &mut cot.0)
    }

    /// The adjoints of stages 7 down to the contact wrenches (the reverse of
    /// [`Simulator::stages_after_muscles`], then passive and contact forces).
    fn adjoints_before_muscles(&self, tape: &Tape, substep: usize, data: &ForwardDynamics<f64>, bar: &mut ForwardDynamicsBar, cot: &mut StartBar) -> Result<(), StepError> {
        let m = &self.model;
        let (state, inputs, mode) = (&tape.states[substep], &tape.inputs, self.config.mass_matrix_mode(substep));
        let (state_bar, inputs_bar) = cot;
        let at = |source| StepError::Dynamics { substep, source };
        bar.clear_substep();
        integrate_joints_vjp(m, &state.q, &state.qd, &data.qacc, self.config.substep_dt(), (&state_bar.q, &state_bar.qd), bar);
        acceleration_stage_vjp(m, &state.qd, data, mode, bar).map_err(at)?;
        actuator_forces_vjp(m, &inputs.ctrl, &data.kinematics, &bar.qfrc, &mut inputs_bar.ctrl, &mut bar.kinematics.pose, &mut bar.kinematics.subspace);
        passive_forces_vjp(m, &state.q, data, bar);
        contact_wrenches_vjp(m, data, bar);
        Ok(())
    }

    /// The adjoints of the velocity and position stages, into (q̄, q̇̄) of the substep's start
    /// state in `state_bar`.
    fn adjoints_after_muscles(&self, tape: &Tape, substep: usize, data: &ForwardDynamics<f64>, bar: &mut ForwardDynamicsBar, state_bar: &mut State<f64>) -> Result<(), StepError> {
        let m = &self.model;
        let state = &tape.states[substep];
        let at = |source| StepError::Dynamics { substep, source };
        velocity_stage_vjp(m, &state.qd, data, bar).map_err(at)?;
        position_stage_vjp(m, &state.q, data, bar).map_err(at)?;
        state_bar.q.copy_from_slice(&bar.q);
        state_bar.qd.copy_from_slice(&bar.qd);
        check_finite(substep, "q_bar", &state_bar.q)?;
        check_finite(substep, "qd_bar", &state_bar.qd)
    }

    /// [`Simulator::control_step_taped_into`] with a workspace from the simulator's pool.
    pub fn control_step_taped_into_pooled(&self, state: &State<f64>, inputs: &Inputs<f64>, tape: &mut Tape) -> Result<State<f64>, StepError> {
        with_pooled(&self.pool.forward, || StepWorkspace::new(&self.model), |work| self.control_step_taped_into(state, inputs, work, tape))
    }

    /// [`Simulator::control_step_vjp`] with a workspace from the simulator's pool.
    pub fn control_step_vjp_pooled(&self, tape: &Tape, next_state_bar: &State<f64>) -> Result<StartBar, StepError> {
        with_pooled(&self.pool.adjoint, || AdjointWorkspace::new(&self.model), |work| self.control_step_vjp(tape, next_state_bar, work))
    }

    /// Adjoint of [`Simulator::control_step_taped`]: given the cotangent of the next state
    /// (q̄', q̇̄'), returns (q̄, q̇̄) of the start state and (ū, ā) of the inputs.
    /// Restores every substep's intermediates from the tape (module docs); cost ≈ the adjoints.
    pub fn control_step_vjp(&self, tape: &Tape, next_state_bar: &State<f64>, work: &mut AdjointWorkspace) -> Result<StartBar, StepError> {
        let mut cot = self.start_vjp(tape, next_state_bar)?;
        work.bar.clear();
        for i in (0..self.config.substeps).rev() {
            self.restore_substep(tape, i, &mut work.data);
            self.substep_vjp(tape, i, &work.data, &mut work.bar, &mut cot)?;
        }
        Ok(cot)
    }

    /// Checks a VJP call and returns its starting cotangents: (q̄', q̇̄') and zero (ū, ā).
    fn start_vjp(&self, tape: &Tape, next_state_bar: &State<f64>) -> Result<StartBar, StepError> {
        next_state_bar.check(&self.model)?;
        check_len("tape", self.config.substeps, tape.states.len())?;
        tape.inputs.check(&self.model)?;
        Ok((next_state_bar.clone(), Inputs { ctrl: vec![0.0; tape.inputs.ctrl.len()], activations: vec![0.0; tape.inputs.activations.len()] }))
    }

    /// Copies substep i's intermediates from `tape` into `data`, and its factor group's when i is
    /// the group's last substep (the first the reverse sweep meets).
    fn restore_substep(&self, tape: &Tape, i: usize, data: &mut ForwardDynamics<f64>) {
        let k = self.config.mass_matrix_every;
        if i + 1 == self.config.substeps || (i + 1).is_multiple_of(k) {
            tape.stages.restore_group(i / k, data);
        }
        tape.stages.restore(i, data);
    }

    /// [`Simulator::control_step_taped_into`] for up to [`LANES`] environments at once,
    /// environment i from `starts[i]` into `tapes[i]`. The stages run environment by
    /// environment, except the muscle stage, which runs once for all of them in SIMD lanes
    /// ([`MuscleLanes`]). Each result is bitwise the one `control_step_taped_into` gives for that
    /// environment alone; a failure stops only its own environment.
    pub fn control_steps_taped_into(&self, starts: &[(&State<f64>, &Inputs<f64>)], tapes: &mut [&mut Tape]) -> Vec<Result<State<f64>, StepError>> {
        let n = starts.len();
        assert!((1..=LANES).contains(&n) && tapes.len() == n, "control_steps_taped_into: 1 to {LANES} environments, one tape each");
        with_pooled(&self.pool.lanes, LaneWorkspace::default, |lw| {
            lw.fit(&self.model, n);
            let mut out: Vec<Result<State<f64>, StepError>> = starts.iter().map(|&(s, u)| self.check_call(s, u).map(|()| s.clone())).collect();
            for (tape, &(_, inputs)) in tapes.iter_mut().zip(starts) {
                self.start_tape(inputs, tape);
            }
            lw.muscles.set_activations(&starts.iter().map(|(_, u)| &u.activations[..]).collect::<Vec<_>>());
            for i in 0..self.config.substeps {
                let mode = self.config.mass_matrix_mode(i);
                for (r, d) in out.iter_mut().zip(&mut lw.data) {
                    if let Err(e) = r.as_ref().map_or(Ok(()), |s| self.stages_before_muscles(i, s, d)) {
                        *r = Err(e);
                    }
                }
                lw.muscles.muscle_wrenches(&self.model, &self.muscles, &mut lw.data[..n]);
                for ((((r, d), next), &(_, inputs)), tape) in out.iter_mut().zip(&mut lw.data).zip(&mut lw.next).zip(starts).zip(tapes.iter_mut()) {
                    let Ok(s) = r else { continue };
                    match self.stages_after_muscles(i, s, inputs, mode, d).and_then(|()| self.integrate(i, s, &d.qacc, next)) {
                        Ok(()) => {
                            tape.record(i, s, d, mode);
                            std::mem::swap(s, next);
                        }
                        Err(e) => *r = Err(e),
                    }
                }
            }
            out
        })
    }

    /// [`Simulator::control_step_vjp`] for up to [`LANES`] environments at once, environment i
    /// through `tapes[i]` from (q̄', q̇̄') = `next_state_bars[i]`, the muscle stage's adjoint in
    /// SIMD lanes as in [`Simulator::control_steps_taped_into`]. Each result is bitwise the one
    /// `control_step_vjp` gives for that environment alone.
    pub fn control_steps_vjp(&self, tapes: &[&Tape], next_state_bars: &[&State<f64>]) -> Vec<Result<StartBar, StepError>> {
        let n = tapes.len();
        assert!((1..=LANES).contains(&n) && next_state_bars.len() == n, "control_steps_vjp: 1 to {LANES} environments, one cotangent each");
        with_pooled(&self.pool.lanes, LaneWorkspace::default, |lw| {
            lw.fit(&self.model, n);
            let mut out: Vec<_> = tapes.iter().zip(next_state_bars).map(|(t, b)| self.start_vjp(t, b)).collect();
            lw.bar[..n].iter_mut().for_each(ForwardDynamicsBar::clear);
            lw.muscles.set_activations(&tapes.iter().map(|t| &t.inputs.activations[..]).collect::<Vec<_>>());
            for i in (0..self.config.substeps).rev() {
                for (((r, d), bar), tape) in out.iter_mut().zip(&mut lw.data).zip(&mut lw.bar).zip(tapes) {
                    self.restore_substep(tape, i, d);
                    if let Err(e) = r.as_mut().map_or(Ok(()), |cot| self.adjoints_before_muscles(tape, i, d, bar, cot)) {
                        *r = Err(e);
                    }
                }
                lw.muscles.muscle_wrenches_vjp(&self.model, &self.muscles, &lw.data[..n], &mut lw.bar[..n]);
                for (((r, d), bar), tape) in out.iter_mut().zip(&lw.data).zip(&mut lw.bar).zip(tapes) {
                    if let Err(e) = r.as_mut().map_or(Ok(()), |cot| self.adjoints_after_muscles(tape, i, d, bar, &mut cot.0)) {
                        *r = Err(e);
                    }
                }
            }
            for (i, r) in out.iter_mut().enumerate() {
                if let Ok((_, inputs_bar)) = r {
                    lw.muscles.activations_bar(i, &mut inputs_bar.activations);
                }
            }
            out
        })
    }
}

/// The cotangents of a control step's start: (q̄, q̇̄) of the state and (ū, ā) of the inputs.
pub type StartBar = (State<f64>, Inputs<f64>);

/// Environments per lockstep call ([`Simulator::control_steps_taped_into`]): the lanes of an
/// [`F64x4`](crate::scalar::F64x4).
pub const LANES: usize = 4;

/// The workspace of the lockstep calls: each environment's stage data, next state and
/// cotangents, and the muscle lanes.
#[derive(Debug, Default)]
struct LaneWorkspace {
    data: Vec<ForwardDynamics<f64>>,
    next: Vec<State<f64>>,
    bar: Vec<ForwardDynamicsBar>,
    muscles: MuscleLanes,
}

impl LaneWorkspace {
    /// Storage for at least `n` environments of `model` (grown once, never shrunk: a call uses
    /// the first n).
    fn fit(&mut self, model: &Model, n: usize) {
        if self.data.len() < n {
            self.data.resize_with(n, || ForwardDynamics::new(model));
            self.next.resize_with(n, || State { q: vec![0.0; model.nq], qd: vec![0.0; model.nv] });
            self.bar.resize_with(n, || ForwardDynamicsBar::new(model));
        }
    }
}
