"""`shac.gym.VectorEnv`: a gymnasium vector env over `shac.make`, autoreset in the same step."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
import shac.gym  # noqa: E402


def test_vector_env_conventions():
    envs = shac.gym.VectorEnv("cartpole", num_envs=3, seed=2)
    assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    assert envs.observation_space.shape == (3, envs.env.obs_dim)
    assert envs.action_space.shape == (3, envs.env.act_dim)
    obs, info = envs.reset(seed=5)
    assert obs in envs.observation_space and info == {}
    np.testing.assert_array_equal(obs, shac.make("cartpole", num_envs=3, seed=5).reset())
    envs.action_space.seed(0)
    for t in range(envs.env.episode_length):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert obs.shape == (3, envs.env.obs_dim) and reward.shape == (3,)
    assert truncated.all() and info["_final_obs"].all()
    assert not np.array_equal(info["final_obs"], obs)
    envs.close()
