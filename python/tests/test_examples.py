"""The examples in examples/python/ run (briefly)."""

import subprocess
import sys

import pytest


def run(root, script, *args):
    out = subprocess.run([sys.executable, str(root / "examples" / "python" / script), *args],
                         check=True, capture_output=True, text=True, timeout=600)
    return out.stdout


def test_ppo_cartpole_example_runs(root):
    out = run(root, "ppo_cartpole.py", "--total-timesteps", "16384", "--seed", "1")
    assert "iter   2/2" in out and "eval: mean return" in out


def test_compare_gymnasium_example_runs(root):
    pytest.importorskip("mujoco", reason="the comparison needs gymnasium[mujoco]")
    out = run(root, "compare_gymnasium.py", "--steps", "50", "--tasks", "inverted_pendulum,hopper,walker2d")
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (["inverted_pendulum"], ["hopper"], ["walker2d"])]
    assert len(rows) == 3, out
    for task, steps, obs_err, rew_err, agree, *_ in rows:
        # float32 observations and rewards: round-off of about 1e-7
        assert float(obs_err) < 1e-6 and float(rew_err) < 1e-6, out
        assert agree == f"{steps}/{steps}", out
