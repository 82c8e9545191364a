"""Generates tests/data/jax_streams/jax_streams.json: the random numbers the
JAX/MJX reference (shared/reference/ppo_mjx_ref.py) draws, so that horde can
prove that its seed S draws the very same ones: the same initial network, the
same reset states, the same action noise and the same minibatch shuffles.

The fixture holds
  * `keys`: for a few seeds, `jax.random.PRNGKey`, `split` (2 and 3 ways),
    `fold_in`, 32-bit `bits`, f32 `uniform` and f32 `normal` draws;
  * `normal_grid`: `sqrt(2) * erf_inv(u)` for a spread of the 2^23 values `u`
    that `jax.random.normal` can feed it (indexed by the 23 random mantissa bits);
  * `permutation`: `jax.random.permutation` for several sizes;
  * `flax_init`: seed 0's initial parameters as the reference's `build` makes
    them (`model.init(mk, ...)`), the flax fold-in constant of each Dense
    kernel, and its key chain (mk, rk, eval key);
  * `first_iteration`: seed 0's first iteration at the defaults: the reset
    states, the first action noise, the observations of the first 16 steps,
    the done flags of all 128 steps and the iteration's loss statistics.

Run it with the reference's virtual environment (JAX, flax, optax, MJX):

    python tools/gen_jax_streams.py --reference ../shared/reference \
        --out tests/data/jax_streams/jax_streams.json

It imports the reference module and calls JAX; nothing of either is copied
into horde. Deterministic (JAX on CPU).
"""
import argparse
import hashlib
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--reference", default=str(Path(__file__).resolve().parents[1] / "../shared/reference"))
    p.add_argument("--out", default="tests/data/jax_streams/jax_streams.json")
    cli = p.parse_args()
    sys.path.insert(0, str(Path(cli.reference).resolve()))
    sys.argv = [sys.argv[0]]  # the reference parses its own defaults

    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax import lax
    import ppo_mjx_ref as ref

    assert jax.config.jax_threefry_partitionable, "the fixture assumes partitionable threefry (JAX's default)"
    u32 = lambda x: [int(v) for v in np.asarray(x, dtype=np.uint32).ravel()]  # noqa: E731
    fbits = lambda x: u32(np.asarray(x, dtype=np.float32).view(np.uint32))  # noqa: E731
    flist = lambda x: [float(np.format_float_positional(v, unique=True, trim="0"))  # noqa: E731
                       for v in np.asarray(x, dtype=np.float32).ravel()]

    # ---- keys and draws ----
    keys = []
    for seed in [0, 1, 42, 2025]:
        k = jax.random.PRNGKey(seed)
        keys.append(dict(
            seed=seed,
            key=u32(k),
            split2=u32(jax.random.split(k)),
            split3=u32(jax.random.split(k, 3)),
            fold_in_7=u32(jax.random.fold_in(k, 7)),
            fold_in_3000000000=u32(jax.random.fold_in(k, np.uint32(3_000_000_000))),
            bits32=u32(jax.random.bits(k, (8,), jnp.uint32)),
            uniform_bits=fbits(jax.random.uniform(k, (8,), jnp.float32, -0.05, 0.05)),
            normal_bits=fbits(jax.random.normal(k, (16,), jnp.float32)),
        ))

    # ---- sqrt(2) erf_inv(u) on the values jax.random.normal can produce ----
    lo = np.nextafter(np.float32(-1.0), np.float32(0.0), dtype=np.float32)
    hi = np.float32(1.0)

    @jax.jit
    def normal_from_mantissa(m):
        fb = lax.bitwise_or(m, jnp.uint32(0x3F800000))
        floats = lax.bitcast_convert_type(fb, jnp.float32) - jnp.float32(1.0)
        u = lax.max(lo, floats * (hi - lo) + lo)
        return jnp.float32(np.sqrt(2)) * lax.erf_inv(u)

    top = (1 << 23) - 1
    mant = sorted(set(list(range(64)) + list(range(top - 63, top + 1))
                      + [int(v) for v in np.linspace(0, top, 4096).round()]))
    grid = normal_from_mantissa(jnp.asarray(mant, dtype=jnp.uint32))

    # ---- permutations ----
    pk = jax.random.PRNGKey(3)
    perms = []
    for n in [1, 2, 10, 1000, 8192]:
        perms.append(dict(n=n, perm=[int(v) for v in np.asarray(jax.random.permutation(pk, n))]))
    big = np.asarray(jax.random.permutation(pk, 32768), dtype=np.uint32)
    perms.append(dict(n=32768, sha256_u32le=hashlib.sha256(big.astype("<u4").tobytes()).hexdigest(),
                      head=[int(v) for v in big[:16]]))

    # ---- the reference's key chain and initial network (seed 0) ----
    args = ref.parse_args()
    seed = 0
    key, eval_key = jax.random.split(jax.random.PRNGKey(seed))
    _, mk, rk = jax.random.split(key, 3)
    params = ref.ActorCritic(args.hidden_dim).init(mk, jnp.zeros((1, ref.OBS_DIM)))["params"]

    def sha1_fold(*xs):
        m = hashlib.sha1()
        for x in xs:
            m.update(x.encode() if isinstance(x, str) else x.to_bytes((x.bit_length() + 7) // 8, "big"))
        return int.from_bytes(m.digest()[:4], "big")

    dense = {}
    for i in range(6):
        name = f"Dense_{i}"
        kern = params[name]["kernel"]
        # Check that the kernel's key is the one documented: fold_in(mk, sha1(name, 1)).
        scale = [np.sqrt(2), np.sqrt(2), 0.01, np.sqrt(2), np.sqrt(2), 1.0][i]
        again = jax.nn.initializers.orthogonal(scale)(jax.random.fold_in(mk, sha1_fold(name, 1)), kern.shape)
        assert np.array_equal(np.asarray(again), np.asarray(kern)), name
        dense[name] = dict(fold=sha1_fold(name, 1), shape=list(kern.shape), kernel=flist(kern),
                           bias_max_abs=float(np.max(np.abs(params[name]["bias"]))))
    flax_init = dict(seed=seed, key=u32(key), mk=u32(mk), rk=u32(rk), eval_key=u32(eval_key),
                     log_std=flist(params["log_std"]), dense=dense)

    # ---- the first iteration at the defaults (seed 0) ----
    runner, update_step = ref.build(args, key)
    ts, datas, obs0, step_count, ep_return, rkey = runner
    _, ak, _ = jax.random.split(rkey, 3)
    noise0 = jax.random.normal(ak, (args.num_envs, ref.ACT_DIM))
    rollout = ref.make_rollout(args.num_steps, args.num_envs)
    _, traj = jax.jit(rollout)(runner)
    t_obs, _, _, _, t_term, t_done, _, t_finished = traj
    runner1, (ret1, stats1) = update_step(runner)
    first = dict(
        num_envs=args.num_envs, num_steps=args.num_steps,
        reset_qpos=flist(datas.qpos), reset_qvel=flist(datas.qvel), obs0=flist(obs0),
        noise0=flist(noise0),
        obs_first16=flist(t_obs[:16]),
        terminated="".join("1" if v else "0" for v in np.asarray(t_term).ravel()),
        done="".join("1" if v else "0" for v in np.asarray(t_done).ravel()),
        mean_episode_return=float(ret1),
        loss=float(stats1[0]), pg_loss=float(stats1[1]), v_loss=float(stats1[2]), entropy=float(stats1[3]),
        key_after=u32(runner1[5]),
    )

    out = dict(
        format="horde-jax-streams",
        generator="tools/gen_jax_streams.py",
        jax=jax.__version__,
        keys=keys,
        normal_grid=dict(mantissa=mant, normal_bits=fbits(grid)),
        permutation=perms,
        flax_init=flax_init,
        first_iteration=first,
    )
    Path(cli.out).parent.mkdir(parents=True, exist_ok=True)
    Path(cli.out).write_text(json.dumps(out, separators=(",", ":")) + "\n")
    print(f"wrote {cli.out}")


if __name__ == "__main__":
    main()
