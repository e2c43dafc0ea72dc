//! `sim::step`: the wrench assembly (contact, muscles), one substep and a whole control step
//! (with and without the cached mass matrix) against their reverse sweep by the dot-product
//! test (both oracles) on random articulated trees, some in contact, some with muscles; and the
//! tape's shape and the typed errors.

use nalgebra::{DMatrix, Vector3};
use proptest::prelude::*;
use rand::RngExt;
use shac::sim::builder::{random_state, random_tree_with, RandomTree};
use shac::sim::dynamics::{ForwardDynamics, MassMatrixMode};
use shac::sim::kinematics::{forward_kinematics, Kinematics};
use shac::sim::contact::{contact_application_point, contact_regime, ContactRegime};
use shac::sim::model::{ContactParams, ContactPoint, Model, Muscle, ViaPoint};
use shac::sim::muscle::LinearMuscle;
use shac::sim::state::State;
use shac::sim::step::{point_velocity, AdjointWorkspace, Inputs, Simulator, StepConfig, StepError, StepWorkspace};
use shac_oracles::check::{dot_product_test, standard_normal_vec, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::seed;
use shac_oracles::GenericFunction;

type Rng = rand_chacha::ChaCha8Rng;

/// A control step as a flat function x = (q, q̇, u, a) ↦ (q', q̇').
struct ControlStepFn {
    sim: Simulator<LinearMuscle>,
}

impl ControlStepFn {
    fn split<'a, T: Copy>(&self, x: &'a [T]) -> (State<T>, Inputs<T>)
    where
        T: shac::scalar::Real,
    {
        let m = self.sim.model();
        let (q, rest) = x.split_at(m.nq);
        let (qd, rest) = rest.split_at(m.nv);
        let (ctrl, act) = rest.split_at(m.actuators.len());
        (State { q: q.to_vec(), qd: qd.to_vec() }, Inputs { ctrl: ctrl.to_vec(), activations: act.to_vec() })
    }

    fn vjp(&self, x: &[f64], yb: &[f64]) -> Vec<f64> {
        let m = self.sim.model();
        let (s, u) = self.split(x);
        let mut work = StepWorkspace::new(m);
        let (_, tape) = self.sim.control_step_taped(&s, &u, &mut work).unwrap();
        let bar = State { q: yb[..m.nq].to_vec(), qd: yb[m.nq..].to_vec() };
        let (sb, ub) = self.sim.control_step_vjp(&tape, &bar, &mut AdjointWorkspace::new(m)).unwrap();
        [sb.q, sb.qd, ub.ctrl, ub.activations].concat()
    }
}

impl GenericFunction for ControlStepFn {
    fn input_dim(&self) -> usize {
        let m = self.sim.model();
        m.nq + m.nv + m.actuators.len() + m.muscles.len()
    }
    fn output_dim(&self) -> usize {
        self.sim.model().nq + self.sim.model().nv
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (s, u) = self.split(x);
        let mut work = StepWorkspace::new(self.sim.model());
        match self.sim.control_step(&s, &u, &mut work) {
            Ok(n) => [n.q, n.qd].concat(),
            // A failure yields NaN, which every oracle reports.
            Err(_) => vec![shac::scalar::c(f64::NAN); self.output_dim()],
        }
    }
}

/// What a random case contains.
#[derive(Clone, Copy, Debug)]
struct Case {
    contact: bool,
    muscles: bool,
    substeps: usize,
    mass_matrix_every: usize,
}

