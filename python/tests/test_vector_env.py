"""The gymnasium.vector.VectorEnv contract of horde.make_vec: spaces,
dtypes, shapes, SAME_STEP autoreset and final observations, seeding,
zero copy, errors."""

import tracemalloc

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorEnv

import horde

N = 5


def random_actions(env, rng):
    low = np.where(np.isfinite(env.single_action_space.low), env.single_action_space.low, -1)
    high = np.where(np.isfinite(env.single_action_space.high), env.single_action_space.high, 1)
    return rng.uniform(low, high, size=(env.num_envs, len(low))).astype(np.float32)


@pytest.mark.parametrize("task", horde.task_names())
def test_spaces_dtypes_shapes_for_every_task(task):
    env = horde.make_vec(task, N, seed=1)
    assert isinstance(env, VectorEnv)
    assert env.num_envs == N
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    so, sa = env.single_observation_space, env.single_action_space
    assert isinstance(so, gym.spaces.Box) and isinstance(sa, gym.spaces.Box)
    assert so.dtype == np.float32 and sa.dtype == np.float32
    od, ad = so.shape[0], sa.shape[0]
    assert env.observation_space.shape == (N, od)
    assert env.action_space.shape == (N, ad)
    obs, infos = env.reset(seed=3)
    assert isinstance(infos, dict)
    assert obs.shape == (N, od) and obs.dtype == np.float32
    assert so.contains(obs[0])
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs, rew, term, trunc, infos = env.step(random_actions(env, rng))
        assert obs.shape == (N, od) and obs.dtype == np.float32
        assert rew.shape == (N,) and rew.dtype == np.float32
        assert term.shape == (N,) and term.dtype == np.bool_
        assert trunc.shape == (N,) and trunc.dtype == np.bool_
        assert infos["final_obs"].shape == (N, od)
        assert infos["_final_obs"].dtype == np.bool_
        for name in env.reward_terms:
            assert infos[name].shape == (N,) and infos["_" + name].all()
    # the action space's own samples step too
    env.step(env.action_space.sample())
    env.close()
    assert env.closed


def test_f64_physics_and_task_kwargs():
    env = horde.make_vec(
        "hopper", 3, precision="f64", healthy_z_range=(0.5, float("inf")), reset_noise_scale=0.01
    )
    p = env.task_params
    assert p["healthy_z_range"] == [0.5, "inf"] and p["reset_noise_scale"] == 0.01
    assert p == horde.task_params("hopper", healthy_z_range=(0.5, float("inf")), reset_noise_scale=0.01)
    obs, _ = env.reset()
    assert obs.dtype == np.float32 and obs.shape == (3, 11)
    env.step(np.zeros((3, 3), np.float32))
    # f64 physics gives other bits than f32 from the same seed
    e32 = horde.make_vec("hopper", 3, healthy_z_range=(0.5, float("inf")), reset_noise_scale=0.01)
    o32, _ = e32.reset()
    assert np.allclose(o32, env.reset(seed=0)[0], atol=1e-5)


def test_autoreset_same_step_and_final_obs():
    # reacher never terminates: every env truncates at its 50-step limit
    env = horde.make_vec("reacher", 4, seed=2)
    obs, _ = env.reset()
    limit = env.max_episode_steps
    assert limit == 50
    rng = np.random.default_rng(1)
    total = np.zeros(4, np.float32)
    for t in range(1, limit + 1):
        prev = obs.copy()
        obs, rew, term, trunc, infos = env.step(random_actions(env, rng))
        total += rew
        ended = infos["_final_obs"]
        assert (ended == (term | trunc)).all()
        if t < limit:
            assert not ended.any()
            assert np.array_equal(infos["final_obs"], obs)
            assert not infos["_episode"].any() and (infos["episode"]["r"] == 0).all()
        else:
            assert trunc.all() and not term.any() and ended.all()
            assert infos["_final_info"].all() and infos["_episode"].all()
            assert (infos["episode"]["l"] == limit).all()
            np.testing.assert_allclose(infos["episode"]["r"], total, rtol=1e-5)
            assert np.array_equal(infos["final_info"]["episode"]["r"], infos["episode"]["r"])
            # SAME_STEP: obs is already the next episode's first observation,
            # the real last one is in final_obs
            assert not np.array_equal(infos["final_obs"], obs)
            assert not np.array_equal(infos["final_obs"], prev)
    # the next step continues the new episodes
    obs2, *_ , infos = env.step(random_actions(env, rng))
    assert not infos["_final_obs"].any()


def test_terminations_reset_only_their_env():
    env = horde.make_vec("cartpole", 64, seed=0)
    obs, _ = env.reset()
    rng = np.random.default_rng(2)
    seen = 0
    for _ in range(200):
        before = obs.copy()
        obs, rew, term, trunc, infos = env.step(random_actions(env, rng))
        done = term | trunc
        seen += done.sum()
        # final_obs equals obs exactly where no episode ended
        assert np.array_equal(infos["final_obs"][~done], obs[~done])
        if done.any():
            assert np.array_equal(infos["_final_obs"], done)
            assert (infos["episode"]["l"][done] >= 1).all()
            assert (infos["episode"]["l"][~done] == 0).all()
        del before
    assert seen > 64  # random cartpole episodes are short


