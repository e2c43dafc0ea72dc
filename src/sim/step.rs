//! One substep composed of the simulator's primitives, one control step of several substeps,
//! and their reverse sweep (spec/shac-reference §3.3; design.md "step").
//!
//! # One substep (h = dt / substeps)
//! 1. position stage: link poses X_i(q), motion subspaces S, world inertias I_i
//!    (`dynamics::position_stage`);
//! 2. velocity stage: link twists v_i(q, q̇) (`dynamics::velocity_stage`);
//! 3. external wrenches f_ext,i from the poses and twists: ground contact at every
//!    [`ContactPoint`](super::model::ContactPoint) ([`contact_wrenches`]) and muscle forces at
//!    every via point ([`muscle_wrenches`]), world frame about the world origin;
//! 4. joint forces τ(q, q̇, u) (springs, damping, limits, gear·u; `joint::joint_forces`);
//! 5. acceleration stage: q̈ = (H + diag(armature))⁻¹(τ − c(q, q̇) + Σ Jᵢᵀ f_ext,i), with H
//!    and its factor formed only on substeps i with i mod K = 0 (K = `mass_matrix_every`, i
//!    counted within the control step, as the reference's `MM_caching_frequency`);
//! 6. semi-implicit Euler: q̇' = q̇ + h q̈, q' = q ⊕ h q̇' (`integrate::integrate_joints` with
//!    [`IntegratorConventions::REFERENCE`], which is the kinematics' velocity convention: ball ω
//!    in the parent-joint frame, free (ω, v) the world twist about the world origin).
//!
//! # Tape and reverse sweep
//! [`Simulator::control_step_taped`] keeps only the state at the start of every substep
//! ([`Tape`]): (nq + nv)·substeps numbers per environment and control step.
//! [`Simulator::control_step_vjp`] walks the substeps backwards. For each group of substeps that
//! share one mass-matrix factor it recomputes the forward of the group's first substep (which
//! forms H), then, last substep first, recomputes each substep's intermediates from its stored
//! start state and applies the primitives' adjoints in reverse: integrator, acceleration stage
//! (H̄ accumulates over the group and is flushed into q̄ at the substep that formed H), joint
//! forces, contact and muscle wrenches, velocity stage, position stage.
//!
//! Inputs are held constant over the control step: joint actuation `ctrl` (one per actuator,
//! generalised force gear·u) and muscle activations (one per muscle, the muscle model's input).

use nalgebra::Vector3;

use super::contact::{contact_application_point, contact_points, ground_contact_wrench, ground_contact_wrench_vjp, point_force_wrench, point_force_wrench_vjp};
use super::dynamics::{
    acceleration_stage, acceleration_stage_vjp, position_stage, position_stage_vjp, velocity_stage, velocity_stage_vjp,
    DynamicsError, ForwardDynamics, ForwardDynamicsBar, MassMatrixMode,
};
use super::integrate::{integrate_joints, integrate_joints_vjp, IntegratorConventions};
use super::joint::{joint_forces, joint_forces_vjp};
use super::model::Model;
use super::muscle::{muscle_point_forces, muscle_point_forces_vjp, LinearMuscle, MuscleModel};
use super::state::{check_len, State, StateError};
use crate::scalar::{c, re, Real};
use crate::spatial::{Force, Motion, Transform};

/// The integrator conventions that match `sim::kinematics`' velocity coordinates.
pub const CONVENTIONS: IntegratorConventions = IntegratorConventions::REFERENCE;

/// The time-stepping parameters (dflex's `integrator.forward(…, sim_dt, substeps,
/// MM_caching_frequency)` and the environment's ground switch; spec §2.0 table).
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
    /// Ant, Hopper and Cheetah: dt = 1/60 s, 16 substeps, H every 16, ground on (spec §2.0).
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
#[derive(Clone, Debug, PartialEq)]
pub struct Inputs<T: Real> {
    /// u, one per actuator (generalised force gear·u on its dof).
    pub ctrl: Vec<T>,
    /// Muscle activations, one per muscle of the model (empty for a model without muscles).
    pub activations: Vec<T>,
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
/// reverse sweep needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Tape {
    /// State at the start of substep i, i = 0 … substeps − 1 (index 0 is the control step's
    /// start state).
    pub states: Vec<State<f64>>,
    /// The inputs of the control step.
    pub inputs: Inputs<f64>,
}

