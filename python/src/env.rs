//! `shac.make(task, …)`: N environments of one task behind one Python type.
//!
//! [`BatchedEnv`] is generic over the task's Rust type; [`DynEnv`] erases it, so that `Env`
//! holds any task. Two families of calls:
//! - the gymnasium-style episode loop (`reset`, `step`, `get_state`, `set_state`), the very
//!   [`BatchedEnv`] the trainer steps (reset inside the step, terminated/truncated);
//! - the pure step (sₜ, aₜ) ↦ (sₜ₊₁, oₜ₊₁, rₜ) on any batch of states, no reset, and its VJP
//!   ([`Task::step_vjp`]), which `shac.torch.step` wraps as a `torch.autograd.Function`.

use std::any::Any;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use shac::envs::registry::{self, TaskVisitor, TASK_NAMES};
use shac::envs::scene::Scene;
use shac::envs::{BatchedEnv, StepCotangents, StepOutput, Task};

use crate::arrays::{matrix, to_matrix, to_vector, Shape};
use crate::errors::value_error;

/// The sizes of a batch.
#[derive(Clone, Copy)]
pub struct Dims {
    num_envs: usize,
    state: usize,
    obs: usize,
    act: usize,
    episode_length: usize,
}

/// The pure step's outputs for a batch of M states, row-major: sₜ₊₁ (M × state), oₜ₊₁
/// (M × obs), rₜ (M).
type PureStep = (Vec<f64>, Vec<f64>, Vec<f64>);

/// A batched task whatever its type.
pub trait DynEnv: Send + Sync {
    fn name(&self) -> &'static str;
    fn dims(&self) -> Dims;
    fn reset(&mut self) -> Vec<f64>;
    fn observations(&self) -> Vec<f64>;
    fn step(&mut self, actions: &[f64]) -> StepOutput;
    fn states(&self) -> Vec<f64>;
    fn set_states(&mut self, states: &[f64]) -> Result<(), String>;
    /// The pure step of M = states.len() / state_dim environments (rayon, order-independent).
    fn pure_step(&self, states: &[f64], actions: &[f64]) -> PureStep;
    /// Its VJP: (s̄ₜ, āₜ) from (s̄ₜ₊₁, ōₜ₊₁, r̄ₜ), per environment.
    fn pure_step_vjp(&self, states: &[f64], actions: &[f64], next_bar: &[f64], obs_bar: &[f64], reward_bar: &[f64]) -> (Vec<f64>, Vec<f64>);
    /// The kink signature of each environment's step (`kinks`).
    fn kink_signatures(&self, states: &[f64], actions: &[f64]) -> Vec<Option<Vec<i8>>>;
}

impl<K: Task + 'static> DynEnv for BatchedEnv<K> {
    fn name(&self) -> &'static str {
        self.task().name()
    }
    fn dims(&self) -> Dims {
        let t = self.task();
        Dims { num_envs: self.num_envs(), state: t.state_dim(), obs: t.obs_dim(), act: t.act_dim(), episode_length: t.episode_length() }
    }
    fn reset(&mut self) -> Vec<f64> {
        BatchedEnv::reset(self)
    }
    fn observations(&self) -> Vec<f64> {
        BatchedEnv::observations(self)
    }
    fn step(&mut self, actions: &[f64]) -> StepOutput {
        BatchedEnv::step(self, actions)
    }
    fn states(&self) -> Vec<f64> {
        BatchedEnv::states(self).to_vec()
    }
    fn set_states(&mut self, states: &[f64]) -> Result<(), String> {
        let mut snap = self.snapshot();
        snap.states = states.to_vec();
        self.restore(&snap)
    }
    fn pure_step(&self, states: &[f64], actions: &[f64]) -> PureStep {
        let t = self.task();
        let rows: Vec<(Vec<f64>, Vec<f64>, f64)> = states
            .par_chunks(t.state_dim())
            .zip(actions.par_chunks(t.act_dim()))
            .map(|(s, a)| {
                let next = t.dynamics(s, a);
                let obs = t.observation(&next);
                let reward = t.reward(&next, a);
                (next, obs, reward)
            })
            .collect();
        let mut out = (Vec::with_capacity(states.len()), Vec::new(), Vec::new());
        for (next, obs, reward) in rows {
            out.0.extend(next);
            out.1.extend(obs);
            out.2.push(reward);
        }
        out
    }
    fn pure_step_vjp(&self, states: &[f64], actions: &[f64], next_bar: &[f64], obs_bar: &[f64], reward_bar: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let t = self.task();
        let rows: Vec<_> = states
            .par_chunks(t.state_dim())
            .zip(actions.par_chunks(t.act_dim()))
            .zip(next_bar.par_chunks(t.state_dim()))
            .zip(obs_bar.par_chunks(t.obs_dim()))
            .zip(reward_bar.par_iter())
            // A failed step passes zero cotangents, the rule of the reverse sweep (`StepCotangents::zeros`).
            .map(|((((s, a), sb), ob), &rb)| t.step_vjp(s, a, sb, ob, rb).unwrap_or_else(|| StepCotangents::zeros(t.state_dim(), t.act_dim())))
            .collect();
        let mut state_bar = Vec::with_capacity(states.len());
        let mut action_bar = Vec::with_capacity(actions.len());
        for c in rows {
            state_bar.extend(c.state);
            action_bar.extend(c.action);
        }
        (state_bar, action_bar)
    }
    fn kink_signatures(&self, states: &[f64], actions: &[f64]) -> Vec<Option<Vec<i8>>> {
        let t = self.task();
        states
            .par_chunks(t.state_dim())
            .zip(actions.par_chunks(t.act_dim()))
            .map(|(s, a)| crate::kinks::signature(t as &dyn Any, s, a))
            .collect()
    }
}

