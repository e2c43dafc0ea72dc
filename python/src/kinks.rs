//! Where a control step is not differentiable, as a signature: two inputs with the same
//! signature lie in one smooth piece of the step, so a finite-difference stencil between them
//! measures its derivative. The property tests of the Rust crate choose their directions this
//! way (`shac_oracles::check::smooth_direction`); the Python tests do the same for
//! `torch.autograd.gradcheck`, whose stencils run along every input coordinate.
//!
//! The pieces: the action clip (|a| > 1); for the simulator's tasks, at the start of every
//! substep, each ground contact point's regime (`sim::contact::contact_regime`: in contact,
//! approaching, friction at the Coulomb cap) and each 1-dof joint's limit side; for CartPole its
//! own [`CartPole::kink_signature`].

use std::any::Any;

use shac::envs::locomotion::env::LocomotionEnv;
use shac::envs::snu_humanoid::{muscle_activations, SnuHumanoid};
use shac::envs::CartPole;
use shac::sim::contact::{contact_application_point, contact_regime, point_velocity};
use shac::sim::joint::violated_bound;
use shac::sim::muscle::{HillMuscle, LinearMuscle, MuscleModel};
use shac::sim::state::State;
use shac::sim::step::{Inputs, Simulator, StepWorkspace};

/// The signature of the step of `task` at (state, action), as small integers; None if the task
/// is not one of the known types or the step fails.
pub fn signature(task: &dyn Any, state: &[f64], action: &[f64]) -> Option<Vec<i8>> {
    if let Some(t) = task.downcast_ref::<CartPole>() {
        return Some(t.kink_signature(state, action));
    }
    if let Some(t) = task.downcast_ref::<LocomotionEnv>() {
        let sim = t.simulator();
        let (nq, nv) = (sim.model().nq, sim.model().nv);
        let ctrl = action.iter().map(|a| a.clamp(-1.0, 1.0)).collect();
        return simulator_signature(sim, state, nq, nv, Inputs { ctrl, activations: Vec::new() }, action);
    }
    if let Some(t) = task.downcast_ref::<SnuHumanoid<LinearMuscle>>() {
        return snu_signature(t, state, action);
    }
    if let Some(t) = task.downcast_ref::<SnuHumanoid<HillMuscle>>() {
        return snu_signature(t, state, action);
    }
    None
}

/// The muscle humanoid without activation dynamics: α(u) are the step's activations. (With
/// them, as Hill muscles have, the activation also depends on the state's last activation; the
/// clip kink is the same.)
fn snu_signature<M: MuscleModel + Send + Sync>(t: &SnuHumanoid<M>, state: &[f64], action: &[f64]) -> Option<Vec<i8>> {
    let sim = t.simulator();
    let (nq, nv) = (sim.model().nq, sim.model().nv);
    let activations = if M::ACTIVATION_STATE {
        let last = &state[nq + nv..];
        sim.muscles().iter().zip(muscle_activations(action).iter().zip(last)).map(|(m, (&u, &a))| m.next_activation(u, a, shac::envs::snu_humanoid::DT)).collect()
    } else {
        muscle_activations(action)
    };
    simulator_signature(sim, state, nq, nv, Inputs { ctrl: Vec::new(), activations }, action)
}

/// The clip side of each action, then per substep start state the contact regimes and the
/// joint-limit sides.
fn simulator_signature<M: MuscleModel>(sim: &Simulator<M>, state: &[f64], nq: usize, nv: usize, inputs: Inputs<f64>, action: &[f64]) -> Option<Vec<i8>> {
    let m = sim.model();
    let mut sig: Vec<i8> = action.iter().map(|&a| side(a, -1.0, 1.0)).collect();
    let start = State { q: state[..nq].to_vec(), qd: state[nq..nq + nv].to_vec() };
    let mut work = StepWorkspace::new(m);
    let (_, tape) = sim.control_step_taped(&start, &inputs, &mut work).ok()?;
    for (i, x) in tape.states.iter().enumerate() {
        sim.substep_dynamics(i, x, &inputs, sim.config().mass_matrix_mode(i), &mut work).ok()?;
        let (pose, twist) = (&work.data.kinematics.pose, &work.data.cvel);
        for cp in &m.contacts {
            let p = pose[cp.link].transform_point(&cp.local);
            let v = point_velocity(&twist[cp.link], &contact_application_point(&p, cp.offset));
            let r = contact_regime(&m.contact, &p, &v, cp.offset);
            sig.extend([r.in_contact as i8, r.approaching as i8, r.friction_capped as i8]);
        }
        for link in &m.links {
            let j = &link.joint;
            if j.kind.nq() == 1 {
                sig.push(match violated_bound(j, x.q[j.q_start]) {
                    None => 0,
                    Some(b) if x.q[j.q_start] < b => -1,
                    Some(_) => 1,
                });
            }
        }
    }
    Some(sig)
}

/// −1 below `lo`, 1 above `hi`, 0 between.
fn side(x: f64, lo: f64, hi: f64) -> i8 {
    if x < lo {
        -1
    } else if x > hi {
        1
    } else {
        0
    }
}
