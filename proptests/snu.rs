//! The muscle humanoid's pure functions (activation map, observation, reward) against both
//! oracles, its start distribution, and muscle forces along the loaded paths of our own model and
//! of the reference lower body.

use nalgebra::Vector3;
use proptest::prelude::*;
use shac::envs::snu_humanoid::*;
use shac::sim::kinematics::{forward_kinematics, Kinematics};
use shac::sim::mass_format::{load_snu_dir, BodyFilter, BuiltinMass};
use shac::sim::model::Model;
use shac::sim::muscle::{muscle_point_forces, LinearMuscle};
use shac_oracles::check::{dot_product_test_random, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::{seed, vec_in, STEP};
use shac_oracles::GenericFunction;

/// The reference lower body's layout: nq = 29, nv = 24 (a free pelvis, four ball joints, six
/// hinges).
const NQ: usize = 29;
const NV: usize = 24;

struct Activations(usize);
impl GenericFunction for Activations {
    fn input_dim(&self) -> usize {
        self.0
    }
    fn output_dim(&self) -> usize {
        self.0
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        muscle_activations(x)
    }
}

/// x = (q, q̇) ↦ observation, start fixed.
struct Observation(Vector3<f64>);
impl GenericFunction for Observation {
    fn input_dim(&self) -> usize {
        NQ + NV
    }
    fn output_dim(&self) -> usize {
        observation_dim(NQ, NV)
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        observation(&x[..NQ], &x[NQ..], &self.0)
    }
}

/// x = (obs, α) ↦ r.
struct Reward(usize, usize);
impl GenericFunction for Reward {
    fn input_dim(&self) -> usize {
        self.0 + self.1
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        vec![reward(&x[..self.0], &x[self.0..])]
    }
}

/// Grid floats shifted half a step off the grid, so none sits exactly on the clip's kinks at ±1.
fn off_grid(n: usize, lo: f64, hi: f64) -> impl Strategy<Value = Vec<f64>> {
    vec_in(n, lo, hi).prop_map(|v| v.into_iter().map(|x| x + 0.5 * STEP).collect())
}

/// World positions of every muscle's via points at q (from `sim::kinematics`).
fn via_points(model: &Model, q: &[f64]) -> Vec<Vec<Vector3<f64>>> {
    let mut kin = Kinematics::new(model);
    forward_kinematics(model, q, &mut kin).unwrap();
    let place = |v: &shac::sim::model::ViaPoint| kin.pose[v.link].transform_point(&v.local);
    model.muscles.iter().map(|m| m.path.iter().map(place).collect()).collect()
}

/// Linear-muscle forces on every path of `model` at q with activations α: finite, and per
/// segment equal and opposite — the forces of a muscle sum to zero and the force at each via
/// point is the sum of T·û over its crossing segments, |T| = α·F_max.
fn check_muscle_forces(model: &Model, q: &[f64], activations: &[f64]) -> Result<(), TestCaseError> {
    let points = via_points(model, q);
    for ((muscle, pts), (&a, f_max)) in
        model.muscles.iter().zip(&points).zip(activations.iter().zip(max_forces(model)))
    {
        let vel = vec![Vector3::zeros(); pts.len()];
        let forces = muscle_point_forces(&LinearMuscle { max_force: f_max }, &muscle.path, pts, &vel, a);
        prop_assert!(forces.iter().all(|f| f.iter().all(|x| x.is_finite())), "{}", muscle.name);
        let mut expected = vec![Vector3::zeros(); pts.len()];
        for k in 0..pts.len() - 1 {
            if muscle.path[k].link != muscle.path[k + 1].link {
                let pull = (pts[k + 1] - pts[k]).normalize() * (a * f_max);
                expected[k] += pull;
                expected[k + 1] -= pull;
            }
        }
        let total: Vector3<f64> = forces.iter().sum();
        // Rounding of sums of at most a few forces of ≤ 650 N: 1e-9 N is ~1e4 ulp of that.
        prop_assert!(total.norm() < 1e-9, "{}: net force {}", muscle.name, total);
        for (f, e) in forces.iter().zip(&expected) {
            prop_assert!((f - e).norm() < 1e-9, "{}: {} vs {}", muscle.name, f, e);
        }
    }
    Ok(())
}

/// The reference's lower body (SNU's human below the waist, 152 muscles), loaded once, if its
/// MASS files are present; the tests on it are skipped otherwise (saying so, once), and their
/// twins on our own model always run.
fn reference_lower_body() -> Option<&'static Model> {
    static MODEL: std::sync::OnceLock<Option<Model>> = std::sync::OnceLock::new();
    MODEL
        .get_or_init(|| {
            let files = ["human.xml", "muscle284.xml"];
            let dir = shac_oracles::external::reference_files(env!("CARGO_MANIFEST_DIR"), "snu", &files, "proptests/snu.rs: the reference lower-body tests")?;
            Some(load_snu_dir(dir, BodyFilter::LowerBody).unwrap())
        })
        .as_ref()
}

