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
//! [`Simulator::control_step_taped`] keeps the state at the start of every substep, its
//! joints' sines and cosines, its q̈, and the factor L of H = LᵀL formed at the first substep of
//! each factor group ([`Tape`]: (nq + 2·nv + 2·links)·substeps + nv²·⌈substeps / K⌉ numbers per
//! control step). [`Simulator::control_step_vjp`] walks the substeps backwards, last substep
//! first: it recomputes from the tape the intermediates each substep's adjoint reads (the
//! position and velocity stages, the external wrenches, RNEA and, where H was formed, CRBA; q̈
//! and the factor come from the tape, so the passive and actuator forces and the solve are not
//! run again) and applies the stages' adjoints in reverse into one [`ForwardDynamicsBar`]:
//! integrator, acceleration stage (H̄ accumulates over the group and is flushed into q̄ at the
//! substep that formed H), actuation, passive forces, contact and muscle wrenches, velocity
//! stage, position stage. Recomputing costs about half a forward per reverse, but in lanes the
//! stages are cheaper to recompute than their intermediates are to store and read back
//! (BENCHMARKS.md, "The whole substep in SIMD lanes", "The tape keeps the factor of H" and
//! "The tape keeps q̈").
//!
//! # Environments in lockstep
//! [`Simulator::control_steps_taped_into`] and [`Simulator::control_steps_vjp`] take up to
//! [`LANES`] environments through the same substeps together, one environment per SIMD lane of
//! `scalar::F64x4`: every stage and every adjoint runs once for all of them. The lane code is the
//! scalar code instantiated on the lane type; the few value branches (contact on or off, joint
//! limits, a muscle's force law, the checks) run lane by lane on each lane's own numbers. So each
//! environment's results are bitwise its results alone (proptests/lanes.rs and proptests/snu.rs
//! hold them equal). A model with tendons or a fluid medium steps its environments one by one.
//!
//! Inputs are held constant over the control step: joint actuation `ctrl` (one per actuator,
//! generalised force gear·u) and muscle activations (one per muscle, the muscle model's input).

use std::sync::Mutex;

use nalgebra::SimdValue;

use super::contact::{contact_points, contact_wrenches, contact_wrenches_vjp};
use super::dynamics::{
    acceleration_stage, acceleration_stage_intermediates, acceleration_stage_lanes, acceleration_stage_vjp, acceleration_stage_vjp_lanes, position_stage, position_stage_at, position_stage_vjp, velocity_stage,
    velocity_stage_vjp, DynamicsError, ForwardDynamics, ForwardDynamicsBar, MassMatrixMode,
};
use super::integrate::{integrate_joints, integrate_joints_vjp};
use super::joint::{actuator_forces, actuator_forces_vjp, joint_actuator_forces, joint_actuator_forces_vjp};
use super::model::Model;
use super::muscle::{muscle_wrenches, muscle_wrenches_vjp, LinearMuscle, MuscleModel};
use super::passive::{joint_forces_only, joint_passive_forces, joint_passive_forces_vjp, passive_forces, passive_forces_vjp};
use super::state::{check_len, State, StateError};
use crate::scalar::{non_finite_lanes, F64x4, Lane, Real};
use crate::spatial::lanes::{extend_lane, pack_slices, unpack_lane};
use crate::spatial::Force;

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
    match non_finite_lanes(v).next() {
        None => Ok(()),
        Some((_, index, value)) => Err(StepError::NonFinite { substep, quantity, index, value }),
    }
}

/// Reports each lane of `v` with a non-finite entry as `fail(lane, NonFinite)`.
fn check_finite_lanes<T: Lane>(substep: usize, quantity: &'static str, v: &[T], fail: &mut dyn FnMut(usize, StepError)) {
    for (lane, index, value) in non_finite_lanes(v) {
        fail(lane, StepError::NonFinite { substep, quantity, index, value });
    }
}

/// The inputs of one control step, held over its substeps.
#[derive(Debug, Default, PartialEq)]
pub struct Inputs<T: Lane> {
    /// u, one per actuator (generalised force gear·u on its dof).
    pub ctrl: Vec<T>,
    /// Muscle activations, one per muscle of the model (empty for a model without muscles).
    pub activations: Vec<T>,
}

