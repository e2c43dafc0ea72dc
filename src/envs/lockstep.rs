//! The simulator's lockstep calls for a task whose tape is the control step's end state and
//! its [`Tape`] (`None` after a failed step): the forward and reverse steps of up to [`LANES`](super::task::LANES)
//! environments at once, one per SIMD lane (`Simulator::control_steps_taped_into`,
//! `Simulator::control_steps_vjp`), with the task's own maps into and out of the control step
//! around them.

use super::task::{StepCotangents, StepVjpJob};
use crate::sim::muscle::MuscleModel;
use crate::sim::state::State;
use crate::sim::step::{Inputs, Simulator, StartBar, Tape};

/// A task's tape of one step: the control step's end state and its tape, or `None` if the step
/// failed.
pub type TaskTape = Option<(State<f64>, Tape)>;

/// The control steps from `starts` (each with the task's own extra `X`), in lockstep, refilling
/// `tapes` in place. Environment i's next task state is `next_state(end state, start i)`, or
/// `state_dim` NaNs if its step failed.
pub fn dynamics<M: MuscleModel, X>(
    sim: &Simulator<M>,
    starts: &[(State<f64>, Inputs<f64>, X)],
    tapes: &mut [&mut TaskTape],
    state_dim: usize,
    next_state: impl Fn(&State<f64>, &(State<f64>, Inputs<f64>, X)) -> Vec<f64>,
) -> Vec<Vec<f64>> {
    let mut taped: Vec<Tape> = tapes.iter_mut().map(|t| t.take().map_or_else(Tape::default, |(_, t)| t)).collect();
    let results = sim.control_steps_taped_into(&starts.iter().map(|(s, u, _)| (s, u)).collect::<Vec<_>>(), &mut taped.iter_mut().collect::<Vec<_>>());
    results
        .into_iter()
        .zip(taped)
        .zip(tapes.iter_mut().zip(starts))
        .map(|((result, taped), (tape, start))| match result {
            Ok(next) => {
                let out = next_state(&next, start);
                **tape = Some((next, taped));
                out
            }
            Err(_) => vec![f64::NAN; state_dim],
        })
        .collect()
}

/// The reverse steps of `jobs` (at most [`LANES`](super::task::LANES)): `to_step(job, end state, tape)` gives each
/// taped job's (q̄', q̇̄') and a task cotangent `X`, the control steps' VJPs run in lockstep, and
/// `from_step(job, start cotangents, X)` finishes each. `None` for a failed step or VJP.
pub fn vjp<M: MuscleModel, X>(
    sim: &Simulator<M>,
    jobs: &[StepVjpJob<'_, TaskTape>],
    to_step: impl Fn(&StepVjpJob<'_, TaskTape>, &State<f64>, &Tape) -> (State<f64>, X),
    from_step: impl Fn(&StepVjpJob<'_, TaskTape>, StartBar, X) -> StepCotangents,
) -> Vec<Option<StepCotangents>> {
    let taped: Vec<_> = jobs.iter().filter_map(|j| j.tape.as_ref().map(|(next, tape)| (j, tape, to_step(j, next, tape)))).collect();
    let (tapes, bars): (Vec<&Tape>, Vec<&State<f64>>) = taped.iter().map(|(_, t, (b, _))| (*t, b)).unzip();
    let from_sim = if tapes.is_empty() { Vec::new() } else { sim.control_steps_vjp(&tapes, &bars) };
    let mut done = taped.into_iter().zip(from_sim).map(|((j, _, (_, x)), r)| r.ok().map(|cot| from_step(j, cot, x)));
    jobs.iter().map(|j| if j.tape.is_some() { done.next().flatten() } else { None }).collect()
}
