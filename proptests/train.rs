//! The training layer: configuration parsing and validation, metrics files, plots.

use std::path::Path;

use proptest::prelude::*;
use shac::train::config::{Algo, ConfigError, TrainConfig};
use shac::train::metrics::{self, EpisodeTracker, EpochMetrics};
use shac::train::plot::{load_group, mean_std, plot_learning_curves, XAxis};
use shac::train::presets::{preset, PRESETS};

fn cartpole(overrides: &[&str]) -> Result<TrainConfig, ConfigError> {
    let text = preset("cartpole", Algo::Shac).unwrap();
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    TrainConfig::from_toml(text, Path::new("cartpole_shac.toml"), &o)
}

/// Every shipped config parses and validates; CartPole's carries the reference's values
/// (DiffRL's `examples/cfg/shac/cartpole_swing_up.yaml`).
#[test]
fn presets_parse_with_reference_values() {
    for (env, algo, text) in PRESETS {
        let cfg = TrainConfig::from_toml(text, Path::new(env), &[]).unwrap();
        assert_eq!(cfg.algo, *algo);
    }
    let c = cartpole(&[]).unwrap();
    assert_eq!((c.num_envs, c.horizon, c.epochs, c.critic_iterations, c.num_batch), (64, 32, 500, 16, 4));
    assert_eq!((c.actor_lr, c.critic_lr, c.target_alpha, c.betas), (1e-2, 1e-3, 0.2, [0.7, 0.95]));
    assert_eq!((c.gamma, c.lambda, c.grad_norm, c.lr_end), (0.99, 0.95, 1.0, 1e-5));
}

/// `--set` overrides any key, with TOML values or bare words.
#[test]
fn overrides_apply() {
    let c = cartpole(&["epochs=7", "algo=shac-td", "actor_hidden=[8, 4]", "betas = [0.9, 0.99]"]).unwrap();
    assert_eq!((c.epochs, c.algo, c.actor_hidden, c.betas), (7, Algo::ShacTd, vec![8, 4], [0.9, 0.99]));
}

/// Unknown keys, wrong types and out-of-range values are refused with the key named.
#[test]
fn bad_configs_are_refused() {
    let msg = |o: &[&str]| cartpole(o).unwrap_err().to_string();
    assert!(msg(&["horizn=3"]).contains("horizn"));
    assert!(msg(&["horizon=0"]).contains("horizon"));
    assert!(msg(&["num_envs=0"]).contains("num_envs"));
    assert!(msg(&["actor_lr=0"]).contains("actor_lr"));
    assert!(msg(&["critic_lr=-1e-3"]).contains("critic_lr"));
    assert!(msg(&["lambda=1.5"]).contains("lambda"));
    assert!(msg(&["lambda=-0.1"]).contains("lambda"));
    assert!(msg(&["epochs=many"]).contains("epochs"));
    assert!(msg(&["algo=ppo"]).contains("algo"));
    assert!(msg(&["noequals"]).contains("key=value"));
    let err = TrainConfig::from_toml("epochs = 5\nbogus = 1\n", Path::new("f.toml"), &[]).unwrap_err().to_string();
    assert!(err.contains("f.toml") && err.contains("bogus") && err.contains("line 2"), "{err}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The tracker's mean is the plain mean of the last ≤ 100 finished returns.
    #[test]
    fn tracker_keeps_last_100(returns in proptest::collection::vec(-1000i32..1000, 1..250)) {
        let mut t = EpisodeTracker::new(1);
        for r in &returns {
            t.record(&[*r as f64], |_| true);
        }
        let tail: Vec<f64> = returns.iter().rev().take(100).map(|&r| r as f64).collect();
        let mean = tail.iter().sum::<f64>() / tail.len() as f64;
        // Sums of ≤ 100 integers below 1e5 are exact in f64; only the order of the final
        // division's rounding could differ, so allow a few ulps of the mean.
        prop_assert!((t.mean().unwrap() - mean).abs() <= 4.0 * f64::EPSILON * mean.abs().max(1.0));
    }
}

/// metrics.csv round-trips the reward column exactly and leaves missing values empty; the
/// plot of two seeds writes a PNG with the embedded font.
#[test]
fn metrics_files_and_plot() {
    let dir = std::env::temp_dir().join(format!("shac-train-test-{}", std::process::id()));
    let mut rows = Vec::new();
    for seed in 0..2 {
        let run = dir.join("group").join(format!("seed{seed}"));
        std::fs::create_dir_all(&run).unwrap();
        rows.clear();
        for e in 0..5 {
            rows.push(EpochMetrics {
                epoch: e,
                env_steps: 2048 * (e as u64 + 1),
                episode_reward: (e > 0).then(|| -1000.0 / (e as f64 + seed as f64 + 0.1)),
                ..Default::default()
            });
        }
        metrics::rewrite(&run, &rows).unwrap();
    }
    let text = std::fs::read_to_string(dir.join("group/seed1/metrics.csv")).unwrap();
    assert!(text.lines().nth(1).unwrap().starts_with("0,2048,0,0.000,,"));
    let back = metrics::read_rewards(&dir.join("group/seed1/metrics.csv")).unwrap();
    assert_eq!(back.len(), 4);
    assert_eq!(back[0].2, rows[1].episode_reward.unwrap());
    let group = load_group(&dir.join("group")).unwrap();
    assert_eq!(group.runs.len(), 2);
    let ms = mean_std(&group);
    assert_eq!(ms.len(), 4);
    assert!(ms[0].2 > 0.0);
    let png = dir.join("curve.png");
    plot_learning_curves(&[group], "test", XAxis::EnvSteps, &png).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    std::fs::remove_dir_all(&dir).unwrap();
}

mod window_gradient {
    //! The whole SHAC actor gradient of one window — rollout through CartPole, frozen
    //! normaliser, target-critic bootstrap, L₀/L_λ blend, resets inside the window — against
    //! both oracles (`train::window_check`: the generic forward re-runs the window on dual
    //! numbers; the adjoint under test is `rollout::reverse_sweep` fed by `loss::actor_loss_vjp`).

    use proptest::prelude::*;
    use rand::SeedableRng;
    use shac::train::window_check::WindowCheck;
    use shac_oracles::check::{dot_product_test_random, DotOptions};
    use shac_oracles::strategies::{float_in, seed};

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// N = 3 environments, h = 5 steps; environments 0 and 1 time out inside the window
        /// (at steps 1 and 3), so the reset cut and the time-out bootstrap are exercised.
        #[test]
        fn shac_window_gradient_dot_product(s in seed(), alpha in float_in(0.0, 1.0)) {
            let check = WindowCheck::new(s, alpha);
            let rec = &check.record;
            prop_assert!(rec.done[1][0] && rec.done[3][1] && !rec.done.iter().any(|d| d[2]));
            let (grad, per_env) = check.gradient();
            // The per-environment shares sum to the batch gradient: they are the same products
            // summed in another order, so they agree to rounding (1e-12 relative to ‖grad‖₁).
            let l1: f64 = grad.iter().map(|g| g.abs()).sum();
            for (k, g) in grad.iter().enumerate() {
                let s: f64 = per_env.iter().map(|p| p[k]).sum();
                prop_assert!((s - g).abs() <= 1e-12 * l1.max(1e-300), "coordinate {k}: {s} vs {g}");
            }
            let theta = check.actor().params().to_vec();
            let vjp = |x: &[f64], yb: &[f64]| {
                assert_eq!(x, &theta[..], "the adjoint is evaluated at the recorded parameters");
                grad.iter().map(|g| g * yb[0]).collect()
            };
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s ^ 1);
            dot_product_test_random(&check, vjp, &theta, &mut rng, &DotOptions::default())?;
        }
    }
}

