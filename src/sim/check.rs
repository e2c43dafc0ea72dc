//! The simulator's oracle adaptors (each forward/adjoint pair flattened into a
//! [`GenericFunction`] and its VJP, for the dot-product tests of `shac_oracles::check`) and its
//! entries for `shac check` ([`selfchecks`]). The property tests (`proptests/sim_*.rs`) use the
//! same adaptors on many more random inputs.

use nalgebra::{RealField, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use shac_oracles::check::{dot_product_test_random, standard_normal_vec, CheckFailure, DotOptions, DotProductReport};
use shac_oracles::GenericFunction;

use super::builder::{random_state, random_tree};
use super::contact::{ground_contact_force, ground_contact_force_vjp};
use super::dynamics::{forward_dynamics, forward_dynamics_vjp, DynamicsError, ForwardDynamics, ForwardDynamicsBar, MassMatrixMode};
use super::integrate::{integrate_ball, integrate_ball_vjp, vector_at};
use super::joint::{quaternion_at, scalar_joint_force, scalar_joint_force_vjp};
use super::path::{PathBar, PathWork};
use super::model::{Actuator, ContactParams, Joint, JointType, Model, ViaPoint};
use super::muscle::{muscle_point_forces, muscle_point_forces_into, muscle_point_forces_vjp, path_length_and_speed, HillMuscle, LinearMuscle, MuscleModel};
use super::state::{check_len, State};
use super::step::{AdjointWorkspace, Inputs, Simulator, StepConfig, StepError, StepWorkspace};
use crate::scalar::{c, Real};
use shac_oracles::NamedCheck;

/// q̈(q, q̇, τ) of a model as one flat function: input (q, q̇, τ), output q̈, with the mass
/// matrix formed at q. [`ForwardDynamicsFn::vjp`] is its adjoint, [`forward_dynamics_vjp`].
pub struct ForwardDynamicsFn {
    /// The model.
    pub model: Model,
}

impl GenericFunction for ForwardDynamicsFn {
    fn input_dim(&self) -> usize {
        self.model.nq + 2 * self.model.nv
    }
    fn output_dim(&self) -> usize {
        self.model.nv
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (nq, nv) = (self.model.nq, self.model.nv);
        let mut d = ForwardDynamics::new(&self.model);
        // A failure (non-SPD H) yields NaN, which every oracle reports.
        match forward_dynamics(&self.model, &x[..nq], &x[nq..nq + nv], &x[nq + nv..], &[], MassMatrixMode::Refresh, &mut d) {
            Ok(()) => d.qacc,
            Err(_) => vec![c(f64::NAN); nv],
        }
    }
}

impl ForwardDynamicsFn {
    /// (q̄, q̇̄, τ̄) = Jᵀ q̈̄ at x = (q, q̇, τ).
    pub fn vjp(&self, x: &[f64], qdd_bar: &[f64]) -> Result<Vec<f64>, DynamicsError> {
        let m = &self.model;
        let (nq, nv) = (m.nq, m.nv);
        check_len("x", nq + 2 * nv, x.len())?;
        check_len("qdd_bar", nv, qdd_bar.len())?;
        let (q, qd, tau) = (&x[..nq], &x[nq..nq + nv], &x[nq + nv..]);
        let mut d = ForwardDynamics::new(m);
        forward_dynamics(m, q, qd, tau, &[], MassMatrixMode::Refresh, &mut d)?;
        let mut bar = ForwardDynamicsBar::new(m);
        bar.qacc.copy_from_slice(qdd_bar);
        forward_dynamics_vjp(m, q, qd, &d, MassMatrixMode::Refresh, &mut bar)?;
        Ok([bar.q, bar.qd, bar.qfrc].concat())
    }
}

/// A control step as one flat function: x = (q, q̇, u, a) ↦ (q', q̇'); [`ControlStepFn::vjp`]
/// is its reverse sweep. A forward failure yields NaN outputs, which every oracle reports.
pub struct ControlStepFn<M: MuscleModel = LinearMuscle> {
    /// The simulator.
    pub sim: Simulator<M>,
}

impl<M: MuscleModel> ControlStepFn<M> {
    /// x split into the state and the inputs.
    pub fn split<T: Real>(&self, x: &[T]) -> (State<T>, Inputs<T>) {
        let m = self.sim.model();
        let (q, rest) = x.split_at(m.nq);
        let (qd, rest) = rest.split_at(m.nv);
        let (ctrl, act) = rest.split_at(m.actuators.len());
        (State { q: q.to_vec(), qd: qd.to_vec() }, Inputs { ctrl: ctrl.to_vec(), activations: act.to_vec() })
    }

    /// (q̄, q̇̄, ū, ā) = Jᵀ·(q̄', q̇̄') at x.
    pub fn vjp(&self, x: &[f64], y_bar: &[f64]) -> Result<Vec<f64>, StepError> {
        let m = self.sim.model();
        check_len("x", self.input_dim(), x.len())?;
        check_len("y_bar", m.nq + m.nv, y_bar.len())?;
        let (s, u) = self.split(x);
        let (_, tape) = self.sim.control_step_taped(&s, &u, &mut StepWorkspace::new(m))?;
        let bar = State { q: y_bar[..m.nq].to_vec(), qd: y_bar[m.nq..].to_vec() };
        let (sb, ub) = self.sim.control_step_vjp(&tape, &bar, &mut AdjointWorkspace::new(m))?;
        Ok([sb.q, sb.qd, ub.ctrl, ub.activations].concat())
    }
}

impl<M: MuscleModel> GenericFunction for ControlStepFn<M> {
    fn input_dim(&self) -> usize {
        let m = self.sim.model();
        m.nq + m.nv + m.actuators.len() + m.muscles.len()
    }
    fn output_dim(&self) -> usize {
        self.sim.model().nq + self.sim.model().nv
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (s, u) = self.split(x);
        match self.sim.control_step(&s, &u, &mut StepWorkspace::new(self.sim.model())) {
            Ok(n) => [n.q, n.qd].concat(),
            Err(_) => vec![c(f64::NAN); self.output_dim()],
        }
    }
}

/// [`scalar_joint_force`] flattened: x = (q, q̇) ↦ (τ).
pub struct ScalarJointCheck(pub Joint);

impl GenericFunction for ScalarJointCheck {
    fn input_dim(&self) -> usize {
        2
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        vec![scalar_joint_force(&self.0, x[0], x[1])]
    }
}

impl ScalarJointCheck {
    /// The adjoint in the flattened layout, from [`scalar_joint_force_vjp`].
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let (q, qd) = scalar_joint_force_vjp(&self.0, x[0], ybar[0]);
        vec![q, qd]
    }
}