/// A copy of the model ready to step: with the ground on, its contact points are the shapes'
/// (spec §3.8, `contact_points`) unless the model already lists some (then they are kept); with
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

/// The velocity (m/s) of the material point at world position p of a body with world twist
/// (ω, v₀) about the world origin: v₀ + ω × p.
#[inline(always)]
pub fn point_velocity<T: Real>(twist: &Motion<T>, p: &Vector3<T>) -> Vector3<T> {
    twist.lin + twist.ang.cross(p)
}

/// Adjoint of [`point_velocity`]: given v̄, adds (ω̄ += p × v̄, v̄₀ += v̄) to `twist_bar` and
/// returns p̄ = v̄ × ω.
#[inline(always)]
pub fn point_velocity_vjp(twist: &Motion<f64>, p: &Vector3<f64>, v_bar: &Vector3<f64>, twist_bar: &mut Motion<f64>) -> Vector3<f64> {
    twist_bar.ang += p.cross(v_bar);
    twist_bar.lin += v_bar;
    v_bar.cross(&twist.ang)
}

/// Adds the ground's wrench at every contact point of `model` into `f_ext` (per link, world
/// frame about the world origin; N·m, N): for a point c on link i, p = X_i·c, the application
/// point p_c = p − n·offset moves with v = [`point_velocity`](v_i, p_c), and
/// f_ext,i += [`ground_contact_wrench`](p, v). Source: spec §3.8.
pub fn contact_wrenches<T: Real>(model: &Model, pose: &[Transform<T>], twist: &[Motion<T>], f_ext: &mut [Force<T>]) {
    for cp in &model.contacts {
        let p = pose[cp.link].transform_point(&cp.local.map(c));
        let v = point_velocity(&twist[cp.link], &contact_application_point(&p, cp.offset));
        let (ang, lin) = ground_contact_wrench(&model.contact, &p, &v, cp.offset);
        f_ext[cp.link] += Force::new(ang, lin);
    }
}

/// Adjoint of [`contact_wrenches`]: given f̄_ext, adds X̄_i into `pose_bar` and v̄_i into
/// `twist_bar`.
pub fn contact_wrenches_vjp(
    model: &Model,
    pose: &[Transform<f64>],
    twist: &[Motion<f64>],
    f_ext_bar: &[Force<f64>],
    pose_bar: &mut [Transform<f64>],
    twist_bar: &mut [Motion<f64>],
) {
    for cp in &model.contacts {
        let x = &pose[cp.link];
        let p = x.transform_point(&cp.local);
        let pc = contact_application_point(&p, cp.offset);
        let v = point_velocity(&twist[cp.link], &pc);
        let fb = &f_ext_bar[cp.link];
        let (mut p_bar, v_bar) = ground_contact_wrench_vjp(&model.contact, &p, &v, cp.offset, &fb.ang, &fb.lin);
        p_bar += point_velocity_vjp(&twist[cp.link], &pc, &v_bar, &mut twist_bar[cp.link]);
        pose_bar[cp.link].accumulate(&x.transform_point_vjp(&cp.local, &p_bar).0);
    }
}

/// World positions and velocities of a muscle's via points.
fn via_points<T: Real>(muscle: &super::model::Muscle, pose: &[Transform<T>], twist: &[Motion<T>]) -> (Vec<Vector3<T>>, Vec<Vector3<T>>) {
    let points: Vec<Vector3<T>> = muscle.path.iter().map(|v| pose[v.link].transform_point(&v.local.map(c))).collect();
    let velocities = muscle.path.iter().zip(&points).map(|(v, p)| point_velocity(&twist[v.link], p)).collect();
    (points, velocities)
}