mod runs {
    //! Whole runs: bitwise determinism across thread counts, exact resume from a checkpoint,
    //! evaluation output.

    use std::path::{Path, PathBuf};

    use shac::envs::CartPole;
    use shac::train::config::TrainConfig;
    use shac::train::metrics::EpochMetrics;
    use shac::train::presets::preset;
    use shac::train::run::{self, TrainOptions};
    use shac::train::{Algo, Trainer, TrainerState};

    /// A small but complete configuration: 4 environments × 32 steps for 8 epochs (256 steps,
    /// so every episode times out and resets once), small networks, 2 critic passes.
    fn small(algo: Algo) -> TrainConfig {
        let text = preset("cartpole", algo).unwrap();
        let o = ["num_envs=4", "epochs=8", "actor_hidden=[16, 16]", "critic_hidden=[16]", "critic_iterations=2", "save_interval=3"];
        TrainConfig::from_toml(text, Path::new("small"), &o.map(String::from)).unwrap()
    }

    fn without_wall(m: &[EpochMetrics]) -> Vec<EpochMetrics> {
        m.iter().map(|r| EpochMetrics { wall_seconds: 0.0, ..r.clone() }).collect()
    }

    fn comparable(mut s: TrainerState) -> TrainerState {
        s.learner.wall_seconds = 0.0;
        s.metrics = without_wall(&s.metrics);
        s
    }

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("shac-runs-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// The same seed and configuration give bitwise-identical metrics and parameters on 1 and
    /// 2 rayon threads, for every variant; the estimator variants log α, σ̂₀², σ̂₁², B.
    #[test]
    fn deterministic_across_thread_counts() {
        for algo in Algo::ALL {
            let run = |threads| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                pool.install(|| {
                    let mut t = Trainer::new(CartPole, small(algo)).unwrap();
                    for _ in 0..3 {
                        t.run_epoch().unwrap();
                    }
                    comparable(t.state())
                })
            };
            let (a, b) = (run(1), run(2));
            assert!(a.metrics.iter().all(|m| m.actor_loss.is_finite() && m.grad_norm > 0.0));
            let estimated = !matches!(algo, Algo::Shac | Algo::ShacTd | Algo::ShacTdSeed);
            for m in &a.metrics {
                assert_eq!(m.alpha.is_some() && m.sigma0_sq.is_some() && m.sigma1_sq.is_some() && m.bias_norm.is_some(), estimated);
                if let Some(al) = m.alpha {
                    assert!((0.0..=1.0).contains(&al));
                    if matches!(algo, Algo::ZobgTheo | Algo::ZobgEmp) {
                        assert_eq!(al, 0.0);
                    }
                }
            }
            assert_eq!(a, b, "{algo:?}");
        }
    }