/// [`integrate_ball`] flattened: x = (r (w, x, y, z), ω, ω̇) ↦ (r', ω').
pub struct BallStepCheck {
    /// The step (s).
    pub h: f64,
}

impl GenericFunction for BallStepCheck {
    fn input_dim(&self) -> usize {
        10
    }
    fn output_dim(&self) -> usize {
        7
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (r, w) = integrate_ball(&quaternion_at(x, 0), &vector_at(x, 4), &vector_at(x, 7), self.h);
        vec![r.w, r.i, r.j, r.k, w.x, w.y, w.z]
    }
}

impl BallStepCheck {
    /// The adjoint in the flattened layout, from [`integrate_ball_vjp`].
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let (rb, wb, ab) = integrate_ball_vjp(&quaternion_at(x, 0), &vector_at(x, 4), &vector_at(x, 7), self.h, &quaternion_at(ybar, 0), &vector_at(ybar, 4));
        let mut out = vec![rb.w, rb.i, rb.j, rb.k];
        out.extend(wb.iter().chain(ab.iter()));
        out
    }
}

/// [`ground_contact_force`] flattened: x = (p, v) ↦ F.
pub struct ContactForceCheck {
    /// The material.
    pub params: ContactParams,
    /// The point's offset (m).
    pub offset: f64,
}

impl GenericFunction for ContactForceCheck {
    fn input_dim(&self) -> usize {
        6
    }
    fn output_dim(&self) -> usize {
        3
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (p, v) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
        ground_contact_force(&self.params, &p, &v, self.offset).as_slice().to_vec()
    }
}

impl ContactForceCheck {
    /// The adjoint in the flattened layout, from [`ground_contact_force_vjp`].
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let (p, v) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
        let fb = Vector3::new(ybar[0], ybar[1], ybar[2]);
        let (pb, vb) = ground_contact_force_vjp(&self.params, &p, &v, self.offset, &fb);
        vec![pb.x, pb.y, pb.z, vb.x, vb.y, vb.z]
    }
}

/// [`muscle_point_forces`] flattened: x = (P (3n), Ṗ (3n), a) ↦ F (3n), for the via-point
/// links of `path`.
pub struct MuscleForcesCheck<M: MuscleModel> {
    /// The muscle model.
    pub model: M,
    /// The path (only the links are used).
    pub path: Vec<ViaPoint>,
}

/// Consecutive triples of `x` as 3-vectors.
pub fn vectors_of<T: Real>(x: &[T]) -> Vec<Vector3<T>> {
    x.chunks(3).map(|c| Vector3::new(c[0], c[1], c[2])).collect()
}