/// A random tree (1–5 links) with one actuator per scalar dof (gear ∈ [0.5, 2]), a random state,
/// and, as asked: contact points on massive links whose depths at the start state are drawn in
/// ±[0.005, 0.03] m (about half in contact), with a soft material (ke 1e3 N/m, kd 1e2, kf 10,
/// μ 0.5) so that the explicit step stays stable for contact points of effective mass down to
/// ≈0.05 kg (kf·h/m ≈ 0.2, √(ke/m)·h ≈ 0.15; the reference's materials assume kilograms), with
/// either friction regime (kf·|v_t| ≈ 10 N against μ·ke·d ≈ 5 N); 1–3 muscles of
/// 2–3 via points on distinct links. Muscles and contact only on links with mass, so no contact
/// force acts on a massless link (whose only inertia is armature, a stiff explicit step).
fn random_case(rng: &mut Rng, case: Case) -> (ControlStepFn, Vec<f64>) {
    let opts = RandomTree { min_links: 1, max_links: 5, ..RandomTree::default() };
    let mut m: Model = random_tree_with(rng, &opts);
    let s = random_state(&m, rng);
    for link in &m.links {
        if link.joint.kind.nv() == 1 {
            m.actuators.push(shac::sim::model::Actuator { name: String::new(), dof: link.joint.v_start, gear: rng.random_range(0.5..2.0) });
        }
    }
    let massive: Vec<usize> = (0..m.links.len()).filter(|&i| m.links[i].inertia.mass > 0.0).collect();
    if case.contact {
        m.contact = ContactParams { ke: 1e3, kd: 1e2, kf: 10.0, mu: 0.5 };
        let mut kin = Kinematics::<f64>::new(&m);
        forward_kinematics(&m, &s.q, &mut kin).unwrap();
        for &i in &massive {
            for _ in 0..rng.random_range(1..=2usize) {
                let local = Vector3::from_fn(|_, _| rng.random_range(-0.1..0.1));
                let z = kin.pose[i].transform_point(&local).z;
                let depth = rng.random_range(0.005..0.03) * if rng.random_range(0.0..1.0) < 0.5 { 1.0 } else { -1.0 };
                m.contacts.push(ContactPoint { link: i, local, offset: z + depth });
            }
        }
    }
    if case.muscles && massive.len() >= 2 {
        for k in 0..rng.random_range(1..=3usize) {
            let n = rng.random_range(2..=3usize);
            let mut path: Vec<ViaPoint> = Vec::new();
            while path.len() < n {
                let link = massive[rng.random_range(0..massive.len())];
                if path.last().is_some_and(|p| p.link == link) {
                    continue;
                }
                path.push(ViaPoint { link, local: Vector3::from_fn(|_, _| rng.random_range(-0.2..0.2)) });
            }
            m.muscles.push(Muscle { name: format!("m{k}"), path, f0: 100.0, lm: 1.0, lt: 1.0, lmax: 1.0, pen_angle: 0.0 });
        }
    }
    let config = StepConfig { dt: case.substeps as f64 / 960.0, substeps: case.substeps, mass_matrix_every: case.mass_matrix_every, ground: true };
    let tensions = m.muscles.iter().map(|_| LinearMuscle { max_force: rng.random_range(1.0..20.0) }).collect();
    let sim = Simulator::with_muscles(&m, config, tensions).unwrap();
    let mut x = [s.q, s.qd].concat();
    x.extend(standard_normal_vec(rng, m.actuators.len()));
    x.extend((0..m.muscles.len()).map(|_| rng.random_range(0.0..1.0)));
    (ControlStepFn { sim }, x)
}

/// κ(H + armature) = λ_max/λ_min at q.
fn condition_number(m: &Model, q: &[f64]) -> f64 {
    let mut d = ForwardDynamics::<f64>::new(m);
    let zero = vec![0.0; m.nv];
    shac::sim::dynamics::forward_dynamics(m, q, &zero, &zero, &[], MassMatrixMode::Refresh, &mut d).unwrap();
    let e = DMatrix::from_row_slice(m.nv, m.nv, &d.mass_matrix).symmetric_eigenvalues();
    e.max() / e.min()
}

/// The contact regimes (in contact, approaching, friction capped) of every contact point at the
/// start of every substep of the control step from x: the step is smooth in x wherever this
/// signature does not change (`sim::contact` module docs: the law has kinks only there; the
/// random trees have no joint limits).
fn regime_signature(f: &ControlStepFn, x: &[f64]) -> Option<Vec<ContactRegime>> {
    let m = f.sim.model();
    let (s, u) = f.split(x);
    let mut work = StepWorkspace::new(m);
    let (_, tape) = f.sim.control_step_taped(&s, &u, &mut work).ok()?;
    let mut out = Vec::new();
    for (i, st) in tape.states.iter().enumerate() {
        f.sim.substep_dynamics(i, st, &u, f.sim.config().mass_matrix_mode(i), &mut work).ok()?;
        let (pose, twist) = (&work.dynamics.kinematics.pose, &work.dynamics.bias.velocity);
        for cp in &m.contacts {
            let p = pose[cp.link].transform_point(&cp.local);
            let v = point_velocity(&twist[cp.link], &contact_application_point(&p, cp.offset));
            out.push(contact_regime(&m.contact, &p, &v, cp.offset));
        }
    }
    Some(out)
}