/// Builds the batch of a task once the registry has built the task.
struct MakeBatch {
    num_envs: usize,
    seed: u64,
    stochastic_init: bool,
}

impl TaskVisitor for MakeBatch {
    type Output = Box<dyn DynEnv>;
    fn visit<K: Scene + 'static>(self, task: K) -> Self::Output {
        Box::new(BatchedEnv::new(task, self.num_envs, self.seed, self.stochastic_init))
    }
}

/// The task names `shac.make` knows.
#[pyfunction]
pub fn tasks() -> Vec<&'static str> {
    TASK_NAMES.to_vec()
}

/// `shac.make(task, num_envs, seed, overrides)`: the batch with the reference's settings (the
/// shipped `configs/<task>_shac.toml`) and `overrides` (`key=value` TOML strings) applied.
#[pyfunction]
#[pyo3(signature = (task, num_envs=64, seed=0, overrides=Vec::new()))]
pub fn make(py: Python<'_>, task: &str, num_envs: usize, seed: u64, overrides: Vec<String>) -> PyResult<Env> {
    let mut all = overrides;
    all.push(format!("num_envs={num_envs}"));
    all.push(format!("seed={seed}"));
    let config = crate::train::resolve_config(task, "shac", &all)?;
    let visitor = MakeBatch { num_envs: config.num_envs, seed: config.seed, stochastic_init: config.stochastic_init };
    let snu = config.snu_options();
    let inner = py
        .detach(|| registry::build(&config.env, &snu, visitor).map_err(|e| e.to_string()))
        .map_err(crate::errors::model_error)?;
    Ok(Env { inner, fresh: true })
}

/// A batch of environments of one task (see `shac.make`).
#[pyclass(module = "shac._core")]
pub struct Env {
    inner: Box<dyn DynEnv>,
    /// Nothing has happened since `make` drew the starts: the first `reset` returns them, so
    /// that `make(seed)`, `reset()`, `step(...)` runs the trainer's random streams exactly.
    fresh: bool,
}

impl Env {
    fn shape<'a>(&self, name: &'a str, rows: Option<usize>, cols: usize, cols_name: &'a str) -> Shape<'a> {
        Shape { name, rows, cols, cols_name }
    }

    /// Reads a batch of states and actions (M rows each, M ≥ 1).
    fn read_pair(&self, state: &Bound<'_, PyAny>, action: &Bound<'_, PyAny>) -> PyResult<(usize, Vec<f64>, Vec<f64>)> {
        let d = self.inner.dims();
        let (m, s) = matrix(state, &self.shape("state", None, d.state, "state_dim"))?;
        let (_, a) = matrix(action, &self.shape("action", Some(m), d.act, "act_dim")).map_err(|e| {
            value_error(format!("{} (one action row per state row: state has {m} rows)", e.value(state.py())))
        })?;
        Ok((m, s, a))
    }
}