impl<M: MuscleModel> GenericFunction for MuscleForcesCheck<M> {
    fn input_dim(&self) -> usize {
        6 * self.path.len() + 1
    }
    fn output_dim(&self) -> usize {
        3 * self.path.len()
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let n = self.path.len();
        let (p, v) = (vectors_of(&x[..3 * n]), vectors_of(&x[3 * n..6 * n]));
        let forces = muscle_point_forces(&self.model, &self.path, &p, &v, x[6 * n]);
        forces.iter().flat_map(|f| [f.x, f.y, f.z]).collect()
    }
}

impl<M: MuscleModel> MuscleForcesCheck<M> {
    /// The adjoint in the flattened layout, from [`muscle_point_forces_vjp`].
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let n = self.path.len();
        let (p, v) = (vectors_of(&x[..3 * n]), vectors_of(&x[3 * n..6 * n]));
        let mut bar = PathBar::default();
        let mut fwd = PathWork { points: p, velocities: v, ..PathWork::default() };
        let at = muscle_point_forces_into(&self.model, &self.path, &mut fwd, x[6 * n]);
        let activation_bar = muscle_point_forces_vjp(&self.model, &self.path, &fwd, at, &vectors_of(ybar), &mut bar);
        let mut out: Vec<f64> = bar.points.iter().flat_map(|f| [f.x, f.y, f.z]).collect();
        // A speed-independent tension leaves Ṗ̄ empty: its cotangent is zero.
        out.extend(bar.velocities.iter().flat_map(|f| [f.x, f.y, f.z]));
        out.resize(6 * n, 0.0);
        out.push(activation_bar);
        out
    }
}

type CheckResult = Result<DotProductReport, CheckFailure>;

/// q̈(q, q̇, τ) on a random tree of 1–6 links and a random state.
fn forward_dynamics_check(rng: &mut ChaCha8Rng, opts: &DotOptions) -> CheckResult {
    let model = random_tree(rng, 6);
    let s = random_state(&model, rng);
    let tau = standard_normal_vec(rng, model.nv);
    let x = [s.q, s.qd, tau].concat();
    let f = ForwardDynamicsFn { model };
    let vjp = |x: &[f64], yb: &[f64]| f.vjp(x, yb).unwrap_or_else(|_| vec![f64::NAN; x.len()]);
    dot_product_test_random(&f, vjp, &x, rng, opts)
}

/// The scalar joint force below, inside and above its range, q kept ≥ 0.05 rad from each bound
/// (the finite differences move it by ≤ 10⁻⁴).
fn scalar_joint_check(rng: &mut ChaCha8Rng, opts: &DotOptions) -> CheckResult {
    let (lower, upper) = (-0.5, 0.8);
    let joint = Joint {
        name: String::new(),
        kind: JointType::Revolute,
        axis: Vector3::z(),
        q_start: 0,
        v_start: 0,
        stiffness: rng.random_range(0.0..5.0),
        damping: rng.random_range(0.0..2.0),
        armature: 0.0,
        target: rng.random_range(-0.3..0.3),
        range: Some((lower, upper)),
        limit_ke: rng.random_range(10.0..1000.0),
        limit_kd: rng.random_range(0.0..10.0),
    };
    let q = match rng.random_range(0..3) {
        0 => rng.random_range(lower - 1.0..lower - 0.05),
        1 => rng.random_range(lower + 0.05..upper - 0.05),
        _ => rng.random_range(upper + 0.05..upper + 1.0),
    };
    let x = [q, rng.random_range(-3.0..3.0)];
    let f = ScalarJointCheck(joint);
    dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
}

/// The contact force of a penetrating point with the Hopper's material (DiffRL's
/// `envs/hopper.py`), drawn until it lies ≥ 0.01 m from the surface, ≥ 0.01 m/s from v_n = 0 and
/// ≥ 10% of μ·ke·d from the friction cap (the finite differences move each by ≤ 10⁻⁴ of its
/// scale), so either friction regime occurs.
fn contact_check(rng: &mut ChaCha8Rng, opts: &DotOptions) -> CheckResult {
    let f = ContactForceCheck { params: ContactParams { ke: 2e4, kd: 1e3, kf: 1e3, mu: 0.9 }, offset: rng.random_range(0.0..0.1) };
    let x = loop {
        let d: f64 = rng.random_range(0.01..0.05);
        let vz: f64 = rng.random_range(-1.0..1.0);
        let (vx, vy): (f64, f64) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let cap = f.params.mu * f.params.ke * d;
        let gap = (f.params.kf * vx.hypot(vy) - cap).abs();
        if vz.abs() >= 0.01 && gap >= 0.1 * cap {
            break [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), f.offset - d, vx, vy, vz];
        }
    };
    dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
}