/// `clone_from` reuses the vectors (a tape refills its inputs in place).
impl<T: Lane> Clone for Inputs<T> {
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

impl<T: Lane> Inputs<T> {
    /// Checks the lengths against the model.
    pub fn check(&self, model: &Model) -> Result<(), StateError> {
        check_len("ctrl", model.actuators.len(), self.ctrl.len())?;
        check_len("activations", model.muscles.len(), self.activations.len())
    }
}

/// The states at the start of every substep of one control step, their joints' sines and
/// cosines, their accelerations q̈, the factors of H and the inputs: all that the reverse sweep
/// needs (it recomputes the rest of the stages' intermediates from them).
/// [`Simulator::control_step_taped_into`] refills a tape in place, reusing its buffers.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tape {
    /// State at the start of substep i, i = 0 … substeps − 1 (index 0 is the control step's
    /// start state).
    pub states: Vec<State<f64>>,
    /// Each link's (sin θ, cos θ) at the start of each substep (`Kinematics::sin_cos`),
    /// substep-major: the reverse's recompute in lanes reads them instead of calling libm again.
    sin_cos: Vec<(f64, f64)>,
    /// The factor L of H = LᵀL (`ForwardDynamics::qld`, nv×nv) formed at the first substep of
    /// each factor group, group-major: the reverse sweep reads it for every substep of the group
    /// instead of forming and factorising H again.
    factors: Vec<f64>,
    /// Each substep's q̈ (`ForwardDynamics::qacc`, nv per substep), substep-major: the reverse's
    /// recompute reads it instead of solving H q̈ = τ − c again, and so also skips the passive
    /// and actuator forces, which enter only τ.
    qacc: Vec<f64>,
    /// The inputs of the control step.
    pub inputs: Inputs<f64>,
}

impl Tape {
    /// Keeps substep i's start state, and from its results `d` its joints' (sin θ, cos θ), q̈
    /// and, if it formed H (`mode`), the factor.
    fn record(&mut self, i: usize, s: &State<f64>, d: &ForwardDynamics<f64>, mode: MassMatrixMode) {
        match self.states.get_mut(i) {
            Some(slot) => slot.clone_from(s),
            None => self.states.push(s.clone()),
        }
        self.sin_cos.extend_from_slice(&d.kinematics.sin_cos);
        self.qacc.extend_from_slice(&d.qacc);
        if mode == MassMatrixMode::Refresh {
            self.factors.extend_from_slice(&d.qld);
        }
    }

    /// [`Tape::record`] of lane `lane`.
    fn record_lane(&mut self, i: usize, s: &State<F64x4>, d: &ForwardDynamics<F64x4>, mode: MassMatrixMode, lane: usize) {
        if self.states.len() <= i {
            self.states.push(State { q: Vec::new(), qd: Vec::new() });
        }
        let slot = &mut self.states[i];
        slot.q.clear();
        slot.qd.clear();
        extend_lane(&s.q, lane, &mut slot.q);
        extend_lane(&s.qd, lane, &mut slot.qd);
        extend_lane(&d.kinematics.sin_cos, lane, &mut self.sin_cos);
        extend_lane(&d.qacc, lane, &mut self.qacc);
        if mode == MassMatrixMode::Refresh {
            extend_lane(&d.qld, lane, &mut self.factors);
        }
    }

    /// Substep i's (sin θ, cos θ) per link, for a model of `links` links.
    fn sin_cos(&self, i: usize, links: usize) -> &[(f64, f64)] {
        &self.sin_cos[i * links..(i + 1) * links]
    }

    /// The factor formed in factor group g, for a model of `nv` dofs.
    fn factor(&self, g: usize, nv: usize) -> &[f64] {
        &self.factors[g * nv * nv..(g + 1) * nv * nv]
    }

