//! One substep of the simulator on the Ant and Humanoid models (forward, and forward + VJP),
//! against MuJoCo's `mj_step` on the same model file at the same timestep, measured in the same
//! run by `benches/mujoco_step.py` (needs `pip install mujoco==4.0.1`; without it the MuJoCo
//! column is reported as missing).
//!
//! A "substep" is one control step divided by its substeps, with the reference's settings
//! (DiffRL's `envs/ant.py` and `envs/humanoid.py`): Ant 16 substeps of 1/960 s, H formed once per control step; Humanoid 48 of
//! 1/2880 s, H once. Both start from the state reached after 0.5 s of falling onto the ground
//! from `qpos0` with zero actuation, so the feet are in contact. The ratios are printed from
//! interleaved timing loops in this run (median of 7 rounds).
//!
//! After the ratios, the cost of the alternative to recomputing: writing each substep's
//! intermediates (the fields of `ForwardDynamics` that the adjoints read) to a tape in the
//! forward and reading them back in the reverse, as plain copies of the four lanes' bytes, for
//! tapes of one control step (in L2), one group of four environments over a 32-step window, and
//! a 64-environment window; printed per environment and substep and as a multiple of the lane
//! forward measured just before.
//!
//! `cargo bench --bench step`

use std::hint::black_box;
use std::process::Command;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use shac::scalar::F64x4;
use shac::sim::dynamics::ForwardDynamics;
use shac::sim::mjcf::BuiltinModel;
use shac::sim::model::ContactParams;
use shac::sim::state::State;
use shac::sim::step::{AdjointWorkspace, Inputs, Simulator, StepConfig, StepWorkspace, Tape, LANES};

struct Case {
    name: &'static str,
    file: &'static str,
    sim: Simulator,
    start: State<f64>,
}

fn case(which: BuiltinModel, name: &'static str, file: &'static str, substeps: usize, contact: ContactParams) -> Case {
    let mut model = which.load().expect("built-in model");
    model.contact = contact;
    let config = StepConfig { dt: 1.0 / 60.0, substeps, mass_matrix_every: substeps, ground: true };
    let sim = Simulator::new(&model, config).expect("valid config");
    let mut s = State::from_model(sim.model());
    let mut work = StepWorkspace::new(sim.model());
    for _ in 0..30 {
        s = sim.control_step(&s, &Inputs::zeros(sim.model()), &mut work).expect("settling");
    }
    Case { name, file, sim, start: s }
}

fn cases() -> Vec<Case> {
    vec![
        case(BuiltinModel::Ant, "ant", "models/ant.xml", 16, ContactParams { ke: 4e4, kd: 1e4, kf: 3e3, mu: 0.75 }),
        case(BuiltinModel::Humanoid, "humanoid", "models/humanoid.xml", 48, ContactParams { ke: 2e4, kd: 5e3, kf: 1e3, mu: 0.75 }),
    ]
}

/// One control step forward; returns the next state.
fn forward(c: &Case, work: &mut StepWorkspace<f64>) -> State<f64> {
    c.sim.control_step(&c.start, &Inputs::zeros(c.sim.model()), work).expect("forward")
}

/// One control step forward with its tape, then its VJP.
fn forward_vjp(c: &Case, work: &mut StepWorkspace<f64>, adj: &mut AdjointWorkspace) -> State<f64> {
    let (next, tape) = c.sim.control_step_taped(&c.start, &Inputs::zeros(c.sim.model()), work).expect("forward");
    c.sim.control_step_vjp(&tape, &next, adj).expect("vjp").0
}

/// [`LANES`] copies of the case's start stepped in lockstep, one per SIMD lane (the rollout's
/// path), into `tapes`.
fn forward_lanes(c: &Case, tapes: &mut [Tape]) -> usize {
    let inputs = Inputs::zeros(c.sim.model());
    let starts = vec![(&c.start, &inputs); LANES];
    c.sim.control_steps_taped_into(&starts, &mut tapes.iter_mut().collect::<Vec<_>>()).into_iter().filter(Result::is_ok).count()
}

/// [`forward_lanes`] and the reverse of all four in lockstep (the reverse sweep's path).
fn forward_vjp_lanes(c: &Case, tapes: &mut [Tape]) -> usize {
    forward_lanes(c, tapes);
    let bar = c.start.clone();
    c.sim.control_steps_vjp(&tapes.iter().collect::<Vec<_>>(), &[&bar; LANES]).into_iter().filter(Result::is_ok).count()
}

/// Median over 7 rounds of the time per call (ns).
fn median_ns(iterations: usize, mut f: impl FnMut()) -> f64 {
    let mut rounds: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..iterations {
                f();
            }
            t.elapsed().as_nanos() as f64 / iterations as f64
        })
        .collect();
    rounds.sort_by(f64::total_cmp);
    rounds[3]
}

/// MuJoCo's ns per mj_step from the script, or `None` if it cannot run.
fn mujoco_ns(c: &Case) -> Option<f64> {
    let root = env!("CARGO_MANIFEST_DIR");
    let h = c.sim.config().substep_dt();
    let out = Command::new("python3")
        .arg(format!("{root}/benches/mujoco_step.py"))
        .arg(format!("{root}/{}", c.file))
        .arg(format!("{h:e}"))
        .arg((30 * c.sim.config().substeps).to_string())
        .arg("4000")
        .output()
        .ok()?;
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    v["ns_per_step"].as_f64()
}

