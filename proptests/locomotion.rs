//! The locomotion tasks: observation and reward adjoints pass the dot-product test against both
//! oracles; the z-up features equal the reference's y-up formulas on the rotated state; model
//! configuration (action strengths, contact points, dimensions) is the spec's.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use proptest::prelude::*;
use shac::envs::locomotion::check::ObsReward;
use shac::envs::locomotion::{Locomotion, StateDims};
use shac_oracles::check::{dot_product_test_random, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::{seed, vec_in, STEP};
use shac_oracles::GenericFunction;

/// Grid values in [lo, hi] shifted by half a grid step, so that no input sits exactly on a kink
/// of the reward (the height clips, e.g. Hopper's cap at z = 0), where finite differences would
/// straddle it; kinks stay within reach (1/512 away).
fn off_grid(n: usize, lo: f64, hi: f64) -> impl Strategy<Value = Vec<f64>> {
    vec_in(n, lo, hi).prop_map(|v| v.into_iter().map(|x| x + 0.5 * STEP).collect())
}

/// Inputs for `task`: positions within ±2 m (so heights span the clipped-height kinks and the
/// termination heights), any (unnormalised) quaternion, velocities ±5, actions in [−1, 1].
fn inputs(task: Locomotion) -> impl Strategy<Value = Vec<f64>> {
    let StateDims { nq, nv, act: na } = task.dims();
    (off_grid(nq, -2.0, 2.0), off_grid(nv, -5.0, 5.0), off_grid(na, -1.0, 1.0)).prop_map(|(q, qd, a)| [q, qd, a].concat())
}

fn check(task: Locomotion, x: &[f64], s: u64) -> Result<(), TestCaseError> {
    let f = ObsReward(task);
    let mut rng = seeded_rng(s);
    dot_product_test_random(&f, |x: &[f64], yb: &[f64]| f.vjp(x, yb), x, &mut rng, &DotOptions::default())?;
    Ok(())
}

/// The reference's `quat_rotate(u, v)` = (2w² − 1)v + 2w(u_v × v) + 2u_v(u_v·v), on (w, vec).
fn quat_rotate(w: f64, u: Vector3<f64>, v: Vector3<f64>) -> Vector3<f64> {
    v * (2.0 * w * w - 1.0) + u.cross(&v) * 2.0 * w + u * (2.0 * u.dot(&v))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Hopper: ⟨ȳ, J u⟩ (dual) = ⟨VJPᵀ ȳ, u⟩ (adjoint) ≈ FD for [obs, reward].
    #[test]
    fn hopper_obs_reward_dot_product(x in inputs(Locomotion::Hopper), s in seed()) {
        check(Locomotion::Hopper, &x, s)?;
    }

    /// Cheetah, as Hopper.
    #[test]
    fn cheetah_obs_reward_dot_product(x in inputs(Locomotion::Cheetah), s in seed()) {
        check(Locomotion::Cheetah, &x, s)?;
    }

    /// Ant, as Hopper.
    #[test]
    fn ant_obs_reward_dot_product(x in inputs(Locomotion::Ant), s in seed()) {
        check(Locomotion::Ant, &x, s)?;
    }

    /// Humanoid, as Hopper.
    #[test]
    fn humanoid_obs_reward_dot_product(x in inputs(Locomotion::Humanoid), s in seed()) {
        check(Locomotion::Humanoid, &x, s)?;
    }

    /// The z-up up and heading features equal the reference's y-up formulas evaluated on the
    /// rotated state: q_ref = C ⊗ q, p_ref = C p, C = rot(x, −π/2), features of
    /// q_ref ⊗ C⁻¹ against e_y and against the target direction with y zeroed. Exact up to
    /// rounding: 1e-12 is ~10⁴ ulps of these O(1) quantities, far below any formula error.
    #[test]
    fn free_torso_features_match_y_up_reference(
        quat in vec_in(4, -1.0, 1.0), p in vec_in(3, -2.0, 2.0), qd in vec_in(14, -3.0, 3.0),
    ) {
        let task = Locomotion::Ant;
        let mut q = task.nominal_state().0;
        q[..3].copy_from_slice(&p);
        q[3..7].copy_from_slice(&quat);
        let o = task.observation(&q, &qd, &[0.0; 8]);
        let c = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2);
        let ours = Quaternion::new(quat[0], quat[1], quat[2], quat[3]);
        let rel = c.quaternion() * ours * c.inverse().quaternion();
        let (w, u) = (rel.w, rel.vector().into_owned());
        let up_ref = quat_rotate(w, u, Vector3::y()).y;
        let p_ref = c * Vector3::new(p[0], p[1], p[2]);
        let start_ref = c * Vector3::new(0.0, 0.0, 0.75);
        let mut to_target = start_ref + Vector3::new(10000.0, 0.0, 0.0) - p_ref;
        to_target.y = 0.0;
        let heading_ref = quat_rotate(w, u, Vector3::x()).dot(&to_target.normalize());
        prop_assert!((o[27] - up_ref).abs() < 1e-12, "up {} vs {}", o[27], up_ref);
        prop_assert!((o[28] - heading_ref).abs() < 1e-12, "heading {} vs {}", o[28], heading_ref);
        // The torso-origin velocity: the reference's v − p × ω on the rotated twist, rotated back.
        let (wv, v) = (Vector3::new(qd[0], qd[1], qd[2]), Vector3::new(qd[3], qd[4], qd[5]));
        let vel_ref = c.inverse() * ((c * v) - p_ref.cross(&(c * wv)));
        for k in 0..3 {
            prop_assert!((o[5 + k] - vel_ref[k]).abs() < 1e-12);
        }
    }
}