def rollout(env, seed, steps, actions_seed=0):
    out = [env.reset(seed=seed)[0].copy()]
    rng = np.random.default_rng(actions_seed)
    for _ in range(steps):
        o, r, te, tr, i = env.step(random_actions(env, rng))
        out += [o.copy(), r.copy(), te.copy(), tr.copy(), i["final_obs"].copy()]
    return out


def same(a, b):
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


def test_same_seed_same_arrays_whatever_the_threads():
    a = rollout(horde.make_vec("cartpole", 37, threads=1), 7, 120)
    b = rollout(horde.make_vec("cartpole", 37, threads=2), 7, 120)
    c = rollout(horde.make_vec("cartpole", 37), 7, 120)
    assert same(a, b) and same(a, c)
    d = rollout(horde.make_vec("cartpole", 37), 8, 120)
    assert not np.array_equal(a[0], d[0])
    h1 = rollout(horde.make_vec("half_cheetah", 20, threads=1), 1, 10)
    h2 = rollout(horde.make_vec("half_cheetah", 20, threads=2), 1, 10)
    assert same(h1, h2)


def test_reset_seeding_sequence():
    env = horde.make_vec("inverted_pendulum", 9, seed=4)
    first = env.reset()[0].copy()  # repeats make_vec's seed
    assert np.array_equal(first, horde.make_vec("inverted_pendulum", 9, seed=4).reset(seed=4)[0])
    second = env.reset()[0].copy()  # fresh states
    assert not np.array_equal(first, second)
    again = horde.make_vec("inverted_pendulum", 9, seed=4)
    again.reset()
    assert np.array_equal(again.reset()[0], second)
    assert np.array_equal(env.reset(seed=4)[0], first)
    # env i's first state does not depend on num_envs
    big = horde.make_vec("inverted_pendulum", 40).reset(seed=4)[0]
    assert np.array_equal(big[:9], first)


def test_reset_with_a_seed_per_env():
    seeds = [11, 3, None, 11, 250]
    env = horde.make_vec("hopper", 5)
    obs = env.reset(seed=seeds)[0].copy()
    for i, s in enumerate(seeds):
        if s is not None:
            one = horde.make_vec("hopper", 1).reset(seed=s)[0]
            assert np.array_equal(obs[i], one[0]), i
    assert np.array_equal(obs[0], obs[3])  # same seed, same state
    assert not np.array_equal(obs[0], obs[1])
    # the same calls give the same arrays
    again = horde.make_vec("hopper", 5)
    assert np.array_equal(again.reset(seed=seeds)[0], obs)
    # a seed list with every seed equals a full reset per env
    full = horde.make_vec("hopper", 5).reset(seed=[7, 8, 9, 10, 11])[0]
    for i in range(5):
        assert np.array_equal(full[i], horde.make_vec("hopper", 1).reset(seed=7 + i)[0][0])


def test_reset_mask_resets_only_its_envs():
    n, mask = 20, np.zeros(20, bool)
    mask[[0, 5, 16, 19]] = True

    def started():
        env = horde.make_vec("half_cheetah", n, seed=2)
        rng = np.random.default_rng(1)
        for _ in range(15):
            env.step(random_actions(env, rng))
        return env

    a, b = started(), started()
    before = [x.copy() for x in b.step(np.zeros((n, 6), np.float32))[:4]]
    a.step(np.zeros((n, 6), np.float32))
    obs, infos = b.reset(seed=9, options={"reset_mask": mask})
    assert infos == {}
    keep = ~mask
    assert np.array_equal(obs[keep], before[0][keep])
    assert np.array_equal(b._reward[keep], before[1][keep])
    assert not b._terminated[mask].any() and not b._truncated[mask].any()
    assert (b._infos["episode"]["l"][mask] == 0).all()
    # masked envs start as a full reset with the same seed starts them
    full = horde.make_vec("half_cheetah", n).reset(seed=9)[0]
    assert np.array_equal(obs[mask], full[mask])
    # the others go on bit for bit
    rng = np.random.default_rng(3)
    for _ in range(30):
        act = random_actions(a, rng)
        oa, ra = a.step(act)[:2]
        ob, rb = b.step(act)[:2]
        assert np.array_equal(oa[keep], ob[keep]) and np.array_equal(ra[keep], rb[keep])
    # an unseeded masked reset draws fresh states for those envs only
    c = started()
    o1 = c.reset(options={"reset_mask": mask})[0].copy()
    d = started()
    assert np.array_equal(d.reset(options={"reset_mask": mask})[0], o1)


