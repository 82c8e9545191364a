"""CleanRL-style continuous-action PPO in plain numpy on horde.make_vec.

One file, CleanRL's structure and names (ppo_continuous_action.py): a tanh
actor (state-independent log-std) and critic, GAE, clipped surrogate and
value loss, entropy bonus, global-norm clipping, Adam, minibatch epochs.
The hyperparameters default to horde's own (`horde.default_config()`, the
`PpoConfig` that `horde train` uses), so this trains what `horde train`
trains, only in Python: the envs are horde's, stepped by Rust.

    python examples/python/ppo_cartpole.py [--total-timesteps 300000] [--seed 1]

Truncated episodes (SAME_STEP autoreset: the real last observation is in
infos["final_obs"]) bootstrap from V(final_obs), as horde's trainer does.
"""

import argparse
import time

import numpy as np

import horde


def parse_args():
    d = horde.default_config()
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default=d["task"])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--total-timesteps", type=int, default=d["total_steps"])
    p.add_argument("--learning-rate", type=float, default=d["learning_rate"])
    p.add_argument("--num-envs", type=int, default=d["num_envs"])
    p.add_argument("--num-steps", type=int, default=d["num_steps"])
    p.add_argument("--gamma", type=float, default=d["gamma"])
    p.add_argument("--gae-lambda", type=float, default=d["gae_lambda"])
    p.add_argument("--num-minibatches", type=int, default=d["num_minibatches"])
    p.add_argument("--update-epochs", type=int, default=d["update_epochs"])
    p.add_argument("--clip-coef", type=float, default=d["clip_coef"])
    p.add_argument("--ent-coef", type=float, default=d["ent_coef"])
    p.add_argument("--vf-coef", type=float, default=d["vf_coef"])
    p.add_argument("--max-grad-norm", type=float, default=d["max_grad_norm"])
    p.add_argument("--hidden", type=int, default=d["hidden"])
    return p.parse_args()


class MLP:
    """in -> hidden -> hidden -> out, tanh, orthogonal init (CleanRL's layer_init)."""

    def __init__(self, rng, n_in, hidden, n_out, out_std):
        def ortho(shape, gain):
            a = rng.standard_normal(shape)
            u, _, vt = np.linalg.svd(a, full_matrices=False)
            return gain * (u if u.shape == shape else vt)

        self.params = [
            ortho((n_in, hidden), np.sqrt(2)), np.zeros(hidden),
            ortho((hidden, hidden), np.sqrt(2)), np.zeros(hidden),
            ortho((hidden, n_out), out_std), np.zeros(n_out),
        ]

    def forward(self, x):
        w1, b1, w2, b2, w3, b3 = self.params
        h1 = np.tanh(x @ w1 + b1)
        h2 = np.tanh(h1 @ w2 + b2)
        return h2 @ w3 + b3, (x, h1, h2)

    def backward(self, cache, dy):
        x, h1, h2 = cache
        _, _, w2, _, w3, _ = self.params
        dz2 = (dy @ w3.T) * (1 - h2**2)
        dz1 = (dz2 @ w2.T) * (1 - h1**2)
        return [x.T @ dz1, dz1.sum(0), h1.T @ dz2, dz2.sum(0), h2.T @ dy, dy.sum(0)]


class Adam:
    def __init__(self, params, lr, eps=1e-5):
        self.lr, self.eps, self.t = lr, eps, 0
        self.m = [np.zeros_like(p) for p in params]
        self.v = [np.zeros_like(p) for p in params]

    def step(self, params, grads):
        self.t += 1
        b1, b2 = 0.9, 0.999
        for p, g, m, v in zip(params, grads, self.m, self.v):
            m *= b1
            m += (1 - b1) * g
            v *= b2
            v += (1 - b2) * g * g
            mhat = m / (1 - b1**self.t)
            vhat = v / (1 - b2**self.t)
            p -= self.lr * mhat / (np.sqrt(vhat) + self.eps)