/// The motor gears are the task files' action strengths (DiffRL's `envs/*.py`), one motor per actuated hinge in
/// joint order, none on the root.
#[test]
fn gears_are_the_action_strengths() {
    let humanoid = [70.0, 70.0, 70.0, 70.0, 70.0, 210.0, 140.0, 35.0, 35.0, 70.0, 70.0, 210.0, 140.0, 35.0, 35.0, 35.0, 35.0, 70.0, 35.0, 35.0, 70.0];
    for task in Locomotion::ALL {
        let model = task.model().unwrap();
        let StateDims { nq, nv, act: na } = task.dims();
        assert_eq!((model.nq, model.nv, model.actuators.len()), (nq, nv, na), "{}", task.name());
        let root = nv - na;
        for (k, act) in model.actuators.iter().enumerate() {
            assert_eq!(act.dof, root + k, "{} actuator {k}", task.name());
            let want = if task == Locomotion::Humanoid { humanoid[k] } else { 200.0 };
            assert_eq!(act.gear, want, "{} actuator {}", task.name(), act.name);
        }
    }
}

/// Contact points (as dflex places them for the task files: Hopper 8, Cheetah 16, Ant 25,
/// Humanoid 35), the task's contact
/// parameters, and the always-on limit damping folded into the joint damping (dflex's `jcalc_tau`).
#[test]
fn ground_and_joint_parameters() {
    for (task, points, ke) in [(Locomotion::Hopper, 8, 2e4), (Locomotion::Cheetah, 16, 2e4), (Locomotion::Ant, 25, 4e4), (Locomotion::Humanoid, 35, 2e4)] {
        let model = task.model().unwrap();
        assert_eq!(model.contacts.len(), points, "{}", task.name());
        assert_eq!(model.contact.ke, ke);
        for link in &model.links {
            let j = &link.joint;
            if j.kind == shac::sim::model::JointType::Revolute || j.kind == shac::sim::model::JointType::Prismatic {
                assert_eq!((j.limit_ke, j.limit_kd), (1e3, 0.0), "{} {}", task.name(), j.name);
            }
        }
    }
    // Ant hinges: damping 1 + limit 10 (`jcalc_tau`); Hopper root slides: 0 + 10.
    let ant = Locomotion::Ant.model().unwrap();
    assert_eq!(ant.links[ant.joint_by_name("hip_1").unwrap()].joint.damping, 11.0);
    let hopper = Locomotion::Hopper.model().unwrap();
    assert_eq!(hopper.links[hopper.joint_by_name("rootx").unwrap()].joint.damping, 10.0);
    assert_eq!(hopper.links[hopper.joint_by_name("thigh_joint").unwrap()].joint.damping, 12.0);
}