/// Prints the ratios of `c` and returns the lane forward's ns per environment and substep.
fn ratios(c: &Case) -> f64 {
    let n = c.sim.config().substeps as f64;
    let mut work = StepWorkspace::new(c.sim.model());
    let mut adj = AdjointWorkspace::new(c.sim.model());
    let fwd = median_ns(200, || {
        black_box(forward(c, &mut work));
    }) / n;
    let both = median_ns(100, || {
        black_box(forward_vjp(c, &mut work, &mut adj));
    }) / n;
    let mut tapes = vec![Tape::default(); LANES];
    let per_env = n * LANES as f64;
    let lanes_fwd = median_ns(100, || {
        black_box(forward_lanes(c, &mut tapes));
    }) / per_env;
    let lanes_both = median_ns(50, || {
        black_box(forward_vjp_lanes(c, &mut tapes));
    }) / per_env;
    println!(
        "{}: {LANES} environments in SIMD lanes, per environment and substep: forward {lanes_fwd:.0} ns, forward+VJP {lanes_both:.0} ns, (forward+VJP)/forward = {:.2}; lane forward / scalar forward = {:.2}",
        c.name,
        lanes_both / lanes_fwd,
        lanes_fwd / fwd
    );
    let mj = mujoco_ns(c);
    let mj_text = mj.map_or("MuJoCo not available (pip install mujoco==4.0.1)".to_string(), |m| format!("MuJoCo mj_step {m:.0} ns, forward/MuJoCo = {:.2}", fwd / m));
    println!(
        "{}: per substep (h = {:.3e} s): forward {fwd:.0} ns, forward+VJP {both:.0} ns, (forward+VJP)/forward = {:.2}; {mj_text}",
        c.name,
        c.sim.config().substep_dt(),
        both / fwd
    );
    lanes_fwd
}

/// Bytes per substep, for four environments in lanes, of the intermediates the adjoints read:
/// the position, velocity, force and acceleration stages' per-link and per-dof fields (not the
/// states, sines and cosines and factors the tape already keeps).
fn intermediate_bytes(c: &Case) -> usize {
    let d = ForwardDynamics::<F64x4>::new(c.sim.model());
    let k = &d.kinematics;
    use std::mem::size_of_val as size;
    let per_dof = [&d.qfrc_passive, &d.qfrc_actuator, &d.qfrc_bias, &d.qacc].map(|v| size(&v[..])).iter().sum::<usize>();
    size(&k.anchor[..]) + size(&k.pose[..]) + size(&k.subspace[..]) + size(&k.inertia[..]) + size(&d.cvel[..]) + size(&d.cacc[..]) + size(&d.cfrc_ext[..]) + size(&d.cfrc_int[..]) + per_dof
}

/// Writes `blocks` substeps' intermediates to a tape and reads them back in reverse order,
/// as [`intermediate_bytes`] copies; median ns per environment and substep.
fn tape_transfer_ns(bytes: usize, blocks: usize) -> f64 {
    let words = bytes / 8;
    let mut tape = vec![0.0f64; words * blocks];
    let mut work: Vec<f64> = (0..words).map(|i| i as f64).collect();
    let iterations = (64 << 20) / (bytes * blocks) + 1;
    median_ns(iterations, || {
        for b in tape.chunks_exact_mut(words) {
            work[0] += 1.0;
            b.copy_from_slice(&work);
        }
        for b in tape.chunks_exact(words).rev() {
            work.copy_from_slice(b);
        }
        black_box(&work);
    }) / (blocks * LANES) as f64
}

/// Prints [`tape_transfer_ns`] for the three tape sizes (module docs) against `lanes_fwd`.
fn tape_transfer(c: &Case, lanes_fwd: f64) {
    let (bytes, n) = (intermediate_bytes(c), c.sim.config().substeps);
    let sizes = [("one control step", n), ("4 environments × 32 steps", n * 32), ("64 environments × 32 steps", n * 32 * 16)];
    let text: Vec<String> = sizes
        .iter()
        .map(|&(name, blocks)| {
            let ns = tape_transfer_ns(bytes, blocks);
            format!("{name} ({:.1} MB): {ns:.0} ns = {:.2} × forward", (bytes * blocks) as f64 / 1e6, ns / lanes_fwd)
        })
        .collect();
    println!("{}: tape of the intermediates, {:.1} KB per environment and substep, written and read back per environment and substep: {}", c.name, bytes as f64 / LANES as f64 / 1e3, text.join("; "));
}

fn bench(cr: &mut Criterion) {
    for c in cases() {
        let lanes_fwd = ratios(&c);
        tape_transfer(&c, lanes_fwd);
        let mut work = StepWorkspace::new(c.sim.model());
        let mut adj = AdjointWorkspace::new(c.sim.model());
        cr.bench_function(&format!("step/{}/control_step_forward", c.name), |b| b.iter(|| black_box(forward(&c, &mut work))));
        cr.bench_function(&format!("step/{}/control_step_forward_vjp", c.name), |b| b.iter(|| black_box(forward_vjp(&c, &mut work, &mut adj))));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