/// One ball-joint step.
fn ball_step_check(rng: &mut ChaCha8Rng, opts: &DotOptions) -> CheckResult {
    let f = BallStepCheck { h: 1.0 / 240.0 };
    let x = standard_normal_vec(rng, 10);
    dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
}

/// Three via points ≥ 0.3 m apart over two links (one crossing, one same-link segment),
/// velocities with |L̇| ≥ 0.2, and an activation.
fn draw_muscle_path(rng: &mut ChaCha8Rng) -> (Vec<ViaPoint>, Vec<f64>) {
    let path = [0, 1, 1].map(|link| ViaPoint { link, local: Vector3::zeros() }).to_vec();
    loop {
        let x: Vec<f64> = (0..19).map(|_| rng.random_range(-1.0..1.0)).collect();
        let p = vectors_of(&x[..9]);
        let (_, speed) = path_length_and_speed(&p, &vectors_of(&x[9..18]));
        if (p[1] - p[0]).norm() >= 0.3 && (p[2] - p[1]).norm() >= 0.3 && speed.abs() >= 0.2 {
            let mut x = x;
            x[18] = x[18].abs();
            return (path, x);
        }
    }
}

/// Linear (reference) muscle point forces.
fn linear_muscle_check(rng: &mut ChaCha8Rng, opts: &DotOptions) -> CheckResult {
    let (path, x) = draw_muscle_path(rng);
    let f = MuscleForcesCheck { model: LinearMuscle { max_force: 300.0 }, path };
    dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
}

/// Hill-type muscle point forces; the tendon slack and v_max are set from the drawn geometry so
/// that l̃ = 1.2 and ṽ = −0.5, far from the kinks at l̃ = 1 and ṽ = −1.
fn hill_muscle_check(rng: &mut ChaCha8Rng, opts: &DotOptions) -> CheckResult {
    let (path, x) = draw_muscle_path(rng);
    let (length, speed) = path_length_and_speed(&vectors_of(&x[..9]), &vectors_of(&x[9..18]));
    let (l_opt, pen) = (0.5 * length, 0.2f64);
    let mut model = HillMuscle::new("selfcheck", 800.0, l_opt, length - 1.2 * l_opt * pen.cos(), pen).expect("valid parameters");
    model.curves.max_speed = speed.abs() / (0.5 * l_opt * pen.cos());
    let mut x = x;
    if speed > 0.0 {
        x[9..18].iter_mut().for_each(|v| *v = -*v);
    }
    let f = MuscleForcesCheck { model, path };
    dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
}

/// A 4-substep control step (H formed at substeps 0 and 2) of a random 1–4 link tree with one
/// motor per scalar dof, ground off (contact has its own check; the property tests cover
/// contact through the whole step).
fn control_step_check(rng: &mut ChaCha8Rng, opts: &DotOptions) -> CheckResult {
    let mut model = random_tree(rng, 4);
    for i in 0..model.links.len() {
        let j = &model.links[i].joint;
        if j.kind.nv() == 1 {
            let dof = j.v_start;
            model.actuators.push(Actuator { name: String::new(), dof, gear: 1.0, tendon: None });
        }
    }
    let s = random_state(&model, rng);
    let ctrl = standard_normal_vec(rng, model.actuators.len());
    let config = StepConfig { dt: 4.0 / 960.0, substeps: 4, mass_matrix_every: 2, ground: false };
    let f = ControlStepFn { sim: Simulator::new(&model, config).expect("valid config") };
    let x = [s.q, s.qd, ctrl].concat();
    let vjp = |x: &[f64], yb: &[f64]| f.vjp(x, yb).unwrap_or_else(|_| vec![f64::NAN; x.len()]);
    dot_product_test_random(&f, vjp, &x, rng, opts)
}

/// Every check of the simulator for `shac check`, lowest layer first.
pub fn selfchecks() -> Vec<NamedCheck> {
    vec![
        NamedCheck { name: "sim: forward dynamics q̈(q, q̇, τ) on a random 1–6 link tree", run: forward_dynamics_check },
        NamedCheck { name: "sim::joint: revolute/prismatic passive force with spring, damping and limits", run: scalar_joint_check },
        NamedCheck { name: "sim::contact: ground penalty force (normal spring-damper, capped friction)", run: contact_check },
        NamedCheck { name: "sim::integrate: ball-joint semi-implicit Euler step", run: ball_step_check },
        NamedCheck { name: "sim::muscle: linear (reference) muscle point forces along a via-point path", run: linear_muscle_check },
        NamedCheck { name: "sim::muscle: Hill-type muscle point forces along a via-point path", run: hill_muscle_check },
        NamedCheck { name: "sim::step: 4-substep control step (cached H every 2) on a random 1–4 link tree", run: control_step_check },
    ]
}
