"""`shac.Model.from_mjcf` against MuJoCo itself (the `mujoco` package): the mass matrix
(`mj_fullM`, armature included), the bias forces (`qfrc_bias`) and the accelerations (`qacc`
with no actuation and contacts and limits disabled) on every shipped MJCF model, at random
states in MuJoCo's coordinates.

Tolerance 1e-9 relative to the norm (floor 1), as the Rust fixture test: both sides evaluate
exact formulas in double precision (rounding ≈ 1e-14, times κ(H) ≲ 10⁴ for q̈); a wrong term
is of order 1."""

import numpy as np
import pytest

import shac

from conftest import MODELS

mujoco = pytest.importorskip("mujoco")

MJCF = sorted(p for p in MODELS.glob("*.xml") if "<mujoco" in p.read_text())


def random_state(model, rng):
    """qpos with unit quaternions, positions ±1, angles ±1 rad; qvel ~ N(0, 1)."""
    qpos = np.zeros(model.nq)
    for j in range(model.njnt):
        a = model.jnt_qposadr[j]
        kind = model.jnt_type[j]
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            qpos[a : a + 3] = rng.uniform(-1, 1, 3)
            q = rng.normal(size=4)
            qpos[a + 3 : a + 7] = q / np.linalg.norm(q)
        elif kind == mujoco.mjtJoint.mjJNT_BALL:
            q = rng.normal(size=4)
            qpos[a : a + 4] = q / np.linalg.norm(q)
        else:
            qpos[a] = rng.uniform(-1, 1)
    return qpos, rng.normal(size=model.nv)


def close(ours, theirs):
    theirs = np.asarray(theirs)
    return np.linalg.norm(ours - theirs) <= 1e-9 * max(np.linalg.norm(theirs), 1.0)


def test_the_shipped_models_are_found():
    names = {p.name for p in MJCF}
    assert {"ant.xml", "cartpole.xml", "half_cheetah.xml", "hopper.xml", "humanoid.xml"} <= names


@pytest.mark.parametrize("path", MJCF, ids=lambda p: p.name)
def test_dynamics_match_mujoco(path):
    ours = shac.Model.from_mjcf(path)
    model = mujoco.MjModel.from_xml_path(str(path))
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    data = mujoco.MjData(model)
    assert (ours.nq, ours.nv) == (model.nq, model.nv)
    rng = np.random.default_rng(20261215)
    for _ in range(4):
        qpos, qvel = random_state(model, rng)
        data.qpos[:], data.qvel[:] = qpos, qvel
        data.ctrl[:] = 0
        mujoco.mj_forward(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)  # MuJoCo 4: (model, data, dst)
        h = ours.mass_matrix(qpos)
        assert h.shape == (model.nv, model.nv)
        assert close(h, full), f"{path.name}: H differs by {np.abs(h - full).max():e}"
        c = ours.bias_forces(qpos, qvel)
        assert close(c, data.qfrc_bias), f"{path.name}: c differs by {np.abs(c - data.qfrc_bias).max():e}"
        qacc = ours.qacc(qpos, qvel)
        assert close(qacc, data.qacc), f"{path.name}: qacc differs by {np.abs(qacc - data.qacc).max():e}"


def test_bad_files_and_states(tmp_path):
    with pytest.raises(FileNotFoundError, match="no/such/model.xml"):
        shac.Model.from_mjcf("no/such/model.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='twist'/></body></worldbody></mujoco>")
    with pytest.raises(shac.ModelError, match=r"bad.xml.*unknown joint type \"twist\""):
        shac.Model.from_mjcf(bad)
    bad.write_text("<mujoco><worldbody>")
    with pytest.raises(shac.ShacError, match="bad.xml.*not well-formed XML"):
        shac.Model.from_mjcf(bad)
    m = shac.Model.from_mjcf(MODELS / "ant.xml")
    with pytest.raises(ValueError, match=rf"qpos: expected shape \[{m.nq}\]"):
        m.mass_matrix(np.zeros(3))
    qpos = m.qpos0.copy()
    qpos[3:7] = 0
    with pytest.raises(ValueError, match="quaternion"):
        m.mass_matrix(qpos)
    with pytest.raises(ValueError, match=r"qvel\[0\] = NaN is not finite"):
        m.bias_forces(m.qpos0, np.full(m.nv, np.nan))
