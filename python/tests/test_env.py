"""The batched environments from Python: sizes, gymnasium's vector-env conventions, state
access, determinism across thread counts, and bad input. Needs numpy only."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import shac

TASKS = ["cartpole", "hopper", "cheetah", "ant", "humanoid", "snu_humanoid"]


def test_tasks_are_the_six():
    assert shac.tasks() == TASKS


@pytest.mark.parametrize("task", TASKS)
def test_sizes_and_shapes(task):
    env = shac.make(task, num_envs=3, seed=1)
    assert env.num_envs == 3
    assert min(env.obs_dim, env.act_dim, env.state_dim, env.episode_length) > 0
    obs = env.reset()
    assert obs.dtype == np.float64 and obs.shape == (3, env.obs_dim)
    state = env.get_state()
    assert state.dtype == np.float64 and state.shape == (3, env.state_dim)
    out = env.step(np.zeros((3, env.act_dim)))
    obs, reward, terminated, truncated, info = out
    assert obs.shape == (3, env.obs_dim) and reward.shape == (3,)
    assert terminated.dtype == np.bool_ and truncated.dtype == np.bool_
    assert info["final_obs"].shape == (3, env.obs_dim)
    nxt, o, r = env.step_pure(state, np.zeros((3, env.act_dim)))
    assert nxt.shape == (3, env.state_dim) and o.shape == (3, env.obs_dim) and r.shape == (3,)


def test_reset_inside_step_at_the_time_out():
    """CartPole never terminates; at its time-out every environment is truncated and reset in
    the same step: `obs` is the new episode's, `info["final_obs"]` the last one's."""
    env = shac.make("cartpole", num_envs=4, seed=3)
    env.reset()
    actions = np.full((4, env.act_dim), 0.3)
    for t in range(env.episode_length):
        before = env.get_state()
        obs, reward, terminated, truncated, info = env.step(actions)
        assert not terminated.any()
        if t < env.episode_length - 1:
            assert not truncated.any() and not info["_final_obs"].any()
            np.testing.assert_array_equal(info["final_obs"], obs)
    assert truncated.all() and info["_final_obs"].all()
    # The pre-reset observation is that of the pure step from the last state.
    _, final, r = env.step_pure(before, actions)
    np.testing.assert_array_equal(info["final_obs"], final)
    np.testing.assert_array_equal(reward, r)
    # The observation returned is the fresh start's, and the state is that start.
    np.testing.assert_array_equal(obs, env.observations())
    assert not np.array_equal(obs, final)


def test_termination_resets_the_environment():
    """Ant falls when its torso is put below the termination height: terminated, not
    truncated, reset inside the step."""
    env = shac.make("ant", num_envs=2, seed=0)
    state = env.get_state()
    state[0, 2] = 0.1  # torso height (m)
    env.set_state(state)
    obs, reward, terminated, truncated, info = env.step(np.zeros((2, env.act_dim)))
    assert terminated[0] and not truncated[0] and info["_final_obs"][0]
    assert not terminated[1]
    assert env.get_state()[0, 2] > 0.5


def test_set_state_round_trip_and_pure_step_agrees_with_step():
    env = shac.make("hopper", num_envs=3, seed=5)
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, (3, env.act_dim)))
    s = env.get_state()
    a = rng.uniform(-1, 1, (3, env.act_dim))
    expected_next, expected_obs, expected_r = env.step_pure(s, a)
    other = shac.make("hopper", num_envs=3, seed=99)
    other.set_state(s)
    np.testing.assert_array_equal(other.get_state(), s)
    obs, reward, terminated, truncated, info = other.step(a)
    live = ~(terminated | truncated)
    np.testing.assert_array_equal(info["final_obs"], expected_obs)
    np.testing.assert_array_equal(reward, expected_r)
    np.testing.assert_array_equal(other.get_state()[live], expected_next[live])


def test_seeds_and_overrides():
    a = shac.make("ant", num_envs=2, seed=0).reset()
    b = shac.make("ant", num_envs=2, seed=0).reset()
    c = shac.make("ant", num_envs=2, seed=1).reset()
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # Without randomised starts every environment starts at the nominal state.
    d = shac.make("ant", num_envs=2, seed=1, stochastic_init=False).reset()
    np.testing.assert_array_equal(d[0], d[1])


DIGEST = textwrap.dedent(
    """
    import hashlib, numpy as np, shac
    env = shac.make("ant", num_envs=6, seed=7)
    rng = np.random.default_rng(1)
    h = hashlib.sha256()
    for _ in range(40):
        out = env.step(rng.uniform(-1, 1, (6, env.act_dim)))
        for x in out[:4]:
            h.update(np.ascontiguousarray(x).tobytes())
    s, a = env.get_state(), rng.uniform(-1, 1, (6, env.act_dim))
    nxt, obs, r = env.step_pure(s, a)
    sb, ab = env.step_pure_vjp(s, a, np.ones_like(nxt), np.ones_like(obs), np.ones_like(r))
    for x in (nxt, obs, r, sb, ab):
        h.update(x.tobytes())
    print(shac.num_threads(), h.hexdigest())
    """
)


def test_bitwise_identical_at_any_thread_count():
    digests = {}
    for threads in ("1", "2", "3"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        out = subprocess.run([sys.executable, "-c", DIGEST], env=env, capture_output=True, text=True, check=True)
        n, digest = out.stdout.split()
        assert n == threads
        digests[threads] = digest
    assert len(set(digests.values())) == 1, digests


# --- bad input ----------------------------------------------------------------------------


def test_unknown_task():
    with pytest.raises(ValueError, match=r"unknown task \"walker\".*cartpole, hopper"):
        shac.make("walker")


def test_bad_override():
    with pytest.raises(ValueError, match="unknown field `no_such_key`"):
        shac.make("cartpole", no_such_key=1)
    with pytest.raises(ValueError, match="num_envs must be an integer"):
        shac.make("cartpole", num_envs=0)
    with pytest.raises(ValueError, match="muscle_model.*applies to snu_humanoid only"):
        shac.make("ant", muscle_model="hill")


def test_missing_assets_folder():
    with pytest.raises(shac.ModelError, match="snu_humanoid.*no/such/dir"):
        shac.make("snu_humanoid", num_envs=1, assets="no/such/dir")


def test_wrong_shapes():
    env = shac.make("hopper", num_envs=2)
    with pytest.raises(ValueError, match=r"actions: expected shape \[2, 3\].*got \[2, 4\]"):
        env.step(np.zeros((2, 4)))
    with pytest.raises(ValueError, match=r"actions: expected shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match=r"state: expected shape \[2, "):
        env.set_state(np.zeros((3, env.state_dim)))
    with pytest.raises(ValueError, match=r"action: expected shape \[3, 3\]"):
        env.step_pure(np.zeros((3, env.state_dim)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="expected an array of float64"):
        env.step("fast")


def test_nan_actions_and_states():
    env = shac.make("ant", num_envs=2)
    a = np.zeros((2, env.act_dim))
    a[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"actions\[1, 3\] = NaN is not finite"):
        env.step(a)
    s = env.get_state()
    s[0, 0] = np.inf
    with pytest.raises(ValueError, match=r"state\[0, 0\] = inf is not finite"):
        env.set_state(s)
    with pytest.raises(ValueError, match=r"is not finite"):
        env.step_pure(s, np.zeros((2, env.act_dim)))