#[pymethods]
impl Env {
    /// The task's name.
    #[getter]
    fn task(&self) -> &'static str {
        self.inner.name()
    }
    /// N, the number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.dims().num_envs
    }
    /// Length of an observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.dims().obs
    }
    /// Length of an action (each entry in [−1, 1]; larger values are clipped).
    #[getter]
    fn act_dim(&self) -> usize {
        self.inner.dims().act
    }
    /// Length of a state.
    #[getter]
    fn state_dim(&self) -> usize {
        self.inner.dims().state
    }
    /// Control steps after which an episode is truncated.
    #[getter]
    fn episode_length(&self) -> usize {
        self.inner.dims().episode_length
    }

    /// Resets every environment (fresh start states from each one's random stream); returns
    /// the observations, float64 [num_envs, obs_dim]. The first call after `make` returns the
    /// starts `make` drew (as the trainer's batch starts).
    fn reset<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let d = self.inner.dims();
        let inner = &mut self.inner;
        let obs = if std::mem::take(&mut self.fresh) { inner.observations() } else { py.detach(|| inner.reset()) };
        to_matrix(py, obs, d.num_envs, d.obs)
    }

    /// The observations of the current states, float64 [num_envs, obs_dim].
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let d = self.inner.dims();
        to_matrix(py, self.inner.observations(), d.num_envs, d.obs)
    }

    /// One control step of every environment: `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, numpy::PyArray2<f64>>, Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<bool>>, Bound<'py, numpy::PyArray1<bool>>, Bound<'py, PyDict>)> {
        let d = self.inner.dims();
        let (_, a) = matrix(actions, &self.shape("actions", Some(d.num_envs), d.act, "act_dim"))?;
        self.fresh = false;
        let inner = &mut self.inner;
        let out = py.detach(|| inner.step(&a));
        let done: Vec<bool> = (0..d.num_envs).map(|i| out.done(i)).collect();
        let info = PyDict::new(py);
        info.set_item("final_obs", to_matrix(py, out.obs_before_reset, d.num_envs, d.obs)?)?;
        info.set_item("_final_obs", to_vector(py, done))?;
        info.set_item("invalid", to_vector(py, out.invalid))?;
        Ok((
            to_matrix(py, out.obs, d.num_envs, d.obs)?,
            to_vector(py, out.rewards),
            to_vector(py, out.terminated),
            to_vector(py, out.truncated),
            info,
        ))
    }

    /// The current states, float64 [num_envs, state_dim] (a copy).
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let d = self.inner.dims();
        to_matrix(py, self.inner.states(), d.num_envs, d.state)
    }

    /// Sets the current states ([num_envs, state_dim], finite); episode progress and random
    /// streams are kept.
    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let d = self.inner.dims();
        let (_, s) = matrix(state, &self.shape("state", Some(d.num_envs), d.state, "state_dim"))?;
        self.fresh = false;
        self.inner.set_states(&s).map_err(value_error)
    }

    /// The pure step of a batch: `(next_state, obs, reward)` for states [M, state_dim] and
    /// actions [M, act_dim], without resets or episode bookkeeping.
    #[allow(clippy::type_complexity)]
    fn step_pure<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, numpy::PyArray2<f64>>, Bound<'py, numpy::PyArray2<f64>>, Bound<'py, numpy::PyArray1<f64>>)> {
        let d = self.inner.dims();
        let (m, s, a) = self.read_pair(state, action)?;
        let inner = &self.inner;
        let (next, obs, reward) = py.detach(|| inner.pure_step(&s, &a));
        Ok((to_matrix(py, next, m, d.state)?, to_matrix(py, obs, m, d.obs)?, to_vector(py, reward)))
    }

    /// The VJP of `step_pure`: `(state_bar, action_bar)` from the cotangents of its outputs.
    #[allow(clippy::too_many_arguments)]
    fn step_pure_vjp<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        action: &Bound<'py, PyAny>,
        next_state_bar: &Bound<'py, PyAny>,
        obs_bar: &Bound<'py, PyAny>,
        reward_bar: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, numpy::PyArray2<f64>>, Bound<'py, numpy::PyArray2<f64>>)> {
        let d = self.inner.dims();
        let (m, s, a) = self.read_pair(state, action)?;
        let (_, sb) = matrix(next_state_bar, &self.shape("next_state_bar", Some(m), d.state, "state_dim"))?;
        let (_, ob) = matrix(obs_bar, &self.shape("obs_bar", Some(m), d.obs, "obs_dim"))?;
        let rb = crate::arrays::vector(reward_bar, "reward_bar", m)?;
        let inner = &self.inner;
        let (state_bar, action_bar) = py.detach(|| inner.pure_step_vjp(&s, &a, &sb, &ob, &rb));
        Ok((to_matrix(py, state_bar, m, d.state)?, to_matrix(py, action_bar, m, d.act)?))
    }

    /// Where each environment's step is not smooth: a tuple of small integers per row
    /// (the action clip; per substep the contact regimes and joint-limit sides). Inputs with
    /// equal signatures lie in one smooth piece, so finite differences between them are valid.
    fn kink_signatures(&self, py: Python<'_>, state: &Bound<'_, PyAny>, action: &Bound<'_, PyAny>) -> PyResult<Vec<Option<Vec<i8>>>> {
        let (_, s, a) = self.read_pair(state, action)?;
        let inner = &self.inner;
        Ok(py.detach(|| inner.kink_signatures(&s, &a)))
    }

    fn __repr__(&self) -> String {
        let d = self.inner.dims();
        format!(
            "shac.Env(task={:?}, num_envs={}, obs_dim={}, act_dim={}, state_dim={}, episode_length={})",
            self.inner.name(),
            d.num_envs,
            d.obs,
            d.act,
            d.state,
            d.episode_length
        )
    }
}
