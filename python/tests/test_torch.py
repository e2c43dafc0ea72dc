"""`shac.torch.step` under PyTorch's own checker, `torch.autograd.gradcheck`: an independent
client of the Rust adjoints. It compares the backward (the Rust VJP, one call per output
coordinate) with central finite differences along every input coordinate, over a batch of
environments (so the cross-environment blocks must be zero too), in float64.

The step is piecewise smooth: contacts switch regime, joint limits engage, actions clip. As the
Rust property tests do (`shac_oracles::check::smooth_direction`), a case is kept only if every
finite-difference stencil of the checker stays in one smooth piece: the step's kink signature
(`Env.kink_signatures`: clip sides, and per substep the contact regimes and joint-limit sides)
is the same at x ± t·eps·e_j for t ∈ {½, 1, 2} and every coordinate j. Cases that cross are
redrawn (and counted; the test fails if most of them cross)."""

import numpy as np
import pytest

import shac

torch = pytest.importorskip("torch")
import shac.torch  # noqa: E402

EPS = 1e-6  # gradcheck's default step


def random_case(env, rng, warmup):
    """States reached by rolling `env` (randomised starts) for a random 0..warmup steps of
    random actions — standing, walking, falling, in and out of contact — with velocities
    jittered by ±0.1; actions U(−0.95, 0.95), inside the clip."""
    env.reset()
    for _ in range(rng.integers(0, warmup + 1)):
        env.step(rng.uniform(-1, 1, (env.num_envs, env.act_dim)))
    s = env.get_state()
    a = rng.uniform(-0.95, 0.95, (env.num_envs, env.act_dim))
    return s, a


def stencils_smooth(env, s, a):
    """Whether every coordinate's stencil x ± t·EPS·e_j keeps the kink signature of x."""
    base = env.kink_signatures(s, a)
    if any(sig is None for sig in base):
        return False
    for which, x in (("s", s), ("a", a)):
        for j in range(x.shape[1]):
            for t in (0.5, 1.0, 2.0, -0.5, -1.0, -2.0):
                xt = x.copy()
                xt[:, j] += t * EPS * max(1.0, np.abs(x[:, j]).max())
                sig = env.kink_signatures(xt, a) if which == "s" else env.kink_signatures(s, xt)
                if sig != base:
                    return False
    return True


def active_kinks(env, s, a):
    """Whether any contact is active or limit engaged (a signature entry past the clip sides)."""
    return any(any(v != 0 for v in sig[env.act_dim :]) for sig in env.kink_signatures(s, a))


CASES = [
    # task, environments per batch, cases, warm-up steps
    ("cartpole", 3, 4, 60),
    ("hopper", 2, 3, 40),
    ("ant", 2, 3, 40),
    ("snu_humanoid", 2, 2, 20),
]


@pytest.mark.parametrize("task,num_envs,cases,warmup", CASES, ids=[c[0] for c in CASES])
def test_gradcheck(task, num_envs, cases, warmup):
    env = shac.make(task, num_envs=num_envs, seed=17)
    rng = np.random.default_rng(1000 + len(task))
    checked, rejected, with_kinks = 0, 0, 0
    while checked < cases:
        s, a = random_case(env, rng, warmup)
        if not stencils_smooth(env, s, a):
            rejected += 1
            assert rejected <= 3 * cases, f"{task}: {rejected} cases crossed a kink, only {checked} checked"
            continue
        with_kinks += active_kinks(env, s, a)
        state = torch.tensor(s, dtype=torch.float64, requires_grad=True)
        action = torch.tensor(a, dtype=torch.float64, requires_grad=True)
        assert torch.autograd.gradcheck(lambda x, u: shac.torch.step(env, x, u), (state, action), eps=EPS, atol=1e-5, rtol=1e-3)
        checked += 1
    if task != "cartpole":
        assert with_kinks > 0, f"{task}: no case had an active contact or limit"


def test_outputs_and_backward_match_the_numpy_calls():
    env = shac.make("hopper", num_envs=4, seed=2)
    rng = np.random.default_rng(5)
    s, a = random_case(env, rng, 30)
    state = torch.tensor(s, requires_grad=True)
    action = torch.tensor(a, requires_grad=True)
    next_state, obs, reward = shac.torch.step(env, state, action)
    assert next_state.dtype == obs.dtype == reward.dtype == torch.float64
    assert next_state.shape == (4, env.state_dim) and obs.shape == (4, env.obs_dim) and reward.shape == (4,)
    n, o, r = env.step_pure(s, a)
    assert np.array_equal(next_state.detach().numpy(), n) and np.array_equal(reward.detach().numpy(), r)
    w = rng.normal(size=(4, env.obs_dim))
    (reward.sum() + (obs * torch.tensor(w)).sum()).backward()
    sb, ab = env.step_pure_vjp(s, a, np.zeros_like(n), w, np.ones(4))
    assert np.array_equal(state.grad.numpy(), sb) and np.array_equal(action.grad.numpy(), ab)


def test_single_environment_and_chained_steps():
    """1-D inputs are one environment; gradients flow through a chain of steps (as SHAC's
    window backpropagates)."""
    env = shac.make("cartpole", num_envs=1, seed=0)
    s0 = torch.tensor(env.get_state()[0], requires_grad=True)
    actions = torch.zeros(5, env.act_dim, dtype=torch.float64, requires_grad=True)
    s, total = s0, 0.0
    for t in range(5):
        s, _, r = shac.torch.step(env, s, actions[t])
        assert r.dim() == 0
        total = total + r
    total.backward()
    assert s0.grad.shape == (env.state_dim,) and torch.isfinite(actions.grad).all()


def test_bad_input():
    env = shac.make("ant", num_envs=2)
    s = torch.tensor(env.get_state())
    with pytest.raises(ValueError, match=r"action: expected shape \[2, 8\]"):
        shac.torch.step(env, s, torch.zeros(2, 3, dtype=torch.float64))
    with pytest.raises(ValueError, match="is not finite"):
        shac.torch.step(env, s, torch.full((2, 8), float("nan"), dtype=torch.float64))
    with pytest.raises(ValueError, match="must be torch tensors"):
        shac.torch.step(env, env.get_state(), torch.zeros(2, 8))