/// Observation sizes (the task files' `num_obs`) and start states: nominal ones do not terminate; randomised
/// ones stay within the spec's boxes and keep a unit quaternion.
#[test]
fn observation_sizes_and_start_states() {
    let sizes = [(Locomotion::Hopper, 11), (Locomotion::Cheetah, 17), (Locomotion::Ant, 37), (Locomotion::Humanoid, 76)];
    let mut rng = seeded_rng(7);
    for (task, od) in sizes {
        assert_eq!(task.obs_dim(), od);
        let (q0, qd0) = task.nominal_state();
        assert!(!task.terminated(&q0));
        assert_eq!(task.observation(&q0, &qd0, &vec![0.0; task.dims().act]).len(), od);
        for _ in 0..64 {
            let (q, qd) = task.start_state(&mut rng, true);
            assert!(!task.terminated(&q), "{}", task.name());
            let qbound = match task { Locomotion::Hopper => 0.05, Locomotion::Cheetah => 0.1, _ => 0.2 };
            let vbound = match task { Locomotion::Hopper => 0.05, _ => 0.25 };
            assert!(qd.iter().all(|v| v.abs() <= vbound));
            let start = if matches!(task, Locomotion::Ant | Locomotion::Humanoid) { 7 } else { 0 };
            assert!(q.iter().zip(&q0).skip(start).all(|(a, b)| (a - b).abs() <= qbound));
            if start == 7 {
                let n: f64 = q[3..7].iter().map(|v| v * v).sum();
                assert!((n - 1.0).abs() < 1e-12);
                // ±7.5° about some axis: the scalar part is at least cos(π/48).
                assert!(q[3] >= (std::f64::consts::PI / 48.0).cos() - 1e-12);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The whole control step of each task (simulator + observation + reward) and its reverse.

use shac::envs::locomotion::env::LocomotionEnv;
use shac::envs::locomotion::planar::Planar;
use shac::envs::locomotion::torso::{FreeTorso, HeightReward};
use shac::envs::locomotion::Features;
use shac::envs::check::StepChain;
use shac::envs::action::clip_unit;
use shac::envs::Task;
use shac::sim::contact::{contact_application_point, contact_regime, point_velocity, ContactRegime};
use shac::sim::joint::violated_bound;
use shac::sim::state::State;
use shac::sim::step::{Inputs, StepWorkspace};
use shac_oracles::check::{dot_product_test, smooth_direction, standard_normal_vec};

/// Substeps of the property tests: 2 (h = 1/120 s) keeps each case cheap; the reference's 16 or
/// 48 substeps are covered by `full_substep_steps_pass_dot_product_test` below.
const PROPERTY_SUBSTEPS: usize = 2;

/// Where a step is not smooth ([`regime_signature`]): contact regimes, limit states, the height
/// reward's piece and the actions' clip sides.
type RegimeSignature = (Vec<ContactRegime>, Vec<Option<f64>>, Option<i8>, Vec<i8>);

/// Where the step is not smooth: per substep start state, every contact point's regime
/// (`sim::contact`: in contact, approaching, friction capped) and every joint's limit state; and
/// the piece of the clipped height reward (Hopper, Humanoid) at the step's end state; and each
/// action's side of the clip to ±1 (`envs::action::clip_unit`). The substeps are those of the
/// environment's step, driven by the clipped actions.
fn regime_signature(env: &LocomotionEnv, s: &[f64], a: &[f64]) -> Option<RegimeSignature> {
    let sim = env.simulator();
    let m = sim.model();
    let StateDims { nq, nv, .. } = env.task().dims();
    let st = State { q: s[..nq].to_vec(), qd: s[nq..nq + nv].to_vec() };
    let clip_side = a.iter().map(|&x| if x > 1.0 { 1 } else if x < -1.0 { -1 } else { 0 }).collect();
    let u = Inputs { ctrl: a.iter().map(|&x| clip_unit(x).0).collect(), activations: Vec::new() };
    let mut work = StepWorkspace::new(m);
    let (next, tape) = sim.control_step_taped(&st, &u, &mut work).ok()?;
    let height_piece = match env.task().features() {
        Features::Planar(Planar { posture: Some(p), .. }) => Some(p.height.piece(next.q[1])),
        Features::FreeTorso(FreeTorso { height: HeightReward::Clipped(t), .. }) => Some(t.piece(next.q[2])),
        _ => None,
    };
    let (mut contacts, mut limits) = (Vec::new(), Vec::new());
    for (i, x) in tape.states.iter().enumerate() {
        sim.substep_dynamics(i, x, &u, sim.config().mass_matrix_mode(i), &mut work).ok()?;
        let (pose, twist) = (&work.data.kinematics.pose, &work.data.cvel);
        for cp in &m.contacts {
            let p = pose[cp.link].transform_point(&cp.local);
            let v = point_velocity(&twist[cp.link], &contact_application_point(&p, cp.offset));
            contacts.push(contact_regime(&m.contact, &p, &v, cp.offset));
        }
        for link in &m.links {
            let j = &link.joint;
            if j.kind.nq() == 1 {
                limits.push(violated_bound(j, x.q[j.q_start]));
            }
        }
    }
    Some((contacts, limits, height_piece, clip_side))
}

/// The lowest contact point's clearance (p_z − offset, m) at configuration q.
fn clearance(env: &LocomotionEnv, q: &[f64]) -> f64 {
    let m = env.simulator().model();
    let mut kin = shac::sim::kinematics::Kinematics::<f64>::new(m);
    shac::sim::kinematics::forward_kinematics(m, q, &mut kin).unwrap();
    m.contacts.iter().map(|cp| kin.pose[cp.link].transform_point(&cp.local).z - cp.offset).fold(f64::INFINITY, f64::min)
}

/// A random state near the task's start, some in contact: the task's randomised start (its own
/// distribution), with the root height shifted so that the lowest contact point's clearance is
/// U(−0.03, 0.05) m (so the deepest point penetrates in about 3/8 of the cases, and the
/// velocities take some others into contact within the step); velocities ±0.5; previous
/// actions ±1; actions ±0.95.
fn random_step_input(env: &LocomotionEnv, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<f64> {
    use rand::{RngExt, SeedableRng};
    let task = env.task();
    let env_rng = &mut rand_chacha::ChaCha8Rng::seed_from_u64(rng.random());
    let (mut q, mut qd) = task.start_state(env_rng, true);
    let height = if matches!(task, Locomotion::Ant | Locomotion::Humanoid) { 2 } else { 1 };
    q[height] += rng.random_range(-0.03..0.05) - clearance(env, &q);
    for v in &mut qd {
        *v = rng.random_range(-0.5..0.5);
    }
    let na = task.dims().act;
    let a: Vec<f64> = (0..na).map(|_| rng.random_range(-0.95..0.95)).collect();
    let prev: Vec<f64> = (0..na).map(|_| rng.random_range(-1.0..1.0)).collect();
    [q, qd, prev, a].concat()
}

/// The dot-product test of one step of `env` at x = [s, a] along a random direction whose
/// finite-difference stencil stays inside one smooth piece (the regime signature is the same at
/// x ± t·dir, t = δ/2 … 4δ, δ twice the oracle's base step 2η^{1/3}·max(1, ‖x‖∞)/‖dir‖∞, as in
/// `sim_step`); up to 8 directions, a case with none is rejected.
fn check_step(env: &LocomotionEnv, x: &[f64], rng: &mut rand_chacha::ChaCha8Rng) -> Result<(), TestCaseError> {
    let f = StepChain { task: env, steps: 1 };
    let sd = env.state_dim();
    let opts = DotOptions::default();
    prop_assume!(regime_signature(env, &x[..sd], &x[sd..]).is_some());
    let dir = smooth_direction(x, |z| regime_signature(env, &z[..sd], &z[sd..]), &opts, rng, 8);
    prop_assume!(dir.is_some(), "every direction crosses a regime boundary");
    let yb = standard_normal_vec(rng, f.output_dim());
    dot_product_test(&f, |x, yb| f.vjp(x, yb), x, &dir.unwrap(), &yb, &opts).map_err(|e| TestCaseError::fail(e.to_string()))?;
    Ok(())
}

/// The fraction of cases with at least one contact point in contact at the start, to show the
/// properties exercise contact.
fn in_contact(env: &LocomotionEnv, x: &[f64]) -> bool {
    let sd = env.state_dim();
    regime_signature(env, &x[..sd], &x[sd..]).is_some_and(|(c, ..)| c.iter().any(|r| r.in_contact))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// One Hopper step (2 substeps) with its observation and reward: both oracles agree with
    /// the adjoint.
    #[test]
    fn hopper_step_dot_product(s in seed()) {
        let env = LocomotionEnv::with_substeps(Locomotion::Hopper, PROPERTY_SUBSTEPS).unwrap();
        let mut rng = seeded_rng(s);
        let x = random_step_input(&env, &mut rng);
        check_step(&env, &x, &mut rng)?;
    }

    /// One Cheetah step, as Hopper.
    #[test]
    fn cheetah_step_dot_product(s in seed()) {
        let env = LocomotionEnv::with_substeps(Locomotion::Cheetah, PROPERTY_SUBSTEPS).unwrap();
        let mut rng = seeded_rng(s);
        let x = random_step_input(&env, &mut rng);
        check_step(&env, &x, &mut rng)?;
    }

    /// One Ant step, as Hopper.
    #[test]
    fn ant_step_dot_product(s in seed()) {
        let env = LocomotionEnv::with_substeps(Locomotion::Ant, PROPERTY_SUBSTEPS).unwrap();
        let mut rng = seeded_rng(s);
        let x = random_step_input(&env, &mut rng);
        check_step(&env, &x, &mut rng)?;
    }

    /// One Humanoid step, as Hopper.
    #[test]
    fn humanoid_step_dot_product(s in seed()) {
        let env = LocomotionEnv::with_substeps(Locomotion::Humanoid, PROPERTY_SUBSTEPS).unwrap();
        let mut rng = seeded_rng(s);
        let x = random_step_input(&env, &mut rng);
        check_step(&env, &x, &mut rng)?;
    }
}

/// The reference configuration (16 substeps; Humanoid 48), one deterministic case per task in
/// contact, against both oracles; and the random inputs of the properties reach contact often.
#[test]
fn full_substep_steps_pass_dot_product_test() {
    for task in Locomotion::ALL {
        let env = LocomotionEnv::new(task).unwrap();
        let mut rng = seeded_rng(11);
        let x = (0..64).map(|_| random_step_input(&env, &mut rng)).find(|x| in_contact(&env, x)).expect("a case in contact");
        let mut tries = 0;
        loop {
            tries += 1;
            match check_step(&env, &x, &mut rng) {
                Ok(()) => break,
                Err(TestCaseError::Reject(_)) if tries < 4 => continue,
                Err(e) => panic!("{}: {e}", task.name()),
            }
        }
        let small = LocomotionEnv::with_substeps(task, PROPERTY_SUBSTEPS).unwrap();
        let mut rng = seeded_rng(12);
        let hits = (0..32).filter(|_| in_contact(&small, &random_step_input(&small, &mut rng))).count();
        // Clearance < 0 with probability 3/8: 32 draws give ≥ 4 hits except with probability < 1e-3.
        assert!(hits >= 4, "{}: only {hits}/32 random inputs in contact", task.name());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// One Hopper and one Ant step with some actions beyond the clip (|a| ∈ [1.1, 2], where the
    /// environment clips them to ±1): the clipped entries get exactly zero cotangent, and the
    /// step passes the dot-product test (the direction keeps every action on its side of ±1).
    #[test]
    fn clipped_actions_pass_nothing_back(s in seed()) {
        clipped_actions_case(s)?;
    }
}

/// The case above that once failed: the regime signature drove its substeps with the unclipped
/// actions, so it watched other contacts than the step's own and let a stencil cross one (finite
/// differences at half the true derivative). On the step's own substeps the case sits on a
/// regime boundary that every direction crosses, and is rejected like the property's other such
/// cases, not failed.
#[test]
fn clipped_actions_signature_follows_the_clipped_step() {
    match clipped_actions_case(104832) {
        Ok(()) | Err(TestCaseError::Reject(_)) => {}
        Err(e) => panic!("{e}"),
    }
}

/// One case of `clipped_actions_pass_nothing_back`, from seed `s`.
fn clipped_actions_case(s: u64) -> Result<(), TestCaseError> {
    use rand::RngExt;
    for task in [Locomotion::Hopper, Locomotion::Ant] {
        let env = LocomotionEnv::with_substeps(task, PROPERTY_SUBSTEPS).unwrap();
        let mut rng = seeded_rng(s);
        let mut x = random_step_input(&env, &mut rng);
        let (sd, na) = (env.state_dim(), env.act_dim());
        let clipped: Vec<usize> = (0..na).filter(|j| j % 2 == 0).collect();
        for &j in &clipped {
            let m = rng.random_range(1.1..2.0);
            x[sd + j] = if rng.random::<bool>() { m } else { -m };
        }
        let f = StepChain { task: &env, steps: 1 };
        let yb = standard_normal_vec(&mut rng, f.output_dim());
        let xbar = f.vjp(&x, &yb);
        for &j in &clipped {
            prop_assert_eq!(xbar[sd + j], 0.0, "{:?}: action {} = {} is clipped", task, j, x[sd + j]);
        }
        check_step(&env, &x, &mut rng)?;
    }
    Ok(())
}