/// Adds every muscle's forces into `f_ext`: the via points P_k = X·local_k move with
/// Ṗ_k = [`point_velocity`]; `muscle_point_forces` gives F_k; f_ext,link_k += (P_k × F_k, F_k)
/// (spec §3.9). `models[m]` is the tension model of `model.muscles[m]`, `activations[m]` its input.
pub fn muscle_wrenches<T: Real, M: MuscleModel>(
    model: &Model,
    models: &[M],
    activations: &[T],
    pose: &[Transform<T>],
    twist: &[Motion<T>],
    f_ext: &mut [Force<T>],
) {
    for ((muscle, tension), &a) in model.muscles.iter().zip(models).zip(activations) {
        let (points, velocities) = via_points(muscle, pose, twist);
        let forces = muscle_point_forces(tension, &muscle.path, &points, &velocities, a);
        for ((via, p), f) in muscle.path.iter().zip(&points).zip(&forces) {
            let (ang, lin) = point_force_wrench(p, f);
            f_ext[via.link] += Force::new(ang, lin);
        }
    }
}

/// Adjoint of [`muscle_wrenches`]: given f̄_ext, adds X̄ into `pose_bar`, v̄ into `twist_bar` and
/// ā into `activations_bar`.
#[allow(clippy::too_many_arguments)] // the forward's inputs and one cotangent per input
pub fn muscle_wrenches_vjp<M: MuscleModel>(
    model: &Model,
    models: &[M],
    activations: &[f64],
    pose: &[Transform<f64>],
    twist: &[Motion<f64>],
    f_ext_bar: &[Force<f64>],
    pose_bar: &mut [Transform<f64>],
    twist_bar: &mut [Motion<f64>],
    activations_bar: &mut [f64],
) {
    for (m, ((muscle, tension), &a)) in model.muscles.iter().zip(models).zip(activations).enumerate() {
        let (points, velocities) = via_points(muscle, pose, twist);
        let forces = muscle_point_forces(tension, &muscle.path, &points, &velocities, a);
        let mut p_bar = Vec::with_capacity(points.len());
        let mut f_bar = Vec::with_capacity(points.len());
        for ((via, p), f) in muscle.path.iter().zip(&points).zip(&forces) {
            let fb = &f_ext_bar[via.link];
            let (pb, fbi) = point_force_wrench_vjp(p, f, &fb.ang, &fb.lin);
            p_bar.push(pb);
            f_bar.push(fbi);
        }
        let bar = muscle_point_forces_vjp(tension, &muscle.path, &points, &velocities, a, &f_bar);
        activations_bar[m] += bar.activation;
        for (k, via) in muscle.path.iter().enumerate() {
            let pb = p_bar[k] + bar.points[k] + point_velocity_vjp(&twist[via.link], &points[k], &bar.velocities[k], &mut twist_bar[via.link]);
            pose_bar[via.link].accumulate(&pose[via.link].transform_point_vjp(&via.local, &pb).0);
        }
    }
}

/// The forward workspace of one environment (no allocation in the substep loop beyond the
/// integrator's and joint forces' small vectors). Make one per thread with
/// [`StepWorkspace::new`] for the simulator's model.
#[derive(Clone, Debug)]
pub struct StepWorkspace<T: Real> {
    /// The dynamics stages' data of the current substep.
    pub dynamics: ForwardDynamics<T>,
    /// External wrenches per link of the current substep.
    pub f_ext: Vec<Force<T>>,
}

impl<T: Real> StepWorkspace<T> {
    /// Storage for `model`.
    pub fn new(model: &Model) -> Self {
        StepWorkspace { dynamics: ForwardDynamics::new(model), f_ext: vec![Force::zero(); model.links.len()] }
    }
}

/// The reverse sweep's workspace: the group's H-forming substep, the current substep, and the
/// cotangents.
#[derive(Clone, Debug)]
pub struct AdjointWorkspace {
    refresh: StepWorkspace<f64>,
    current: StepWorkspace<f64>,
    bar: ForwardDynamicsBar,
}

impl AdjointWorkspace {
    /// Storage for `model`.
    pub fn new(model: &Model) -> Self {
        AdjointWorkspace { refresh: StepWorkspace::new(model), current: StepWorkspace::new(model), bar: ForwardDynamicsBar::new(model) }
    }
}

