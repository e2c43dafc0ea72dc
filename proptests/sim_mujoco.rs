//! The simulator against MuJoCo (fixtures/mujoco, made by `make_fixtures.py` with MuJoCo 4.0.1
//! from our model files and random trees), through the coordinate map of `sim::mujoco_coords`
//! and the `shac probe dynamics` command; and that map against the kinematics.

use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use rand::RngExt;
use shac::sim::builder::{random_state, random_tree_with, RandomTree};
use shac::sim::fluid::{add_fluid_forces, add_fluid_forces_vjp, drag_regimes, Medium};
use shac::sim::kinematics::{body_velocities, body_velocities_vjp, forward_kinematics, forward_kinematics_vjp, Kinematics, KinematicsBar};
use shac::sim::tendon::{add_tendon_forces, add_tendon_forces_vjp, Site, Tendon, TendonForcesBar, TendonJoint, TendonPath};
use shac_oracles::check::{dot_product_test, dot_product_test_random, smooth_direction, standard_normal_vec, DotOptions};
use shac::sim::model::{JointType, Model};
use shac::sim::mujoco_coords::{velocity_from_mujoco, velocity_map, velocity_map_inverse, velocity_to_mujoco};
use shac::sim::probe_dynamics::{dynamics_at, MujocoState};
use shac::sim::contact::point_velocity;
use shac::spatial::Motion;
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::seed;

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A JSON array of numbers.
pub(crate) fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("a JSON array").iter().map(|x| x.as_f64().expect("a number")).collect()
}

