#!/usr/bin/env python3
"""SHAC (Xu et al., "Accelerated Policy Learning with Parallel Differentiable Simulation",
ICLR 2022, Algorithm 1) in PyTorch on shac's CartPole swing-up.

The actor and the critic are PyTorch modules written here; the simulator is shac's, through
`shac.torch.step`, whose backward is the Rust step's hand-checked VJP. Each epoch:

1. roll the 64 environments 32 steps with the stochastic policy a = tanh(μ(ô) + σ·ε),
   differentiably: sₜ₊₁, oₜ₊₁, rₜ = shac.torch.step(env, sₜ, aₜ);
2. the short-horizon actor loss (the paper's eq. 5)
       L = −1/(hN) Σᵢ [ Σₜ γᵗ rₜⁱ + γʰ V′(oₕⁱ) ]
   with the discount restarted at each episode end and V′(o) of the pre-reset observation
   (0 after a termination), backpropagated through all 32 steps into the actor;
3. the critic regressed on TD(λ) targets from the target critic V′ (16 passes of 4
   minibatches), and V′ ← 0.2·V′ + 0.8·V.

The episodes themselves (time-outs, resets inside the step, the reward of the last 100
episodes) are kept by `env.step`, gymnasium-style; its pre-reset results are the very numbers of
the differentiable step. Hyperparameters are the reference's for CartPole (configs/cartpole_shac.toml).

    python python/examples/torch_shac.py --out results/torch_shac_cartpole
    shac plot results/torch_shac_cartpole --out curve.png     # the learning curve

Writes <out>/metrics.csv (one row per epoch, the columns `shac plot` reads) and prints the
final episode reward. Needs `pip install "./python[torch]"`.
"""

import argparse
import csv
import os
import time
from collections import deque

import numpy as np
import torch
from torch import nn

import shac
import shac.torch