    /// Ant with its reference configuration (networks, horizon 32, critic passes), 16
    /// environments, 20 epochs: bitwise-identical metrics on 1 and 2 rayon threads (the
    /// simulator's pooled workspaces and taped intermediates carry no state between calls).
    #[test]
    fn ant_deterministic_across_thread_counts() {
        use shac::envs::locomotion::{env::LocomotionEnv, Locomotion};
        let cfg = || {
            let o = ["num_envs=16", "epochs=20"].map(String::from);
            TrainConfig::from_toml(preset("ant", Algo::Shac).unwrap(), Path::new("ant"), &o).unwrap()
        };
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut t = Trainer::new(LocomotionEnv::new(Locomotion::Ant).unwrap(), cfg()).unwrap();
                for _ in 0..20 {
                    t.run_epoch().unwrap();
                }
                without_wall(t.metrics())
            })
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(a.len(), 20);
        assert!(a.iter().all(|m| m.actor_loss.is_finite()));
        assert_eq!(a, b);
    }

    /// A policy producing NaN actions (weights of 1e308: the first layer meets ∞ − ∞) makes
    /// every step invalid (flagged, reset, never trained on) and the NaN gradient stops training
    /// with a clear error instead of an update; the trainer is rewound to the epoch's start, the
    /// last good state. A NaN parameter itself is refused by `from_state`, naming the field.
    #[test]
    fn nan_policy_stops_with_an_error() {
        let mut state = Trainer::new(CartPole, small(Algo::Shac)).unwrap().state();
        state.learner.actor.params_mut()[0] = f64::NAN;
        let err = Trainer::from_state(CartPole, state.clone()).err().expect("a NaN parameter is refused").to_string();
        assert!(err.contains("learner.actor.params[0]"), "{err}");
        let ls = state.learner.actor.logstd_offset();
        state.learner.actor.params_mut()[..ls].fill(1e308);
        state.learner.config.audit_every = 0; // this test is about the trainer's own check
        let mut t = Trainer::from_state(CartPole, state.clone()).unwrap();
        let err = t.run_epoch().unwrap_err();
        assert!(matches!(err, shac::train::TrainError::GradientExplosion { epoch: 0, .. }), "{err}");
        assert!(err.to_string().contains("NaN"));
        assert!(t.metrics().is_empty());
        assert_eq!(t.state(), state, "rewound to the epoch's start");
    }

    /// Every task of the registry (and the muscle humanoid with Hill muscles) runs through
    /// `shac train` from its shipped config, shrunk to 2 environments × 4 steps × 2 epochs:
    /// finite metrics, and 1 epoch + `resume` equals 2 epochs bit for bit; `eval` runs.
    #[test]
    fn every_task_trains_and_resumes() {
        use shac::envs::registry::TASK_NAMES;
        let shrink = ["num_envs=2", "horizon=4", "epochs=2", "actor_hidden=[8]", "critic_hidden=[8]", "critic_iterations=1", "num_batch=1", "save_interval=1"];
        let mut cases: Vec<(&str, Vec<String>)> = TASK_NAMES.iter().map(|&t| (t, Vec::new())).collect();
        cases.push(("snu_humanoid", vec!["muscle_model=hill".to_string()]));
        for (env, extra) in cases {
            let overrides: Vec<String> = shrink.iter().map(|s| s.to_string()).chain(extra.clone()).collect();
            let cfg = TrainConfig::from_toml(preset(env, Algo::Shac).unwrap(), Path::new(env), &overrides).unwrap();
            let (a, b) = (temp(&format!("{env}-a")), temp(&format!("{env}-b")));
            let full = run::train(cfg.clone(), &a, &TrainOptions::default()).unwrap();
            assert!(full.metrics.iter().all(|m| m.actor_loss.is_finite() && m.grad_norm.is_finite()), "{env} {extra:?}");
            run::train(cfg, &b, &TrainOptions { stop_after: Some(1), ..TrainOptions::default() }).unwrap();
            let resumed = run::resume(&b, &TrainOptions::default()).unwrap();
            assert_eq!(comparable(resumed), comparable(full), "{env} {extra:?}");
            assert!(run::eval(&a, 1).unwrap().mean_return.is_finite(), "{env} {extra:?}");
            for d in [a, b] {
                std::fs::remove_dir_all(d).unwrap();
            }
        }
    }

    /// A task that cannot be built (a MASS folder that does not exist) is a clear error naming
    /// the file, and leaves no run folder behind.
    #[test]
    fn bad_assets_are_an_error_and_leave_nothing() {
        let o = ["assets=\"/nonexistent/snu\"".to_string()];
        let cfg = TrainConfig::from_toml(preset("snu_humanoid", Algo::Shac).unwrap(), Path::new("snu"), &o).unwrap();
        let dir = temp("bad-assets");
        let err = run::train(cfg, &dir, &TrainOptions::default()).unwrap_err().to_string();
        assert!(err.contains("/nonexistent/snu/human.xml") && err.contains("assets"), "{err}");
        assert!(!dir.exists());
    }

    /// The reverse sweep through the rollout's own step tapes gives bit for bit the gradient of
    /// the sweep that re-runs every step's forward, on every task (4 environments × 6 steps,
    /// random networks, a random loss cotangent); the rollouts agree too.
    #[test]
    fn taped_sweep_equals_recomputing_sweep() {
        use rand::SeedableRng;
        use shac::envs::registry::{build, SnuOptions, TaskVisitor, TASK_NAMES};
        use shac::envs::scene::Scene;
        use shac::envs::BatchedEnv;
        use shac::nn::{Actor, Critic, RunningMeanStd};
        use shac::train::rollout::{reverse_sweep, rollout, SweepWorkspace, WindowRecord};

        struct Compare;
        impl TaskVisitor for Compare {
            type Output = ();
            fn visit<K: Scene + 'static>(self, task: K) {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
                let actor = Actor::new(task.obs_dim(), &[16], task.act_dim(), &mut rng).unwrap();
                let critic = Critic::new(task.obs_dim(), &[16], &mut rng).unwrap();
                let (n, h) = (4, 6);
                let cot = shac_oracles::check::standard_normal_vec(&mut rng, 2 * n * h);
                let name = task.name();
                let mut env = BatchedEnv::new(task, n, 3, true);
                let start = env.snapshot();
                let mut sweep = |keep_tapes: bool| {
                    env.restore(&start).unwrap();
                    let mut rec = WindowRecord { keep_tapes, ..WindowRecord::default() };
                    let (mut rms, mut noise) = (RunningMeanStd::new(actor.obs_dim()), rand_chacha::ChaCha8Rng::seed_from_u64(9));
                    rollout(&mut env, &actor, &critic, &mut rms, &mut noise, h, true, &mut rec, |_, _| {});
                    let mut grad = vec![0.0; actor.num_params()];
                    reverse_sweep(env.task(), &actor, &critic, &rec, &cot[..n * h], &cot[n * h..], &mut grad, None, &mut SweepWorkspace::default());
                    assert_eq!(rec.tapes.len(), if keep_tapes { h } else { 0 });
                    (rec.rewards, grad)
                };
                let (taped, recomputed) = (sweep(true), sweep(false));
                assert!(taped.1.iter().any(|g| *g != 0.0), "{name}");
                assert_eq!(taped, recomputed, "{name}");
            }
        }
        for env in TASK_NAMES {
            build(env, &SnuOptions::default(), Compare).unwrap();
        }
    }

    /// Training 8 epochs equals 4 epochs, a checkpoint on disk, and `resume` for the other 4:
    /// identical metrics files (but wall time), parameters, optimiser moments, normaliser,
    /// environment states and random streams.
    #[test]
    fn resume_matches_uninterrupted_run() {
        let (a, b) = (temp("a"), temp("b"));
        let full = run::train(small(Algo::Shac), &a, &TrainOptions::default()).unwrap();
        let half = run::train(small(Algo::Shac), &b, &TrainOptions { stop_after: Some(4), ..TrainOptions::default() }).unwrap();
        assert_eq!(half.learner.epoch, 4);
        let resumed = run::resume(&b, &TrainOptions::default()).unwrap();
        assert_eq!(comparable(resumed), comparable(full));
        let csv = |d: &Path| {
            let text = std::fs::read_to_string(d.join("metrics.csv")).unwrap();
            let wall = text.lines().next().unwrap().split(',').position(|c| c == "wall_seconds").unwrap();
            text.lines().map(|l| l.split(',').enumerate().filter(|(i, _)| *i != wall).map(|(_, c)| c.to_string()).collect::<Vec<_>>()).collect::<Vec<_>>()
        };
        assert_eq!(csv(&a).len(), 9);
        assert_eq!(csv(&a), csv(&b));
        assert!(a.join(run::CURVE).is_file());
        let e = run::eval(&a, 3).unwrap();
        assert_eq!(e.episodes, 3);
        assert!(e.mean_return.is_finite() && e.std_return >= 0.0);
        // A second fresh run into a used folder is refused rather than overwriting it.
        assert!(run::train(small(Algo::Shac), &a, &TrainOptions::default()).is_err());
        for d in [a, b] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}

