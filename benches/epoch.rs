//! One whole SHAC epoch per task (CartPole and the simulator's tasks) with its shipped reference config (`configs/
//! <task>_shac.toml`): the rollout, the loss, the reverse sweep through every control step,
//! Adam, the critic fit and the Polyak update, on a rayon pool of both cores, called from one of
//! its threads as `shac train` runs (`train::run`). Baseline
//! in the same run, per task: the forward rollout of the same window alone (environment steps,
//! actor forward, target-critic values; no loss, no reverse sweep, no critic fit). Throughput:
//! environment steps, N·h per epoch. After each task, the phase breakdown of the epochs
//! criterion ran (`train::phase`) is printed.
//!
//! The muscle humanoid runs twice: on the model shipped with the crate, and on the reference's
//! 152-muscle lower body (`snu_humanoid_152`, `--assets DIR` in `shac train`) when its MASS files
//! are present (`SHAC_REFERENCE_ASSETS`, as the tests find them; otherwise skipped).
//!
//! Run: `cargo bench --bench epoch` (or `-- ant` for one task).

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand::SeedableRng;
use shac::envs::registry::{build, SnuOptions, TaskVisitor};
use shac::envs::scene::Scene;
use shac::envs::BatchedEnv;
use shac::nn::{Actor, Critic, RunningMeanStd};
use shac::train::config::{Algo, TrainConfig};
use shac::train::presets::preset;
use shac::train::rollout::{rollout, WindowRecord};
use shac::train::Trainer;

/// The bench of one task: its baseline rollout, or (`full`) its whole epoch, named `label`.
struct Epoch<'a> {
    c: &'a mut Criterion,
    full: bool,
    label: &'a str,
}

impl TaskVisitor for Epoch<'_> {
    type Output = ();
    fn visit<K: Scene + 'static>(self, task: K) {
        let (name, label) = (task.name(), self.label);
        // Many epochs, so that the learning-rate schedule stays positive however long criterion runs.
        let o = vec!["epochs=1000000".to_string()];
        let cfg = TrainConfig::from_toml(preset(name, Algo::Shac).unwrap(), Path::new(name), &o).unwrap();
        let (od, ad) = (task.obs_dim(), task.act_dim());
        let mut group = self.c.benchmark_group(format!("shac_epoch_{label}"));
        group.throughput(Throughput::Elements((cfg.num_envs * cfg.horizon) as u64));
        group.sample_size(10);
        // On one of the pool's threads, as `shac train` runs (`train::run`).
        let pool = rayon::ThreadPoolBuilder::new().build().unwrap();
        if self.full {
            let mut trainer = Trainer::new(task, cfg).unwrap();
            group.bench_function("full_epoch", |b| b.iter(|| pool.install(|| trainer.run_epoch().unwrap().actor_loss)));
            println!("{label}: {}", trainer.phase_times().summary());
        } else {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
            let actor = Actor::new(od, &cfg.actor_hidden, ad, &mut rng).unwrap();
            let critic = Critic::new(od, &cfg.critic_hidden, &mut rng).unwrap();
            let mut env = BatchedEnv::new(task, cfg.num_envs, 0, true);
            let mut rms = RunningMeanStd::new(od);
            let mut rec = WindowRecord::default();
            group.bench_function("baseline_forward_rollout", |b| {
                b.iter(|| {
                    pool.install(|| rollout(&mut env, &actor, &critic, &mut rms, &mut rng, cfg.horizon, true, &mut rec, |_, _| {}));
                    rec.rewards[0]
                })
            });
        }
        group.finish();
    }
}

fn epochs(c: &mut Criterion) {
    let reference = shac_oracles::external::reference_files(env!("CARGO_MANIFEST_DIR"), "snu", &["human.xml", "muscle284.xml"], "the 152-muscle epoch bench");
    let snu_152 = SnuOptions { assets: reference.as_deref(), ..SnuOptions::default() };
    // (task, label, its options)
    let mut tasks: Vec<_> = ["cartpole", "hopper", "ant", "humanoid", "snu_humanoid"].into_iter().map(|t| (t, t, SnuOptions::default())).collect();
    if reference.is_some() {
        tasks.push(("snu_humanoid", "snu_humanoid_152", snu_152));
    }
    for (task, label, options) in &tasks {
        for full in [false, true] {
            build(task, options, Epoch { c, full, label }).unwrap();
        }
    }
}

criterion_group!(benches, epochs);
criterion_main!(benches);
