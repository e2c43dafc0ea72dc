"""The control step of a shac task as a differentiable PyTorch function.

    import shac, shac.torch
    env = shac.make("hopper", num_envs=16)
    state = torch.as_tensor(env.get_state(), requires_grad=True)
    action = torch.zeros(16, env.act_dim, dtype=torch.float64, requires_grad=True)
    next_state, obs, reward = shac.torch.step(env, state, action)
    reward.sum().backward()            # state.grad, action.grad from the Rust VJP

The forward runs the task's step in Rust (all substeps, then the observation and the reward,
on the thread pool); the backward runs its hand-written vector–Jacobian product, which the
Rust crate checks against dual numbers and finite differences. The step is pure: no resets and
no episode bookkeeping (``env.step`` does those); the environments of ``env`` are not touched.
Needs PyTorch (``pip install "shac[torch]"``).
"""

from __future__ import annotations

from typing import Tuple

import numpy as np
import torch
from torch.autograd.function import once_differentiable

__all__ = ["step", "Step"]


def _numpy(t: torch.Tensor) -> np.ndarray:
    return t.detach().to(device="cpu", dtype=torch.float64).contiguous().numpy()


class Step(torch.autograd.Function):
    """(sₜ, aₜ) ↦ (sₜ₊₁, oₜ₊₁, rₜ) for a batch [M, state_dim] × [M, act_dim]; its backward is
    the Rust VJP (first derivatives only)."""

    @staticmethod
    def forward(ctx, state: torch.Tensor, action: torch.Tensor, env) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        s, a = _numpy(state), _numpy(action)
        next_state, obs, reward = env.step_pure(s, a)
        ctx.env = env
        ctx.inputs = (s, a)
        ctx.dtypes = (state.dtype, action.dtype)
        dev = state.device
        return tuple(torch.from_numpy(x).to(dev) for x in (next_state, obs, reward))

    @staticmethod
    @once_differentiable
    def backward(ctx, next_state_bar, obs_bar, reward_bar):
        s, a = ctx.inputs
        env = ctx.env
        m = s.shape[0]

        def cot(g, shape):
            return np.zeros(shape) if g is None else _numpy(g)

        state_bar, action_bar = env.step_pure_vjp(
            s,
            a,
            cot(next_state_bar, (m, env.state_dim)),
            cot(obs_bar, (m, env.obs_dim)),
            cot(reward_bar, (m,)),
        )
        dev = next_state_bar.device if next_state_bar is not None else torch.device("cpu")
        return (
            torch.from_numpy(state_bar).to(device=dev, dtype=ctx.dtypes[0]),
            torch.from_numpy(action_bar).to(device=dev, dtype=ctx.dtypes[1]),
            None,
        )


def step(env, state: torch.Tensor, action: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One control step of ``env``'s task at ``state`` [M, state_dim] under ``action``
    [M, act_dim] (M any batch size; a 1-D state and action are one environment).

    Returns ``(next_state, obs, reward)`` as float64 tensors of shapes [M, state_dim],
    [M, obs_dim], [M] (without the batch dimension for 1-D inputs), differentiable with
    respect to ``state`` and ``action``. Shapes are checked and NaN refused (``ValueError``).
    """
    if not isinstance(state, torch.Tensor) or not isinstance(action, torch.Tensor):
        raise ValueError(f"state and action must be torch tensors, got {type(state).__name__} and {type(action).__name__}")
    if state.dim() == 1 and action.dim() == 1:
        next_state, obs, reward = Step.apply(state.unsqueeze(0), action.unsqueeze(0), env)
        return next_state[0], obs[0], reward[0]
    return Step.apply(state, action, env)
