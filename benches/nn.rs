//! Criterion benches of the learning parts: actor and critic forward + VJP (w.r.t. observations
//! and all parameters) on a batch of 2048, at Ant and Humanoid sizes, on 1 and 2 rayon threads;
//! and one minibatch of the critic fit in f64 and in f32.
//! `benches/torch_mlp.py --compare` runs these and the same in PyTorch and prints the ratios.
//!
//! Each network is measured three ways: `_t1` and `_t2` are wall-clock times on a rayon pool of
//! 1 and 2 threads; `_t1_cpu` is the PROCESS CPU time per iteration on 1 thread, which the other
//! jobs on a shared machine inflate far less than the wall clock (they take turns on the cores;
//! CPU time counts only our turns).
//!
//! Sizes (DiffRL's `examples/cfg/shac/ant.yaml` and `envs/ant.py`): Ant obs 37, act 8, actor [128, 64, 32], critic [64, 64];
//! Humanoid obs 76, act 21, actor [256, 128], critic [128, 128].

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use shac::nn::{
    standard_normal_fill, Actor, ActorTape, ActorWorkspace, Critic, MlpTape, MlpWorkspace,
    NetFloat,
};
use shac::train::critic_fit::{minibatch_gradient, rounded};
use shac_oracles::montecarlo::seeded_rng;

const BATCH: usize = 2048;

struct Task {
    name: &'static str,
    obs: usize,
    act: usize,
    actor_hidden: &'static [usize],
    critic_hidden: &'static [usize],
}

const TASKS: [Task; 2] = [
    Task {
        name: "ant",
        obs: 37,
        act: 8,
        actor_hidden: &[128, 64, 32],
        critic_hidden: &[64, 64],
    },
    Task {
        name: "humanoid",
        obs: 76,
        act: 21,
        actor_hidden: &[256, 128],
        critic_hidden: &[128, 128],
    },
];

fn bench_networks(c: &mut Criterion) {
    let mut group = c.benchmark_group("nn");
    for task in &TASKS {
        let mut rng = seeded_rng(1);
        let actor = Actor::new(task.obs, task.actor_hidden, task.act, &mut rng).unwrap();
        let critic = Critic::new(task.obs, task.critic_hidden, &mut rng).unwrap();
        let mut obs = vec![0.0; BATCH * task.obs];
        let mut eps = vec![0.0; BATCH * task.act];
        let mut action_bar = vec![0.0; BATCH * task.act];
        let mut value_bar = vec![0.0; BATCH];
        for v in [&mut obs, &mut eps, &mut action_bar, &mut value_bar] {
            standard_normal_fill(&mut rng, v);
        }
        for (threads, clock) in [(1, Clock::Wall), (1, Clock::Cpu), (2, Clock::Wall)] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let suffix = match clock {
                Clock::Wall => format!("t{threads}"),
                Clock::Cpu => format!("t{threads}_cpu"),
            };
            let (mut tape, mut ws) = (ActorTape::new(), ActorWorkspace::new());
            let mut obs_bar = vec![0.0; obs.len()];
            let mut theta_bar = vec![0.0; actor.num_params()];
            group.bench_function(format!("{}_actor_{suffix}", task.name), |b| {
                b.iter_custom(|iters| {
                    clock.time(iters, || {
                        pool.install(|| {
                            actor.forward(black_box(&obs), Some(&eps), &mut tape);
                            theta_bar.fill(0.0);
                            actor.vjp(
                                &tape,
                                &action_bar,
                                Some(&mut obs_bar),
                                &mut theta_bar,
                                &mut ws,
                            );
                        });
                        black_box(&theta_bar);
                    })
                })
            });
            let (mut tape, mut ws) = (MlpTape::new(), MlpWorkspace::new());
            let mut phi_bar = vec![0.0; critic.num_params()];
            group.bench_function(format!("{}_critic_{suffix}", task.name), |b| {
                b.iter_custom(|iters| {
                    clock.time(iters, || {
                        pool.install(|| {
                            critic.forward(black_box(&obs), &mut tape);
                            phi_bar.fill(0.0);
                            critic.vjp(
                                &tape,
                                &value_bar,
                                Some(&mut obs_bar),
                                &mut phi_bar,
                                &mut ws,
                            );
                        });
                        black_box(&phi_bar);
                    })
                })
            });
            // One minibatch of the critic fit (forward and parameter adjoint in one sweep, the
            // MSE's cotangent), in each of its precisions: `value_bar` serves as the targets.
            let fit = FitMinibatch { critic: &critic, inputs: &obs, targets: &value_bar, pool: &pool, clock };
            fit.bench::<f64>(&mut group, &format!("{}_critic_fit_f64_{suffix}", task.name));
            fit.bench::<f32>(&mut group, &format!("{}_critic_fit_f32_{suffix}", task.name));
        }
    }
    group.finish();
}

/// One minibatch of the critic fit (`train::critic_fit::minibatch_gradient`), its buffers
/// reused across iterations as the fit reuses them.
struct FitMinibatch<'a> {
    critic: &'a Critic,
    inputs: &'a [f64],
    targets: &'a [f64],
    pool: &'a rayon::ThreadPool,
    clock: Clock,
}

impl FitMinibatch<'_> {
    fn bench<E: NetFloat>(&self, group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>, name: &str) {
        let (params, inputs, targets) = (rounded::<E>(self.critic.params()), rounded::<E>(self.inputs), rounded::<E>(self.targets));
        let (mut tape, mut ws) = (MlpTape::new(), MlpWorkspace::new());
        let mut grad = vec![E::zero(); params.len()];
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                self.clock.time(iters, || {
                    self.pool.install(|| minibatch_gradient(self.critic.mlp(), &params, black_box(&inputs), &targets, &mut grad, &mut tape, &mut ws));
                    black_box(&grad);
                })
            })
        });
    }
}

/// Which clock a bench reads.
#[derive(Clone, Copy)]
enum Clock {
    /// Elapsed real time.
    Wall,
    /// CPU time of the whole process (all its threads), `CLOCK_PROCESS_CPUTIME_ID`.
    Cpu,
}

impl Clock {
    /// The time `iters` runs of `f` take on this clock.
    fn time(self, iters: u64, mut f: impl FnMut()) -> Duration {
        match self {
            Clock::Wall => {
                let t0 = Instant::now();
                for _ in 0..iters {
                    f();
                }
                t0.elapsed()
            }
            Clock::Cpu => {
                let t0 = process_cpu_time();
                for _ in 0..iters {
                    f();
                }
                process_cpu_time().saturating_sub(t0)
            }
        }
    }
}

fn process_cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant libc defines.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_PROCESS_CPUTIME_ID) failed");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = bench_networks
}
criterion_main!(benches);