def main():
    args = parse_args()
    rng = np.random.default_rng(args.seed)
    envs = horde.make_vec(args.task, args.num_envs, seed=args.seed)
    obs_dim = envs.single_observation_space.shape[0]
    act_dim = envs.single_action_space.shape[0]
    actor = MLP(rng, obs_dim, args.hidden, act_dim, 0.01)
    critic = MLP(rng, obs_dim, args.hidden, 1, 1.0)
    log_std = np.zeros(act_dim)
    params = actor.params + [log_std] + critic.params
    opt = Adam(params, args.learning_rate)

    T, N = args.num_steps, args.num_envs
    batch_size = T * N
    minibatch_size = batch_size // args.num_minibatches
    num_iterations = args.total_timesteps // batch_size
    obs_buf = np.zeros((T, N, obs_dim))
    act_buf = np.zeros((T, N, act_dim))
    logp_buf = np.zeros((T, N))
    rew_buf = np.zeros((T, N))
    end_buf = np.zeros((T, N))  # terminated or truncated: the episode ends
    val_buf = np.zeros((T, N))

    next_obs, _ = envs.reset(seed=args.seed)
    next_obs = next_obs.astype(np.float64)
    global_step, start = 0, time.time()
    for iteration in range(1, num_iterations + 1):
        returns_seen = []
        for t in range(T):
            global_step += N
            obs_buf[t] = next_obs
            mean, _ = actor.forward(next_obs)
            value, _ = critic.forward(next_obs)
            std = np.exp(log_std)
            action = mean + std * rng.standard_normal(mean.shape)
            logp_buf[t] = (-0.5 * ((action - mean) / std) ** 2 - log_std - 0.5 * np.log(2 * np.pi)).sum(1)
            act_buf[t], val_buf[t] = action, value[:, 0]
            obs, reward, term, trunc, infos = envs.step(action.astype(np.float32))
            rew_buf[t] = reward
            if trunc.any():  # bootstrap truncated episodes from V(real last obs)
                final = infos["final_obs"][trunc].astype(np.float64)
                rew_buf[t, trunc] += args.gamma * critic.forward(final)[0][:, 0]
            end_buf[t] = term | trunc
            next_obs = obs.astype(np.float64)  # a copy: horde's obs is rewritten by the next step
            returns_seen += list(infos["episode"]["r"][infos["_episode"]])

        # GAE; episodes end at `end` (val_buf[t + 1] is then a new episode's)
        next_value = critic.forward(next_obs)[0][:, 0]
        adv = np.zeros((T, N))
        last = 0.0
        for t in reversed(range(T)):
            nv = next_value if t == T - 1 else val_buf[t + 1]
            # a truncated step's reward already holds gamma * V(final_obs)
            delta = rew_buf[t] + args.gamma * nv * (1 - end_buf[t]) - val_buf[t]
            last = delta + args.gamma * args.gae_lambda * (1 - end_buf[t]) * last
            adv[t] = last
        ret = adv + val_buf

        b_obs = obs_buf.reshape(batch_size, obs_dim)
        b_act = act_buf.reshape(batch_size, act_dim)
        b_logp, b_adv, b_ret = logp_buf.ravel(), adv.ravel(), ret.ravel()
        for _ in range(args.update_epochs):
            perm = rng.permutation(batch_size)
            for s in range(0, batch_size, minibatch_size):
                mb = perm[s:s + minibatch_size]
                B = len(mb)
                x, a = b_obs[mb], b_act[mb]
                mean, a_cache = actor.forward(x)
                value, c_cache = critic.forward(x)
                std = np.exp(log_std)
                z = (a - mean) / std
                logp = (-0.5 * z**2 - log_std - 0.5 * np.log(2 * np.pi)).sum(1)
                ratio = np.exp(logp - b_logp[mb])
                mb_adv = b_adv[mb]
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
                l1 = -mb_adv * ratio
                l2 = -mb_adv * np.clip(ratio, 1 - args.clip_coef, 1 + args.clip_coef)
                # d(mean(max(l1, l2)))/d logp: the unclipped branch only
                dlogp = np.where(l1 >= l2, -mb_adv * ratio, 0.0) / B
                d_mean = dlogp[:, None] * z / std
                d_log_std = (dlogp[:, None] * (z**2 - 1)).sum(0) - args.ent_coef
                d_value = args.vf_coef * (value[:, 0] - b_ret[mb]) / B
                grads = actor.backward(a_cache, d_mean) + [d_log_std] + critic.backward(c_cache, d_value[:, None])
                norm = np.sqrt(sum((g**2).sum() for g in grads))
                if norm > args.max_grad_norm:
                    grads = [g * (args.max_grad_norm / (norm + 1e-6)) for g in grads]
                opt.step(params, grads)

        sps = int(global_step / (time.time() - start))
        mean_ret = np.mean(returns_seen) if returns_seen else float("nan")
        print(f"iter {iteration:3d}/{num_iterations}  global_step {global_step:8d}  "
              f"episodic_return {mean_ret:7.1f}  SPS {sps}")

    # deterministic evaluation: the mean action on fresh envs, first episodes
    eval_envs = horde.make_vec(args.task, 64, seed=args.seed + 1000)
    obs, _ = eval_envs.reset()
    alive, total = np.ones(64, bool), np.zeros(64)
    for _ in range(eval_envs.max_episode_steps):
        obs, r, term, trunc, _ = eval_envs.step(actor.forward(obs.astype(np.float64))[0].astype(np.float32))
        total += r * alive
        alive &= ~(term | trunc)
        if not alive.any():
            break
    print(f"eval: mean return {total.mean():.1f} over 64 envs")
    return total.mean()


if __name__ == "__main__":
    main()
