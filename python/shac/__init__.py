"""shac from Python: the batched differentiable tasks, their VJPs, the MJCF model and the trainer
of the Rust crate `shac`, whose every gradient is checked against dual numbers and finite
differences.

    import shac
    env = shac.make("ant", num_envs=64, seed=0)
    obs = env.reset()                                   # float64 [64, obs_dim]
    obs, reward, terminated, truncated, info = env.step(actions)

    import torch, shac.torch
    next_state, obs, reward = shac.torch.step(env, state, action)   # differentiable

Only numpy is needed at run time; ``shac.torch`` needs PyTorch (``pip install "shac[torch]"``).
See python/README.md for the whole API.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Dict, List, Optional

import numpy as np

from . import _core
from ._core import Env, Model, ModelError, ShacError, SimulationError, TrainingError

__all__ = [
    "Env",
    "Model",
    "ModelError",
    "ShacError",
    "SimulationError",
    "TrainingError",
    "make",
    "num_threads",
    "tasks",
    "train",
]


def tasks() -> List[str]:
    """The task names `make` and `train` know: cartpole, hopper, cheetah, ant, humanoid,
    snu_humanoid."""
    return list(_core.tasks())


def num_threads() -> int:
    """Threads of the Rust pool the batched calls run on (set ``RAYON_NUM_THREADS`` before
    importing shac to change it). Results are bitwise the same whatever the size."""
    return _core.num_threads()


def _toml_value(key: str, value: Any) -> str:
    """A Python value as TOML text, for the config override ``key=value``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"config key `{key}`: {value} is not a finite number")
        return repr(value)
    if isinstance(value, (str, os.PathLike)):
        return json.dumps(os.fspath(value))  # a JSON string is a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(key, v) for v in value) + "]"
    raise ValueError(f"config key `{key}`: cannot pass a {type(value).__name__} ({value!r}) as a config value")


def _overrides(overrides: Dict[str, Any]) -> List[str]:
    return [f"{k}={_toml_value(k, v)}" for k, v in overrides.items()]


def make(task: str, num_envs: int = 64, seed: int = 0, **overrides: Any) -> Env:
    """``num_envs`` environments of ``task`` with the reference's settings (the shipped
    ``configs/<task>_shac.toml``), each with its own random stream seeded from ``seed``.

    ``overrides`` are config keys, e.g. ``stochastic_init=False`` or, for snu_humanoid,
    ``muscle_model="hill"`` or ``assets="path/to/MASS"``. Unknown tasks or keys and bad values
    raise ``ValueError``; a model that does not build raises ``shac.ModelError``.

    The returned `Env` has ``num_envs``, ``obs_dim``, ``act_dim``, ``state_dim``,
    ``episode_length``; ``reset()``, ``step(actions)``, ``get_state()``, ``set_state(state)``;
    and the pure step ``step_pure(state, action)`` with its VJP ``step_pure_vjp`` (used by
    ``shac.torch.step``).
    """
    _check_count("num_envs", num_envs)
    _check_count("seed", seed, minimum=0)
    return _core.make(task, num_envs, seed, _overrides(overrides))


def _check_count(name: str, value: Any, minimum: int = 1) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer ≥ {minimum}, got {value!r}")


def train(
    env: str = "cartpole",
    algo: str = "shac",
    seed: Optional[int] = None,
    epochs: Optional[int] = None,
    out: "str | os.PathLike[str]" = "runs/run",
    *,
    config: "str | os.PathLike[str] | None" = None,
    progress: bool = True,
    stop_after: Optional[int] = None,
    **overrides: Any,
) -> Optional[Dict[str, Any]]:
    """Trains a policy as ``shac train --env ENV --algo ALGO --seed S --epochs E --out OUT
    [--set key=value ...]`` does: the shipped config (or the file ``config``), a progress bar,
    the run folder ``out`` with ``config.toml``, ``metrics.csv``, ``log.jsonl``,
    ``checkpoint.json`` and ``learning_curve.png``. Resume it with ``shac train --resume OUT``.

    Returns the last epoch's metrics row as a dict (the columns of ``metrics.csv``:
    ``epoch``, ``env_steps``, ``wall_seconds``, ``episode_reward``, ``actor_loss``, ...), or
    None if no epoch ran. Bad configs raise ``ValueError``, an existing run in ``out``
    ``FileExistsError``, a run that stops (exploding gradients) ``shac.TrainingError``.
    """
    if seed is not None:
        _check_count("seed", seed, minimum=0)
    if epochs is not None:
        _check_count("epochs", epochs)
    row = _core.train(
        env,
        algo,
        os.fspath(out),
        seed=seed,
        epochs=epochs,
        overrides=_overrides(overrides),
        config=None if config is None else os.fspath(config),
        progress=progress,
        stop_after=stop_after,
    )
    return None if row is None else json.loads(row)


def __getattr__(name: str) -> Any:
    # ``shac.torch`` and ``shac.gym`` are imported on first use, so that ``import shac`` needs
    # neither PyTorch nor gymnasium.
    if name in ("torch", "gym"):
        import importlib

        return importlib.import_module("." + name, __name__)
    raise AttributeError(f"module 'shac' has no attribute {name!r}")
