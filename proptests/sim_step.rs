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
use shac::sim::check::ControlStepFn;
use shac::sim::contact::{contact_application_point, contact_regime, point_velocity, ContactRegime};
use shac::sim::model::{ContactParams, ContactPoint, Model, Muscle, ViaPoint};
use shac::sim::muscle::LinearMuscle;
use shac::sim::state::State;
use shac::sim::step::{Inputs, Simulator, StepConfig, StepError, StepWorkspace};
use shac_oracles::check::{dot_product_test, smooth_direction, standard_normal_vec, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::seed;
use shac_oracles::GenericFunction;

type Rng = rand_chacha::ChaCha8Rng;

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
fn random_case(rng: &mut Rng, case: Case) -> (ControlStepFn<LinearMuscle>, Vec<f64>) {
    let opts = RandomTree { min_links: 1, max_links: 5, ..RandomTree::default() };
    let mut m: Model = random_tree_with(rng, &opts);
    let s = random_state(&m, rng);
    for link in &m.links {
        if link.joint.kind.nv() == 1 {
            m.actuators.push(shac::sim::model::Actuator { name: String::new(), dof: link.joint.v_start, gear: rng.random_range(0.5..2.0), tendon: None });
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
    let e = DMatrix::from_row_slice(m.nv, m.nv, &d.qm).symmetric_eigenvalues();
    e.max() / e.min()
}

/// The contact regimes (in contact, approaching, friction capped) of every contact point at the
/// start of every substep of the control step from x: the step is smooth in x wherever this
/// signature does not change (`sim::contact` module docs: the law has kinks only there; the
/// random trees have no joint limits).
fn regime_signature(f: &ControlStepFn<LinearMuscle>, x: &[f64]) -> Option<Vec<ContactRegime>> {
    let m = f.sim.model();
    let (s, u) = f.split(x);
    let mut work = StepWorkspace::new(m);
    let (_, tape) = f.sim.control_step_taped(&s, &u, &mut work).ok()?;
    let mut out = Vec::new();
    for (i, st) in tape.states.iter().enumerate() {
        f.sim.substep_dynamics(i, st, &u, f.sim.config().mass_matrix_mode(i), &mut work).ok()?;
        let (pose, twist) = (&work.data.kinematics.pose, &work.data.cvel);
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
fn check(f: &ControlStepFn<LinearMuscle>, x: &[f64], rng: &mut Rng) -> Result<(), TestCaseError> {
    let m = f.sim.model();
    let (s, u) = f.split(x);
    let (_, tape) = f.sim.control_step_taped(&s, &u, &mut StepWorkspace::new(m)).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let kappa = tape.states.iter().map(|st| condition_number(m, &st.q)).fold(1.0, f64::max);
    let mut opts = DotOptions::default();
    opts.fd.relative_noise *= kappa;
    prop_assume!(regime_signature(f, x).is_some());
    let dir = smooth_direction(x, |z| regime_signature(f, z), &opts, rng, 8);
    prop_assume!(dir.is_some(), "every direction crosses a contact-regime boundary");
    let yb = standard_normal_vec(rng, f.output_dim());
    dot_product_test(f, |x, yb| f.vjp(x, yb).unwrap(), x, &dir.unwrap(), &yb, &opts).map_err(|e| TestCaseError::fail(e.to_string()))?;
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

/// E = ½q̇ᵀ(H + armature)q̇ − Σ mᵢ g·comᵢ (J): kinetic plus potential energy.
fn energy(m: &Model, s: &State<f64>) -> f64 {
    let mut d = ForwardDynamics::<f64>::new(m);
    let zero = vec![0.0; m.nv];
    shac::sim::dynamics::forward_dynamics(m, &s.q, &s.qd, &zero, &[], MassMatrixMode::Refresh, &mut d).unwrap();
    let h = DMatrix::from_row_slice(m.nv, m.nv, &d.qm);
    let qd = nalgebra::DVector::from_column_slice(&s.qd);
    let kinetic = 0.5 * (qd.transpose() * h * &qd)[0];
    let potential: f64 = m.links.iter().zip(&d.kinematics.pose).map(|(l, x)| -l.inertia.mass * m.gravity.dot(&x.transform_point(&l.inertia.com))).sum();
    kinetic + potential
}

/// Σ Iᵢvᵢ, the spatial momentum about the world origin (world frame).
fn momentum(m: &Model, s: &State<f64>) -> [f64; 6] {
    let mut kin = Kinematics::<f64>::new(m);
    forward_kinematics(m, &s.q, &mut kin).unwrap();
    let mut v = vec![shac::spatial::Motion::zero(); m.links.len()];
    shac::sim::kinematics::body_velocities(m, &kin, &s.qd, &mut v).unwrap();
    let mut total = shac::spatial::Force::<f64>::zero();
    for (i, vi) in kin.inertia.iter().zip(&v) {
        total += i.apply(vi);
    }
    total.to_array()
}

/// The largest |g(sₖ) − g(s₀)| over the substep states of `control_steps` control steps
/// (no contact, no inputs) of `sim` from `s`.
fn max_drift(sim: &Simulator, s: &State<f64>, control_steps: usize, g: impl Fn(&State<f64>) -> Vec<f64>) -> f64 {
    let m = sim.model();
    let g0 = g(s);
    let mut work = StepWorkspace::new(m);
    let mut s = s.clone();
    let mut worst = 0.0f64;
    for _ in 0..control_steps {
        s = sim.control_step(&s, &Inputs::zeros(m), &mut work).unwrap();
        let gs = g(&s);
        worst = worst.max(gs.iter().zip(&g0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
    }
    worst
}

/// The drift order p = log₂(drift(h)/drift(h/2)) over a fixed time (8 control steps of 1/60 s,
/// 16 vs 32 substeps), and drift(h) relative to `scale`.
fn drift_order(m: &Model, s: &State<f64>, scale: f64, g: impl Fn(&State<f64>) -> Vec<f64> + Copy) -> (f64, f64) {
    let run = |substeps| {
        let sim = Simulator::new(m, StepConfig { dt: 1.0 / 60.0, substeps, mass_matrix_every: 1, ground: false }).unwrap();
        max_drift(&sim, s, 8, g)
    };
    let (coarse, fine) = (run(16), run(32));
    ((coarse / fine).log2(), coarse / scale)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Without contact, damping, springs or actuation, the energy of a random tree (armature
    /// included, a constant added inertia) drifts only at semi-implicit Euler's first order:
    /// halving h over the same 0.133 s halves the largest drift (order p ≥ 0.8, allowing for the
    /// O(h²) terms at h = 1/960 s), and that drift stays below 5% of the energy scale
    /// 1 J + M·g·(1 m) (M the total mass). Velocities ~N(0, 0.25²) keep the trees out
    /// of chaotic tumbling, where the asymptotic regime needs far smaller h.
    #[test]
    fn energy_drifts_at_first_order(s in seed()) {
        let mut rng = seeded_rng(s);
        let m = random_tree_with(&mut rng, &RandomTree { min_links: 1, max_links: 4, massless_links: false, ..RandomTree::default() });
        let mut st = random_state(&m, &mut rng);
        st.qd.iter_mut().for_each(|v| *v *= 0.25);
        let scale = 1.0 + m.total_mass() * 9.81;
        let (p, rel) = drift_order(&m, &st, scale, |x| vec![energy(&m, x)]);
        prop_assert!(p >= 0.8 && rel <= 0.05, "energy drift order {p}, relative size {rel}");
    }

    /// A floating tree in free flight (no gravity, armature, contact or inputs) conserves its
    /// spatial momentum Σ Iᵢvᵢ up to semi-implicit Euler's first-order drift (same test as the
    /// energy's: order p ≥ 0.8 under halving h, drift ≤ 5% of the momentum's size + 1).
    #[test]
    fn momentum_is_conserved_in_free_flight(s in seed()) {
        let mut rng = seeded_rng(s);
        let opts = RandomTree { min_links: 1, max_links: 4, free_root: true, nested_free: true, armature: false, massless_links: false, gravity: Vector3::zeros() };
        let m = random_tree_with(&mut rng, &opts);
        let mut st = random_state(&m, &mut rng);
        st.qd.iter_mut().for_each(|v| *v *= 0.25);
        let scale = 1.0 + momentum(&m, &st).iter().map(|x| x.abs()).fold(0.0, f64::max);
        let (p, rel) = drift_order(&m, &st, scale, |x| momentum(&m, x).to_vec());
        prop_assert!((p >= 0.8 || rel <= 1e-12) && rel <= 0.05, "momentum drift order {p}, relative size {rel}");
    }
}

/// A 40 kg box (0.4 × 0.3 × 0.2 m, about the Ant torso's mass) set on the ground sliding at
/// 0.1 m/s, with the Ant's material (`envs/ant.py`: ke 4e4, kd 1e4, kf 3e3, μ 0.75), settles: after
/// 10 s (600 control steps of 16 substeps) its speed is below 1e-3 m/s and rad/s and its centre
/// sits at the penalty equilibrium, half-height − m·g/(4·ke) (four bottom corners carry it), to within 1e-5 m. (The damping is
/// proportional to depth and acts only while approaching, so the bounce decays at only
/// ≈ 4·kd·d/(4m) ≈ 0.6/s; from ≈0.1 m/s that is ≈ 2.5e-4 m/s after 10 s.)
#[test]
fn a_resting_box_settles() {
    use shac::sim::builder::{LinkSpec, ModelBuilder};
    use shac::sim::model::{JointType, Shape, ShapeKind};
    let (mass, half): (f64, Vector3<f64>) = (40.0, Vector3::new(0.2, 0.15, 0.1));
    let inertia = nalgebra::Matrix3::from_diagonal(&Vector3::new(half.y.powi(2) + half.z.powi(2), half.x.powi(2) + half.z.powi(2), half.x.powi(2) + half.y.powi(2))) * (mass / 3.0);
    let mut b = ModelBuilder::new();
    b.add_link(LinkSpec::new("box", None, JointType::Free).inertia(mass, Vector3::zeros(), inertia)).unwrap();
    let mut m = b.build();
    m.links[0].shapes.push(Shape { kind: ShapeKind::Box { half_extents: half }, pose: nalgebra::Isometry3::identity() });
    m.contact = ContactParams { ke: 4e4, kd: 1e4, kf: 3e3, mu: 0.75 };
    let sim = Simulator::new(&m, StepConfig::LOCOMOTION).unwrap();
    assert_eq!(sim.model().contacts.len(), 8);
    let mut s = State { q: vec![0.0, 0.0, half.z, 1.0, 0.0, 0.0, 0.0], qd: vec![0.0, 0.0, 0.0, 0.1, 0.0, 0.0] };
    let mut work = StepWorkspace::new(sim.model());
    for _ in 0..600 {
        s = sim.control_step(&s, &Inputs::zeros(&m), &mut work).unwrap();
    }
    // The box origin's velocity ṗ = v₀ + ω × p (q̇ is the world twist, v₀ at the world origin).
    let (w, v0, p) = (Vector3::new(s.qd[0], s.qd[1], s.qd[2]), Vector3::new(s.qd[3], s.qd[4], s.qd[5]), Vector3::new(s.q[0], s.q[1], s.q[2]));
    let speed = (v0 + w.cross(&p)).amax().max(w.amax());
    let rest = half.z - mass * 9.81 / (4.0 * 4e4);
    assert!(speed < 1e-3, "still moving: {:?} at {:?}", s.qd, s.q);
    assert!((s.q[2] - rest).abs() < 1e-5, "height {} vs equilibrium {rest}", s.q[2]);
}
