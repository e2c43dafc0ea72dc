"""Python against the `shac` command line, bit for bit: `shac.make("ant").step` against
`shac probe rollout` (the same batch, seed and actions), and `shac.train` against `shac train`
(the same run folder contents)."""

import csv
import json

import numpy as np
import pytest

import shac

from conftest import run_cli


def test_ant_rollout_matches_the_cli_bit_for_bit(cli):
    """Two Ant environments, seed 3, 1001 steps of random actions in [−1.2, 1.2] (so the clip
    is exercised): every observation, reward, flag and pre-reset observation agrees exactly,
    through at least one reset inside the step (the time-out at step 1000)."""
    n, steps = 2, 1001
    env = shac.make("ant", num_envs=n, seed=3)
    rng = np.random.default_rng(11)
    actions = rng.uniform(-1.2, 1.2, (steps, n, env.act_dim))
    request = {"env": "ant", "num_envs": n, "seed": 3, "actions": actions.tolist()}
    done = run_cli(cli, "probe", "rollout", stdin=json.dumps(request))
    assert done.returncode == 0, done.stderr
    expected = json.loads(done.stdout)
    np.testing.assert_array_equal(env.reset(), expected["reset_obs"])
    resets = 0
    for t in range(steps):
        obs, reward, terminated, truncated, info = env.step(actions[t])
        e = expected["steps"][t]
        assert obs.tobytes() == np.array(e["obs"]).tobytes(), f"step {t}: obs"
        assert reward.tobytes() == np.array(e["rewards"]).tobytes(), f"step {t}: reward"
        assert terminated.tolist() == e["terminated"] and truncated.tolist() == e["truncated"], f"step {t}"
        assert info["final_obs"].tobytes() == np.array(e["final_obs"]).tobytes(), f"step {t}: final_obs"
        resets += int(np.sum(terminated | truncated))
    assert resets >= n


def test_cli_rollout_rejects_bad_input(cli):
    done = run_cli(cli, "probe", "rollout", stdin=json.dumps({"env": "ant", "num_envs": 1, "seed": 0, "actions": [[[0.0]]]}))
    assert done.returncode == 2 and "expected 1 rows of 8 numbers" in done.stderr


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_train_matches_the_cli(cli, tmp_path):
    """`shac.train` runs the CLI's trainer: the same metrics (bar the wall-clock columns), the
    same resolved config, a checkpoint; it returns the last metrics row."""
    py_out, cli_out = tmp_path / "py", tmp_path / "cli"
    row = shac.train(env="cartpole", algo="shac", seed=4, epochs=3, out=py_out, progress=False, actor_hidden=[16, 16])
    done = run_cli(cli, "train", "--env", "cartpole", "--algo", "shac", "--seed", "4", "--epochs", "3", "--set", "actor_hidden=[16, 16]", "--out", str(cli_out), "--quiet")
    assert done.returncode == 0, done.stderr
    for name in ("config.toml", "checkpoint.json", "learning_curve.png", "log.jsonl"):
        assert (py_out / name).is_file()
    assert (py_out / "config.toml").read_text() == (cli_out / "config.toml").read_text()
    ours, theirs = read_csv(py_out / "metrics.csv"), read_csv(cli_out / "metrics.csv")
    assert len(ours) == len(theirs) == 3
    for a, b in zip(ours, theirs):
        a.pop("wall_seconds"), b.pop("wall_seconds")
        assert a == b
    assert row["epoch"] == 2 and row["env_steps"] == 3 * 64 * 32
    assert row["actor_loss"] == float(ours[-1]["actor_loss"])
    # A second run into the same folder is refused, as by the CLI.
    with pytest.raises(FileExistsError, match="already holds a run"):
        shac.train(env="cartpole", epochs=1, out=py_out, progress=False)


def test_train_bad_input(tmp_path):
    with pytest.raises(ValueError, match="unknown algo"):
        shac.train(env="cartpole", algo="ppo", out=tmp_path / "a")
    with pytest.raises(ValueError, match=r"unknown task \"walker\""):
        shac.train(env="walker", out=tmp_path / "b")
    with pytest.raises(ValueError, match="config key `gamma`"):
        shac.train(env="cartpole", out=tmp_path / "c", gamma=2.0)
    with pytest.raises(FileNotFoundError, match="no/such.toml"):
        shac.train(config="no/such.toml", out=tmp_path / "d")
    assert not (tmp_path / "a").exists() and not (tmp_path / "c").exists()
