//! Simulator core: bias forces + mass matrix + Cholesky + solve (forward dynamics), forward
//! alone and forward + VJP, on a random 15-link tree; reported as the ratio VJP/forward.
//!
//! `cargo bench --bench sim`. The ratio is also measured directly in one run (interleaved
//! timing loops, median of rounds) and printed, so it needs no second run to compare.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use shac::sim::builder::{random_state, random_tree_with, RandomTree};
use shac::linalg::cholesky::{factor_in_place, ltl_factor_in_place};
use shac::sim::dynamics::{
    bias_forces, forward_dynamics, forward_dynamics_vjp, mass_matrix, BiasForces, ForwardDynamics, ForwardDynamicsBar,
    MassMatrixMode,
};
use shac::sim::kinematics::{forward_kinematics, Kinematics};
use shac::spatial::SpatialInertia;
use shac::sim::model::Model;
use shac::sim::state::State;
use shac_oracles::montecarlo::seeded_rng;

fn setup() -> (Model, State<f64>, Vec<f64>) {
    let mut rng = seeded_rng(15);
    // A floating base with hinges, slides, balls and welds below it, like the task models.
    let opts = RandomTree { min_links: 15, max_links: 15, free_root: true, nested_free: false, ..RandomTree::default() };
    let model = random_tree_with(&mut rng, &opts);
    let state = random_state(&model, &mut rng);
    let tau = vec![0.1; model.nv];
    (model, state, tau)
}

fn forward(m: &Model, s: &State<f64>, tau: &[f64], d: &mut ForwardDynamics<f64>, mode: MassMatrixMode) {
    forward_dynamics(m, &s.q, &s.qd, tau, &[], mode, d).unwrap();
}

fn forward_and_vjp(m: &Model, s: &State<f64>, tau: &[f64], d: &mut ForwardDynamics<f64>, bar: &mut ForwardDynamicsBar, qdd_bar: &[f64]) {
    forward(m, s, tau, d, MassMatrixMode::Refresh);
    bar.clear();
    forward_dynamics_vjp(m, &s.q, &s.qd, d, qdd_bar, MassMatrixMode::Refresh, bar).unwrap();
}

fn bench(c: &mut Criterion) {
    let (m, s, tau) = setup();
    let mut d = ForwardDynamics::new(&m);
    let mut bar = ForwardDynamicsBar::new(&m);
    let qdd_bar = vec![1.0; m.nv];
    let name = format!("{} links, nv = {}", m.links.len(), m.nv);
    c.bench_function(&format!("sim forward dynamics (refresh H) [{name}]"), |b| {
        b.iter(|| forward(&m, black_box(&s), &tau, &mut d, MassMatrixMode::Refresh))
    });
    c.bench_function(&format!("sim forward dynamics (cached H) [{name}]"), |b| {
        b.iter(|| forward(&m, black_box(&s), &tau, &mut d, MassMatrixMode::Cached))
    });
    c.bench_function(&format!("sim forward + VJP [{name}]"), |b| {
        b.iter(|| forward_and_vjp(&m, black_box(&s), &tau, &mut d, &mut bar, &qdd_bar))
    });

    let mut kin = Kinematics::new(&m);
    forward_kinematics(&m, &s.q, &mut kin).unwrap();
    c.bench_function(&format!("sim stage: forward kinematics [{name}]"), |b| {
        b.iter(|| forward_kinematics(&m, black_box(&s.q), &mut kin).unwrap())
    });
    let mut bias = BiasForces::new(&m);
    c.bench_function(&format!("sim stage: bias forces [{name}]"), |b| {
        b.iter(|| bias_forces(&m, &kin, black_box(&s.qd), &[], &mut bias).unwrap())
    });
    let mut comp = vec![SpatialInertia::zero(); m.links.len()];
    let mut h = vec![0.0; m.nv * m.nv];
    mass_matrix(&m, &kin, &mut comp, &mut h).unwrap();
    c.bench_function(&format!("sim stage: mass matrix [{name}]"), |b| {
        b.iter(|| mass_matrix(&m, black_box(&kin), &mut comp, &mut h).unwrap())
    });
    let mut l = h.clone();
    let mut work = vec![0; m.nv];
    c.bench_function(&format!("sim stage: tree Cholesky LᵀL [{name}]"), |b| {
        b.iter(|| {
            l.copy_from_slice(black_box(&h));
            ltl_factor_in_place(&mut l, m.nv, &kin.dof_parent, &mut work).unwrap()
        })
    });
    c.bench_function(&format!("sim stage: dense Cholesky LLᵀ [{name}]"), |b| {
        b.iter(|| {
            l.copy_from_slice(black_box(&h));
            factor_in_place(&mut l, m.nv).unwrap()
        })
    });
    // Baseline: nalgebra's dense Cholesky of the same matrix.
    let hm = nalgebra::DMatrix::from_row_slice(m.nv, m.nv, &h);
    c.bench_function(&format!("baseline: nalgebra Cholesky [{name}]"), |b| {
        b.iter(|| nalgebra::Cholesky::new(black_box(hm.clone())).unwrap())
    });

    // The ratio in one run: interleaved rounds, median of per-round ratios.
    let reps = 2000;
    let mut ratios = Vec::new();
    let (mut tf, mut tv) = (Vec::new(), Vec::new());
    for _ in 0..15 {
        let t0 = Instant::now();
        for _ in 0..reps {
            forward(&m, black_box(&s), &tau, &mut d, MassMatrixMode::Refresh);
        }
        let f = t0.elapsed().as_secs_f64() / reps as f64;
        let t1 = Instant::now();
        for _ in 0..reps {
            forward_and_vjp(&m, black_box(&s), &tau, &mut d, &mut bar, &qdd_bar);
        }
        let v = t1.elapsed().as_secs_f64() / reps as f64;
        ratios.push(v / f);
        tf.push(f);
        tv.push(v);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "sim [{name}]: forward {:.2} µs, forward+VJP {:.2} µs, ratio (forward+VJP)/forward = {:.2}",
        median(&mut tf) * 1e6,
        median(&mut tv) * 1e6,
        median(&mut ratios)
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
