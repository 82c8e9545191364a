"""Env-steps/s of horde.make_vec driven from a Python loop with random
actions, against `horde bench env` (the same envs without Python), in
alternating rounds, and against Gymnasium's SyncVectorEnv (and EnvPool
where it is installed).

    python examples/python/bench_vec.py [--num-envs 4096] [--rounds 3] [--json out.json]

Figures:
- horde-python, table: actions drawn once (64 batches of uniform actions,
  cycled, as `horde bench physics` cycles its controls), so the loop times
  `env.step` alone; `horde bench env`'s `env_steps_per_sec_step_only` is
  its Rust-only counterpart.
- horde-python, fresh: a new numpy draw every step into a preallocated
  array (`rng.random(out=...)`), against `horde bench env`'s
  `env_steps_per_sec`, which draws its actions every step too.
- the Python-side overhead of one `step` call: the time per call at
  num_envs 16 (one SIMD block, under a microsecond of physics) minus the
  Rust-only step time of the same envs, and at `--num-envs` the per-call
  time minus `horde bench env`'s per-step time.
"""

import argparse
import json
import os
import pathlib
import subprocess
import time

import numpy as np

import horde

ROOT = pathlib.Path(__file__).resolve().parents[2]


def load():
    try:
        return os.getloadavg()
    except OSError:
        return (float("nan"),) * 3


def horde_python(num_envs, steps, fresh, threads=None):
    env = horde.make_vec("cartpole", num_envs, threads=threads)
    env.reset(seed=0)
    lo, hi = env.single_action_space.low, env.single_action_space.high
    rng = np.random.default_rng(0)
    table = [rng.uniform(lo, hi, (num_envs, len(lo))).astype(np.float32) for _ in range(64)]
    buf = np.empty((num_envs, len(lo)), np.float32)
    step = env.step
    for k in range(20):
        step(table[k % 64])
    t0 = time.perf_counter()
    if fresh:
        scale, shift = (hi - lo).astype(np.float32), lo.astype(np.float32)
        for _ in range(steps):
            rng.random(out=buf, dtype=np.float32)
            buf *= scale
            buf += shift
            step(buf)
    else:
        for k in range(steps):
            step(table[k & 63])
    secs = time.perf_counter() - t0
    return {"env_steps_per_sec": num_envs * steps / secs, "us_per_call": 1e6 * secs / steps}


def bench_env(exe, num_envs, steps):
    out = subprocess.run(
        [str(exe), "bench", "env", "--task", "cartpole", "--num-envs", str(num_envs),
         "--steps", str(steps), "--json"],
        check=True, capture_output=True, text=True,
    )
    row = json.loads(out.stdout)["rows"][0]
    return {
        "env_steps_per_sec": row["env_steps_per_sec"],
        "env_steps_per_sec_step_only": row["env_steps_per_sec_step_only"],
        "us_per_step": 1e6 * row["seconds"] / row["steps"],
        "us_per_step_only": 1e6 * num_envs / row["env_steps_per_sec_step_only"],
    }


def gym_sync(num_envs, steps):
    import gymnasium as gym

    env = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(num_envs)])
    env.reset(seed=0)
    acts = [env.action_space.sample() for _ in range(8)]
    t0 = time.perf_counter()
    for k in range(steps):
        env.step(acts[k % 8])
    secs = time.perf_counter() - t0
    env.close()
    return num_envs * steps / secs


def gym_numpy_vector(num_envs, steps):
    import gymnasium as gym

    env = gym.make_vec("CartPole-v1", num_envs, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    acts = [env.action_space.sample() for _ in range(8)]
    t0 = time.perf_counter()
    for k in range(steps):
        env.step(acts[k % 8])
    secs = time.perf_counter() - t0
    return num_envs * steps / secs


def envpool_cartpole(num_envs, steps):
    import envpool

    env = envpool.make("CartPole-v1", env_type="gymnasium", num_envs=num_envs, seed=0)
    env.reset()
    acts = [np.random.default_rng(k).integers(0, 2, num_envs) for k in range(8)]
    t0 = time.perf_counter()
    for k in range(steps):
        env.step(acts[k % 8])
    secs = time.perf_counter() - t0
    return num_envs * steps / secs


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--gym-steps", type=int, default=20)
    p.add_argument("--horde-bin", default=os.environ.get("HORDE_BIN", ROOT / "target" / "release" / "horde"))
    p.add_argument("--json", help="write the figures here")
    args = p.parse_args()
    n = args.num_envs
    res = {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "num_envs": n, "steps": args.steps,
           "cpus": os.cpu_count(), "load_before": load(), "rounds": []}
    for r in range(args.rounds):
        rnd = {
            "horde_python_table": horde_python(n, args.steps, fresh=False),
            "bench_env": bench_env(args.horde_bin, n, args.steps),
            "horde_python_fresh": horde_python(n, args.steps, fresh=True),
            "horde_python_16": horde_python(16, 20000, fresh=False),
            "bench_env_16": bench_env(args.horde_bin, 16, 20000),
            "load": load(),
        }
        t, b = rnd["horde_python_table"], rnd["bench_env"]
        rnd["ratio_table_vs_step_only"] = t["env_steps_per_sec"] / b["env_steps_per_sec_step_only"]
        rnd["ratio_fresh_vs_bench_env"] = rnd["horde_python_fresh"]["env_steps_per_sec"] / b["env_steps_per_sec"]
        rnd["overhead_us_16"] = rnd["horde_python_16"]["us_per_call"] - rnd["bench_env_16"]["us_per_step_only"]
        rnd["overhead_us_n"] = t["us_per_call"] - b["us_per_step_only"]
        res["rounds"].append(rnd)
        print(f"round {r + 1}: horde-python {t['env_steps_per_sec'] / 1e6:.2f}M (table) "
              f"{rnd['horde_python_fresh']['env_steps_per_sec'] / 1e6:.2f}M (fresh) | bench env "
              f"{b['env_steps_per_sec_step_only'] / 1e6:.2f}M (step only) {b['env_steps_per_sec'] / 1e6:.2f}M | "
              f"ratios {rnd['ratio_table_vs_step_only']:.2f} {rnd['ratio_fresh_vs_bench_env']:.2f} | "
              f"overhead {rnd['overhead_us_16']:.1f} us/call (16 envs), {rnd['overhead_us_n']:.1f} us ({n} envs) | "
              f"load {rnd['load'][0]:.2f}", flush=True)
    res["gymnasium_sync_vector_env_cartpole_v1"] = gym_sync(n, args.gym_steps)
    print(f"gymnasium SyncVectorEnv(CartPole-v1) x {n}: {res['gymnasium_sync_vector_env_cartpole_v1'] / 1e6:.3f}M env-steps/s")
    res["gymnasium_numpy_cartpole_vector_env"] = gym_numpy_vector(n, args.steps)
    print(f"gymnasium CartPoleVectorEnv (numpy) x {n}: {res['gymnasium_numpy_cartpole_vector_env'] / 1e6:.2f}M env-steps/s")
    try:
        res["envpool_cartpole_v1"] = envpool_cartpole(n, args.steps)
        print(f"EnvPool CartPole-v1 x {n}: {res['envpool_cartpole_v1'] / 1e6:.2f}M env-steps/s")
    except Exception as e:  # not installed, or does not run here
        res["envpool_cartpole_v1"] = f"not run: {type(e).__name__}: {e}"
        print(f"EnvPool: {res['envpool_cartpole_v1']}")
    res["load_after"] = load()
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