mod zobg_window {
    //! The theoretical ZoBG assembled over a window (noise layout, σ scaling, the logstd score
    //! term, the noise-free baseline) agrees in mean with the FoBG on CartPole, whose dynamics
    //! are smooth along the window, so both are unbiased for ∇E[F] (Suh et al. 2022, §3).

    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use shac::envs::{BatchedEnv, CartPole};
    use shac::loss::{actor_loss_vjp, LossParams, LossWeights, Window};
    use shac::nn::{Actor, Critic, RunningMeanStd};
    use shac::train::variants::{first_order_samples, zobg_theoretical_samples, WindowStart};
    use shac::train::rollout::{reverse_sweep, rollout, SweepWorkspace, WindowRecord};
    use shac_oracles::check::standard_normal_vec;
    use shac_oracles::montecarlo::one_sample_mean_test;

    /// 4000 environments from one start state (away from the reward's kink at θ = ±π), h = 3.
    /// Paired z-tests on ⟨g₀ᵢ − g₁ᵢ, u⟩ = 0 along a random direction, the logstd coordinate and
    /// one weight; seeded, each with false-failure probability 1e-3 (≤ 3e-3 in all).
    #[test]
    fn zobg_matches_fobg_in_mean() {
        let n = 4000;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let actor = Actor::new(5, &[8], 1, &mut rng).unwrap();
        let critic = Critic::new(5, &[8], &mut rng).unwrap();
        let mut env = BatchedEnv::new(CartPole, n, 5, false);
        let mut snap = env.snapshot();
        for s in snap.states.chunks_mut(4) {
            s.copy_from_slice(&[0.3, -2.0, 0.1, 0.2]);
        }
        env.restore(&snap).unwrap();
        let rms = RunningMeanStd::new(5);
        let mut live = rms.clone();
        let mut rec = WindowRecord::default();
        rollout(&mut env, &actor, &critic, &mut live, &mut rng, 3, true, &mut rec, |_, _| {});
        let params = LossParams::new(0.99, 0.95, LossWeights::blend(1.0)).unwrap();
        let w = Window::new(n, 3, &rec.rewards, &rec.next_values, &rec.terminated, &rec.truncated).unwrap();
        let d = actor_loss_vjp(&w, &params, 1.0);
        let mut grad = vec![0.0; actor.num_params()];
        let mut per_env = vec![vec![0.0; actor.num_params()]; n];
        reverse_sweep(&CartPole, &actor, &critic, &rec, &d.d_rewards, &d.d_next_values, &mut grad, Some(&mut per_env), &mut SweepWorkspace::default());
        let g1 = first_order_samples(&per_env);
        let mut start = WindowStart { env: &mut env, start: &snap, obs_rms: &rms, target_critic: &critic, horizon: 3, params: &params, sim_steps: 0 };
        let g0 = zobg_theoretical_samples(&mut start, &actor, &rec).unwrap();
        let dim = actor.num_params();
        let unit = |k: usize| {
            let mut u = vec![0.0; dim];
            u[k] = 1.0;
            u
        };
        let directions = [standard_normal_vec(&mut rng, dim), unit(dim - 1), unit(3)];
        for (name, u) in ["random", "logstd", "weight 3"].iter().zip(&directions) {
            let diff: Vec<f64> = g0
                .iter()
                .zip(&g1)
                .map(|(a, b)| a.iter().zip(b).zip(u).map(|((x, y), ui)| (x - y) * ui).sum())
                .collect();
            let t = one_sample_mean_test(&diff, 0.0, 1e-3);
            let mean1: f64 = g1.iter().map(|g| g.iter().zip(u).map(|(x, y)| x * y).sum::<f64>()).sum::<f64>() / n as f64;
            assert!(t.passed, "{name}: z = {} (threshold {}), FoBG mean {mean1}", t.z, t.threshold);
            assert!(mean1.abs() > 0.0);
        }
    }
}

