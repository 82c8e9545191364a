"""horde.train against `horde train --json`, and load_policy on the
checkpoint it saves."""

import numpy as np
import pytest
import safetensors.numpy

import horde

SMALL = {"task": "cartpole", "num_envs": 16, "num_steps": 32, "total_steps": 16 * 32 * 3, "seed": 5}


def cli_args(cfg):
    args = []
    for k, v in cfg.items():
        args += ["--" + k.replace("_", "-"), v]
    return args


def deterministic(m):
    m = dict(m)
    del m["timing"]
    return m


def test_train_matches_the_cli_bit_for_bit(horde_cli, tmp_path):
    out = tmp_path / "m.json"
    horde_cli("train", *cli_args(SMALL), "--json", out, "--quiet", json_out=False)
    import json

    cli = json.loads(out.read_text())
    py = horde.train(SMALL)
    assert py["final_params_sha256"] == cli["final_params_sha256"]
    assert deterministic(py) == deterministic(cli)
    assert py["config"] == {**horde.default_config(), **SMALL}
    assert py["timing"]["threads"] >= 1 and py["timing"]["env_steps_per_sec"] > 0
    # the thread count does not change a bit
    assert horde.train(SMALL, threads=1)["final_params_sha256"] == cli["final_params_sha256"]


def test_train_from_a_toml_file_with_task_params(horde_cli, tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text(
        'task = "inverted_pendulum"\nnum_envs = 8\nnum_steps = 16\ntotal_steps = 256\n'
        "[task_params]\nreset_noise_scale = 0.05\n"
    )
    out = tmp_path / "m.json"
    horde_cli("train", "--config", toml, "--json", out, "--quiet", json_out=False)
    import json

    cli = json.loads(out.read_text())
    py = horde.train(str(toml))
    assert deterministic(py) == deterministic(cli)
    d = horde.train({"task": "inverted_pendulum", "num_envs": 8, "num_steps": 16,
                     "total_steps": 256, "task_params": {"reset_noise_scale": 0.05}})
    assert d["final_params_sha256"] == cli["final_params_sha256"]


def test_callback_sees_every_iteration_and_can_stop():
    seen = []
    m = horde.train(SMALL, callback=seen.append)
    assert [r["iteration"] for r in seen] == [1, 2, 3]
    assert seen == m["iterations"]
    assert "losses/policy_loss" in seen[0] and "charts/episode_return" in seen[0]
    stopped = horde.train(SMALL, callback=lambda rec: rec["iteration"] < 2)
    assert stopped["interrupted_after"] == 2 and len(stopped["iterations"]) == 2
    with pytest.raises(ZeroDivisionError):
        horde.train(SMALL, callback=lambda rec: 1 / 0)


def test_load_policy_weights_and_deterministic_act(tmp_path):
    ckpt = tmp_path / "p.safetensors"
    cfg = {**SMALL, "norm_obs": True}
    m = horde.train(cfg, save=ckpt)
    pol = horde.load_policy(ckpt)
    assert pol.config == m["config"]
    raw = safetensors.numpy.load_file(str(ckpt))
    for name, w in pol.weights.items():
        assert np.array_equal(raw[name], w), name
    assert pol.weights["actor.l1.weight"].shape == (pol.obs_dim, cfg.get("hidden", horde.default_config()["hidden"]))
    env = horde.make_vec("cartpole", 300, seed=1)
    obs, _ = env.reset()
    a = pol.act(obs)
    assert a.shape == (300, 1) and a.dtype == np.float32
    assert np.array_equal(a, pol.act(obs.copy()))
    assert np.array_equal(a[7], pol.act(obs[7]))
    np.testing.assert_allclose(a, pol.act_numpy(obs), rtol=1e-4, atol=1e-5)
    # the policy drives the envs
    env.step(a)


def test_train_errors():
    with pytest.raises(ValueError, match="nope"):
        horde.train({"nope": 1})
    with pytest.raises(ValueError, match="num_envs"):
        horde.train({"num_envs": 0})
    with pytest.raises(ValueError, match="num_minibatches"):
        horde.train({"num_envs": 3, "num_steps": 5, "num_minibatches": 4})
    with pytest.raises(ValueError, match="unknown task"):
        horde.train({"task": "nope"})
    with pytest.raises(FileNotFoundError):
        horde.train("/nonexistent/config.toml")
    with pytest.raises(TypeError):
        horde.train(3.5)
    with pytest.raises(FileNotFoundError):
        horde.load_policy("/nonexistent/p.safetensors")


def test_corrupt_checkpoint_is_a_value_error(tmp_path):
    ckpt = tmp_path / "p.safetensors"
    horde.train({**SMALL, "total_steps": 512}, save=ckpt)
    data = bytearray(ckpt.read_bytes())
    data[-3] ^= 0xFF
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="corrupt checkpoint"):
        horde.load_policy(bad)
    (tmp_path / "junk").write_text("not a checkpoint")
    with pytest.raises(ValueError):
        horde.load_policy(tmp_path / "junk")
