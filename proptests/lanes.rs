//! Environments stepped in lockstep, one per SIMD lane (`Simulator::control_steps_taped_into`,
//! `control_steps_vjp`), against each environment stepped alone (`control_step_taped`,
//! `control_step_vjp`): the next states, the tapes and every cotangent equal bit for bit, and a
//! failing environment fails alone. Here on the locomotion models (free, ball, hinge and slide
//! joints; contact in and out, joint limits active or not, the mass matrix cached over two
//! substeps); the muscle humanoid's cases are in `snu.rs`.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rand::RngExt;
use shac::envs::locomotion::Locomotion;
use shac::envs::Task;
use shac::sim::muscle::MuscleModel;
use shac::sim::state::State;
use shac::sim::step::{AdjointWorkspace, Inputs, Simulator, StepConfig, StepError, StepWorkspace, Tape};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::seed;

/// Checks that `sim` steps the environments `starts` in lockstep exactly as alone, and that the
/// reverse from the cotangents `bars` of their next states is exactly each one's alone.
/// Returns which environments failed (in lockstep and alone alike).
pub fn check_lanes_bitwise<M: MuscleModel + Send + Sync>(sim: &Simulator<M>, starts: &[(State<f64>, Inputs<f64>)], bars: &[State<f64>]) -> Result<Vec<bool>, TestCaseError> {
    let (m, n) = (sim.model(), starts.len());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    // Errors compare by their messages (a NaN value is not equal to itself).
    let message = |e: Option<&StepError>| e.map(ToString::to_string);
    let mut tapes = vec![Tape::default(); n];
    let lockstep = sim.control_steps_taped_into(&starts.iter().map(|(s, u)| (s, u)).collect::<Vec<_>>(), &mut tapes.iter_mut().collect::<Vec<_>>());
    let ok: Vec<usize> = (0..n).filter(|&i| lockstep[i].is_ok()).collect();
    let reverse = if ok.is_empty() { Vec::new() } else { sim.control_steps_vjp(&ok.iter().map(|&i| &tapes[i]).collect::<Vec<_>>(), &ok.iter().map(|&i| &bars[i]).collect::<Vec<_>>()) };
    for (i, (s, u)) in starts.iter().enumerate() {
        let alone = sim.control_step_taped(s, u, &mut StepWorkspace::new(m));
        prop_assert_eq!(message(alone.as_ref().err()), message(lockstep[i].as_ref().err()), "environment {} of {}: the error alone and in lockstep", i, n);
        let Ok((next, tape)) = alone else { continue };
        let together = lockstep[i].as_ref().unwrap();
        prop_assert_eq!(bits(&next.q), bits(&together.q), "q' of environment {} of {}", i, n);
        prop_assert_eq!(bits(&next.qd), bits(&together.qd), "q̇' of environment {} of {}", i, n);
        prop_assert!(tape == tapes[i], "the tape of environment {} of {}", i, n);
        let alone = sim.control_step_vjp(&tape, &bars[i], &mut AdjointWorkspace::new(m));
        let together = &reverse[ok.iter().position(|&k| k == i).unwrap()];
        prop_assert_eq!(message(alone.as_ref().err()), message(together.as_ref().err()), "environment {} of {}: the reverse's error alone and in lockstep", i, n);
        let (Ok((state_bar, inputs_bar)), Ok((lane_state_bar, lane_inputs_bar))) = (alone, together) else { continue };
        prop_assert_eq!(bits(&state_bar.q), bits(&lane_state_bar.q), "q̄ of environment {} of {}", i, n);
        prop_assert_eq!(bits(&state_bar.qd), bits(&lane_state_bar.qd), "q̇̄ of environment {} of {}", i, n);
        prop_assert_eq!(bits(&inputs_bar.ctrl), bits(&lane_inputs_bar.ctrl), "ū of environment {} of {}", i, n);
        prop_assert_eq!(bits(&inputs_bar.activations), bits(&lane_inputs_bar.activations), "ā of environment {} of {}", i, n);
    }
    Ok(lockstep.iter().map(Result::is_err).collect())
}

/// Random cotangents of the next states, one per environment, in (−1, 1).
pub fn random_bars(nq: usize, nv: usize, n: usize, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<State<f64>> {
    (0..n).map(|_| State { q: (0..nq).map(|_| rng.random_range(-1.0..1.0)).collect(), qd: (0..nv).map(|_| rng.random_range(-1.0..1.0)).collect() }).collect()
}

/// `n` environments of `task` from its random start states, the root lowered by up to 0.1 m
/// or raised by up to 0.3 m (contact points pressed in, touching, or in the air), every joint
/// coordinate moved by up to ±0.6 (past some limits), random rates in (−2, 2) and controls in
/// (−1, 1); with `broken`, environment 0 starts from a NaN rate. Four substeps, the mass matrix
/// formed every second one.
fn check_task(task: Locomotion, n: usize, s: u64, broken: bool) -> Result<(), TestCaseError> {
    let model = task.model().unwrap();
    let sim = Simulator::new(&model, StepConfig { dt: 1.0 / 60.0, substeps: 4, mass_matrix_every: 2, ground: true }).unwrap();
    let env = shac::envs::locomotion::env::LocomotionEnv::new(task).unwrap();
    let m = sim.model();
    let up = if task == Locomotion::Hopper { 1 } else { 2 };
    let mut rng = seeded_rng(s);
    let starts: Vec<(State<f64>, Inputs<f64>)> = (0..n)
        .map(|k| {
            let x = env.initial_state(&mut rng, true);
            let mut q = x[..m.nq].to_vec();
            let free = m.links.first().is_some_and(|l| l.joint.kind.nq() == 7);
            for (i, qi) in q.iter_mut().enumerate() {
                if !(free && i < 7) {
                    *qi += rng.random_range(-0.6..0.6);
                }
            }
            q[up] += rng.random_range(-0.1..0.3);
            let mut qd: Vec<f64> = (0..m.nv).map(|_| rng.random_range(-2.0..2.0)).collect();
            if broken && k == 0 {
                qd[0] = f64::NAN;
            }
            (State { q, qd }, Inputs { ctrl: (0..m.actuators.len()).map(|_| rng.random_range(-1.0..1.0)).collect(), activations: Vec::new() })
        })
        .collect();
    let bars = random_bars(m.nq, m.nv, n, &mut rng);
    let failed = check_lanes_bitwise(&sim, &starts, &bars)?;
    prop_assert!(!broken || failed[0], "the NaN environment failed");
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// Ant (a free root and hinges).
    #[test]
    fn lanes_equal_scalar_ant(n in 2usize..=4, s in seed(), broken in proptest::bool::weighted(0.25)) {
        check_task(Locomotion::Ant, n, s, broken)?;
    }

    /// Humanoid (a free root, hinges, contact of many shapes).
    #[test]
    fn lanes_equal_scalar_humanoid(n in 2usize..=4, s in seed(), broken in proptest::bool::weighted(0.25)) {
        check_task(Locomotion::Humanoid, n, s, broken)?;
    }

    /// Hopper (slide and hinge joints, a planar root).
    #[test]
    fn lanes_equal_scalar_hopper(n in 2usize..=4, s in seed(), broken in proptest::bool::weighted(0.25)) {
        check_task(Locomotion::Hopper, n, s, broken)?;
    }
}
