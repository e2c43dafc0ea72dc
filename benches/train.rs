//! One SHAC training epoch on CartPole with the reference settings (N = 64 environments,
//! h = 32 steps, networks [64, 64], 16 × 4 critic minibatches), against its baseline: the
//! forward rollout of the same window alone (no loss, no reverse sweep, no critic fit). The
//! throughput is environment steps (h·N = 2048 per epoch).
//!
//! Run: `cargo bench --bench train`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand::SeedableRng;
use shac::envs::{BatchedEnv, CartPole};
use shac::nn::{Actor, Critic, RunningMeanStd};
use shac::train::config::{Algo, TrainConfig};
use shac::train::presets::preset;
use shac::train::rollout::{rollout, WindowRecord};
use shac::train::Trainer;

fn config() -> TrainConfig {
    // Many epochs, so that the learning-rate schedule stays positive however long criterion runs.
    let o = vec!["epochs=1000000".to_string()];
    TrainConfig::from_toml(preset("cartpole", Algo::Shac).unwrap(), Path::new("cartpole_shac.toml"), &o).unwrap()
}

fn epoch(c: &mut Criterion) {
    let cfg = config();
    let steps = (cfg.num_envs * cfg.horizon) as u64;
    let mut group = c.benchmark_group("shac_epoch_cartpole");
    group.throughput(Throughput::Elements(steps));
    group.sample_size(20);
    let mut trainer = Trainer::new(CartPole, cfg.clone()).unwrap();
    group.bench_function("full_epoch", |b| b.iter(|| trainer.run_epoch().unwrap().actor_loss));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let actor = Actor::new(5, &cfg.actor_hidden, 1, &mut rng).unwrap();
    let critic = Critic::new(5, &cfg.critic_hidden, &mut rng).unwrap();
    let mut env = BatchedEnv::new(CartPole, cfg.num_envs, 0, true);
    let mut rms = RunningMeanStd::new(5);
    let mut rec = WindowRecord::default();
    group.bench_function("baseline_forward_rollout", |b| {
        b.iter(|| {
            rollout(&mut env, &actor, &critic, &mut rms, &mut rng, cfg.horizon, true, &mut rec, |_, _| {});
            rec.rewards[0]
        })
    });
    group.finish();
}

criterion_group!(benches, epoch);
criterion_main!(benches);
