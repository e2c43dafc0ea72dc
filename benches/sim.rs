//! Simulator core: bias forces + mass matrix + Cholesky + solve (forward dynamics), forward
//! alone and forward + VJP, on a random 15-link tree; reported as the ratio VJP/forward.
//!
//! `cargo bench --bench sim`. The ratio is also measured directly in one run (interleaved
//! timing loops, median of rounds) and printed, so it needs no second run to compare.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Isometry3, Matrix3, Vector3};
use shac::sim::builder::{random_state, random_tree_with, LinkSpec, ModelBuilder, RandomTree};
use shac::sim::model::JointType;
use shac::linalg::cholesky::{factor_in_place, ltl_factor_in_place};
use shac::sim::dynamics::{
    crb, forward_dynamics, forward_dynamics_vjp, position_stage, rne, velocity_stage, ForwardDynamics, ForwardDynamicsBar,
    MassMatrixMode,
};
use shac::sim::model::Model;
use shac::sim::state::State;
use shac_oracles::montecarlo::seeded_rng;

/// A random 15-link tree: a floating base with hinges, slides, balls and welds below it.
fn random_15() -> Model {
    let opts = RandomTree { min_links: 15, max_links: 15, free_root: true, nested_free: false, ..RandomTree::default() };
    random_tree_with(&mut seeded_rng(15), &opts)
}

/// A humanoid-shaped tree (the MuJoCo humanoid's topology, nv = 26): a free torso; a 2-hinge
/// abdomen; legs of hip ball, knee hinge, 2-hinge ankle; arms of 2-hinge shoulder and elbow.
/// Multi-hinge joints are chains with massless intermediate links, as the MJCF loader makes them.
fn humanoid_like() -> Model {
    let mut b = ModelBuilder::new();
    let inertia = |spec: LinkSpec, m: f64| spec.inertia(m, Vector3::new(0.0, 0.0, -0.15), Matrix3::from_diagonal(&Vector3::new(0.02, 0.02, 0.005)) * m);
    let at = |x: f64, y: f64, z: f64| Isometry3::translation(x, y, z);
    let torso = b.add_link(inertia(LinkSpec::new("torso", None, JointType::Free), 8.0)).unwrap();
    let add = |b: &mut ModelBuilder, name: &str, parent: usize, kind: JointType, axis: Vector3<f64>, x: Isometry3<f64>, m: f64| {
        let spec = LinkSpec::new(name, Some(parent), kind).axis(axis).x_pj(x).armature(0.02);
        let spec = if m > 0.0 { inertia(spec, m) } else { spec.inertia(0.0, Vector3::zeros(), Matrix3::zeros()) };
        b.add_link(spec).unwrap()
    };
    let az = add(&mut b, "abdomen_z", torso, JointType::Revolute, Vector3::z(), at(0.0, 0.0, -0.3), 0.0);
    let pelvis = add(&mut b, "abdomen_y", az, JointType::Revolute, Vector3::y(), Isometry3::identity(), 6.0);
    for side in [-1.0, 1.0] {
        let thigh = add(&mut b, "hip", pelvis, JointType::Ball, Vector3::z(), at(0.0, 0.1 * side, -0.1), 4.0);
        let shin = add(&mut b, "knee", thigh, JointType::Revolute, Vector3::y(), at(0.0, 0.0, -0.4), 2.5);
        let ax = add(&mut b, "ankle_x", shin, JointType::Revolute, Vector3::x(), at(0.0, 0.0, -0.4), 0.0);
        add(&mut b, "ankle_y", ax, JointType::Revolute, Vector3::y(), Isometry3::identity(), 1.0);
        let s1 = add(&mut b, "shoulder1", torso, JointType::Revolute, Vector3::x(), at(0.0, 0.2 * side, 0.2), 0.0);
        let upper = add(&mut b, "shoulder2", s1, JointType::Revolute, Vector3::y(), Isometry3::identity(), 1.5);
        add(&mut b, "elbow", upper, JointType::Revolute, Vector3::y(), at(0.0, 0.0, -0.3), 1.0);
    }
    b.build()
}

