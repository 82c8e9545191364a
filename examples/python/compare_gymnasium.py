"""Steps horde.make_vec and Gymnasium's own MuJoCo env from the same states.

For each Gymnasium v5 task horde has, Gymnasium's env (MuJoCo C) runs a
random policy; before every step its state (qpos, qvel) is copied into a
horde env (`set_state`), both take the same action, and the observations
and rewards are compared, scaled |horde - gymnasium| / max(1, |gymnasium|).
horde runs f64 physics here; its observations and rewards are float32, so
errors of about 1e-7 are the float32 rounding. Ant's reward is the
exception: its forward reward needs the torso position of the previous
step's last RK4 stage, which horde keeps per env but cannot recompute from
(qpos, qvel) when a state is set from outside (seen here: 3e-2), while its
observations agree as the others'.

    pip install "gymnasium[mujoco]"
    python examples/python/compare_gymnasium.py [--steps 200]

(horde's fixture tests make the same comparison in Rust from recorded
Gymnasium states; this script makes it live, from Python.)
"""

import argparse

import gymnasium as gym
import numpy as np

import horde

TASKS = {
    "inverted_pendulum": "InvertedPendulum-v5",
    "inverted_double_pendulum": "InvertedDoublePendulum-v5",
    "reacher": "Reacher-v5",
    "half_cheetah": "HalfCheetah-v5",
    "hopper": "Hopper-v5",
    "walker2d": "Walker2d-v5",
    "ant": "Ant-v5",
}


def scaled(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))) if a.size else 0.0


def compare(task, gym_id, steps, seed):
    genv = gym.make(gym_id)
    henv = horde.make_vec(task, 1, seed=seed, precision="f64")
    henv.reset()
    gobs, _ = genv.reset(seed=seed)
    data = genv.unwrapped.data
    worst_obs = worst_rew = 0.0
    term_agree = ends = 0
    for _ in range(steps):
        henv.set_state(0, data.qpos.copy(), data.qvel.copy())
        action = genv.action_space.sample()
        gobs, grew, gterm, gtrunc, _ = genv.step(action)
        hobs, hrew, hterm, htrunc, infos = henv.step(action[None].astype(np.float32))
        hfinal = infos["final_obs"][0]  # the real next obs, even where horde's episode ended
        worst_obs = max(worst_obs, scaled(hfinal, gobs))
        worst_rew = max(worst_rew, scaled(hrew[0], grew))
        term_agree += bool(hterm[0]) == bool(gterm)
        if gterm or gtrunc:
            ends += 1
            gobs, _ = genv.reset()
    genv.close()
    return worst_obs, worst_rew, term_agree, ends


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tasks", default=",".join(TASKS))
    args = p.parse_args()
    print(f"{'task':26s} {'steps':>5s} {'obs err':>9s} {'reward err':>10s} {'terminated agrees':>18s} {'episodes ended':>14s}")
    for task in args.tasks.split(","):
        o, r, agree, ends = compare(task, TASKS[task], args.steps, args.seed)
        print(f"{task:26s} {args.steps:5d} {o:9.1e} {r:10.1e} {agree:>12d}/{args.steps:<5d} {ends:14d}")


if __name__ == "__main__":
    main()
