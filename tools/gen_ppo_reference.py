"""Generates tests/data/ppo_reference/ppo_reference.json: what the JAX/MJX
reference PPO (shared/reference/ppo_mjx_ref.py, the competitor horde is
measured against) computes for one fixed input, so that horde's PPO can be
checked against the real thing rather than against a re-derivation.

The fixture holds
  * `update`: the reference's own initial network (flax orthogonal init),
    a batch of 256 transitions, the loss statistics of each of 4 full-batch
    steps of the reference's `make_update` (clipped surrogate, value
    clipping, entropy bonus, global-norm clipping, Adam) and the parameters
    after the last of them; the ratio clip, the value clip and the
    gradient-norm clip are all active on some rows / steps;
  * `gae`: a 64-step x 8-env trajectory with terminations and truncations and
    the reference's `compute_gae` advantages and returns.

Run it with the reference's virtual environment (JAX, flax, optax, MJX):

    python tools/gen_ppo_reference.py --reference ../shared/reference \
        --out tests/data/ppo_reference/ppo_reference.json

It imports the reference module and calls its functions; nothing of the
reference is copied into horde. Deterministic (fixed numpy seed, JAX on CPU).
"""
import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--reference", default=str(Path(__file__).resolve().parents[1] / "../shared/reference"))
    p.add_argument("--out", default="tests/data/ppo_reference/ppo_reference.json")
    cli = p.parse_args()
    sys.path.insert(0, str(Path(cli.reference).resolve()))
    sys.argv = [sys.argv[0]]  # the reference parses its own defaults

    import jax
    import jax.numpy as jnp
    import numpy as np
    import optax
    from flax.training.train_state import TrainState
    import ppo_mjx_ref as ref

    rng = np.random.default_rng(20261212)
    f32 = lambda x: np.asarray(x, dtype=np.float32)  # noqa: E731
    # Each float32 as its shortest round-trip decimal (at most 9 digits).
    flist = lambda x: [float(np.format_float_positional(v, unique=True, trim="0"))  # noqa: E731
                       for v in np.asarray(x, dtype=np.float32).ravel()]

    # ---- the update ----
    args = ref.parse_args()
    args.ent_coef = 0.01  # nonzero, so the entropy term's gradient is exercised too
    args.update_epochs = 1
    b, hidden, k_steps = 256, args.hidden_dim, 4
    model = ref.ActorCritic(hidden)
    params0 = model.init(jax.random.PRNGKey(7), jnp.zeros((1, ref.OBS_DIM)))["params"]

    # Cartpole-like observations: x, xdot, cos(theta), sin(theta), thetadot.
    theta = rng.uniform(-0.2, 0.2, b)
    obs = f32(np.stack([rng.uniform(-2, 2, b), rng.normal(0, 1, b), np.cos(theta), np.sin(theta),
                        rng.normal(0, 1, b)], axis=1))
    mean0, logstd0, value0 = model.apply({"params": params0}, jnp.asarray(obs))
    actions = f32(np.asarray(mean0) + rng.normal(0, 1, (b, 1)))
    # Rollout log-probs off from the current policy, so ratios spread beyond the clip range.
    logprob = f32(np.asarray(ref.gaussian_logprob(jnp.asarray(actions), mean0, logstd0))
                  + rng.normal(0, 0.25, b))
    advantages = f32(rng.normal(0.5, 3.0, b))
    # Rollout values off from the critic by more than clip_coef on many rows (value clipping),
    # returns of cartpole's size (a large value loss: the gradient-norm clip is active; horde's
    # test checks that from its own gradient norm, which this fixture does not hold).
    values = f32(np.asarray(value0) + rng.normal(0, 0.3, b))
    returns = f32(values + rng.uniform(0, 40, b))
    flat = tuple(jnp.asarray(x) for x in (obs, actions, logprob, advantages, returns, values))

    tx = optax.chain(optax.clip_by_global_norm(args.max_grad_norm), optax.adam(args.lr, eps=1e-5))
    ts = TrainState.create(apply_fn=model.apply, params=params0, tx=tx)
    update = jax.jit(ref.make_update(args, b, b))  # one minibatch = the whole batch

    def layout(p):
        """horde's flat layout per MLP: l1.weight [in, h], l1.bias, l2.weight, l2.bias, l3.weight, l3.bias."""
        def mlp(names):
            return flist(np.concatenate([np.asarray(p[n][leaf], dtype=np.float32).ravel()
                                         for n in names for leaf in ("kernel", "bias")]))
        return dict(actor=mlp(["Dense_0", "Dense_1", "Dense_2"]), log_std=flist(p["log_std"]),
                    critic=mlp(["Dense_3", "Dense_4", "Dense_5"]))

    steps = []
    for k in range(k_steps):
        ts, stats = update(ts, flat, jax.random.PRNGKey(100 + k))
        loss, pg, v_loss, entropy = (float(s) for s in stats)
        steps.append(dict(loss=loss, pg_loss=pg, v_loss=v_loss, entropy=entropy))

    # ---- GAE ----
    t_max, n = 64, 8
    g_values = f32(rng.normal(20, 5, (t_max, n)))
    u = rng.uniform(0, 1, (t_max, n))
    terminated = u < 0.06
    truncated = (u > 0.96) & ~terminated
    done = terminated | truncated
    bootstrap = f32(np.where(done, rng.normal(20, 5, (t_max, n)), 0.0))
    last_value = f32(rng.normal(20, 5, n))
    zeros = jnp.zeros((t_max, n))
    traj = (zeros, zeros, zeros, jnp.asarray(g_values), jnp.asarray(terminated), jnp.asarray(done),
            jnp.asarray(bootstrap), zeros)
    adv, ret = jax.jit(ref.compute_gae, static_argnums=(2, 3))(traj, jnp.asarray(last_value),
                                                               args.gamma, args.gae_lambda)

    out = dict(
        format="horde-ppo-reference",
        format_version=1,
        generator="tools/gen_ppo_reference.py",
        reference="shared/reference/ppo_mjx_ref.py (make_update, compute_gae)",
        versions=dict(jax=jax.__version__, optax=optax.__version__, numpy=np.__version__),
        update=dict(
            obs_dim=ref.OBS_DIM, act_dim=ref.ACT_DIM, hidden=hidden, rows=b,
            clip_coef=args.clip_coef, ent_coef=args.ent_coef, vf_coef=args.vf_coef,
            max_grad_norm=args.max_grad_norm, learning_rate=args.lr, adam_eps=1e-5,
            params0=layout(params0),
            batch=dict(obs=flist(obs), actions=flist(actions), logprobs=flist(logprob),
                       advantages=flist(advantages), returns=flist(returns), values=flist(values)),
            steps=steps,
            params_final=layout(ts.params),
        ),
        gae=dict(
            num_steps=t_max, num_envs=n, gamma=args.gamma, gae_lambda=args.gae_lambda,
            values=flist(g_values), terminated=[bool(x) for x in terminated.ravel()],
            truncated=[bool(x) for x in truncated.ravel()], final_values=flist(bootstrap),
            last_values=flist(last_value), advantages=flist(adv), returns=flist(ret),
        ),
    )
    Path(cli.out).parent.mkdir(parents=True, exist_ok=True)
    Path(cli.out).write_text(json.dumps(out, separators=(",", ":")) + "\n")
    print(f"wrote {cli.out}")


if __name__ == "__main__":
    main()