#[test]
fn own_model_muscle_forces_at_qpos0() {
    let model = BuiltinMass::SnuLower.load().unwrap();
    let full = vec![1.0; model.muscles.len()];
    check_muscle_forces(&model, &model.qpos0, &full).unwrap();
    assert_eq!(observation_dim(model.nq, model.nv), 45);
}

#[test]
fn reference_lower_body_force_range() {
    let Some(model) = reference_lower_body() else { return };
    assert_eq!(observation_dim(model.nq, model.nv), 53);
    let f = max_forces(model);
    let (lo, hi) = f.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
    // F_max = 0.36·f0 from 16.2 to 645 N (the files' f0 from 45 to 1793 N), mean 131 N, each
    // rounded, so ±0.5 N (±1 N on the mean).
    assert!((lo - 16.2).abs() < 0.5 && (hi - 645.0).abs() < 0.5, "{lo} {hi}");
    let mean = f.iter().sum::<f64>() / f.len() as f64;
    assert!((mean - 131.0).abs() < 1.0, "{mean}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// α = 0.5·clip(u) + 0.5 and its adjoint; u spans ±1.5 so the clip is active in some cases.
    #[test]
    fn activations_dot_product(u in off_grid(8, -1.5, 1.5), s in seed()) {
        let f = Activations(8);
        if u.iter().all(|v| v.abs() > 1.0) {
            // Every excitation clipped (probability (1/3)⁸ per case): J = 0, so a dot-product
            // test would be vacuous; the property is then that the adjoint is exactly zero.
            prop_assert!(muscle_activations_vjp(&u, &[1.0; 8]).iter().all(|g| *g == 0.0));
        } else {
            dot_product_test_random(&f, muscle_activations_vjp, &u, &mut seeded_rng(s), &DotOptions::default())?;
        }
    }

    /// The 53-value observation and its adjoint at random (not unit) quaternions, positions
    /// within 2 m of the start and fast rates.
    #[test]
    fn observation_dot_product(x in vec_in(NQ + NV, -2.0, 2.0), s in seed()) {
        let start = Vector3::new(0.0, 0.0, START_HEIGHT);
        let mut x = x;
        // Keep the pelvis quaternion (the only one rotated; the others are copied) away from
        // zero norm: w ≥ 2.5.
        x[3] = 2.5 + x[3].abs();
        let f = Observation(start);
        let vjp = |x: &[f64], yb: &[f64]| {
            let (qb, qdb) = observation_vjp(&x[..NQ], &x[NQ..], &start, yb);
            [qb, qdb].concat()
        };
        dot_product_test_random(&f, vjp, &x, &mut seeded_rng(s), &DotOptions::default())?;
    }

    /// The reward and its adjoint (activations in (0, 1], as the map produces them).
    #[test]
    fn reward_dot_product(obs in vec_in(53, -3.0, 3.0), a in vec_in(12, 0.01, 1.0), s in seed()) {
        let f = Reward(53, 12);
        let x = [obs, a].concat();
        let vjp = |x: &[f64], yb: &[f64]| {
            let (ob, ab) = reward_vjp(&x[..53], &x[53..], yb[0]);
            [ob, ab].concat()
        };
        dot_product_test_random(&f, vjp, &x, &mut seeded_rng(s), &DotOptions::default())?;
    }

    /// Start states: pelvis within ±0.1 m of (0, 0, 1), unit quaternion within 7.5° of the
    /// identity, joints at qpos0, rates within ±0.25; the same seed gives the same state.
    #[test]
    fn initial_state_bounds(s in seed()) {
        let model = BuiltinMass::SnuLower.load().unwrap();
        let (q, qd) = initial_state(&model.qpos0, model.nv, &mut seeded_rng(s), true);
        let again = initial_state(&model.qpos0, model.nv, &mut seeded_rng(s), true);
        prop_assert_eq!((&q, &qd), (&again.0, &again.1));
        let start = [0.0, 0.0, START_HEIGHT];
        prop_assert!((0..3).all(|k| (q[k] - start[k]).abs() <= RANDOM_POSITION));
        let norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        // A product of two unit quaternions: unit up to rounding.
        prop_assert!((norm - 1.0).abs() < 1e-12);
        // Rotation angle 2·acos|w| ≤ 7.5° (+1e-12 rad for rounding).
        prop_assert!(2.0 * q[3].abs().min(1.0).acos() <= RANDOM_ANGLE + 1e-12);
        prop_assert_eq!(&q[7..], &model.qpos0[7..]);
        prop_assert!(qd.iter().all(|x| x.abs() <= RANDOM_RATE));
        let (q0, qd0) = initial_state(&model.qpos0, model.nv, &mut seeded_rng(s), false);
        prop_assert_eq!(&q0[..7], &[0.0, 0.0, START_HEIGHT, 1.0, 0.0, 0.0, 0.0]);
        prop_assert!(qd0.iter().all(|&x| x == 0.0));
        prop_assert!(!terminated(&q0, &qd0));
    }

    /// Linear-muscle forces along all 152 reference paths at random joint angles (ball joints
    /// at random unit quaternions) and random activations.
    #[test]
    fn reference_muscle_forces(u in vec_in(152, -1.0, 1.0), angles in vec_in(NQ, -1.0, 1.0)) {
        let Some(model) = reference_lower_body() else { return Ok(()) };
        let mut q = model.qpos0.clone();
        for link in &model.links {
            let j = &link.joint;
            let a = &angles[j.q_start..j.q_start + j.kind.nq()];
            match j.kind {
                shac::sim::model::JointType::Revolute => q[j.q_start] = a[0],
                shac::sim::model::JointType::Ball => {
                    let n = (1.0 + a[1] * a[1] + a[2] * a[2] + a[3] * a[3]).sqrt();
                    q[j.q_start..j.q_start + 4].copy_from_slice(&[1.0 / n, a[1] / n, a[2] / n, a[3] / n]);
                }
                _ => {}
            }
        }
        check_muscle_forces(model, &q, &muscle_activations(&u))?;
    }
}

#[test]
fn termination_rules() {
    let model = BuiltinMass::SnuLower.load().unwrap();
    let (mut q, qd) = initial_state(&model.qpos0, model.nv, &mut seeded_rng(1), false);
    q[2] = TERMINATION_HEIGHT - 1e-3;
    assert!(terminated(&q, &qd));
    q[2] = 0.9;
    q[8] = f64::NAN;
    assert!(terminated(&q, &qd));
}

/// One control step of the `snu_humanoid` task (48 substeps, H every 8) and its reverse
/// (reward, observation, step VJP, activation map), against both oracles: airborne from a
/// randomised start, and 25 mm lower (the feet in the ground on our model).
///
/// The start state is moved off the step's kinks, where a derivative does not exist and the
/// central difference returns the mean of the two one-sided slopes: the reference's start puts
/// the knees exactly on their lower limit (q = 0, range [0, 2.3]), so every limited hinge is set
/// to U(0.2, 0.8) of its range; the ball joints start at the identity, where every Hill fibre
/// sits exactly at its passive onset l̃ = 1 (the Hill muscles are calibrated to the rest pose,
/// `SnuHumanoid::with_hill`), so each ball quaternion is turned by a random rotation of about
/// 0.1 rad; every joint rate is set to U(−0.5, 0.5) rad/s, away from rest; and Hill
/// activations (a state) to U(0.1, 0.9), away from the excitations (the kink u = a of the
/// activation dynamics).
fn check_control_step<M: shac::sim::muscle::MuscleModel + Send + Sync>(task: &SnuHumanoid<M>, label: &str) {
    use rand::RngExt;
    use shac::envs::check::StepChain;
    use shac::envs::Task;
    let m = task.simulator().model();
    for (seed, height) in [(3u64, START_HEIGHT), (4, START_HEIGHT - 0.025)] {
        let mut rng = seeded_rng(seed);
        let mut x = task.initial_state(&mut rng, true);
        x[2] = height;
        for j in m.links.iter().map(|l| &l.joint) {
            if let (1, Some((lo, hi))) = (j.kind.nq(), j.range) {
                x[j.q_start] = lo + (hi - lo) * rng.random_range(0.2..0.8);
            }
        }
        for j in m.links.iter().map(|l| &l.joint).filter(|j| j.kind.nq() == 4) {
            let r = &mut x[j.q_start..j.q_start + 4];
            r.iter_mut().skip(1).for_each(|c| *c += rng.random_range(-0.05..0.05));
            let n = r.iter().map(|c| c * c).sum::<f64>().sqrt();
            r.iter_mut().for_each(|c| *c /= n);
        }
        for v in &mut x[m.nq + 6..m.nq + m.nv] {
            *v = rng.random_range(-0.5..0.5);
        }
        // Hill activations (a state of their own): off the activation/deactivation switch u = a.
        for a in &mut x[m.nq + m.nv..] {
            *a = rng.random_range(0.1..0.9);
        }
        // Excitations inside (−1, 1), off the clip's kinks.
        x.extend((0..task.act_dim()).map(|k| 0.9 * ((k as f64 * 0.77).sin())));
        let f = StepChain { task, steps: 1 };
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut rng, &DotOptions::default())
            .unwrap_or_else(|e| panic!("{label}, height {height}: {e}"));
    }
}