mod blind_spots {
    //! Tests aimed at bugs a mutation run planted and the rest of the suite missed: the sign of
    //! the critic's MSE gradient, the noise layout and the logstd score of the window ZoBG on a
    //! task with several actions, and the reset cut of the reverse sweep (a metamorphic test,
    //! beside the dot-product test of `window_gradient`). The actor loss's seed in the trainer
    //! and the action clip are covered by `audit` (the in-run audit) and by
    //! `locomotion::clipped_actions_pass_nothing_back`.
    //!
    //! Re-planted on 2026-12-15 against the whole `cargo test --workspace`:
    //! - the logstd score ε² − 1 as ε² − 0.5 (`variants::zobg_theoretical_samples`): caught by
    //!   `zobg_samples_follow_their_definition_with_several_actions` (the definition) and by
    //!   `zobg_window::zobg_matches_fobg_in_mean` (the statistics);
    //! - the reset cut as `t == 0` alone (`rollout::reverse_sweep`): caught by
    //!   `nothing_flows_back_across_a_reset`, `window_gradient::shac_window_gradient_dot_product`,
    //!   `locomotion::clipped_actions_pass_nothing_back`, and by the in-run audit of
    //!   `runs::resume_matches_uninterrupted_run` (the run stops at its audit with a failure file).

    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use shac::envs::locomotion::env::LocomotionEnv;
    use shac::envs::locomotion::Locomotion;
    use shac::envs::{BatchedEnv, CartPole, Task};
    use shac::loss::{LossParams, LossWeights};
    use shac::nn::{Actor, ActorTape, ActorWorkspace, Adam, AdamConfig, Critic, RunningMeanStd};
    use shac::train::audit::CriticMinibatch;
    use shac::train::critic_fit::{fit_critic, CriticPrecision, FitSettings};
    use shac::train::audit::F32_GRADIENT_TOL;
    use shac::train::variants::{per_env_losses, zobg_theoretical_samples, WindowStart};
    use shac::train::rollout::{reverse_sweep, rollout, SweepWorkspace, WindowRecord};
    use shac_oracles::check::{standard_normal_vec, DotOptions};
    use shac_oracles::strategies::seed;

