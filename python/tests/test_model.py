"""horde.Model / horde.Data: the raw engine."""

import numpy as np
import pytest

import horde


def test_model_sizes_match_the_cli(root, horde_cli):
    for name in ["cartpole", "hopper", "ant"]:
        path = root / "assets" / "models" / f"{name}.xml"
        m = horde.Model(path)
        info = horde_cli("model", "info", path, "--json")
        assert (m.nq, m.nv, m.nu, m.nbody) == (info["nq"], info["nv"], info["nu"], info["nbody"])
        assert m.timestep == info["timestep"]
        assert np.array_equal(m.qpos0, info["qpos0"])
        assert m.actuator_ctrlrange.shape == (m.nu, 2)
        assert m.unsupported is None


def test_data_steps_batched_worlds_deterministically(root):
    m = horde.Model(root / "assets" / "models" / "cartpole.xml")
    n = 37
    d = horde.Data(m, n)
    assert d.qpos.shape == (n, m.nq) and d.qvel.shape == (n, m.nv) and d.ctrl.shape == (n, m.nu)
    assert d.qpos.dtype == np.float64
    assert np.array_equal(d.qpos, np.tile(m.qpos0, (n, 1)))
    rng = np.random.default_rng(0)
    q0 = d.qpos + rng.uniform(-0.1, 0.1, d.qpos.shape)
    v0 = rng.normal(0, 0.1, d.qvel.shape)
    c0 = rng.uniform(-1, 1, d.ctrl.shape)
    ptr = d.qpos.__array_interface__["data"][0]
    d.qpos, d.qvel, d.ctrl = q0, v0, c0
    assert d.qpos.__array_interface__["data"][0] == ptr  # assignment copies in
    assert d.step(10) == 0
    np.testing.assert_allclose(d.time, 10 * m.timestep)
    assert not np.allclose(d.qpos, q0)
    after = d.qpos.copy()
    # the same again, and world 5 alone, give the same bits (lanes are independent)
    e = horde.Data(m, n, threads=1)
    e.qpos, e.qvel, e.ctrl = q0, v0, c0
    e.step(10)
    assert np.array_equal(e.qpos, after)
    one = horde.Data(m, 1)
    one.qpos, one.qvel, one.ctrl = q0[5:6], v0[5:6], c0[5:6]
    one.step(10)
    assert np.array_equal(one.qpos[0], after[5])
    # f64 lanes agree to f32 accuracy
    f = horde.Data(m, n, precision="f64")
    f.qpos, f.qvel, f.ctrl = q0, v0, c0
    f.step(10)
    np.testing.assert_allclose(f.qpos, after, atol=1e-4)
    d.reset()
    assert np.array_equal(d.qpos, np.tile(m.qpos0, (n, 1))) and (d.time == 0).all()


def test_model_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        horde.Model(tmp_path / "missing.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='nope'/></body></worldbody></mujoco>")
    with pytest.raises(ValueError, match="bad.xml"):
        horde.Model(bad)
    with pytest.raises(TypeError):
        horde.Model(3)
    m = horde.Model.from_xml("<mujoco><worldbody><body><joint type='hinge'/><geom size='0.1'/></body></worldbody></mujoco>")
    assert m.nq == 1
    with pytest.raises(ValueError, match="nworld"):
        horde.Data(m, 0)
    with pytest.raises(TypeError):
        horde.Data("model", 1)
    with pytest.raises(ValueError):
        horde.Data(m, 2).step(-1)
