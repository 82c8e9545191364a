"""Random-policy episodes of horde.make_vec driven from Python against
`horde env rollout --policy random` (the same envs, other random numbers:
the statistics must agree within their standard errors; the seeds are
fixed, so the check gives the same answer on every run)."""

import numpy as np
import pytest

import horde


def python_rollout(task, num_envs, episodes, seed):
    env = horde.make_vec(task, num_envs, seed=seed)
    env.reset()
    lo, hi = env.single_action_space.low, env.single_action_space.high
    lo = np.where(np.isfinite(lo), lo, -1.0)
    hi = np.where(np.isfinite(hi), hi, 1.0)
    rng = np.random.default_rng(seed)
    full = (episodes - 1) // num_envs
    rem = episodes - full * num_envs
    quota = np.full(num_envs, full) + (np.arange(num_envs) < rem)
    count = np.zeros(num_envs, int)
    lengths, returns = [], []
    actions = np.empty((num_envs, len(lo)), np.float32)
    while len(lengths) < episodes:
        actions[...] = rng.uniform(lo, hi, size=actions.shape)
        _, _, term, trunc, infos = env.step(actions)
        for i in np.flatnonzero((term | trunc) & (count < quota)):
            count[i] += 1
            lengths.append(int(infos["episode"]["l"][i]))
            returns.append(float(infos["episode"]["r"][i]))
    return np.array(lengths, float), np.array(returns)


@pytest.mark.parametrize("task", ["cartpole", "inverted_pendulum", "hopper"])
def test_random_policy_episode_lengths_match_the_cli(task, horde_cli):
    n, episodes = 256, 1000
    cli = horde_cli("env", "rollout", "--task", task, "--policy", "random",
                    "--episodes", episodes, "--num-envs", n, "--seed", 0, "--json")
    lengths, returns = python_rollout(task, n, episodes, seed=1)
    assert cli["episodes"] == len(lengths) == episodes
    se = np.sqrt(lengths.var() / episodes + cli["std_length"] ** 2 / episodes)
    assert abs(lengths.mean() - cli["mean_length"]) < 4 * se, (lengths.mean(), cli)
    assert abs(lengths.std() - cli["std_length"]) < 0.15 * cli["std_length"] + 0.5, (lengths.std(), cli)
    se_r = np.sqrt(returns.var() / episodes + cli["std_return"] ** 2 / episodes)
    assert abs(returns.mean() - cli["mean_return"]) < 4 * se_r + 1e-9, (returns.mean(), cli)