    /// Substep i's q̈, for a model of `nv` dofs.
    fn qacc(&self, i: usize, nv: usize) -> &[f64] {
        &self.qacc[i * nv..(i + 1) * nv]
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

/// The reverse sweep's workspace: the current substep's recomputed stages and the cotangents.
#[derive(Clone, Debug)]
pub struct AdjointWorkspace {
    step: StepWorkspace<f64>,
    bar: ForwardDynamicsBar,
}

impl AdjointWorkspace {
    /// Storage for `model`.
    pub fn new(model: &Model) -> Self {
        AdjointWorkspace { step: StepWorkspace::new(model), bar: ForwardDynamicsBar::new(model) }
    }
}

/// A model prepared for stepping (contact points generated per `config.ground`), its step
/// configuration and one tension model per muscle. Immutable; share it across threads.
#[derive(Clone, Debug)]
pub struct Simulator<M: MuscleModel = LinearMuscle> {
    model: Model,
    config: StepConfig,
    muscles: Vec<M>,
    /// Whether the lockstep calls run in lanes ([`joint_forces_only`]: no tendons, no medium).
    lanes: bool,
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
        let model = prepare_model(model, config.ground);
        Ok(Simulator { lanes: joint_forces_only(&model), model, config, muscles, pool: WorkspacePool::default() })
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
        let (m, d) = (&self.model, &mut work.data);
        let at = |source| StepError::Dynamics { substep, source };
        position_stage(m, &state.q, d).map_err(at)?;
        velocity_stage(m, &state.qd, d).map_err(at)?;
        passive_forces(m, &state.q, &state.qd, d);
        self.external_wrenches(&inputs.activations, d);
        actuator_forces(m, &inputs.ctrl, &d.kinematics, &mut d.qfrc_actuator);
        acceleration_stage(m, &state.qd, mode, d).map_err(at)
    }

    /// Stage 4 of a substep: the contact and muscle wrenches into `d.cfrc_ext` (zeroed first),
    /// with the position and velocity stages in `d`.
    fn external_wrenches<T: Lane>(&self, activations: &[T], d: &mut ForwardDynamics<T>) {
        d.cfrc_ext.iter_mut().for_each(|f| *f = Force::zero());
        contact_wrenches(&self.model, d);
        muscle_wrenches(&self.model, &self.muscles, activations, d);
    }

    /// The intermediates of substep i that its adjoint reads, recomputed into `d` from the
    /// tape's start state, sines and cosines and q̈, with the substep's factor of H already in
    /// `d.qld`: the position and velocity stages, the external wrenches and the acceleration
    /// stage's RNEA (and CRBA where H was formed, [`acceleration_stage_intermediates`]). The
    /// passive and actuator forces and the solve for q̈ are not run: they only make q̈.
    fn recompute(&self, i: usize, tape: &Tape, d: &mut ForwardDynamics<f64>) -> Result<(), StepError> {
        let (m, state) = (&self.model, &tape.states[i]);
        let at = |source| StepError::Dynamics { substep: i, source };
        d.kinematics.sin_cos.copy_from_slice(tape.sin_cos(i, m.links.len()));
        d.qacc.copy_from_slice(tape.qacc(i, m.nv));
        self.recompute_stages(i, state, &tape.inputs.activations, d).map_err(at)
    }

    /// The stages [`Simulator::recompute`] runs, on any lane type, at `state` with its sines and
    /// cosines already in `d`.
    fn recompute_stages<T: Lane>(&self, i: usize, state: &State<T>, activations: &[T], d: &mut ForwardDynamics<T>) -> Result<(), DynamicsError> {
        position_stage_at(&self.model, &state.q, d)?;
        velocity_stage(&self.model, &state.qd, d)?;
        self.external_wrenches(activations, d);
        acceleration_stage_intermediates(&self.model, &state.qd, self.config.mass_matrix_mode(i), d);
        Ok(())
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
        self.control_step_recording(state, inputs, work, |i, s, d, mode| tape.record(i, s, d, mode))
    }

    /// Empties `tape` for a control step under `inputs` (its buffers kept).
    fn start_tape(&self, inputs: &Inputs<f64>, tape: &mut Tape) {
        let n = self.config.substeps;
        tape.states.truncate(n);
        tape.sin_cos.clear();
        tape.factors.clear();
        tape.qacc.clear();
        tape.inputs.clone_from(inputs);
    }

    /// The control step, calling `record(substep, its start state, its results, its mass-matrix
    /// mode)` after each substep.
    fn control_step_recording<T: Real>(&self, state: &State<T>, inputs: &Inputs<T>, work: &mut StepWorkspace<T>, mut record: impl FnMut(usize, &State<T>, &ForwardDynamics<T>, MassMatrixMode)) -> Result<State<T>, StepError> {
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

    /// Adjoint of substep `substep` of `tape`, whose stages were just recomputed into `data`
    /// ([`Simulator::substep_dynamics`]): given (q̄', q̇̄') in `cot.0`, replaces it with
    /// (q̄, q̇̄) and adds ū, ā into `cot.1`. `bar.qm` carries H̄ between the substeps of one
    /// factor group (flushed at the substep that formed H).
    fn substep_vjp(&self, tape: &Tape, substep: usize, data: &ForwardDynamics<f64>, bar: &mut ForwardDynamicsBar, cot: &mut StartBar) -> Result<(), StepError> {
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
        muscle_wrenches_vjp(m, &self.muscles, data, bar, &mut inputs_bar.activations);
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
    /// Recomputes from the tape what each substep's adjoint reads (module docs); cost ≈ half a
    /// forward and the adjoints.
    pub fn control_step_vjp(&self, tape: &Tape, next_state_bar: &State<f64>, work: &mut AdjointWorkspace) -> Result<StartBar, StepError> {
        let mut cot = self.start_vjp(tape, next_state_bar)?;
        work.bar.clear();
        for i in (0..self.config.substeps).rev() {
            if let Some(g) = self.factor_to_load(i) {
                work.step.data.qld.copy_from_slice(tape.factor(g, self.model.nv));
            }
            self.recompute(i, tape, &mut work.step.data)?;
            self.substep_vjp(tape, i, &work.step.data, &mut work.bar, &mut cot)?;
        }
        Ok(cot)
    }

    /// The factor group whose taped factor the reverse sweep loads into the workspace before
    /// recomputing substep i: at the last substep of a group (the first the sweep meets), its
    /// group's; the factor then stays in the workspace for the group's other substeps. None
    /// elsewhere.
    fn factor_to_load(&self, i: usize) -> Option<usize> {
        let k = self.config.mass_matrix_every;
        let group_end = i + 1 == self.config.substeps || (i + 1).is_multiple_of(k);
        group_end.then_some(i / k)
    }

    /// Checks a VJP call and returns its starting cotangents: (q̄', q̇̄') and zero (ū, ā).
    fn start_vjp(&self, tape: &Tape, next_state_bar: &State<f64>) -> Result<StartBar, StepError> {
        self.check_vjp(tape, next_state_bar)?;
        Ok((next_state_bar.clone(), Inputs { ctrl: vec![0.0; tape.inputs.ctrl.len()], activations: vec![0.0; tape.inputs.activations.len()] }))
    }

    /// Checks a VJP call's lengths.
    fn check_vjp(&self, tape: &Tape, next_state_bar: &State<f64>) -> Result<(), StepError> {
        next_state_bar.check(&self.model)?;
        check_len("tape", self.config.substeps, tape.states.len())?;
        check_len("tape's sines and cosines", self.config.substeps * self.model.links.len(), tape.sin_cos.len())?;
        let groups = self.config.substeps.div_ceil(self.config.mass_matrix_every);
        check_len("tape's factors", groups * self.model.nv * self.model.nv, tape.factors.len())?;
        check_len("tape's accelerations", self.config.substeps * self.model.nv, tape.qacc.len())?;
        Ok(tape.inputs.check(&self.model)?)
    }

    /// [`Simulator::control_step_taped_into`] for up to [`LANES`] environments at once,
    /// environment i from `starts[i]` into `tapes[i]`, one environment per lane (module docs).
    /// Each result is bitwise the one `control_step_taped_into` gives for that environment
    /// alone; a failure stops only its own environment.
    pub fn control_steps_taped_into(&self, starts: &[(&State<f64>, &Inputs<f64>)], tapes: &mut [&mut Tape]) -> Vec<Result<State<f64>, StepError>> {
        let n = starts.len();
        assert!((1..=LANES).contains(&n) && tapes.len() == n, "control_steps_taped_into: 1 to {LANES} environments, one tape each");
        if !self.lanes || n == 1 {
            return starts.iter().zip(tapes.iter_mut()).map(|(&(s, u), t)| self.control_step_taped_into_pooled(s, u, t)).collect();
        }
        for (tape, &(_, inputs)) in tapes.iter_mut().zip(starts) {
            self.start_tape(inputs, tape);
        }
        let mut status: Vec<Result<(), StepError>> = starts.iter().map(|&(s, u)| self.check_call(s, u)).collect();
        let Some(source) = lane_sources(&status) else {
            return status.into_iter().map(|r| r.map(|()| unreachable!("no environment passed its checks"))).collect();
        };
        with_pooled(&self.pool.lanes, || LaneWorkspace::new(&self.model), |lw| {
            let start = |l: usize| starts[source[l]];
            pack_slices(LANES, |l| &start(l).0.q[..], &mut lw.state.q);
            pack_slices(LANES, |l| &start(l).0.qd[..], &mut lw.state.qd);
            pack_slices(LANES, |l| &start(l).1.ctrl[..], &mut lw.inputs.ctrl);
            pack_slices(LANES, |l| &start(l).1.activations[..], &mut lw.inputs.activations);
            for i in 0..self.config.substeps {
                let mode = self.config.mass_matrix_mode(i);
                let mut failed: [Option<StepError>; LANES] = Default::default();
                self.substep_lanes(i, mode, lw, &mut |lane, e| {
                    failed[lane].get_or_insert(e);
                });
                for (e, (r, tape)) in status.iter_mut().zip(tapes.iter_mut()).enumerate() {
                    if r.is_ok() {
                        match failed[e].take() {
                            Some(err) => *r = Err(err),
                            None => tape.record_lane(i, &lw.state, &lw.data, mode, e),
                        }
                    }
                }
                std::mem::swap(&mut lw.state, &mut lw.next);
                if !refill_failed_lanes(&status, &mut lw.state) {
                    break;
                }
            }
            let lane_state = |e: usize| {
                let mut s = State { q: vec![0.0; self.model.nq], qd: vec![0.0; self.model.nv] };
                unpack_lane(&lw.state.q, e, &mut s.q);
                unpack_lane(&lw.state.qd, e, &mut s.qd);
                s
            };
            status.into_iter().enumerate().map(|(e, r)| r.map(|()| lane_state(e))).collect()
        })
    }

    /// One substep of four environments in lanes (module docs), from `lw.state` under
    /// `lw.inputs` into `lw.next`, each lane's failures reported as `fail(lane, error)` (the
    /// first of a lane is the error [`Simulator::substep`] gives it alone).
    fn substep_lanes(&self, substep: usize, mode: MassMatrixMode, lw: &mut LaneWorkspace, fail: &mut dyn FnMut(usize, StepError)) {
        self.substep_dynamics_lanes(substep, mode, lw, fail);
        let LaneWorkspace { data: d, state: s, next, .. } = lw;
        integrate_joints(&self.model, &s.q, &s.qd, &d.qacc, self.config.substep_dt(), &mut next.q, &mut next.qd);
        check_finite_lanes(substep, "q", &next.q, fail);
        check_finite_lanes(substep, "qd", &next.qd, fail);
    }

    /// Stages 1–6 of a substep of four environments in lanes ([`Simulator::substep_dynamics`]),
    /// at `lw.state` under `lw.inputs` into `lw.data`.
    fn substep_dynamics_lanes(&self, substep: usize, mode: MassMatrixMode, lw: &mut LaneWorkspace, fail: &mut dyn FnMut(usize, StepError)) {
        let (m, sized) = (&self.model, "the lane workspace is made for the model");
        let LaneWorkspace { data: d, state: s, inputs: u, .. } = lw;
        position_stage(m, &s.q, d).expect(sized);
        velocity_stage(m, &s.qd, d).expect(sized);
        joint_passive_forces(m, &s.q, &s.qd, d);
        self.external_wrenches(&u.activations, d);
        joint_actuator_forces(m, &u.ctrl, &mut d.qfrc_actuator);
        acceleration_stage_lanes(m, &s.qd, mode, d, &mut |lane, source| fail(lane, StepError::Dynamics { substep, source }));
    }

    /// [`Simulator::control_step_vjp`] for up to [`LANES`] environments at once, environment i
    /// through `tapes[i]` from (q̄', q̇̄') = `next_state_bars[i]`, one environment per lane as in
    /// [`Simulator::control_steps_taped_into`]. Each result is bitwise the one
    /// `control_step_vjp` gives for that environment alone.
    pub fn control_steps_vjp(&self, tapes: &[&Tape], next_state_bars: &[&State<f64>]) -> Vec<Result<StartBar, StepError>> {
        let n = tapes.len();
        assert!((1..=LANES).contains(&n) && next_state_bars.len() == n, "control_steps_vjp: 1 to {LANES} environments, one cotangent each");
        if !self.lanes || n == 1 {
            return tapes.iter().zip(next_state_bars).map(|(t, b)| self.control_step_vjp_pooled(t, b)).collect();
        }
        let mut status: Vec<Result<(), StepError>> = tapes.iter().zip(next_state_bars).map(|(t, b)| self.check_vjp(t, b)).collect();
        let Some(source) = lane_sources(&status) else {
            return status.into_iter().map(|r| r.map(|()| unreachable!("no environment passed its checks"))).collect();
        };
        with_pooled(&self.pool.lanes, || LaneWorkspace::new(&self.model), |lw| {
            let tape = |l: usize| tapes[source[l]];
            pack_slices(LANES, |l| &tape(l).inputs.ctrl[..], &mut lw.inputs.ctrl);
            pack_slices(LANES, |l| &tape(l).inputs.activations[..], &mut lw.inputs.activations);
            pack_slices(LANES, |l| &next_state_bars[source[l]].q[..], &mut lw.state_bar.q);
            pack_slices(LANES, |l| &next_state_bars[source[l]].qd[..], &mut lw.state_bar.qd);
            lw.inputs_bar.ctrl.iter_mut().for_each(|x| *x = nalgebra::zero::<F64x4>());
            lw.inputs_bar.activations.iter_mut().for_each(|x| *x = nalgebra::zero::<F64x4>());
            lw.bar.clear();
            for i in (0..self.config.substeps).rev() {
                let mut failed: [Option<StepError>; LANES] = Default::default();
                let mut fail = |lane: usize, e| {
                    failed[lane].get_or_insert(e);
                };
                if let Some(g) = self.factor_to_load(i) {
                    pack_slices(LANES, |l| tape(l).factor(g, self.model.nv), &mut lw.data.qld);
                }
                self.recompute_lanes(i, &tape, lw);
                self.substep_vjp_lanes(i, lw, &mut fail);
                for (r, f) in status.iter_mut().zip(failed) {
                    if let (Ok(()), Some(err)) = (&r, f) {
                        *r = Err(err);
                    }
                }
            }
            let lane_bar = |e: usize| {
                let t = tapes[e];
                let mut cot: StartBar = (State { q: vec![0.0; self.model.nq], qd: vec![0.0; self.model.nv] }, Inputs { ctrl: vec![0.0; t.inputs.ctrl.len()], activations: vec![0.0; t.inputs.activations.len()] });
                unpack_lane(&lw.state_bar.q, e, &mut cot.0.q);
                unpack_lane(&lw.state_bar.qd, e, &mut cot.0.qd);
                unpack_lane(&lw.inputs_bar.ctrl, e, &mut cot.1.ctrl);
                unpack_lane(&lw.inputs_bar.activations, e, &mut cot.1.activations);
                cot
            };
            status.into_iter().enumerate().map(|(e, r)| r.map(|()| lane_bar(e))).collect()
        })
    }

    /// [`Simulator::recompute`] of substep i for four environments in lanes, environment l from
    /// `tape(l)`, into `lw` (its data and start state).
    fn recompute_lanes<'t>(&self, i: usize, tape: &impl Fn(usize) -> &'t Tape, lw: &mut LaneWorkspace) {
        let (m, sized) = (&self.model, "the lane workspace is made for the model");
        let LaneWorkspace { data: d, state: s, inputs: u, .. } = lw;
        pack_slices(LANES, |l| &tape(l).states[i].q[..], &mut s.q);
        pack_slices(LANES, |l| &tape(l).states[i].qd[..], &mut s.qd);
        pack_slices(LANES, |l| tape(l).sin_cos(i, m.links.len()), &mut d.kinematics.sin_cos);
        pack_slices(LANES, |l| tape(l).qacc(i, m.nv), &mut d.qacc);
        self.recompute_stages(i, s, &u.activations, d).expect(sized);
    }

    /// The adjoint of [`Simulator::substep_lanes`] at the substep recomputed into `lw` (its data
    /// and start state): (q̄', q̇̄') in `lw.state_bar` becomes (q̄, q̇̄), and ū, ā accumulate in
    /// `lw.inputs_bar`; the stages' adjoints in the order of [`Simulator::substep_vjp`].
    fn substep_vjp_lanes(&self, substep: usize, lw: &mut LaneWorkspace, fail: &mut dyn FnMut(usize, StepError)) {
        let (m, sized) = (&self.model, "the lane workspace is made for the model");
        let mode = self.config.mass_matrix_mode(substep);
        let LaneWorkspace { data: d, state: s, bar, state_bar, inputs_bar, .. } = lw;
        bar.clear_substep();
        integrate_joints_vjp(m, &s.q, &s.qd, &d.qacc, self.config.substep_dt(), (&state_bar.q, &state_bar.qd), bar);
        acceleration_stage_vjp_lanes(m, &s.qd, d, mode, bar, &mut |lane, source| fail(lane, StepError::Dynamics { substep, source }));
        joint_actuator_forces_vjp(m, &bar.qfrc, &mut inputs_bar.ctrl);
        joint_passive_forces_vjp(m, &s.q, bar);
        contact_wrenches_vjp(m, d, bar);
        muscle_wrenches_vjp(m, &self.muscles, d, bar, &mut inputs_bar.activations);
        velocity_stage_vjp(m, &s.qd, d, bar).expect(sized);
        position_stage_vjp(m, &s.q, d, bar).expect(sized);
        state_bar.q.copy_from_slice(&bar.q);
        state_bar.qd.copy_from_slice(&bar.qd);
        check_finite_lanes(substep, "q_bar", &state_bar.q, fail);
        check_finite_lanes(substep, "qd_bar", &state_bar.qd, fail);
    }
}

/// The cotangents of a control step's start: (q̄, q̇̄) of the state and (ū, ā) of the inputs.
pub type StartBar = (State<f64>, Inputs<f64>);

/// Environments per lockstep call ([`Simulator::control_steps_taped_into`]): the lanes of an
/// [`F64x4`].
pub const LANES: usize = 4;

/// The environment each of the [`LANES`] lanes computes, for the environments whose checks
/// `status` passed: lane l ≥ n repeats the last environment, and a lane whose environment
/// failed its checks (and so cannot be packed) computes the first that passed. None if none
/// passed.
fn lane_sources(status: &[Result<(), StepError>]) -> Option<[usize; LANES]> {
    let first = status.iter().position(Result::is_ok)?;
    Some(std::array::from_fn(|l| {
        let e = l.min(status.len() - 1);
        if status[e].is_ok() { e } else { first }
    }))
}

/// After a substep, gives every lane whose environment has failed the state of the first
/// environment still running, so that a failed lane computes nothing out of range. False if
/// none is still running.
fn refill_failed_lanes(status: &[Result<(), StepError>], state: &mut State<F64x4>) -> bool {
    let Some(live) = status.iter().position(Result::is_ok) else { return false };
    for lane in (0..LANES).filter(|&l| status[l.min(status.len() - 1)].is_err()) {
        for x in state.q.iter_mut().chain(state.qd.iter_mut()) {
            x.replace(lane, x.extract(live));
        }
    }
    true
}

/// The lockstep calls' workspace: four environments' stage data, states, inputs and
/// cotangents, lane l holding environment l.
#[derive(Debug)]
struct LaneWorkspace {
    data: ForwardDynamics<F64x4>,
    state: State<F64x4>,
    next: State<F64x4>,
    inputs: Inputs<F64x4>,
    bar: ForwardDynamicsBar<F64x4>,
    state_bar: State<F64x4>,
    inputs_bar: Inputs<F64x4>,
}

impl LaneWorkspace {
    /// Storage for `model`.
    fn new(model: &Model) -> Self {
        let state = || State { q: vec![nalgebra::zero::<F64x4>(); model.nq], qd: vec![nalgebra::zero::<F64x4>(); model.nv] };
        let inputs = || Inputs { ctrl: vec![nalgebra::zero::<F64x4>(); model.actuators.len()], activations: vec![nalgebra::zero::<F64x4>(); model.muscles.len()] };
        LaneWorkspace {
            data: ForwardDynamics::new(model),
            state: state(),
            next: state(),
            inputs: inputs(),
            bar: ForwardDynamicsBar::new(model),
            state_bar: state(),
            inputs_bar: inputs(),
        }
    }
}