/// A model prepared for stepping (contact points generated per `config.ground`), its step
/// configuration and one tension model per muscle. Immutable; share it across threads.
#[derive(Clone, Debug)]
pub struct Simulator<M: MuscleModel = LinearMuscle> {
    model: Model,
    config: StepConfig,
    muscles: Vec<M>,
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
        Ok(Simulator { model: prepare_model(model, config.ground), config, muscles })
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

    /// Stages 1–5 of a substep (module docs) at `state`: afterwards `work.dynamics.qdd` holds
    /// q̈, `work.f_ext` the external wrenches, and the stages' data their intermediates.
    pub fn substep_dynamics<T: Real>(
        &self,
        substep: usize,
        state: &State<T>,
        inputs: &Inputs<T>,
        mode: MassMatrixMode,
        work: &mut StepWorkspace<T>,
    ) -> Result<(), StepError> {
        let m = &self.model;
        let at = |source| StepError::Dynamics { substep, source };
        position_stage(m, &state.q, &mut work.dynamics).map_err(at)?;
        velocity_stage(m, &state.qd, &mut work.dynamics).map_err(at)?;
        work.f_ext.iter_mut().for_each(|f| *f = Force::zero());
        let (pose, twist) = (&work.dynamics.kinematics.pose, &work.dynamics.bias.velocity);
        contact_wrenches(m, pose, twist, &mut work.f_ext);
        muscle_wrenches(m, &self.muscles, &inputs.activations, pose, twist, &mut work.f_ext);
        let tau = joint_forces(m, &state.q, &state.qd, &inputs.ctrl);
        acceleration_stage(m, &state.qd, &tau, &work.f_ext, mode, &mut work.dynamics).map_err(at)
    }

    /// One substep (module docs) from `state`: (q', q̇'). Errors name the substep index.
    pub fn substep<T: Real>(
        &self,
        substep: usize,
        state: &State<T>,
        inputs: &Inputs<T>,
        mode: MassMatrixMode,
        work: &mut StepWorkspace<T>,
    ) -> Result<State<T>, StepError> {
        self.substep_dynamics(substep, state, inputs, mode, work)?;
        let h = self.config.substep_dt();
        let (q, qd) = integrate_joints(&self.model, &state.q, &state.qd, &work.dynamics.qdd, h, CONVENTIONS);
        check_finite(substep, "q", &q)?;
        check_finite(substep, "qd", &qd)?;
        Ok(State { q, qd })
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
        self.control_step_recording(state, inputs, work, |_| ())
    }

    /// [`Simulator::control_step`] on f64, keeping the [`Tape`] for
    /// [`Simulator::control_step_vjp`].
    pub fn control_step_taped(&self, state: &State<f64>, inputs: &Inputs<f64>, work: &mut StepWorkspace<f64>) -> Result<(State<f64>, Tape), StepError> {
        let mut states = Vec::with_capacity(self.config.substeps);
        let next = self.control_step_recording(state, inputs, work, |s| states.push(s.clone()))?;
        Ok((next, Tape { states, inputs: inputs.clone() }))
    }

    fn control_step_recording<T: Real>(
        &self,
        state: &State<T>,
        inputs: &Inputs<T>,
        work: &mut StepWorkspace<T>,
        mut record: impl FnMut(&State<T>),
    ) -> Result<State<T>, StepError> {
        self.check_call(state, inputs)?;
        let mut s = state.clone();
        for i in 0..self.config.substeps {
            record(&s);
            s = self.substep(i, &s, inputs, self.config.mass_matrix_mode(i), work)?;
        }
        Ok(s)
    }