/// The dot-product test of a control step at x along a random direction whose finite-difference
/// stencil stays inside one smooth piece: the regime signature must be the same at x ± t·dir for
/// t = δ/2, δ, 2δ, 4δ, where δ = 2η^{1/3}·max(1, ‖x‖∞)/‖dir‖∞ is twice the oracle's base step (its
/// stencil reaches 2× the base step; `shac_oracles::fd`). Up to 8 directions are drawn; a case
/// without any is rejected (at most a few percent of cases: each of ≤ 10 points × 16 substeps
/// must keep its regime under a ≈10⁻³ perturbation).
///
/// The finite-difference noise level is scaled by the largest κ(H) over the substeps' start
/// states: each q̈ comes from a solve with H, whose relative forward error is ≲ c·n·ε·κ(H)
/// (Higham, Accuracy and Stability of Numerical Algorithms, Thm 10.4), as in `sim_dynamics`.
fn check(f: &ControlStepFn, x: &[f64], rng: &mut Rng) -> Result<(), TestCaseError> {
    let m = f.sim.model();
    let (s, u) = f.split(x);
    let (_, tape) = f.sim.control_step_taped(&s, &u, &mut StepWorkspace::new(m)).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let kappa = tape.states.iter().map(|st| condition_number(m, &st.q)).fold(1.0, f64::max);
    let mut opts = DotOptions::default();
    opts.fd.relative_noise *= kappa;
    let base = regime_signature(f, x);
    prop_assume!(base.is_some());
    let scale = x.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let smooth_along = |dir: &[f64]| {
        let delta = 2.0 * opts.fd.relative_noise.cbrt() * scale / dir.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        [0.5, 1.0, 2.0, 4.0, -0.5, -1.0, -2.0, -4.0].iter().all(|t| {
            let xt: Vec<f64> = x.iter().zip(dir).map(|(a, d)| a + t * delta * d).collect();
            regime_signature(f, &xt) == base
        })
    };
    let dir = (0..8).map(|_| standard_normal_vec(rng, f.input_dim())).find(|d| smooth_along(d));
    prop_assume!(dir.is_some(), "every direction crosses a contact-regime boundary");
    let yb = standard_normal_vec(rng, f.output_dim());
    dot_product_test(f, |x, yb| f.vjp(x, yb), x, &dir.unwrap(), &yb, &opts).map_err(|e| TestCaseError::fail(e.to_string()))?;
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// One substep (h = 1/960 s) with contact and muscles against both oracles.
    #[test]
    fn substep_passes_dot_product_test(s in seed()) {
        let mut rng = seeded_rng(s);
        let (f, x) = random_case(&mut rng, Case { contact: true, muscles: true, substeps: 1, mass_matrix_every: 1 });
        check(&f, &x, &mut rng)?;
    }

    /// A 16-substep control step (dt = 1/60 s), with H formed every substep, every 4 or once
    /// (the reference's caching), in or out of contact, with or without muscles.
    #[test]
    fn control_step_passes_dot_product_test(s in seed(), every in prop::sample::select(vec![1usize, 4, 16]), contact: bool, muscles: bool) {
        let mut rng = seeded_rng(s);
        let (f, x) = random_case(&mut rng, Case { contact, muscles, substeps: 16, mass_matrix_every: every });
        check(&f, &x, &mut rng)?;
    }

    /// A control step whose substep count K does not divide (5 substeps, H every 2): the
    /// groups {0, 1}, {2, 3}, {4}.
    #[test]
    fn ragged_caching_groups_pass_dot_product_test(s in seed()) {
        let mut rng = seeded_rng(s);
        let (f, x) = random_case(&mut rng, Case { contact: true, muscles: false, substeps: 5, mass_matrix_every: 2 });
        check(&f, &x, &mut rng)?;
    }
}

/// The tape holds one state per substep, the first the start state, and caching changes the
/// result (H is really reused).
#[test]
fn tape_holds_substep_boundaries_and_caching_reuses_h() {
    let mut rng = seeded_rng(7);
    let (f, x) = random_case(&mut rng, Case { contact: true, muscles: true, substeps: 16, mass_matrix_every: 16 });
    let m = f.sim.model();
    let (s, u) = f.split(&x);
    let mut work = StepWorkspace::new(m);
    let (next, tape) = f.sim.control_step_taped(&s, &u, &mut work).unwrap();
    assert_eq!(tape.states.len(), 16);
    assert_eq!(tape.states[0], s);
    let every = Simulator::with_muscles(m, StepConfig { mass_matrix_every: 1, ..*f.sim.config() }, f.sim.muscles().to_vec()).unwrap();
    let fresh = every.control_step(&s, &u, &mut work).unwrap();
    assert_ne!(fresh, next, "with K = 16 H is formed once, so the step differs from K = 1");
}

/// Bad lengths, non-finite states and bad configurations are typed errors, never panics.
#[test]
fn bad_input_is_reported() {
    let mut rng = seeded_rng(3);
    let (f, x) = random_case(&mut rng, Case { contact: false, muscles: false, substeps: 2, mass_matrix_every: 1 });
    let m = f.sim.model();
    let (s, u) = f.split(&x);
    let mut work = StepWorkspace::new(m);
    let short = State { q: s.q[1..].to_vec(), qd: s.qd.clone() };
    assert!(matches!(f.sim.control_step(&short, &u, &mut work), Err(StepError::State(_))));
    let mut nan = s.clone();
    nan.qd[0] = f64::NAN;
    assert!(matches!(f.sim.control_step(&nan, &u, &mut work), Err(StepError::NonFinite { quantity: "qd", index: 0, .. })));
    let mut huge = s.clone();
    huge.qd.iter_mut().for_each(|v| *v = 1e300);
    let err = f.sim.control_step(&huge, &u, &mut work).unwrap_err();
    assert!(matches!(err, StepError::NonFinite { .. } | StepError::Dynamics { .. }), "{err}");
    let bad = StepConfig { substeps: 0, ..*f.sim.config() };
    assert!(matches!(Simulator::new(m, bad), Err(StepError::Config(_))));
    let bad = StepConfig { dt: f64::NAN, ..*f.sim.config() };
    assert!(Simulator::new(m, bad).unwrap_err().to_string().contains("dt"));
}