/// The control step on our own model with the reference's linear muscles.
#[test]
fn own_model_control_step_dot_product() {
    check_control_step(&SnuHumanoid::new(&BuiltinMass::SnuLower.load().unwrap()).unwrap(), "own, linear");
}

/// The control step on our own model with Hill-type muscles (force–length–velocity, passive
/// element, first-order activation).
#[test]
fn own_model_hill_control_step_dot_product() {
    check_control_step(&SnuHumanoid::with_hill(&BuiltinMass::SnuLower.load().unwrap()).unwrap(), "own, Hill");
}

/// The control step on the reference's lower body (152 muscles) with its linear muscles.
#[test]
fn reference_model_control_step_dot_product() {
    let Some(model) = reference_lower_body() else { return };
    check_control_step(&SnuHumanoid::new(model).unwrap(), "reference, linear");
}

/// The module's `shac check` entries pass on 16 random inputs each.
#[test]
fn selfchecks_pass() {
    let mut rng = seeded_rng(7);
    for check in shac::envs::check::selfchecks().into_iter().filter(|c| c.name.starts_with("envs::snu_humanoid")) {
        for _ in 0..16 {
            (check.run)(&mut rng, &DotOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", check.name));
        }
    }
}

/// The Hill-type switch: built from the MASS parameters for both models, and one control step
/// of our own model from the start state stays finite and non-terminated.
#[test]
fn hill_muscles_switch() {
    use shac::envs::Task;
    let own = BuiltinMass::SnuLower.load().unwrap();
    let task = SnuHumanoid::with_hill(&own).unwrap();
    let state = task.initial_state(&mut seeded_rng(5), false);
    let next = task.dynamics(&state, &vec![0.3; task.act_dim()]);
    assert!(next.iter().all(|x| x.is_finite()) && !task.terminated(&next));
    if let Some(model) = reference_lower_body() {
        assert_eq!(SnuHumanoid::with_hill(model).unwrap().act_dim(), 152);
    }
}

/// Environments stepped in lockstep, one per SIMD lane, against each stepped alone
/// (`lanes::check_lanes_bitwise`): groups of 1 to 4 environments, with the pelvis from 0.05 m
/// below to 0.3 m above the start height (feet pressed into the ground, touching, or in the
/// air), random joint angles, rates and activations; with `broken`, environment 0 starts from a
/// NaN rate, fails alone, and leaves the others' results untouched.
fn check_lanes_bitwise<M: shac::sim::muscle::MuscleModel + Send + Sync>(task: &SnuHumanoid<M>, n: usize, seed: u64, broken: bool) -> Result<(), TestCaseError> {
    use rand::RngExt;
    use shac::envs::Task;
    use shac::sim::state::State;
    use shac::sim::step::Inputs;
    let sim = task.simulator();
    let m = sim.model();
    let mut rng = seeded_rng(seed);
    let mut starts = Vec::new();
    for _ in 0..n {
        let x = task.initial_state(&mut rng, true);
        let mut q = x[..m.nq].to_vec();
        q[2] = START_HEIGHT + rng.random_range(-0.05..0.3);
        let qd: Vec<f64> = (0..m.nv).map(|_| rng.random_range(-0.5..0.5)).collect();
        let activations = (0..m.muscles.len()).map(|_| rng.random_range(0.0..1.0)).collect();
        starts.push((State { q, qd }, Inputs { ctrl: Vec::new(), activations }));
    }
    if broken {
        starts[0].0.qd[0] = f64::NAN;
    }
    let bars = crate::lanes::random_bars(m.nq, m.nv, n, &mut rng);
    let failed = crate::lanes::check_lanes_bitwise(sim, &starts, &bars)?;
    prop_assert_eq!(broken, failed[0]);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// The lockstep step on our own model, linear and Hill muscles (module docs of
    /// `check_lanes_bitwise`).
    #[test]
    fn lanes_equal_scalar_own_model(n in 1usize..=4, s in seed(), broken in proptest::bool::weighted(0.25)) {
        let model = BuiltinMass::SnuLower.load().unwrap();
        check_lanes_bitwise(&SnuHumanoid::new(&model).unwrap(), n, s, broken)?;
        check_lanes_bitwise(&SnuHumanoid::with_hill(&model).unwrap(), n, s, broken)?;
    }

    /// The same on the reference's lower body (152 muscles), when its files are present.
    #[test]
    fn lanes_equal_scalar_reference_model(n in 1usize..=4, s in seed()) {
        let Some(model) = reference_lower_body() else { return Ok(()) };
        check_lanes_bitwise(&SnuHumanoid::new(model).unwrap(), n, s, false)?;
    }
}