    /// A random critic and a dataset of `rows` rows with targets y = 3·sin(Σ o).
    fn critic_data(s: u64, rows: usize) -> (Critic, Vec<f64>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(s);
        let critic = Critic::new(4, &[8, 8], &mut rng).unwrap();
        let inputs = standard_normal_vec(&mut rng, rows * 4);
        let targets = inputs.chunks(4).map(|o| 3.0 * o.iter().sum::<f64>().sin()).collect();
        (critic, inputs, targets)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The critic fit's minibatch gradient against dual numbers and finite differences
        /// (the check the in-run audit makes), on random critics and data; with an `f32` fit,
        /// its gradient within the audit's tolerance of the checked `f64` one.
        #[test]
        fn critic_minibatch_gradient_dot_product(s in seed(), single in proptest::bool::ANY) {
            let (critic, inputs, targets) = critic_data(s, 24);
            let mut rng = ChaCha8Rng::seed_from_u64(s ^ 7);
            let precision = if single { CriticPrecision::F32 } else { CriticPrecision::F64 };
            let m = CriticMinibatch::first_of_fit(&critic, &inputs, &targets, 3, precision, &mut rng);
            prop_assert_eq!(m.targets.len(), 8);
            let check = m.check(&DotOptions::default());
            prop_assert!(check.is_ok(), "{:?}", check);
            prop_assert_eq!(m.fit_gradient.is_empty(), !single);
            prop_assert!(m.precision_check().passed, "{:?}", m.precision_check());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// An `f32` critic fit's minibatch gradient lies within the audit's tolerance of the
        /// `f64` one, for critics up to the shipped tasks' size (widths 4–256, up to 128
        /// observations), on batches of up to three chunks, with targets of any scale. (Over
        /// 401 such cases the largest gap was 1.7·10⁻⁶, 36 times below the tolerance. Widths
        /// of 2 are left out: a LayerNorm over two features maps each row to ±1 with a
        /// derivative proportional to 1/|x₁ − x₂|, which amplifies rounding without bound; gaps
        /// of up to 8·10⁻⁴ were measured there.)
        #[test]
        fn f32_critic_gradient_within_audit_tolerance(obs in 1usize..=128, w0 in 4usize..=256, w1 in 4usize..=256, rows in 1usize..=600, scale in -3i32..=3, s in seed()) {
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            let critic = Critic::new(obs, &[w0, w1], &mut rng).unwrap();
            let inputs = standard_normal_vec(&mut rng, rows * obs);
            let targets: Vec<f64> = standard_normal_vec(&mut rng, rows).iter().map(|y| y * 10f64.powi(scale)).collect();
            let gap = CriticMinibatch::first_of_fit(&critic, &inputs, &targets, 1, CriticPrecision::F32, &mut rng).precision_gap();
            prop_assert!(gap <= F32_GRADIENT_TOL, "gap {gap:e}");
        }
    }

    /// The critic fit descends, in either precision: 20 passes of 4 minibatches at a small
    /// learning rate lower the dataset's MSE on every seed tried (with the gradient's sign
    /// flipped it rises).
    #[test]
    fn critic_fit_lowers_the_loss() {
        for precision in [CriticPrecision::F64, CriticPrecision::F32] {
            for s in 0..8 {
                let (mut critic, inputs, targets) = critic_data(s, 64);
                let mse = |c: &Critic| {
                    let v = c.forward_generic(c.params(), &inputs);
                    v.iter().zip(&targets).map(|(v, y)| (v - y) * (v - y)).sum::<f64>() / targets.len() as f64
                };
                let before = mse(&critic);
                let mut opt = Adam::new(critic.num_params(), AdamConfig { lr: 1e-3, ..AdamConfig::default() });
                let settings = FitSettings { iterations: 20, num_batch: 4, max_grad_norm: 1.0, precision };
                fit_critic(&mut critic, &mut opt, &inputs, &targets, &settings).unwrap();
                let after = mse(&critic);
                assert!(after < 0.95 * before, "{precision:?}, seed {s}: MSE {before} -> {after}");
            }
        }
    }

    /// Suh's window ZoBG on Hopper (3 actions, 3 environments, h = 3) is, sample by sample,
    /// its definition: for environment i, with ΔFᵢ = Fᵢ(ε) − Fᵢ(0) and εₜ its own noise
    /// (row i of each step's N × act_dim noise),
    /// - mean-network coordinates: ΔFᵢ Σₜ D_θμ(sₜⁱ)ᵀ (εₜ/σ) (w/σ² with w = σ ⊙ ε);
    /// - logstd_j: ΔFᵢ Σₜ (ε²ₜⱼ − 1), the score ∂/∂log σⱼ of log N(w; 0, σ²).
    ///
    /// Exact up to summation order (1e-12 relative to the sample's ℓ1 norm).
    #[test]
    fn zobg_samples_follow_their_definition_with_several_actions() {
        let task = LocomotionEnv::new(Locomotion::Hopper).unwrap();
        let (n, h, ad) = (3, 3, task.act_dim());
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut actor = Actor::new(task.obs_dim(), &[8], ad, &mut rng).unwrap();
        let off = actor.logstd_offset();
        // Distinct σ per action dimension, so a mixed-up layout cannot agree by symmetry.
        actor.params_mut()[off..].copy_from_slice(&[-0.7, -1.0, -1.3]);
        let critic = Critic::new(task.obs_dim(), &[8], &mut rng).unwrap();
        let mut env = BatchedEnv::new(task, n, 2, true);
        let start = env.snapshot();
        let rms = RunningMeanStd::new(actor.obs_dim());
        let params = LossParams::new(0.99, 0.95, LossWeights::blend(1.0)).unwrap();
        let mut rec = WindowRecord::default();
        rollout(&mut env, &actor, &critic, &mut rms.clone(), &mut rng, h, true, &mut rec, |_, _| {});
        let mut from = WindowStart { env: &mut env, start: &start, obs_rms: &rms, target_critic: &critic, horizon: h, params: &params, sim_steps: 0 };
        let samples = zobg_theoretical_samples(&mut from, &actor, &rec).unwrap();
        env.restore(&start).unwrap();
        let mut base = WindowRecord::default();
        rollout(&mut env, &actor, &critic, &mut rms.clone(), &mut ChaCha8Rng::seed_from_u64(0), h, false, &mut base, |_, _| {});
        let (noisy, baseline) = (per_env_losses(&rec, &params), per_env_losses(&base, &params));
        let sigma: Vec<f64> = actor.logstd().iter().map(|l| l.exp()).collect();
        let od = actor.obs_dim();
        for i in 0..n {
            let df = noisy[i] - baseline[i];
            let eps = |t: usize, j: usize| rec.actor_tapes[t].noise().unwrap()[i * ad + j];
            let mut expected = vec![0.0; actor.num_params()];
            let (mut tape, mut ws) = (ActorTape::new(), ActorWorkspace::new());
            for t in 0..h {
                actor.forward(&rec.norm_obs[t][i * od..(i + 1) * od], None, &mut tape);
                let c: Vec<f64> = (0..ad).map(|j| df * eps(t, j) / sigma[j]).collect();
                actor.vjp_pre_tanh(&tape, &c, None, &mut expected, &mut ws);
            }
            for j in 0..ad {
                expected[off + j] = df * (0..h).map(|t| eps(t, j).powi(2) - 1.0).sum::<f64>();
            }
            let l1: f64 = expected.iter().map(|g| g.abs()).sum();
            assert!(df != 0.0 && l1 > 0.0);
            for (k, (a, b)) in samples[i].iter().zip(&expected).enumerate() {
                assert!((a - b).abs() <= 1e-12 * l1, "env {i}, coordinate {k}: {a} vs {b}");
            }
        }
    }

    /// The reset cut, metamorphically: environment 0 times out after step 2 of a 6-step
    /// CartPole window, so its steps 3–5 start from a fresh state drawn from its own stream.
    /// Two windows that differ only in the state before the reset share those steps; the
    /// gradient of the loss terms of steps 3–5 alone must then be the same bit for bit (it
    /// cannot reach back across the reset), and non-zero.
    #[test]
    fn nothing_flows_back_across_a_reset() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let actor = Actor::new(5, &[8], 1, &mut rng).unwrap();
        let critic = Critic::new(5, &[8], &mut rng).unwrap();
        let (n, h, t0) = (1, 6, 2);
        let grad_after_reset = |first_state: [f64; 4]| {
            let mut env = BatchedEnv::new(CartPole, n, 3, true);
            let mut snap = env.snapshot();
            snap.progress = vec![CartPole.episode_length() - t0 - 1];
            snap.states.copy_from_slice(&first_state);
            env.restore(&snap).unwrap();
            let mut rec = WindowRecord::taped();
            rollout(&mut env, &actor, &critic, &mut RunningMeanStd::new(5), &mut ChaCha8Rng::seed_from_u64(1), h, true, &mut rec, |_, _| {});
            assert!(rec.done[t0][0] && rec.truncated[t0] && !rec.done.iter().enumerate().any(|(t, d)| t != t0 && d[0]));
            let d_rewards: Vec<f64> = (0..h).map(|t| if t > t0 { 1.0 + t as f64 } else { 0.0 }).collect();
            let d_values: Vec<f64> = (0..h).map(|t| if t > t0 { 0.5 } else { 0.0 }).collect();
            let mut grad = vec![0.0; actor.num_params()];
            reverse_sweep(&CartPole, &actor, &critic, &rec, &d_rewards, &d_values, &mut grad, None, &mut SweepWorkspace::default());
            (rec.rewards[t0 + 1..].to_vec(), grad)
        };
        let (a, b) = (grad_after_reset([0.1, -0.2, 0.05, 0.3]), grad_after_reset([-0.4, 0.6, -0.1, -0.8]));
        assert_eq!(a.0, b.0, "the steps after the reset are the same");
        assert!(a.1.iter().any(|g| *g != 0.0));
        assert_eq!(a.1, b.1);
    }
}

