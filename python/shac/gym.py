"""A shac task as a `gymnasium.vector.VectorEnv` (needs ``pip install "shac[gymnasium]"``).

    import shac.gym
    envs = shac.gym.VectorEnv("hopper", num_envs=16, seed=0)
    obs, info = envs.reset()
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())

The batch is `shac.make`'s; its autoreset mode is gymnasium's ``SAME_STEP``: an environment
whose episode ends is reset inside the step, ``info["final_obs"]`` holds its last observation
and ``info["_final_obs"]`` marks it. ``envs.env`` is the underlying `shac.Env` (states, the pure
step, ``shac.torch.step``).
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import numpy as np
from gymnasium.vector.utils import batch_space

import shac

__all__ = ["VectorEnv"]


class VectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` environments of a shac task (see `shac.make` for ``overrides``)."""

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}

    def __init__(self, task: str, num_envs: int = 64, seed: int = 0, **overrides: Any):
        self._task, self._overrides = task, overrides
        self.env = shac.make(task, num_envs=num_envs, seed=seed, **overrides)
        self.num_envs = num_envs
        self.single_observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.env.obs_dim,), np.float64)
        self.single_action_space = gymnasium.spaces.Box(-1.0, 1.0, (self.env.act_dim,), np.float64)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        """Fresh starts; with ``seed``, the environments' random streams restart from it."""
        super().reset(seed=seed)
        if seed is not None:
            self.env = shac.make(self._task, num_envs=self.num_envs, seed=seed, **self._overrides)
        return self.env.reset(), {}

    def step(self, actions):
        return self.env.step(np.asarray(actions, dtype=np.float64))