def test_zero_copy_views_and_no_allocation_per_step():
    env = horde.make_vec("cartpole", 4096)
    obs, _ = env.reset(seed=0)
    actions = [random_actions(env, np.random.default_rng(k)) for k in range(8)]
    o1, r1, te1, tr1, i1 = env.step(actions[0])
    addr = {k: v.__array_interface__["data"][0] for k, v in
            [("obs", o1), ("rew", r1), ("term", te1), ("trunc", tr1), ("final", i1["final_obs"])]}
    assert o1 is obs
    assert not o1.flags.writeable and not r1.flags.writeable
    assert o1.base is not None  # a view of Rust's buffer, not an own copy
    for k in range(1, 8):
        o, r, te, tr, i = env.step(actions[k])
        assert o is o1 and r is r1 and te is te1 and tr is tr1 and i is i1
        assert o.__array_interface__["data"][0] == addr["obs"]
        assert i["final_obs"].__array_interface__["data"][0] == addr["final"]
    tracemalloc.start()
    base, _ = tracemalloc.get_traced_memory()
    tracemalloc.reset_peak()
    for k in range(400):
        env.step(actions[k % 8])
    cur, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # one obs array alone is 4096 * 5 * 4 = 80 KB: nothing of that size is
    # allocated, nor anything that grows with the steps
    assert peak - base < 2048, (base, cur, peak)
    assert cur - base < 1024, (base, cur, peak)
    # float64 and non-contiguous actions are read too (copied on the Rust side)
    env.step(actions[0].astype(np.float64))
    env.step(np.asfortranarray(np.repeat(actions[0], 2, axis=1))[:, :1])


def test_state_access():
    env = horde.make_vec("inverted_pendulum", 3)
    env.reset(seed=0)
    q, v = env.get_state(1)
    assert q.shape == (2,) and v.shape == (2,)
    env.set_state(2, q, v)
    assert np.array_equal(env.get_state(2)[0], q)
    obs = env.step(np.zeros((3, 1), np.float32))[0]
    assert np.array_equal(obs[1], obs[2])
    with pytest.raises(ValueError, match="out of range"):
        env.get_state(3)
    with pytest.raises(ValueError, match="qpos"):
        env.set_state(0, [0.0], v)


def test_errors_are_python_exceptions_with_hordes_message():
    with pytest.raises(ValueError, match='unknown task "nope"'):
        horde.make_vec("nope", 2)
    with pytest.raises(ValueError, match="num_envs must be at least 1, got 0"):
        horde.make_vec("cartpole", 0)
    with pytest.raises(ValueError, match="num_envs must be at least 1, got -3"):
        horde.make_vec("cartpole", -3)
    with pytest.raises(TypeError):
        horde.make_vec("cartpole", "8")
    with pytest.raises(ValueError, match="precision"):
        horde.make_vec("cartpole", 2, precision="f16")
    with pytest.raises(ValueError, match="threads must be at least 1"):
        horde.make_vec("cartpole", 2, threads=0)
    with pytest.raises(ValueError, match="seed"):
        horde.make_vec("cartpole", 2, seed=-1)
    with pytest.raises(ValueError, match="no parameters"):
        horde.make_vec("cartpole", 2, reset_noise_scale=0.1)
    with pytest.raises(ValueError, match="reset_noise_scale"):
        horde.make_vec("inverted_pendulum", 2, reset_noise_scale=-1.0)
    with pytest.raises(ValueError, match="healthy_rewrd"):
        horde.make_vec("hopper", 2, healthy_rewrd=1.0)
    with pytest.raises(TypeError):
        horde.make_vec("hopper", 2, healthy_reward=object())
    env = horde.make_vec("cartpole", 4)
    env.reset()
    with pytest.raises(ValueError, match=r"actions must have shape \[4, 1\], got \[4\]"):
        env.step(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match=r"got \[3, 1\]"):
        env.step(np.zeros((3, 1)))
    with pytest.raises(ValueError):
        env.step([["a"]] * 4)
    with pytest.raises(TypeError, match="seed must be an int"):
        env.reset(seed="7")
    with pytest.raises(TypeError, match="ints or None"):
        env.reset(seed=[1, 2, 3.5, 4])
    with pytest.raises(ValueError, match="one seed per env: expected 4, got 3"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="seed must be >= 0"):
        env.reset(seed=[1, 2, -3, 4])
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"reset_mask": np.ones(4, bool), "other": 1})
    with pytest.raises(TypeError, match="dtype bool"):
        env.reset(options={"reset_mask": np.ones(4)})
    with pytest.raises(TypeError, match="dtype bool"):
        env.reset(options={"reset_mask": [True] * 4})
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.reset(options={"reset_mask": np.ones(5, bool)})
    with pytest.raises(ValueError, match="resets no env"):
        env.reset(options={"reset_mask": np.zeros(4, bool)})
    env.step(np.zeros((4, 1)))  # still usable after the errors
    env.close()
    with pytest.raises(ValueError, match="closed"):
        env.step(np.zeros((4, 1)))
