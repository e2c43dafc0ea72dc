//! The muscle humanoid's control step (48 substeps, H every 8): forward alone, and forward with
//! the tape plus the reverse sweep, on our own model (26 muscles) and on the reference lower body
//! (152 muscles, when the reference's MASS files are present; see `shac_oracles::external`).
//! One control step is one env-step; env-steps/s = 1 / time.

use criterion::{criterion_group, criterion_main, Criterion};
use shac::envs::snu_humanoid::SnuHumanoid;
use shac::envs::Task;
use shac::sim::mass_format::{load_snu_dir, BodyFilter, BuiltinMass};
use shac::sim::model::Model;

fn bench_model(c: &mut Criterion, label: &str, model: &Model) {
    let task = SnuHumanoid::new(model).unwrap();
    let mut rng = shac_oracles::montecarlo::seeded_rng(0);
    let state = task.initial_state(&mut rng, true);
    let action: Vec<f64> = (0..task.act_dim()).map(|k| 0.5 * (k as f64).sin()).collect();
    let (ns, no) = (task.state_dim(), task.obs_dim());
    let (sb, ob) = (vec![1e-3; ns], vec![1e-3; no]);
    let mut group = c.benchmark_group(format!("snu_control_step/{label}"));
    group.sample_size(20);
    group.bench_function("forward", |b| b.iter(|| task.dynamics(&state, &action)));
    group.bench_function("forward+vjp", |b| b.iter(|| task.step_vjp(&state, &action, &sb, &ob, 1.0)));
    group.finish();
}

fn control_step(c: &mut Criterion) {
    bench_model(c, "own_26_muscles", &BuiltinMass::SnuLower.load().unwrap());
    let files = ["human.xml", "muscle284.xml"];
    if let Some(dir) = shac_oracles::external::reference_files(env!("CARGO_MANIFEST_DIR"), "snu", &files, "the 152-muscle bench") {
        bench_model(c, "reference_152_muscles", &load_snu_dir(dir, BodyFilter::LowerBody).unwrap());
    }
}

criterion_group!(benches, control_step);
criterion_main!(benches);