/// Every fixture of fixtures/mujoco: (its path, its JSON, our model of its source file).
pub(crate) fn fixtures() -> Vec<(std::path::PathBuf, serde_json::Value, Model)> {
    let mut files: Vec<_> = std::fs::read_dir(root().join("fixtures/mujoco"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert!(files.len() >= 11, "fixtures missing: run fixtures/mujoco/make_fixtures.py");
    files
        .into_iter()
        .map(|file| {
            let fx: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
            let model = shac::sim::mjcf::load_file(root().join(fx["source"].as_str().unwrap())).unwrap_or_else(|e| panic!("{e}"));
            (file, fx, model)
        })
        .collect()
}

/// ‖a − b‖ ≤ tol·max(‖b‖, floor): relative, with an absolute floor for quantities near zero.
pub(crate) fn close(a: &[f64], b: &[f64], tol: f64, floor: f64) -> bool {
    let diff = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    let size = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    a.len() == b.len() && diff <= tol * size.max(floor)
}

/// On every fixture state (Ant, Humanoid, Hopper, HalfCheetah, CartPole and six random trees
/// with free, ball, hinge and slide joints), the probe's answer agrees with MuJoCo:
/// - mass matrix (armature included, as `mj_fullM`) and bias forces (`qfrc_bias`) to 1e-9
///   relative to their norms: the same physics by different algorithms (CRBA/RNEA in world
///   coordinates vs MuJoCo's in COM coordinates), so only rounding (≈1e-14) separates them;
/// - qacc (passive forces, no actuation, no contact) to 1e-8: the solve amplifies that
///   disagreement by κ(H), so this allows κ up to ≈1e6 (the fixtures' κ is below 1e5).
#[test]
fn probe_matches_mujoco_on_every_fixture() {
    for (file, fx, model) in fixtures() {
        let nv = model.nv;
        for (k, state) in fx["states"].as_array().unwrap().iter().enumerate() {
            let st = MujocoState { qpos: numbers(&state["qpos"]), qvel: numbers(&state["qvel"]) };
            let ours = dynamics_at(&model, &st, "fixture").unwrap();
            let h: Vec<f64> = ours.mass_matrix.concat();
            let h_mj: Vec<f64> = state["mass_matrix"].as_array().unwrap().iter().flat_map(numbers).collect();
            let what = format!("{} state {k}", file.display());
            assert_eq!(h.len(), nv * nv);
            assert!(close(&h, &h_mj, 1e-9, 0.0), "{what}: mass matrix\nours {h:?}\nMuJoCo {h_mj:?}");
            let c_mj = numbers(&state["qfrc_bias"]);
            assert!(close(&ours.bias_forces, &c_mj, 1e-9, 1.0), "{what}: bias\nours {:?}\nMuJoCo {c_mj:?}", ours.bias_forces);
            let a_mj = numbers(&state["qacc"]);
            assert!(close(&ours.qacc, &a_mj, 1e-8, 1.0), "{what}: qacc\nours {:?}\nMuJoCo {a_mj:?}", ours.qacc);
        }
    }
}

/// Every model file Gymnasium's MuJoCo environments ship (fixtures/gymnasium, copied from the
/// installed package by its `make_fixtures.py` with MuJoCo 4.0.1): at qpos0 (at rest and
/// moving) and at three random states, the probe agrees with MuJoCo on the mass matrix, the
/// bias forces, the passive forces (joint springs toward `springref`, damping, tendon and fluid
/// forces) and qacc with no actuation and no constraints, each to 1e-9 relative to its norm
/// (floor 1 N or 1 rad/s² for vectors that vanish). Also checks the loader's qpos0 (joint `ref`).
#[test]
fn probe_matches_mujoco_on_every_gymnasium_model() {
    let failures = dynamics_fixture_failures("fixtures/gymnasium", 14);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Our spatial-tendon models (fixtures/tendons, made by its `make_fixtures.py` with MuJoCo
/// 4.0.1: tendons through sites on hinged, sliding, ball-jointed, welded and free bodies, with
/// default, single and dead-band spring lengths): the Gymnasium test's comparison at qpos0 (at
/// rest and moving) and three random states, each to 1e-9 relative.
#[test]
fn probe_matches_mujoco_on_spatial_tendon_models() {
    let failures = dynamics_fixture_failures("fixtures/tendons", 2);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// On the same fixtures, the tendons themselves: the loader's spring lengths (MuJoCo's default,
/// the length at `qpos_spring`, included) and the lengths L(q) at every state to 1e-12
/// relative, and the motors on spatial tendons (τ = Jᵀ·gear·u, with the fixture's random
/// controls, carried into MuJoCo's coordinates as T⁻ᵀτ) against `qfrc_actuator` to 1e-9.
#[test]
fn spatial_tendons_match_mujoco_lengths_and_motors() {
    let dir = root().join("fixtures/tendons");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "json")).collect();
    files.sort();
    assert_eq!(files.len(), 2, "fixtures missing: run fixtures/tendons/make_fixtures.py");
    for file in files {
        let fx: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        let model = shac::sim::mjcf::load_file_for_dynamics(root().join(fx["source"].as_str().unwrap())).unwrap();
        let spring: Vec<f64> = fx["tendon_lengthspring"].as_array().unwrap().iter().flat_map(numbers).collect();
        let ours: Vec<f64> = model.tendons.iter().flat_map(|t| [t.lengthspring.0, t.lengthspring.1]).collect();
        assert!(close(&ours, &spring, 1e-12, 0.0), "{}: springlength {ours:?} vs MuJoCo {spring:?}", file.display());
        for (k, state) in fx["states"].as_array().unwrap().iter().enumerate() {
            let (q, ctrl) = (numbers(&state["qpos"]), numbers(&state["ctrl"]));
            let what = format!("{} state {k}", file.display());
            let lengths = tendon_lengths(&model, &q);
            assert!(close(&lengths, &numbers(&state["ten_length"]), 1e-12, 0.0), "{what}: lengths {lengths:?}");
            let mut tau = vec![0.0; model.nv];
            shac::sim::joint::actuator_forces(&model, &ctrl, &kinematics_at(&model, &q), &mut tau);
            let tau_mj = velocity_map_inverse(&model, &q).unwrap().transpose() * DVector::from_column_slice(&tau);
            let expected = numbers(&state["qfrc_actuator"]);
            assert!(close(tau_mj.as_slice(), &expected, 1e-9, 1.0), "{what}: qfrc_actuator\n  ours   {:?}\n  MuJoCo {expected:?}", tau_mj.as_slice());
        }
    }
}

/// The comparison of the Gymnasium test for every `<dir>/*.json` fixture (`count` of them) in
/// fixtures/gymnasium's format: qpos0, then the mass matrix, bias forces, passive forces and
/// qacc at each state to 1e-9 relative (floor 1 for vectors). Returns one message per failure.
pub(crate) fn dynamics_fixture_failures(dir: &str, count: usize) -> Vec<String> {
    let mut files: Vec<_> = std::fs::read_dir(root().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert_eq!(files.len(), count, "fixtures missing: run {dir}/make_fixtures.py");
    let mut failures = Vec::new();
    for file in files {
        let fx: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        let model = match shac::sim::mjcf::load_file_for_dynamics(root().join(fx["source"].as_str().unwrap())) {
            Ok(m) => m,
            Err(e) => {
                failures.push(format!("{}: {e}", file.display()));
                continue;
            }
        };
        if !close(&model.qpos0, &numbers(&fx["qpos0"]), 1e-12, 1.0) {
            failures.push(format!("{}: qpos0 {:?} vs MuJoCo {:?}", file.display(), model.qpos0, numbers(&fx["qpos0"])));
        }
        for (k, state) in fx["states"].as_array().unwrap().iter().enumerate() {
            let st = MujocoState { qpos: numbers(&state["qpos"]), qvel: numbers(&state["qvel"]) };
            let what = format!("{} state {k}", file.display());
            let ours = match dynamics_at(&model, &st, "fixture") {
                Ok(a) => a,
                Err(e) => {
                    failures.push(format!("{what}: {e}"));
                    continue;
                }
            };
            let h: Vec<f64> = ours.mass_matrix.concat();
            let h_mj: Vec<f64> = state["mass_matrix"].as_array().unwrap().iter().flat_map(numbers).collect();
            let checks = [
                ("mass matrix", h, h_mj, 0.0),
                ("bias", ours.bias_forces, numbers(&state["qfrc_bias"]), 1.0),
                ("passive", ours.passive_forces, numbers(&state["qfrc_passive"]), 1.0),
                ("qacc", ours.qacc, numbers(&state["qacc"]), 1.0),
            ];
            for (name, a, b, floor) in checks {
                if !close(&a, &b, 1e-9, floor) {
                    failures.push(format!("{what}: {name}\n  ours   {a:?}\n  MuJoCo {b:?}"));
                }
            }
        }
    }
    failures
}

/// The command itself on a fixture: `shac probe dynamics --model … --state …` prints the same
/// JSON, and bad files or JSON give exit code 2 with a message naming the problem.
#[test]
fn probe_command_and_its_errors() {
    let (_, fx, model) = fixtures().into_iter().find(|(p, _, _)| p.ends_with("ant.json")).unwrap();
    let dir = std::env::temp_dir().join(format!("shac-probe-dynamics-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let state = &fx["states"][0];
    let good = dir.join("state.json");
    std::fs::write(&good, serde_json::json!({"qpos": state["qpos"], "qvel": state["qvel"]}).to_string()).unwrap();
    let model_file = root().join(fx["source"].as_str().unwrap());
    let run = |m: &std::path::Path, s: &std::path::Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_shac"))
            .args(["probe", "dynamics", "--model"])
            .arg(m)
            .arg("--state")
            .arg(s)
            .output()
            .unwrap()
    };
    let out = run(&model_file, &good);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let answer: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let st = MujocoState { qpos: numbers(&state["qpos"]), qvel: numbers(&state["qvel"]) };
    let direct = dynamics_at(&model, &st, "x").unwrap();
    // 1e-12 relative: serde_json's default float parser may be 1 ulp off the exact decimal.
    assert!(close(&numbers(&answer["qacc"]), &direct.qacc, 1e-12, 1.0));
    assert_eq!(answer["mass_matrix"].as_array().unwrap().len(), model.nv);

    let cases: [(&str, &str); 5] = [
        ("not json", "bad.json: expected"),
        (r#"{"qpos": [1, 2], "qvel": []}"#, "qpos has 2 entries, but the model needs 15"),
        (r#"{"qpos": [], "qvel": [], "extra": 1}"#, "unknown field `extra`"),
        (r#"{"qvel": []}"#, "missing field `qpos`"),
        (&format!(r#"{{"qpos": [0,0,0.5,0,0,0,0{}], "qvel": {}}}"#, ",0".repeat(8), serde_json::json!(vec![0.0; 14])), "quaternion"),
    ];
    for (text, needle) in cases {
        let bad = dir.join("bad.json");
        std::fs::write(&bad, text).unwrap();
        let out = run(&model_file, &bad);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(needle), "{text}: {err}");
    }
    let out = run(&dir.join("missing.json"), &good);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.json"));
    let out = run(&model_file, &dir.join("missing.json"));
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.json"));
    std::fs::remove_dir_all(&dir).ok();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The map means what the module table says, checked through our own kinematics: for random
    /// trees and random MuJoCo velocities, the q̇ it gives moves each free root's origin with
    /// `qvel[0..3]` and turns it with R·`qvel[3..6]` (world), and turns each ball child relative
    /// to its parent with R_child·ω_c; T⁻¹ is T's inverse and the round trip is the identity.
    /// Tolerance 1e-12 relative: a few products of unit-size rotations.
    #[test]
    fn velocity_map_matches_the_kinematics(s in seed()) {
        let mut rng = seeded_rng(s);
        let opts = RandomTree { nested_free: false, free_root: rng.random_range(0.0..1.0) < 0.7, ..RandomTree::default() };
        let mut m = random_tree_with(&mut rng, &opts);
        // MuJoCo's free joints sit on top-level bodies, their pose entirely in qpos.
        if m.links[0].joint.kind == JointType::Free {
            m.links[0].x_pj = nalgebra::Isometry3::identity();
        }
        let q = random_state(&m, &mut rng).q;
        let qvel: Vec<f64> = (0..m.nv).map(|_| rng.random_range(-2.0..2.0)).collect();
        let qd = velocity_from_mujoco(&m, &q, &qvel).unwrap();
        let back = velocity_to_mujoco(&m, &q, &qd).unwrap();
        prop_assert!(close(&back, &qvel, 1e-12, 1.0), "round trip {back:?} vs {qvel:?}");
        let t = velocity_map(&m, &q).unwrap() * velocity_map_inverse(&m, &q).unwrap();
        prop_assert!((t - DMatrix::identity(m.nv, m.nv)).norm() <= 1e-12);
        let mut kin = Kinematics::<f64>::new(&m);
        forward_kinematics(&m, &q, &mut kin).unwrap();
        let mut v = vec![Motion::zero(); m.links.len()];
        body_velocities(&m, &kin, &qd, &mut v).unwrap();
        for (i, link) in m.links.iter().enumerate() {
            let s = link.joint.v_start;
            let mj = |k: usize| DVector::from_column_slice(&qvel[s + k..s + k + 3]);
            let rot = kin.pose[i].rot;
            match (link.joint.kind, link.parent) {
                (JointType::Free, None) => {
                    let origin = point_velocity(&v[i], &kin.pose[i].pos);
                    prop_assert!(close(origin.as_slice(), mj(0).as_slice(), 1e-12, 1.0));
                    prop_assert!(close(v[i].ang.as_slice(), (rot * nalgebra::Vector3::from_column_slice(mj(3).as_slice())).as_slice(), 1e-12, 1.0));
                }
                (JointType::Ball, parent) => {
                    let rel = v[i].ang - parent.map_or(nalgebra::Vector3::zeros(), |p| v[p].ang);
                    let expected = rot * nalgebra::Vector3::from_column_slice(mj(0).as_slice());
                    prop_assert!(close(rel.as_slice(), expected.as_slice(), 1e-12, 1.0));
                }
                _ => {}
            }
        }
    }
}

/// The passive terms the MJCF loader adds, as one function of (q, q̇): fluid forces (MuJoCo's
/// inertia-box model, `sim::fluid`) plus fixed and spatial tendon spring-dampers and limit
/// penalties (`sim::tendon`).
struct PassiveFn {
    model: Model,
}

impl shac_oracles::GenericFunction for PassiveFn {
    fn input_dim(&self) -> usize {
        self.model.nq + self.model.nv
    }
    fn output_dim(&self) -> usize {
        self.model.nv
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let m = &self.model;
        let (q, qd) = x.split_at(m.nq);
        let kin = kinematics_at(m, q);
        let mut v = vec![Motion::zero(); m.links.len()];
        body_velocities(m, &kin, qd, &mut v).unwrap();
        let mut tau = vec![T::zero(); m.nv];
        add_fluid_forces(m, &kin, &v, &mut tau);
        add_tendon_forces(m, q, qd, &kin, &v, &mut tau);
        tau
    }
}

impl PassiveFn {
    /// x̄ = Jᵀτ̄: the terms' adjoints, then the velocity and position stages'.
    fn vjp(&self, x: &[f64], tau_bar: &[f64]) -> Vec<f64> {
        let m = &self.model;
        let (q, qd) = x.split_at(m.nq);
        let kin = kinematics_at(m, q);
        let mut v = vec![Motion::zero(); m.links.len()];
        body_velocities(m, &kin, qd, &mut v).unwrap();
        let mut bar = KinematicsBar::new(m);
        let mut v_bar = vec![Motion::zero(); m.links.len()];
        let (mut q_bar, mut qd_bar) = (vec![0.0; m.nq], vec![0.0; m.nv]);
        add_fluid_forces_vjp(m, &kin, &v, tau_bar, &mut bar.pose, &mut bar.subspace, &mut v_bar);
        let tendons_bar = TendonForcesBar { q: &mut q_bar, qd: &mut qd_bar, pose: &mut bar.pose, subspace: &mut bar.subspace, cvel: &mut v_bar };
        add_tendon_forces_vjp(m, q, &kin, &v, tau_bar, tendons_bar);
        body_velocities_vjp(m, &kin, qd, &mut v_bar, &mut bar.subspace, &mut qd_bar).unwrap();
        forward_kinematics_vjp(m, q, &kin, &mut bar, &mut q_bar).unwrap();
        q_bar.extend(qd_bar);
        q_bar
    }
}

/// A random tree in a random medium (density up to 2000 kg/m³, viscosity up to 1 Pa·s, wind
/// up to 2 m/s), with up to three random fixed tendons over its hinges and slides and up to
/// three random spatial tendons through 2–4 sites on random links or the world (dead band of
/// random width, possibly zero, placed so that the length at the drawn state is inside, below
/// or above it; half limited; half pulled by a motor).
fn passive_model(rng: &mut impl rand::Rng) -> (Model, Vec<f64>) {
    let opts = RandomTree { nested_free: false, free_root: rng.random_range(0.0..1.0) < 0.5, ..RandomTree::default() };
    let mut m = random_tree_with(rng, &opts);
    m.medium = Medium {
        density: rng.random_range(0.0..2000.0),
        viscosity: if rng.random_range(0.0..1.0) < 0.3 { 0.0 } else { rng.random_range(0.0..1.0) },
        wind: nalgebra::Vector3::from_fn(|_, _| rng.random_range(-2.0..2.0)),
    };
    let scalar: Vec<_> = m.links.iter().map(|l| &l.joint).filter(|j| matches!(j.kind, JointType::Revolute | JointType::Prismatic)).cloned().collect();
    let mut paths = Vec::new();
    if !scalar.is_empty() {
        for _ in 0..rng.random_range(0..4) {
            let joints = (0..rng.random_range(1..4))
                .map(|_| {
                    let j = &scalar[rng.random_range(0..scalar.len())];
                    TendonJoint { q_index: j.q_start, dof: j.v_start, coef: rng.random_range(-2.0..2.0) }
                })
                .collect();
            paths.push(TendonPath::Fixed(joints));
        }
    }
    for _ in 0..rng.random_range(0..4) {
        let sites = (0..rng.random_range(2..5))
            .map(|k| Site {
                name: format!("s{k}"),
                link: if rng.random_range(0.0..1.0) < 0.2 { None } else { Some(rng.random_range(0..m.links.len())) },
                local: nalgebra::Vector3::from_fn(|_, _| rng.random_range(-0.5..0.5)),
            })
            .collect();
        paths.push(TendonPath::Spatial(sites));
    }
    let s = random_state(&m, rng);
    let pose = poses(&m, &s.q);
    for path in paths {
        let mut t = Tendon { name: String::new(), path, stiffness: rng.random_range(0.0..5.0), damping: rng.random_range(0.0..2.0), lengthspring: (0.0, 0.0), range: None, limit_ke: 0.0, limit_kd: 0.0 };
        if let TendonPath::Spatial(sites) = &t.path {
            // Consecutive sites kept ≥ 5 cm apart at the state, away from the kink of |Δp| at 0.
            let p: Vec<_> = sites.iter().map(|s| s.link.map_or(s.local, |l| pose[l].transform_point(&s.local))).collect();
            if p.windows(2).any(|w| (w[1] - w[0]).norm() < 0.05) {
                continue;
            }
        }
        let l = t.length(&s.q, &pose);
        let lo = l + rng.random_range(-1.0..1.0);
        let width = if rng.random_range(0.0..1.0) < 0.5 { 0.0 } else { rng.random_range(0.0..0.5) };
        t.lengthspring = (lo, lo + width);
        // Half the tendons limited, with a range around the length that random states leave often.
        if rng.random_range(0.0..1.0) < 0.5 {
            let lower = l + rng.random_range(-1.0..0.0);
            (t.range, t.limit_ke, t.limit_kd) = (Some((lower, lower + rng.random_range(0.0..1.0))), rng.random_range(0.0..50.0), rng.random_range(0.0..5.0));
        }
        let dof = match &t.path {
            TendonPath::Fixed(joints) => joints[0].dof,
            TendonPath::Spatial(_) => 0,
        };
        m.tendons.push(t);
        // Half the tendons pulled by a motor (MJCF `<motor tendon=…>`).
        if rng.random_range(0.0..1.0) < 0.5 {
            let tendon = Some(m.tendons.len() - 1);
            m.actuators.push(shac::sim::model::Actuator { name: String::new(), dof, gear: rng.random_range(-3.0..3.0), tendon });
        }
    }
    let mut x = s.q;
    x.extend(s.qd);
    (m, x)
}

/// The position stage at q.
fn kinematics_at<T: shac::scalar::Real>(m: &Model, q: &[T]) -> Kinematics<T> {
    let mut kin = Kinematics::<T>::new(m);
    forward_kinematics(m, q, &mut kin).unwrap();
    kin
}

/// The link poses at q (world frame).
fn poses(m: &Model, q: &[f64]) -> Vec<shac::spatial::Transform<f64>> {
    kinematics_at(m, q).pose
}

/// Every tendon's length at q.
fn tendon_lengths(m: &Model, q: &[f64]) -> Vec<f64> {
    let pose = poses(m, q);
    m.tendons.iter().map(|t| t.length(q, &pose)).collect()
}

/// The regimes ([`tendon_regime`]) of every tendon at q.
fn tendon_regimes(m: &Model, q: &[f64]) -> Vec<i8> {
    m.tendons.iter().zip(tendon_lengths(m, q)).flat_map(|(t, l)| tendon_regime(t, l)).collect()
}

/// The pieces of the fluid forces' drag laws at state `st` (`sim::fluid::drag_regimes`).
fn fluid_regimes(m: &Model, st: &shac::sim::state::State<f64>) -> Vec<i8> {
    let kin = kinematics_at(m, &st.q);
    let mut cvel = vec![Motion::zero(); m.links.len()];
    body_velocities(m, &kin, &st.qd, &mut cvel).unwrap();
    drag_regimes(m, &kin, &cvel)
}

/// The pieces of a tendon's force law at length `l`: which side of its dead band, and which
/// limit it violates (each −1, 0 or 1).
fn tendon_regime(t: &Tendon, l: f64) -> [i8; 2] {
    let band = if l > t.lengthspring.1 { 1 } else if l < t.lengthspring.0 { -1 } else { 0 };
    let limit = match (t.violated_bound(l), t.range) {
        (Some(b), Some((lower, _))) if b == lower => -1,
        (Some(_), _) => 1,
        _ => 0,
    };
    [band, limit]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Fluid and tendon forces against their adjoints: the dot-product test with both oracles
    /// (dual numbers exactly, finite differences within their error estimate) on random trees,
    /// media and tendons (half of them limited, with their limit active or not), along
    /// directions that cross no kink of a tendon's dead band or limits.
    #[test]
    fn passive_terms_adjoint_dot_product(s in seed()) {
        let mut rng = seeded_rng(s);
        let (model, x) = passive_model(&mut rng);
        passive_adjoint_dot_product(model, &x, &mut rng)?;
    }

    /// Tendon limits in each regime by construction: every tendon gets a limit penalty and a
    /// range that its length at x violates (`active`, below or above at random) or lies inside.
    #[test]
    fn tendon_limits_adjoint_in_both_regimes(s in seed(), active in any::<bool>()) {
        let mut rng = seeded_rng(s);
        let (mut model, x) = passive_model(&mut rng);
        let lengths = tendon_lengths(&model, &x[..model.nq]);
        for (t, l) in model.tendons.iter_mut().zip(lengths) {
            let (gap, width) = (rng.random_range(0.05..0.5), rng.random_range(0.0..1.0));
            let lower = match (active, rng.random_range(0.0..1.0) < 0.5) {
                (true, true) => l + gap,
                (true, false) => l - gap - width,
                (false, _) => l - gap,
            };
            t.range = Some((lower, lower + width + if active { 0.0 } else { 2.0 * gap }));
            t.limit_ke = rng.random_range(1.0..50.0);
            t.limit_kd = rng.random_range(0.0..5.0);
            prop_assert_eq!(t.violated_bound(l).is_some(), active);
        }
        passive_adjoint_dot_product(model, &x, &mut rng)?;
    }

    /// Tendon springs in each regime by construction: every tendon's length at x is below
    /// (`side` 0), inside (1, a band of positive width) or above (2) its dead band, so the
    /// spatial tendons' adjoint is tested with the spring both slack and stretched.
    #[test]
    fn tendon_springs_adjoint_in_every_regime(s in seed(), side in 0..3usize) {
        let mut rng = seeded_rng(s);
        let (mut model, x) = passive_model(&mut rng);
        let lengths = tendon_lengths(&model, &x[..model.nq]);
        for (t, l) in model.tendons.iter_mut().zip(lengths) {
            let (gap, width) = (rng.random_range(0.05..0.5), rng.random_range(0.0..0.5));
            let lo = match side {
                0 => l + gap,
                1 => l - gap,
                _ => l - gap - width,
            };
            t.lengthspring = (lo, lo + width + if side == 1 { 2.0 * gap } else { 0.0 });
            t.stiffness = rng.random_range(0.5..5.0);
            prop_assert_eq!(tendon_regime(t, l)[0], side as i8 - 1);
        }
        passive_adjoint_dot_product(model, &x, &mut rng)?;
    }
}

/// The passive terms' dot-product test at x, along a direction that crosses no kink of a
/// tendon's dead band or limits.
fn passive_adjoint_dot_product(model: Model, x: &[f64], rng: &mut impl rand::Rng) -> Result<(), TestCaseError> {
    let f = PassiveFn { model };
    let opts = DotOptions::default();
    let regimes = |z: &[f64]| -> Vec<i8> { tendon_regimes(&f.model, &z[..f.model.nq]) };
    let Some(u) = smooth_direction(x, regimes, &opts, rng, 20) else { return Ok(()) };
    let ybar = standard_normal_vec(rng, f.model.nv);
    dot_product_test(&f, |x, yb| f.vjp(x, yb), x, &u, &ybar, &opts)?;
    Ok(())
}

/// The actuator stage as one function of (q, u): gear·u on joints and fixed tendons, Jᵀ(gear·u)
/// along spatial tendons (`sim::joint::actuator_forces`), whose moment arms depend on q.
struct ActuatorFn {
    model: Model,
}

impl shac_oracles::GenericFunction for ActuatorFn {
    fn input_dim(&self) -> usize {
        self.model.nq + self.model.actuators.len()
    }
    fn output_dim(&self) -> usize {
        self.model.nv
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let m = &self.model;
        let (q, ctrl) = x.split_at(m.nq);
        let kin = kinematics_at(m, q);
        let mut tau = vec![T::zero(); m.nv];
        shac::sim::joint::actuator_forces(m, ctrl, &kin, &mut tau);
        tau
    }
}

impl ActuatorFn {
    /// x̄ = Jᵀτ̄: the stage's adjoint (ū and the moment arms' X̄, S̄), then the position stage's.
    fn vjp(&self, x: &[f64], tau_bar: &[f64]) -> Vec<f64> {
        let m = &self.model;
        let (q, ctrl) = x.split_at(m.nq);
        let kin = kinematics_at(m, q);
        let mut bar = KinematicsBar::new(m);
        let (mut q_bar, mut ctrl_bar) = (vec![0.0; m.nq], vec![0.0; ctrl.len()]);
        shac::sim::joint::actuator_forces_vjp(m, ctrl, &kin, tau_bar, &mut ctrl_bar, &mut bar.pose, &mut bar.subspace);
        forward_kinematics_vjp(m, q, &kin, &mut bar, &mut q_bar).unwrap();
        q_bar.extend(ctrl_bar);
        q_bar
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Motors on joints, fixed tendons and spatial tendons against their adjoint: the
    /// dot-product test with both oracles on `passive_model`'s random trees and tendons, every
    /// tendon pulled by a motor of random gear, plus one joint motor (the stage is smooth while
    /// consecutive sites stay apart, which the models ensure).
    #[test]
    fn tendon_motors_adjoint_dot_product(s in seed()) {
        let mut rng = seeded_rng(s);
        let (mut model, x) = passive_model(&mut rng);
        model.actuators = (0..model.tendons.len())
            .map(|t| shac::sim::model::Actuator { name: String::new(), dof: 0, gear: rng.random_range(-3.0..3.0), tendon: Some(t) })
            .collect();
        if let Some(link) = model.links.iter().find(|l| l.joint.kind.nv() == 1) {
            model.actuators.push(shac::sim::model::Actuator { name: String::new(), dof: link.joint.v_start, gear: 2.0, tendon: None });
        }
        let f = ActuatorFn { model };
        let mut x = x[..f.model.nq].to_vec();
        x.extend(standard_normal_vec(&mut rng, f.model.actuators.len()));
        // Nothing to test where the motors exert no generalised force (up to rounding): no
        // tendons and no scalar joint, or tendons only between sites on one rigid body (a link
        // and those welded to it) or the world.
        let tau: Vec<f64> = shac_oracles::GenericFunction::eval(&f, &x);
        let pull: f64 = f.model.actuators.iter().zip(&x[f.model.nq..]).map(|(a, u)| (a.gear * u).abs()).sum();
        if tau.iter().map(|t| t * t).sum::<f64>().sqrt() <= 1e-12 * pull {
            return Ok(());
        }
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut rng, &DotOptions::default())?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The same terms inside the simulator's control step (two substeps, the passive stage's
    /// adjoint feeding the velocity and position stages'): the step's VJP against both oracles,
    /// on random trees in a random medium with random fixed tendons (some pulled by motors, so
    /// the controls' cotangents go through the tendons' moment arms), along directions that keep
    /// every substep's tendon lengths on one side of their dead bands and every drag term on one
    /// side of zero. FD noise scaled by κ(H) as in `sim_step`.
    #[test]
    fn control_step_with_fluid_and_tendons_passes_dot_product_test(s in seed()) {
        control_step_with_fluid_and_tendons_case(s)?;
    }
}

/// The case above that once failed: a stencil across a sign change of a link's velocity in the
/// medium, where the |v|v drag law is only C¹ and the central difference lost its accuracy. The
/// directions now keep every drag term on one side (`sim::fluid::drag_regimes`).
#[test]
fn control_step_dot_product_test_keeps_the_drag_laws_on_one_piece() {
    control_step_with_fluid_and_tendons_case(491131).unwrap();
}

/// One case of `control_step_with_fluid_and_tendons_passes_dot_product_test`, from seed `s`.
fn control_step_with_fluid_and_tendons_case(s: u64) -> Result<(), TestCaseError> {
    use shac::sim::check::ControlStepFn;
    use shac::sim::step::{Simulator, StepConfig, StepWorkspace};
    let mut rng = seeded_rng(s);
    let (model, mut x) = passive_model(&mut rng);
    let config = StepConfig { dt: 2.0 / 960.0, substeps: 2, mass_matrix_every: 1, ground: false };
    let f = ControlStepFn { sim: Simulator::new(&model, config).unwrap() };
    x.extend(standard_normal_vec(&mut rng, model.actuators.len()));
    let bands = |z: &[f64]| -> Option<Vec<i8>> {
        let (st, u) = f.split(z);
        let (_, tape) = f.sim.control_step_taped(&st, &u, &mut StepWorkspace::new(&model)).ok()?;
        Some(tape.states.iter().flat_map(|st| [tendon_regimes(&model, &st.q), fluid_regimes(&model, st)].concat()).collect())
    };
    let (st, u) = f.split(&x);
    let (_, tape) = f.sim.control_step_taped(&st, &u, &mut StepWorkspace::new(&model)).unwrap();
    let kappa = tape.states.iter().map(|st| {
        let mut d = shac::sim::dynamics::ForwardDynamics::<f64>::new(&model);
        let zero = vec![0.0; model.nv];
        shac::sim::dynamics::forward_dynamics(&model, &st.q, &zero, &zero, &[], shac::sim::dynamics::MassMatrixMode::Refresh, &mut d).unwrap();
        let e = DMatrix::from_row_slice(model.nv, model.nv, &d.qm).symmetric_eigenvalues();
        e.max() / e.min()
    }).fold(1.0, f64::max);
    let mut opts = DotOptions::default();
    opts.fd.relative_noise *= kappa;
    let Some(u_dir) = smooth_direction(&x, bands, &opts, &mut rng, 20) else { return Ok(()) };
    let ybar = standard_normal_vec(&mut rng, model.nq + model.nv);
    dot_product_test(&f, |x, yb| f.vjp(x, yb).unwrap(), &x, &u_dir, &ybar, &opts)?;
    Ok(())
}

/// A singular mass matrix names the dof, its joint and its body (a model edited after loading:
/// the loader itself refuses massless moving bodies, as MuJoCo's compiler does).
#[test]
fn singular_mass_matrix_names_the_joint_and_body() {
    let path = root().join("fixtures/gymnasium/models/inverted_double_pendulum.xml");
    let mut model = shac::sim::mjcf::load_file_for_dynamics(&path).unwrap();
    let k = model.links.iter().rposition(|l| l.joint.kind == JointType::Revolute).unwrap();
    for l in &mut model.links[k..] {
        l.inertia.mass = 0.0;
        l.inertia.inertia = nalgebra::Matrix3::zeros();
        l.joint.armature = 0.0;
    }
    let (joint, body) = (model.links[k].joint.name.clone(), model.links[k].name.clone());
    let st = MujocoState { qpos: model.qpos0.clone(), qvel: vec![0.0; model.nv] };
    let e = dynamics_at(&model, &st, "s.json").unwrap_err().to_string();
    assert!(e.contains(&format!("joint \"{joint}\" of body \"{body}\"")), "{e}");
}