def mlp(sizes):
    """Linear → ELU → LayerNorm per hidden layer, then a linear output (the reference's)."""
    layers = []
    for a, b in zip(sizes[:-2], sizes[1:-1]):
        layers += [nn.Linear(a, b), nn.ELU(), nn.LayerNorm(b)]
    layers.append(nn.Linear(sizes[-2], sizes[-1]))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Gaussian policy with a state-independent log σ; the environment gets tanh of a sample."""

    def __init__(self, obs_dim, act_dim, hidden=(64, 64), logstd=-1.0):
        super().__init__()
        self.mu = mlp([obs_dim, *hidden, act_dim])
        self.logstd = nn.Parameter(torch.full((act_dim,), logstd))

    def forward(self, obs):
        return torch.tanh(self.mu(obs) + self.logstd.exp() * torch.randn(obs.shape[0], self.logstd.numel(), dtype=obs.dtype))


class RunningMeanStd:
    """The observation normaliser: running mean and variance over every observation seen."""

    def __init__(self, dim):
        self.mean, self.var, self.count = torch.zeros(dim, dtype=torch.float64), torch.ones(dim, dtype=torch.float64), 1e-4

    def update(self, x):
        m, v, n = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta, total = m - self.mean, self.count + n
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count + v * n + delta**2 * self.count * n / total) / total
        self.count = total

    def normalize(self, x, mean, var):
        return ((x - mean) / torch.sqrt(var + 1e-5)).clamp(-5.0, 5.0)


def td_lambda_targets(rewards, next_values, done, gamma, lam):
    """TD(λ) targets per step (the reference's recursion), [h, N]; done[h−1] is all true."""
    h, n = rewards.shape
    targets = torch.zeros_like(rewards)
    a, b, lam_t = torch.zeros(n, dtype=rewards.dtype), torch.zeros(n, dtype=rewards.dtype), torch.ones(n, dtype=rewards.dtype)
    for t in reversed(range(h)):
        d = done[t].to(rewards.dtype)
        lam_t = lam_t * lam * (1 - d) + d
        a = (1 - d) * (lam * gamma * a + gamma * next_values[t] + (1 - lam_t) / (1 - lam) * rewards[t])
        b = gamma * (next_values[t] * d + b * (1 - d)) + rewards[t]
        targets[t] = (1 - lam) * a + lam_t * b
    return targets


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=300_000, help="environment-step budget")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--horizon", type=int, default=32)
    p.add_argument("--out", default="runs/torch_shac_cartpole")
    args = p.parse_args()
    torch.manual_seed(args.seed)
    torch.set_default_dtype(torch.float64)
    torch.set_num_threads(1)  # tiny tensors: one thread is fastest, and leaves the cores to the simulator
    gamma, lam, actor_lr, critic_lr, lr_end = 0.99, 0.95, 1e-2, 1e-3, 1e-5
    critic_iterations, num_batch, target_alpha, grad_norm = 16, 4, 0.2, 1.0
    n, h = args.num_envs, args.horizon
    epochs = args.steps // (n * h)

    env = shac.make("cartpole", num_envs=n, seed=args.seed)
    actor, critic = Actor(env.obs_dim, env.act_dim), mlp([env.obs_dim, 64, 64, 1])
    target_critic = mlp([env.obs_dim, 64, 64, 1])
    target_critic.load_state_dict(critic.state_dict())
    actor_opt = torch.optim.Adam(actor.parameters(), lr=actor_lr, betas=(0.7, 0.95))
    critic_opt = torch.optim.Adam(critic.parameters(), lr=critic_lr, betas=(0.7, 0.95))
    rms = RunningMeanStd(env.obs_dim)

    os.makedirs(args.out, exist_ok=True)
    log = open(os.path.join(args.out, "metrics.csv"), "w", newline="")
    writer = csv.writer(log)
    writer.writerow(["epoch", "env_steps", "wall_seconds", "episode_reward", "actor_loss", "critic_loss", "grad_norm", "policy_sigma"])
    returns, finished = np.zeros(n), deque(maxlen=100)
    env.reset()
    start = time.time()
    for epoch in range(epochs):
        frac = epoch / epochs
        for g, lr in ((actor_opt, actor_lr), (critic_opt, critic_lr)):
            g.param_groups[0]["lr"] = (lr_end - lr) * frac + lr  # linear decay

        # 1-2. The differentiable window and the short-horizon actor loss.
        mean, var = rms.mean.clone(), rms.var.clone()
        state = torch.tensor(env.get_state())
        obs = torch.tensor(env.observations())
        disc, rew_acc = torch.ones(n), torch.zeros(n)
        loss = torch.zeros(())
        obs_buf, rew_buf, done_buf, next_v = [], [], [], []
        for t in range(h):
            rms.update(obs.detach())
            nobs = rms.normalize(obs, mean, var)
            action = actor(nobs)
            next_state, next_obs, reward = shac.torch.step(env, state, action)
            # The environment keeps the episodes: time-outs, terminations, resets.
            _, r_env, terminated, truncated, info = env.step(action.detach().numpy())
            done = terminated | truncated
            returns += r_env
            for i in np.flatnonzero(done):
                finished.append(returns[i])
                returns[i] = 0.0
            done_t, term_t = torch.from_numpy(done), torch.from_numpy(terminated)
            v_next = target_critic(rms.normalize(next_obs, mean, var)).squeeze(-1)
            v_next = torch.where(term_t, torch.zeros(()), v_next)
            rew_acc = rew_acc + disc * reward
            last = t == h - 1
            ends = torch.ones(n, dtype=torch.bool) if last else done_t
            loss = loss - torch.where(ends, rew_acc + gamma * disc * v_next, torch.zeros(())).sum()
            obs_buf.append(nobs.detach())
            rew_buf.append(reward.detach())
            done_buf.append(ends)
            next_v.append(v_next.detach())
            disc = torch.where(done_t, torch.ones(()), disc * gamma)
            rew_acc = torch.where(done_t, torch.zeros(()), rew_acc)
            # Reset environments start fresh (no gradient across an episode's end).
            reset_state = torch.tensor(env.get_state())
            state = torch.where(done_t[:, None], reset_state, next_state)
            obs = torch.where(done_t[:, None], torch.tensor(env.observations()), next_obs)
        loss = loss / (h * n)
        actor_opt.zero_grad()
        loss.backward()
        gnorm = nn.utils.clip_grad_norm_(actor.parameters(), grad_norm)
        actor_opt.step()

        # 3. The critic on TD(λ) targets, then the target critic.
        targets = td_lambda_targets(torch.stack(rew_buf), torch.stack(next_v), torch.stack(done_buf), gamma, lam)
        x, y = torch.cat(obs_buf), targets.reshape(-1)
        for _ in range(critic_iterations):
            perm = torch.randperm(x.shape[0])
            total = 0.0
            for batch in perm.chunk(num_batch):
                c_loss = ((critic(x[batch]).squeeze(-1) - y[batch]) ** 2).mean()
                critic_opt.zero_grad()
                c_loss.backward()
                nn.utils.clip_grad_norm_(critic.parameters(), grad_norm)
                critic_opt.step()
                total += c_loss.item() / num_batch
        with torch.no_grad():
            for tp, cp in zip(target_critic.parameters(), critic.parameters()):
                tp.mul_(target_alpha).add_((1 - target_alpha) * cp)

        ep_reward = float(np.mean(finished)) if finished else ""
        steps = (epoch + 1) * n * h
        sigma = actor.logstd.exp().mean().item()
        writer.writerow([epoch, steps, f"{time.time() - start:.3f}", ep_reward, f"{loss.item():e}", f"{total:e}", f"{gnorm.item():e}", f"{sigma:e}"])
        log.flush()
        if epoch % 10 == 0 or epoch == epochs - 1:
            shown = f"{ep_reward:.1f}" if finished else "–"
            print(f"epoch {epoch:4d}  steps {steps:7d}  episode_reward {shown:>8}  actor_loss {loss.item():9.3f}  critic_loss {total:9.3f}", flush=True)
    log.close()
    print(f"final episode reward {np.mean(finished):.1f} (mean of the last {len(finished)} episodes) after {epochs * n * h} steps, {time.time() - start:.0f} s")


if __name__ == "__main__":
    main()