    /// Adjoint of one substep whose stages 1–5 were just run into `work` at `state`
    /// ([`Simulator::substep_dynamics`]): given (q̄', q̇̄') in `state_bar`, replaces it with
    /// (q̄, q̇̄) and adds ū, ā into `inputs_bar`. `bar.mass_matrix` carries H̄ between the
    /// substeps of one factor group (flushed when `mode` is `Refresh`).
    #[allow(clippy::too_many_arguments)] // the forward's state, inputs, data, and cotangents
    fn substep_vjp(
        &self,
        substep: usize,
        state: &State<f64>,
        inputs: &Inputs<f64>,
        mode: MassMatrixMode,
        work: &StepWorkspace<f64>,
        bar: &mut ForwardDynamicsBar,
        state_bar: &mut State<f64>,
        inputs_bar: &mut Inputs<f64>,
    ) -> Result<(), StepError> {
        let m = &self.model;
        let at = |source| StepError::Dynamics { substep, source };
        let d = &work.dynamics;
        let h = self.config.substep_dt();
        let (q_int, qd_int, qdd_bar) = integrate_joints_vjp(m, &state.q, &state.qd, &d.qdd, h, CONVENTIONS, &state_bar.q, &state_bar.qd);
        bar.q.iter_mut().for_each(|x| *x = 0.0);
        bar.qd.iter_mut().for_each(|x| *x = 0.0);
        bar.tau.iter_mut().for_each(|x| *x = 0.0);
        bar.f_ext.iter_mut().for_each(|x| *x = Force::zero());
        acceleration_stage_vjp(m, &state.qd, d, &qdd_bar, mode, bar).map_err(at)?;
        let (q_joint, qd_joint, ctrl_bar) = joint_forces_vjp(m, &state.q, &bar.tau);
        let (pose, twist) = (&d.kinematics.pose, &d.bias.velocity);
        contact_wrenches_vjp(m, pose, twist, &bar.f_ext, &mut bar.kinematics.pose, &mut bar.velocity);
        muscle_wrenches_vjp(
            m,
            &self.muscles,
            &inputs.activations,
            pose,
            twist,
            &bar.f_ext,
            &mut bar.kinematics.pose,
            &mut bar.velocity,
            &mut inputs_bar.activations,
        );
        velocity_stage_vjp(m, &state.qd, d, bar).map_err(at)?;
        position_stage_vjp(m, &state.q, d, bar).map_err(at)?;
        for (k, x) in state_bar.q.iter_mut().enumerate() {
            *x = q_int[k] + q_joint[k] + bar.q[k];
        }
        for (k, x) in state_bar.qd.iter_mut().enumerate() {
            *x = qd_int[k] + qd_joint[k] + bar.qd[k];
        }
        for (u, b) in inputs_bar.ctrl.iter_mut().zip(&ctrl_bar) {
            *u += b;
        }
        check_finite(substep, "q_bar", &state_bar.q)?;
        check_finite(substep, "qd_bar", &state_bar.qd)
    }

    /// Adjoint of [`Simulator::control_step_taped`]: given the cotangent of the next state
    /// (q̄', q̇̄'), returns (q̄, q̇̄) of the start state and (ū, ā) of the inputs. Recomputes
    /// every substep's intermediates from the tape (module docs); cost ≈ one forward plus the
    /// adjoints, plus one more forward of each cached group's first substep.
    pub fn control_step_vjp(&self, tape: &Tape, next_state_bar: &State<f64>, work: &mut AdjointWorkspace) -> Result<(State<f64>, Inputs<f64>), StepError> {
        let cfg = &self.config;
        next_state_bar.check(&self.model)?;
        check_len("tape", cfg.substeps, tape.states.len())?;
        tape.inputs.check(&self.model)?;
        let mut state_bar = next_state_bar.clone();
        let mut inputs_bar = Inputs { ctrl: vec![0.0; tape.inputs.ctrl.len()], activations: vec![0.0; tape.inputs.activations.len()] };
        work.bar.clear();
        let group = cfg.mass_matrix_every;
        let first_of_last_group = (cfg.substeps - 1) / group * group;
        for start in (0..=first_of_last_group).rev().step_by(group) {
            let end = (start + group).min(cfg.substeps);
            self.substep_dynamics(start, &tape.states[start], &tape.inputs, MassMatrixMode::Refresh, &mut work.refresh)?;
            for i in (start + 1..end).rev() {
                work.current.dynamics.factor.copy_from_slice(&work.refresh.dynamics.factor);
                self.substep_dynamics(i, &tape.states[i], &tape.inputs, MassMatrixMode::Cached, &mut work.current)?;
                self.substep_vjp(i, &tape.states[i], &tape.inputs, MassMatrixMode::Cached, &work.current, &mut work.bar, &mut state_bar, &mut inputs_bar)?;
            }
            self.substep_vjp(start, &tape.states[start], &tape.inputs, MassMatrixMode::Refresh, &work.refresh, &mut work.bar, &mut state_bar, &mut inputs_bar)?;
        }
        Ok((state_bar, inputs_bar))
    }
}