fn forward(m: &Model, s: &State<f64>, tau: &[f64], d: &mut ForwardDynamics<f64>, mode: MassMatrixMode) {
    forward_dynamics(m, &s.q, &s.qd, tau, &[], mode, d).unwrap();
}

fn forward_and_vjp(m: &Model, s: &State<f64>, tau: &[f64], d: &mut ForwardDynamics<f64>, bar: &mut ForwardDynamicsBar, qdd_bar: &[f64]) {
    forward(m, s, tau, d, MassMatrixMode::Refresh);
    bar.clear();
    bar.qacc.copy_from_slice(qdd_bar);
    forward_dynamics_vjp(m, &s.q, &s.qd, d, MassMatrixMode::Refresh, bar).unwrap();
}

fn bench(c: &mut Criterion) {
    bench_model(c, "random tree", &random_15());
    bench_model(c, "humanoid-like", &humanoid_like());
}

fn bench_model(c: &mut Criterion, label: &str, m: &Model) {
    let s = random_state(m, &mut seeded_rng(7));
    let tau = vec![0.1; m.nv];
    let m = m.clone();
    let mut d = ForwardDynamics::new(&m);
    // Form H and its factor once, so that the cached-H runs have one whatever the filter.
    forward(&m, &s, &tau, &mut d, MassMatrixMode::Refresh);
    let mut bar = ForwardDynamicsBar::new(&m);
    let qdd_bar = vec![1.0; m.nv];
    let name = format!("{label}, {} links, nv = {}", m.links.len(), m.nv);
    c.bench_function(&format!("sim forward dynamics (refresh H) [{name}]"), |b| {
        b.iter(|| forward(&m, black_box(&s), &tau, &mut d, MassMatrixMode::Refresh))
    });
    c.bench_function(&format!("sim forward dynamics (cached H) [{name}]"), |b| {
        b.iter(|| forward(&m, black_box(&s), &tau, &mut d, MassMatrixMode::Cached))
    });
    c.bench_function(&format!("sim forward + VJP [{name}]"), |b| {
        b.iter(|| forward_and_vjp(&m, black_box(&s), &tau, &mut d, &mut bar, &qdd_bar))
    });

    let mut st = ForwardDynamics::new(&m);
    c.bench_function(&format!("sim stage: forward kinematics [{name}]"), |b| {
        b.iter(|| position_stage(&m, black_box(&s.q), &mut st).unwrap())
    });
    velocity_stage(&m, &s.qd, &mut st).unwrap();
    c.bench_function(&format!("sim stage: bias forces (RNEA) [{name}]"), |b| {
        b.iter(|| rne(&m, black_box(&s.qd), &mut st))
    });
    crb(&m, &mut st);
    c.bench_function(&format!("sim stage: mass matrix (CRBA) [{name}]"), |b| {
        b.iter(|| crb(&m, black_box(&mut st)))
    });
    let kin = &st.kinematics;
    let h = st.qm.clone();
    let mut l = h.clone();
    c.bench_function(&format!("sim stage: tree Cholesky LᵀL [{name}]"), |b| {
        b.iter(|| {
            l.copy_from_slice(black_box(&h));
            ltl_factor_in_place(&mut l, &kin.dof_tree).unwrap()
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
    let (mut tf, mut tv, mut tc) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..15 {
        let t0 = Instant::now();
        for _ in 0..reps {
            forward(&m, black_box(&s), &tau, &mut d, MassMatrixMode::Cached);
        }
        tc.push(t0.elapsed().as_secs_f64() / reps as f64);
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
    let (f, v, cached) = (median(&mut tf), median(&mut tv), median(&mut tc));
    println!(
        "sim [{name}]: forward {:.2} µs, forward+VJP {:.2} µs, ratio (forward+VJP)/forward = {:.2}; \
         cached-H forward {:.2} µs, so a substep with H refreshed every 16 costs {:.2} µs",
        f * 1e6,
        v * 1e6,
        median(&mut ratios),
        cached * 1e6,
        (f + 15.0 * cached) / 16.0 * 1e6
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
