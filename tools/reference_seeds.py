"""Runs the JAX/MJX reference PPO (shared/reference/ppo_mjx_ref.py) once per
seed at its defaults and writes the band in `horde seeds --json` format, so
`horde seeds --compare FILE` can draw horde's band next to it.

    python tools/reference_seeds.py --reference ../shared/reference \
        --seeds 0-99 --out docs/seeds_reference.json

All seeds run in one Python process with JAX's persistent compilation cache,
so the reference's set-up (about 25 s) and compile are paid once: each seed
then takes about 7 s on a 2-core machine. Every row is what
`ppo_mjx_ref.py --seed S` gives on its own (same eval return and params hash).
"""
import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")


def parse_seeds(text):
    out = []
    for entry in text.split(","):
        a, _, b = entry.strip().partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--reference", default=str(Path(__file__).resolve().parents[1] / "../shared/reference"))
    p.add_argument("--seeds", default="0-9")
    p.add_argument("--out", default="docs/seeds_reference.json")
    p.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "horde-ref-jax-cache"))
    cli = p.parse_args()
    seeds = parse_seeds(cli.seeds)
    sys.path.insert(0, str(Path(cli.reference).resolve()))
    import jax
    jax.config.update("jax_compilation_cache_dir", cli.cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
    import ppo_mjx_ref as ref

    rows = []
    start = time.perf_counter()
    for s in seeds:
        sys.argv = [sys.argv[0], "--seed", str(s)]
        args = ref.parse_args()
        r = ref.train(args)
        rows.append(dict(
            seed=s, eval_return=r["eval_return"], final_params_sha256=r["final_params_sha256"],
            episode_return=[h["ret"] if h["ret"] == h["ret"] else None for h in r["history"]],
            timing=dict(train_s=r["timing"]["train_loop_s"], wall_s=r["timing"]["total_s"],
                        env_steps_per_sec=r["timing"]["mean_env_steps_per_sec"]),
        ))
        print(f"seed {s}: eval return {r['eval_return']:.1f}", flush=True)
    out = dict(
        format="horde-seeds", version=1, label="JAX/MJX reference", task="cartpole",
        # (no summary: horde computes it from the rows when it reads the file)
        meta=dict(
            what="shared/reference/ppo_mjx_ref.py --seed S at its defaults, one row per seed",
            generator="tools/reference_seeds.py", wall_s=time.perf_counter() - start,
            measured_at=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            jax=jax.__version__, backend=jax.default_backend(), machine=platform.processor() or platform.machine(),
            cpus=os.cpu_count(), args={k: v for k, v in vars(ref.parse_args()).items() if k != "seed"},
        ),
        rows=rows,
    )
    Path(cli.out).parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(str(cli.out) + ".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(cli.out)
    print(f"wrote {cli.out}: {len(rows)} seeds")


if __name__ == "__main__":
    main()