/// A control step as one flat function for the gradient oracles: x = (q, q̇, u, a) ↦ (q', q̇');
/// [`ControlStepFn::vjp`] is its reverse sweep. A forward failure yields NaN outputs, which every
/// oracle reports.
pub struct ControlStepFn<M: MuscleModel = LinearMuscle> {
    /// The simulator.
    pub sim: Simulator<M>,
}

impl<M: MuscleModel> ControlStepFn<M> {
    /// x split into the state and the inputs.
    pub fn split<T: Real>(&self, x: &[T]) -> (State<T>, Inputs<T>) {
        let m = &self.sim.model;
        let (q, rest) = x.split_at(m.nq);
        let (qd, rest) = rest.split_at(m.nv);
        let (ctrl, act) = rest.split_at(m.actuators.len());
        (State { q: q.to_vec(), qd: qd.to_vec() }, Inputs { ctrl: ctrl.to_vec(), activations: act.to_vec() })
    }

    /// (q̄, q̇̄, ū, ā) = Jᵀ·(q̄', q̇̄') at x.
    pub fn vjp(&self, x: &[f64], y_bar: &[f64]) -> Result<Vec<f64>, StepError> {
        let m = &self.sim.model;
        check_len("x", self.input_len(), x.len())?;
        check_len("y_bar", m.nq + m.nv, y_bar.len())?;
        let (s, u) = self.split(x);
        let (_, tape) = self.sim.control_step_taped(&s, &u, &mut StepWorkspace::new(m))?;
        let bar = State { q: y_bar[..m.nq].to_vec(), qd: y_bar[m.nq..].to_vec() };
        let (sb, ub) = self.sim.control_step_vjp(&tape, &bar, &mut AdjointWorkspace::new(m))?;
        Ok([sb.q, sb.qd, ub.ctrl, ub.activations].concat())
    }

    fn input_len(&self) -> usize {
        let m = &self.sim.model;
        m.nq + m.nv + m.actuators.len() + m.muscles.len()
    }
}

impl<M: MuscleModel> shac_oracles::GenericFunction for ControlStepFn<M> {
    fn input_dim(&self) -> usize {
        self.input_len()
    }
    fn output_dim(&self) -> usize {
        self.sim.model.nq + self.sim.model.nv
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (s, u) = self.split(x);
        match self.sim.control_step(&s, &u, &mut StepWorkspace::new(&self.sim.model)) {
            Ok(n) => [n.q, n.qd].concat(),
            Err(_) => vec![c(f64::NAN); self.output_dim()],
        }
    }
}

/// The step's check for `shac check`: a 4-substep control step (H formed at substeps 0 and 2)
/// of a random 1–4 link tree with one motor per scalar dof, ground off (contact has its own
/// check; the property tests cover contact through the whole step).
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    vec![shac_oracles::NamedCheck {
        name: "sim::step: 4-substep control step (cached H every 2) on a random 1–4 link tree",
        run: |rng, opts| {
            let mut model = super::builder::random_tree(rng, 4);
            for i in 0..model.links.len() {
                let j = &model.links[i].joint;
                if j.kind.nv() == 1 {
                    let dof = j.v_start;
                    model.actuators.push(super::model::Actuator { name: String::new(), dof, gear: 1.0 });
                }
            }
            let s = super::builder::random_state(&model, rng);
            let ctrl = shac_oracles::check::standard_normal_vec(rng, model.actuators.len());
            let config = StepConfig { dt: 4.0 / 960.0, substeps: 4, mass_matrix_every: 2, ground: false };
            let f = ControlStepFn { sim: Simulator::new(&model, config).expect("valid config") };
            let x = [s.q, s.qd, ctrl].concat();
            let vjp = |x: &[f64], yb: &[f64]| f.vjp(x, yb).unwrap_or_else(|_| vec![f64::NAN; x.len()]);
            shac_oracles::check::dot_product_test_random(&f, vjp, &x, rng, opts)
        },
    }]
}