mod variant_costs {
    //! What the estimator variants simulate and which objective their zeroth-order estimates
    //! see: `sim_steps` counts every simulated control step, and the empirical cGSG evaluates
    //! the stochastic objective with common random numbers.

    use std::path::Path;
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Arc;

    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use shac::envs::{BatchedEnv, CartPole, StepCotangents, Task};
    use shac::loss::{LossParams, LossWeights};
    use shac::nn::{Actor, Critic, RunningMeanStd};
    use shac::scalar::Real;
    use shac::train::config::TrainConfig;
    use shac::train::presets::preset;
    use shac::train::variants::WindowStart;
    use shac::train::{Algo, Trainer};

    /// CartPole, counting every control step simulated (each call of its dynamics).
    #[derive(Clone, Default)]
    struct Counted(Arc<AtomicU64>);

    impl Task for Counted {
        fn name(&self) -> &'static str {
            "cartpole"
        }
        fn state_dim(&self) -> usize {
            CartPole.state_dim()
        }
        fn obs_dim(&self) -> usize {
            CartPole.obs_dim()
        }
        fn act_dim(&self) -> usize {
            CartPole.act_dim()
        }
        fn episode_length(&self) -> usize {
            CartPole.episode_length()
        }
        fn initial_state(&self, rng: &mut ChaCha8Rng, stochastic: bool) -> Vec<f64> {
            CartPole.initial_state(rng, stochastic)
        }
        fn dynamics<T: Real>(&self, state: &[T], action: &[T]) -> Vec<T> {
            self.0.fetch_add(1, Ordering::Relaxed);
            CartPole.dynamics(state, action)
        }
        fn observation<T: Real>(&self, state: &[T]) -> Vec<T> {
            CartPole.observation(state)
        }
        fn reward<T: Real>(&self, next_state: &[T], action: &[T]) -> T {
            CartPole.reward(next_state, action)
        }
        fn terminated(&self, next_state: &[f64]) -> bool {
            CartPole.terminated(next_state)
        }
        type Tape = ();
        fn dynamics_taped(&self, state: &[f64], action: &[f64]) -> (Vec<f64>, ()) {
            self.0.fetch_add(1, Ordering::Relaxed);
            CartPole.dynamics_taped(state, action)
        }
        fn step_vjp_taped(&self, tape: &(), s: &[f64], a: &[f64], sb: &[f64], ob: &[f64], rb: f64) -> Option<StepCotangents> {
            CartPole.step_vjp_taped(tape, s, a, sb, ob, rb)
        }
    }

    fn small(algo: Algo) -> TrainConfig {
        // No in-run audit: its replays verify the gradient and are not the variant's cost.
        let o = ["num_envs=4", "horizon=8", "epochs=3", "actor_hidden=[8]", "critic_hidden=[8]", "critic_iterations=1", "num_batch=1", "audit_every=0"];
        TrainConfig::from_toml(preset("cartpole", algo).unwrap(), Path::new("small"), &o.map(String::from)).unwrap()
    }

    /// `sim_steps` equals the number of control steps the task actually simulated, for every
    /// variant: N·h per epoch for SHAC and the blends, 2·N·h for the theoretical variants (the
    /// noise-free baseline window), (1 + 2·queries)·N·h for the empirical ones; `env_steps` stays
    /// the training rollout's N·h.
    #[test]
    fn sim_steps_count_every_simulated_step() {
        for algo in Algo::ALL {
            let task = Counted::default();
            let count = task.0.clone();
            let cfg = small(algo);
            let (nh, q) = ((cfg.num_envs * cfg.horizon) as u64, cfg.cgsg_queries as u64);
            let mut t = Trainer::new(task, cfg).unwrap();
            for _ in 0..3 {
                t.run_epoch().unwrap();
            }
            let last = t.metrics().last().unwrap();
            assert_eq!(last.sim_steps, count.load(Ordering::Relaxed), "{algo:?}");
            let per_epoch = match algo {
                Algo::AobgTheo | Algo::ZobgTheo => 2,
                Algo::AobgEmp | Algo::ZobgEmp => 1 + 2 * q,
                _ => 1,
            };
            assert_eq!((last.env_steps, last.sim_steps), (3 * nh, 3 * per_epoch * nh), "{algo:?}");
        }
    }

    /// The empirical objective is the stochastic window loss: it depends on the policy's σ
    /// (so the cGSG can learn it: perturbing logstd changes the value), it is a deterministic
    /// function of (θ, key, query) (common random numbers on both sides of a query), and
    /// another query draws other noise.
    #[test]
    fn empirical_objective_is_the_stochastic_loss() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let actor = Actor::new(5, &[8], 1, &mut rng).unwrap();
        let critic = Critic::new(5, &[8], &mut rng).unwrap();
        let mut env = BatchedEnv::new(CartPole, 8, 2, true);
        let snap = env.snapshot();
        let rms = RunningMeanStd::new(5);
        let params = LossParams::new(0.99, 0.95, LossWeights::blend(1.0)).unwrap();
        let mut start = WindowStart { env: &mut env, start: &snap, obs_rms: &rms, target_critic: &critic, horizon: 16, params: &params, sim_steps: 0 };
        let theta = actor.params().to_vec();
        let mut wider = theta.clone();
        wider[actor.logstd_offset()] += 0.5;
        let base = start.stochastic_loss(&actor, &theta, 7, 0);
        assert_eq!(base, start.stochastic_loss(&actor, &theta, 7, 0), "same θ, key and query: same noise");
        assert_ne!(base, start.stochastic_loss(&actor, &wider, 7, 0), "σ must change the objective");
        assert_ne!(base, start.stochastic_loss(&actor, &theta, 7, 1), "another query, other noise");
        assert_eq!(start.sim_steps, 4 * 8 * 16);
    }
}
