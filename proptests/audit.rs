//! The in-run gradient audit (`train::audit`): it catches a wrong adjoint in a real run and
//! `shac check --replay` reproduces it, it passes on every task and variant, it does not change
//! training, and `shac audit` detects tampering.

use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use shac::envs::locomotion::env::LocomotionEnv;
use shac::envs::locomotion::Locomotion;
use shac::envs::{StepCotangents, Task};
use shac::scalar::Real;
use shac::train::audit::{replay, report, AuditRecord, AUDIT_LOG};
use shac::train::config::TrainConfig;
use shac::train::metrics::EpochMetrics;
use shac::train::presets::preset;
use shac::train::run::{self, TrainOptions};
use shac::train::{Algo, TrainError, Trainer, TrainerState};

/// 2 environments × 4 steps, small networks, one critic pass, an audit every epoch.
const SHRINK: [&str; 9] = ["num_envs=2", "horizon=4", "actor_hidden=[8]", "critic_hidden=[8]", "critic_iterations=1", "num_batch=1", "save_interval=1", "audit_every=1", "epochs=3"];

fn small(env: &str, algo: Algo, extra: &[&str]) -> TrainConfig {
    let text = preset(env, algo).or_else(|| preset(env, Algo::Shac)).unwrap();
    let o: Vec<String> = SHRINK.iter().chain(extra).map(|s| s.to_string()).chain([format!("algo={}", algo.name())]).collect();
    TrainConfig::from_toml(text, Path::new(env), &o).unwrap()
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shac-audit-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn records(dir: &Path) -> Vec<AuditRecord> {
    std::fs::read_to_string(dir.join(AUDIT_LOG)).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// A real task whose step VJP is subtly wrong: the first entry of the action cotangent is
/// scaled by 1.01. The forward is the task's own.
struct WrongVjp<K>(K);

impl<K: Task> Task for WrongVjp<K> {
    type Tape = K::Tape;
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn state_dim(&self) -> usize {
        self.0.state_dim()
    }
    fn obs_dim(&self) -> usize {
        self.0.obs_dim()
    }
    fn act_dim(&self) -> usize {
        self.0.act_dim()
    }
    fn episode_length(&self) -> usize {
        self.0.episode_length()
    }
    fn initial_state(&self, rng: &mut ChaCha8Rng, stochastic: bool) -> Vec<f64> {
        self.0.initial_state(rng, stochastic)
    }
    fn dynamics<T: Real>(&self, state: &[T], action: &[T]) -> Vec<T> {
        self.0.dynamics(state, action)
    }
    fn observation<T: Real>(&self, state: &[T]) -> Vec<T> {
        self.0.observation(state)
    }
    fn reward<T: Real>(&self, next_state: &[T], action: &[T]) -> T {
        self.0.reward(next_state, action)
    }
    fn terminated(&self, next_state: &[f64]) -> bool {
        self.0.terminated(next_state)
    }
    fn dynamics_taped(&self, state: &[f64], action: &[f64]) -> (Vec<f64>, Self::Tape) {
        self.0.dynamics_taped(state, action)
    }
    fn step_vjp_taped(&self, tape: &Self::Tape, s: &[f64], a: &[f64], s_bar: &[f64], o_bar: &[f64], r_bar: f64) -> Option<StepCotangents> {
        let mut c = self.0.step_vjp_taped(tape, s, a, s_bar, o_bar, r_bar)?;
        c.action[0] *= 1.01;
        Some(c)
    }
}

/// An audited Hopper run whose step VJP is 1 % off in one entry stops at its first audit
/// (epoch 0, before any update) with an error naming the epoch, the task and the worst case,
/// writes `audit_failure_0.json`, and `shac check --replay` on that file reproduces the failure
/// with the harness's drill-down report (exit status 1).
#[test]
fn wrong_adjoint_stops_the_run_and_replays() {
    let dir = temp("wrong-vjp");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = small("hopper", Algo::Shac, &[]);
    let mut trainer = Trainer::new(WrongVjp(LocomotionEnv::new(Locomotion::Hopper).unwrap()), cfg).unwrap();
    trainer.auditor.attach(&dir, 0).unwrap();
    let err = trainer.run_epoch().unwrap_err();
    let TrainError::Audit(e) = &err else { panic!("not an audit failure: {err}") };
    let msg = err.to_string();
    assert!(msg.contains("epoch 0") && msg.contains("hopper") && msg.contains("adjoint") && msg.contains("tolerance"), "{msg}");
    assert!(trainer.metrics().is_empty() && trainer.epoch() == 0, "the failed epoch must not be recorded");
    let file = dir.join("audit_failure_0.json");
    assert_eq!(e.file.as_deref(), Some(file.as_path()));
    assert!(msg.contains("shac check --replay"), "{msg}");
    let logged = records(&dir);
    assert_eq!(logged.len(), 1);
    assert!(!logged[0].passed && logged[0].rel_err_dual > logged[0].tolerance);
    // The library's replay, then the command line's.
    let r = replay::replay(&file).unwrap();
    assert!(!r.passed, "{}", r.text);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_shac")).args(["check", "--replay"]).arg(&file).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("the adjoint disagrees with the dual-number oracle") && text.contains("FAIL  actor direction"), "{text}");
    // The drill-down names input coordinates (θ has few enough): a table row per coordinate.
    assert!(text.contains("rel. err"), "{text}");
    // `shac audit` on the folder reports the failure.
    let a = report::audit_run(&dir);
    assert!(!a.passed && a.failures == vec![0]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Audits pass for 3 epochs on every task (CartPole, Hopper, Cheetah, Ant, Humanoid, the muscle
/// humanoid on our model with linear and Hill muscles, and on the reference's 152-muscle lower
/// body when its MASS files are present), each with 2 environments × 4 steps; every record has
/// the three numbers per direction and a critic check.
#[test]
fn audits_pass_on_every_task() {
    use shac::envs::registry::TASK_NAMES;
    let snu = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets/snu");
    let mut cases: Vec<(&str, Vec<String>)> = TASK_NAMES.iter().map(|&t| (t, Vec::new())).collect();
    cases.push(("snu_humanoid", vec!["muscle_model=hill".into()]));
    if snu.join("human.xml").is_file() {
        cases.push(("snu_humanoid", vec![format!("assets={:?}", snu.display().to_string())]));
    }
    for (env, extra) in cases {
        let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
        let dir = temp(&format!("every-{env}"));
        run::train(small(env, Algo::Shac, &extra), &dir, &TrainOptions::default()).unwrap_or_else(|e| panic!("{env} {extra:?}: {e}"));
        let recs = records(&dir);
        assert_eq!(recs.iter().map(|r| r.epoch).collect::<Vec<_>>(), vec![0, 1, 2], "{env}");
        for r in &recs {
            assert!(r.passed && r.critic.passed, "{env} {extra:?}: {r:?}");
            assert_eq!((r.adjoint.len(), r.dual.len(), r.fd.len(), r.envs.len()), (2, 2, 2, 2));
            assert!(r.adjoint.iter().any(|a| *a != 0.0), "{env}: a vacuous audit");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Every variant on a task with several actions (Hopper, 3): the audit checks the first-order
/// part every variant computes, and passes.
#[test]
fn audits_pass_on_every_variant() {
    for algo in [Algo::Shac, Algo::ShacTd, Algo::AobgTheo, Algo::AobgEmp, Algo::ZobgTheo, Algo::ZobgEmp] {
        let mut t = Trainer::new(LocomotionEnv::new(Locomotion::Hopper).unwrap(), small("hopper", algo, &[])).unwrap();
        for _ in 0..3 {
            t.run_epoch().unwrap_or_else(|e| panic!("{algo:?}: {e}"));
        }
        assert_eq!(t.auditor.records.len(), 3);
        assert!(t.auditor.records.iter().all(|r| r.passed && r.algo == algo.name()), "{algo:?}");
        assert!(t.metrics().iter().all(|m| m.audit_rel_err_dual.is_some() && m.audit_rel_err_fd.is_some()));
    }
}

fn without_audit(mut s: TrainerState) -> TrainerState {
    s.learner.wall_seconds = 0.0;
    s.learner.config.audit_every = 0;
    s.metrics = s.metrics.iter().map(|m| EpochMetrics { wall_seconds: 0.0, audit_rel_err_dual: None, audit_rel_err_fd: None, ..m.clone() }).collect();
    s
}

/// A run with an audit every epoch equals the run without audits bit for bit (metrics but
/// their audit columns and wall time, parameters, optimiser moments, normaliser, environments,
/// random streams), on 1 and on 2 threads, on CartPole and on Hopper with an estimator variant.
#[test]
fn audits_do_not_change_training() {
    let run = |env: &str, algo: Algo, every: &str, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let cfg = small(env, algo, &[every, "num_envs=3", "epochs=4", "critic_iterations=2"]);
            let state = match env {
                "cartpole" => {
                    let mut t = Trainer::new(shac::envs::CartPole, cfg).unwrap();
                    while !t.finished() {
                        t.run_epoch().unwrap();
                    }
                    t.state()
                }
                _ => {
                    let mut t = Trainer::new(LocomotionEnv::new(Locomotion::Hopper).unwrap(), cfg).unwrap();
                    while !t.finished() {
                        t.run_epoch().unwrap();
                    }
                    t.state()
                }
            };
            let audited = state.metrics.iter().filter(|m| m.audit_rel_err_dual.is_some()).count();
            (without_audit(state), audited)
        })
    };
    for (env, algo) in [("cartpole", Algo::Shac), ("hopper", Algo::Shac), ("hopper", Algo::AobgTheo)] {
        let off = run(env, algo, "audit_every=0", 1);
        assert_eq!(off.1, 0);
        for threads in [1, 2] {
            let on = run(env, algo, "audit_every=1", threads);
            assert_eq!(on.1, 4, "{env} {algo:?}");
            assert_eq!(on.0, off.0, "{env} {algo:?}, {threads} threads");
        }
    }
}

/// `shac audit` passes an intact run folder and refuses it after one changed byte of the
/// checkpoint, and after an edit of config.toml.
#[test]
fn tampering_is_detected() {
    let dir = temp("tamper");
    run::train(small("cartpole", Algo::Shac, &["num_envs=4", "horizon=8"]), &dir, &TrainOptions::default()).unwrap();
    let a = report::audit_run(&dir);
    assert!(a.passed, "{}", report::summary(&a));
    assert_eq!(a.audits, 3);
    assert!(dir.join("audit_report.md").is_file() && dir.join("audit.png").is_file());
    let ckpt = dir.join(shac::train::checkpoint::FILE_NAME);
    let original = std::fs::read(&ckpt).unwrap();
    // One digit of a parameter: still valid JSON, a different run.
    let text = String::from_utf8(original.clone()).unwrap();
    let k = text.find("\"params\":[").unwrap() + 12;
    let k = k + text[k..].find(|c: char| c.is_ascii_digit() && c != '0').unwrap();
    let mut bytes = original.clone();
    bytes[k] = if bytes[k] == b'9' { b'8' } else { bytes[k] + 1 };
    std::fs::write(&ckpt, &bytes).unwrap();
    let a = report::audit_run(&dir);
    assert!(!a.passed && a.checks.iter().any(|c| c.name == "checkpoint" && !c.ok), "{}", report::summary(&a));
    std::fs::write(&ckpt, &original).unwrap();
    assert!(report::audit_run(&dir).passed);
    let cfg = dir.join("config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&cfg, text.replace("gamma = 0.99", "gamma = 0.98")).unwrap();
    let a = report::audit_run(&dir);
    assert!(!a.passed && a.checks.iter().any(|c| c.name == "config" && !c.ok), "{}", report::summary(&a));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_shac")).arg("audit").arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The logistic map z ↦ r·z·(1 − z), r = 3.9 (chaotic), iterated `steps` times from
/// z₀ = x₀: a scalar whose derivative, late in the orbit, moves far more under 1-ulp
/// perturbations of x than its own magnitude times 1e-9, like a late-training window.
struct Logistic {
    steps: usize,
}

impl shac_oracles::GenericFunction for Logistic {
    fn input_dim(&self) -> usize {
        1
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let r: T = nalgebra::convert(3.9);
        let mut z = x[0];
        for _ in 0..self.steps {
            z = r * z * (T::one() - z);
        }
        vec![z]
    }
}

impl Logistic {
    /// The gradient by a hand-written reverse sweep whose primal rounds differently from the
    /// generic forward (r·z − r·z², as the training path's networks round differently from
    /// the generic forward): dz_N/dz₀ = Π r(1 − 2 z_k).
    fn gradient(&self, x: &[f64]) -> Vec<f64> {
        let (r, mut z, mut d) = (3.9, x[0], 1.0);
        for _ in 0..self.steps {
            d *= r * (1.0 - 2.0 * z);
            z = r * z - r * z * z;
        }
        vec![d]
    }
}

#[test]
fn the_rounding_floor_separates_chaos_from_a_wrong_adjoint() {
    use shac::train::audit::{audit_options, check_direction};
    let (x, u) = ([0.61], [1.0]);
    let opts = audit_options();
    // A short orbit is well conditioned: the exact tolerance alone decides, and a gradient
    // wrong by 1e-6 (relative) fails.
    let short = Logistic { steps: 3 };
    let ok = check_direction(&short, &short.gradient(&x), &x, &u, &opts).expect("a right adjoint passes");
    assert_eq!(ok.rounding_floor, 0.0, "the floor is only measured beyond the exact tolerance");
    let wrong: Vec<f64> = short.gradient(&x).iter().map(|g| g * (1.0 + 1e-6)).collect();
    let bad = check_direction(&short, &wrong, &x, &u, &opts).expect_err("a wrong adjoint fails");
    assert!(bad.rounding_floor < 1e-3 * (bad.adjoint - bad.dual).abs(), "a well-conditioned floor is far below the error: {bad:?}");
    // A long orbit: the right adjoint of a differently rounded primal parts from the dual
    // numbers beyond the exact tolerance, within the rounding floor; a gradient wrong by
    // a few times the floor still fails.
    let long = Logistic { steps: 40 };
    let chaotic = check_direction(&long, &long.gradient(&x), &x, &u, &opts).expect("a right adjoint passes within the floor");
    assert!(chaotic.rel_err_dual > opts.exact_rel, "the orbit must be chaotic enough to need the floor: {chaotic:?}");
    assert!(chaotic.rounding_floor > 0.0);
    let wrong = vec![long.gradient(&x)[0] + 10.0 * chaotic.rounding_floor];
    check_direction(&long, &wrong, &x, &u, &opts).expect_err("a wrong adjoint fails above the floor");
}
