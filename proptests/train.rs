//! The training layer: configuration parsing and validation, metrics files, plots.

use std::path::Path;

use proptest::prelude::*;
use shac::train::config::{Algo, ConfigError, TrainConfig};
use shac::train::metrics::{self, EpisodeTracker, EpochMetrics};
use shac::train::plot::{load_group, mean_std, plot_learning_curves};
use shac::train::presets::{preset, PRESETS};

fn cartpole(overrides: &[&str]) -> Result<TrainConfig, ConfigError> {
    let text = preset("cartpole", Algo::Shac).unwrap();
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    TrainConfig::from_toml(text, Path::new("cartpole_shac.toml"), &o)
}

/// Every shipped config parses and validates; CartPole's carries the reference's values
/// (shac-reference §1.6).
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
    assert!(text.lines().nth(1).unwrap().starts_with("0,2048,0.000,,"));
    let back = metrics::read_rewards(&dir.join("group/seed1/metrics.csv")).unwrap();
    assert_eq!(back.len(), 4);
    assert_eq!(back[0].2, rows[1].episode_reward.unwrap());
    let group = load_group(&dir.join("group")).unwrap();
    assert_eq!(group.runs.len(), 2);
    let ms = mean_std(&group);
    assert_eq!(ms.len(), 4);
    assert!(ms[0].2 > 0.0);
    let png = dir.join("curve.png");
    plot_learning_curves(&[group], "test", &png).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    std::fs::remove_dir_all(&dir).unwrap();
}
